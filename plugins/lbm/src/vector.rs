//! The vector builds of the fused kernel ([`crate::simd`], x86-64) for any storage
//! type: the two-array row, the row from pulled f64 populations and the in-place (AA)
//! row. f64 and f32 storage have builds; these functions pick them by type (the check
//! folds away at compile time), and answer "no build" (false, or 0 sites done) for any
//! other storage type, on other architectures and where the CPU lacks the instruction
//! set ([`crate::isa`]): the caller then takes the portable kernel.

// The casts between a generic row and the row of the type it is, after checking that
// the types are the same.
#![allow(unsafe_code)]

use crate::d3q19::Q;
use crate::fused::Row;
use crate::storage::Storage;
use std::any::TypeId;

/// `row` as a row of `T` from `V` where `S` is `T` and `U` is `V`.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn cast<'r, 'a, S: 'static, U: 'static, T: 'static, V: 'static>(
    row: &'r mut Row<'a, S, U>,
) -> Option<&'r mut Row<'a, T, V>> {
    (TypeId::of::<S>() == TypeId::of::<T>() && TypeId::of::<U>() == TypeId::of::<V>()).then(|| {
        // SAFETY: S is T and U is V, so the two are one type
        unsafe { &mut *(row as *mut Row<'a, S, U>).cast::<Row<'a, T, V>>() }
    })
}

/// Collide a two-array row with the vector build for storage `S` where there is one
/// (an empty `row.vel` stores no velocities); false where there is none.
pub(crate) fn row<S: Storage>(row: &mut Row<'_, S>, omega: f64, omega_odd: f64) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(r) = cast::<S, S, f64, f64>(row) {
            return crate::simd::f64_row(r, omega, omega_odd);
        }
        if let Some(r) = cast::<S, S, f32, f32>(row) {
            return crate::simd::f32_row(r, omega, omega_odd);
        }
    }
    let _ = (row, omega, omega_odd);
    false
}

/// As [`row`], from a row of populations already pulled (f64, the row passes' buffer).
pub(crate) fn pulled_row<S: Storage>(
    row: &mut Row<'_, S, f64>,
    omega: f64,
    omega_odd: f64,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(r) = cast::<S, f64, f64, f64>(row) {
            return crate::simd::f64_row(r, omega, omega_odd);
        }
        if let Some(r) = cast::<S, f64, f32, f64>(row) {
            return crate::simd::f32_pulled_row(r, omega, omega_odd);
        }
    }
    let _ = (row, omega, omega_odd);
    false
}

/// The in-place (AA) vector kernel on a row of storage `S`, pattern `P` (1: even step,
/// 2: odd step; see `crate::simd`): returns the first site it left, 0 where there is no
/// such kernel. An empty `vel` stores no velocities. `last`: whether the row's last
/// site is wanted (not where it is set after the step): a row's last sites past the
/// groups, which the f64 kernel takes one lane at a time, are left to the caller where
/// the last one alone is left and not wanted.
///
/// # Safety
/// `a` and the rows as the kernel's contract requires (every index in bounds, each
/// site reading and writing only its own slots).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn in_place<S: Storage, const P: u8>(
    a: *mut S,
    from: &[usize; Q],
    to: &[usize; Q],
    vel: &mut [[f64; 3]],
    force: Option<&[[f64; 3]]>,
    nx: usize,
    last: bool,
    omega: f64,
    omega_odd: f64,
) -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        let (o, oo) = (omega, omega_odd);
        if TypeId::of::<S>() == TypeId::of::<f64>() {
            // SAFETY: S is f64; the rest is the caller's contract
            return unsafe {
                crate::simd::f64_in_place::<P>(a.cast(), from, to, vel, force, nx, last, o, oo)
            };
        }
        if TypeId::of::<S>() == TypeId::of::<f32>() {
            // SAFETY: S is f32; the rest is the caller's contract
            return unsafe {
                crate::simd::f32_in_place::<P>(a.cast(), from, to, vel, force, nx, last, o, oo)
            };
        }
    }
    let _ = (a, from, to, vel, force, nx, last, omega, omega_odd);
    0
}
