//! The vector builds of the fused kernel ([`crate::fused`]): one generic core over a
//! lane type, instantiated for each instruction set the CPU may have.
//!
//! The core ([`core`]) pulls and collides a group of `L::N` sites per instruction, every
//! step written out (no loops over the velocity set), the 19 source and destination
//! rows addressed by pointers checked once per row. What varies is the lane type
//! ([`Lanes`]): its width, its arithmetic (f64 on the populations, or f32 on the stored
//! deviations f_i - w_i) and the instructions behind each operation; and how a storage
//! type loads and stores lanes ([`Io`]). The builds:
//!
//! | build | lanes | storage | arithmetic |
//! |---|---|---|---|
//! | `avx2::f64_core` | 4 x f64 (`__m256d`) | f64 | f64, the reference's bits |
//! | `avx2::f32_core` | 4 x f64 | f32 | f64, the reference's bits |
//! | `avx2::f32_pulled_core` | 4 x f64 | f64 in, f32 out | f64, the reference's bits |
//! | `avx2::f32x8_core` | 8 x f32 (`__m256`) | f32 | f32 on the deviations |
//! | `avx512::f64_core` | 8 x f64 (`__m512d`) | f64 | f64, the reference's bits |
//! | `avx512::f32x16_core` | 16 x f32 (`__m512`) | f32 | f32, the bits of `f32x8_core` |
//!
//! Every lane computes the same operations in the same order whatever the width (no
//! fused multiply-add, no horizontal operation), so the f64 builds give the portable
//! kernel's bits and the two f32 builds give each other's; the tests check both on
//! whichever builds the CPU runs.
//!
//! Why hand-written intrinsics behind a trait rather than a dispatch crate (`pulp`,
//! `multiversion`) or `std::simd`: the kernel needs lane blends at the row ends, the
//! velocity transpose and exact control of the order of operations (bit identity with
//! the reference); `std::simd` is not stable; `multiversion` recompiles scalar code
//! for several targets, which leaves the portable kernel's site-by-site structure as
//! it is (that kernel runs at a fifth of the vector builds: 21 against 93-117 MLUPS,
//! f64, 128^3, 2 threads, Intel Xeon with AVX-512); `pulp` would give the same
//! generic-over-lanes structure as [`Lanes`] but with its own operation set and none of
//! the blends and transposes needed here. The trait costs nothing: every method is
//! `#[inline(always)]` and the generic core is instantiated inside a function compiled
//! for the instruction set (`#[target_feature]`), so the intrinsics inline into it.

#![allow(unsafe_code)]

use crate::d3q19::{E, OPP, Q, W};
use crate::fused::Row;
use std::arch::x86_64::*;

/// How far ahead (in bytes of a source row) the source rows are prefetched: 512 (64
/// f64 sites) measured best of 0, 256, 512, 1024 (5-15 % faster than none at 128^3;
/// the hardware prefetchers lose track of 19 interleaved streams).
const PF_BYTES: usize = 512;

/// A vector of `N` lanes and its arithmetic.
///
/// # Safety
/// Every method needs the instruction set of the lane type; they are called only from
/// the functions compiled for it (`avx2`, `avx512`).
pub(crate) trait Lanes: Copy {
    /// Lanes per vector.
    const N: usize;
    /// Whether the arithmetic is on the stored deviations d_i = f_i - w_i (in f32:
    /// rho = 1 + sum d_i, so that rounding acts on values of the order of the Mach
    /// number) rather than on the populations themselves (f64).
    const DEVIATIONS: bool;
    /// Every lane `v` (rounded to the lane type).
    unsafe fn splat(v: f64) -> Self;
    /// Lane by lane `self + o`.
    unsafe fn add(self, o: Self) -> Self;
    /// Lane by lane `self - o`.
    unsafe fn sub(self, o: Self) -> Self;
    /// Lane by lane `self * o`.
    unsafe fn mul(self, o: Self) -> Self;
    /// Lane by lane `self / o`.
    unsafe fn div(self, o: Self) -> Self;
    /// The sign of every lane flipped (exact, zeros included).
    unsafe fn neg(self) -> Self;
    /// Lane 0 replaced by `v`.
    unsafe fn with_first(self, v: f64) -> Self;
    /// Lane `N - 1` replaced by `v`.
    unsafe fn with_last(self, v: f64) -> Self;
    /// The lanes as f64 (the first `N` entries).
    unsafe fn lanes(self) -> [f64; 16];
    /// A vector of the `N` values at `v`.
    unsafe fn from_f64(v: *const f64) -> Self;
    /// The three vectors' lanes as f64 triples, (x0 y0 z0 x1 y1 z1 ..) at `out`
    /// (3 `N` values).
    unsafe fn store_xyz(x: Self, y: Self, z: Self, out: *mut f64);
}

/// How a storage type holds lanes of `L`.
///
/// # Safety
/// As for [`Lanes`].
pub(crate) trait Io<L: Lanes>: Copy {
    /// The lanes from `L::N` stored values at `p`, whose lattice weight is `w`.
    unsafe fn load(p: *const Self, w: f64) -> L;
    /// Store the lanes of `v` (lattice weight `w`) at `p`.
    unsafe fn store(p: *mut Self, v: L, w: f64);
    /// The lane value of one stored value (as f64).
    fn scalar_in(self, w: f64) -> f64;
    /// The stored value of one lane value.
    fn scalar_out(v: f64, w: f64) -> Self;
    /// Store the lanes of `v` (lattice weight `w`) at `p` but one, lane 0 (`skip_first`)
    /// or lane `L::N - 1`: lane l at `p + l`, each as [`Io::scalar_out`] stores it.
    #[inline(always)]
    unsafe fn store_but_one(p: *mut Self, v: L, w: f64, skip_first: bool) {
        let lanes = v.lanes();
        let skip = if skip_first { 0 } else { L::N - 1 };
        for (l, value) in lanes[..L::N].iter().enumerate() {
            if l != skip {
                *p.add(l) = Self::scalar_out(*value, w);
            }
        }
    }
}

/// One f64 lane (the low lane of an SSE2 register, scalar operations): the in-place
/// rows' last sites past the groups of four, by the groups' own code.
#[derive(Clone, Copy)]
pub(crate) struct F64x1(__m128d);
/// Four f64 lanes (AVX2).
#[derive(Clone, Copy)]
pub(crate) struct F64x4(__m256d);
/// Eight f64 lanes (AVX-512F).
#[derive(Clone, Copy)]
pub(crate) struct F64x8(__m512d);
/// Eight f32 lanes (AVX2).
#[derive(Clone, Copy)]
pub(crate) struct F32x8(__m256);
/// Sixteen f32 lanes (AVX-512F).
#[derive(Clone, Copy)]
pub(crate) struct F32x16(__m512);

/// (x0 x1 x2 x3), (y0 ..), (z0 ..) stored as x0 y0 z0 x1 y1 z1 .. at `out` (AVX).
#[inline(always)]
unsafe fn transpose_store(x: __m256d, y: __m256d, z: __m256d, out: *mut f64) {
    let xy_lo = _mm256_unpacklo_pd(x, y); // x0 y0 x2 y2
    let yz_hi = _mm256_unpackhi_pd(y, z); // y1 z1 y3 z3
    let zx = _mm256_blend_pd::<0b1010>(z, x); // z0 x1 z2 x3
    _mm256_storeu_pd(out, _mm256_permute2f128_pd::<0x20>(xy_lo, zx)); // x0 y0 z0 x1
    _mm256_storeu_pd(out.add(4), _mm256_permute2f128_pd::<0x30>(yz_hi, xy_lo)); // y1 z1 x2 y2
    _mm256_storeu_pd(out.add(8), _mm256_permute2f128_pd::<0x31>(zx, yz_hi)); // z2 x3 y3 z3
}

/// The items of a [`Lanes`] implementation that are one intrinsic each: the width `N`,
/// `DEVIATIONS`, `splat` (the value rounded to the lane type `$t`) and the four
/// operations.
macro_rules! lane_arith {
    ($n:expr, $dev:expr, $t:ty, $set1:ident, $add:ident, $sub:ident, $mul:ident, $div:ident) => {
        const N: usize = $n;
        const DEVIATIONS: bool = $dev;
        #[inline(always)]
        unsafe fn splat(v: f64) -> Self {
            Self($set1(v as $t))
        }
        #[inline(always)]
        unsafe fn add(self, o: Self) -> Self {
            Self($add(self.0, o.0))
        }
        #[inline(always)]
        unsafe fn sub(self, o: Self) -> Self {
            Self($sub(self.0, o.0))
        }
        #[inline(always)]
        unsafe fn mul(self, o: Self) -> Self {
            Self($mul(self.0, o.0))
        }
        #[inline(always)]
        unsafe fn div(self, o: Self) -> Self {
            Self($div(self.0, o.0))
        }
    };
}

/// `neg`, `with_first` and `with_last` of an AVX2 [`Lanes`] type of lane type `$t`:
/// the sign flipped by xor with -0 (`$xor`), an end lane replaced by a blend (`$blend`,
/// lane 0 by mask 1, the last lane by `$last`).
macro_rules! lane_edges_avx2 {
    ($t:ty, $set1:ident, $xor:ident, $blend:ident, $last:literal) => {
        #[inline(always)]
        unsafe fn neg(self) -> Self {
            Self($xor(self.0, $set1(-0.0)))
        }
        #[inline(always)]
        unsafe fn with_first(self, v: f64) -> Self {
            Self($blend::<1>(self.0, $set1(v as $t)))
        }
        #[inline(always)]
        unsafe fn with_last(self, v: f64) -> Self {
            Self($blend::<$last>(self.0, $set1(v as $t)))
        }
    };
}

/// The same for an AVX-512F [`Lanes`] type: the sign flipped by an integer xor with
/// `$sign` (AVX-512F has no floating-point xor; it is AVX-512DQ), through the casts
/// `$to_int` and `$from_int`; the end lanes by a masked blend (`$last`: the last lane's
/// mask).
macro_rules! lane_edges_avx512 {
    ($t:ty, $set1:ident, $blend:ident, $last:literal, $sign:expr, $to_int:ident, $from_int:ident) => {
        #[inline(always)]
        unsafe fn neg(self) -> Self {
            Self($from_int(_mm512_xor_si512($to_int(self.0), $sign)))
        }
        #[inline(always)]
        unsafe fn with_first(self, v: f64) -> Self {
            Self($blend(1, self.0, $set1(v as $t)))
        }
        #[inline(always)]
        unsafe fn with_last(self, v: f64) -> Self {
            Self($blend($last, self.0, $set1(v as $t)))
        }
    };
}

/// `lanes` and `from_f64` of a [`Lanes`] type of f64 lanes: one unaligned store or
/// load (`$store`, `$load`).
macro_rules! f64_lane_io {
    ($load:ident, $store:ident) => {
        #[inline(always)]
        unsafe fn lanes(self) -> [f64; 16] {
            let mut out = [0.0; 16];
            $store(out.as_mut_ptr(), self.0);
            out
        }
        #[inline(always)]
        unsafe fn from_f64(v: *const f64) -> Self {
            Self($load(v))
        }
    };
}

/// An [`Io`] of a storage type `$t` whose lanes `$lanes` hold the stored values as they
/// are (loaded by `$load`, stored by `$store`; no weight added), and where given, the
/// store of all lanes but an end one by one masked store (`$masked`, mask type `$m`).
macro_rules! plain_io {
    ($(#[$doc:meta])* $lanes:ident, $t:ty, $load:ident, $store:ident
        $(, $masked:ident, $m:ty)?) => {
        $(#[$doc])*
        impl Io<$lanes> for $t {
            #[inline(always)]
            unsafe fn load(p: *const $t, _w: f64) -> $lanes {
                $lanes($load(p))
            }
            #[inline(always)]
            unsafe fn store(p: *mut $t, v: $lanes, _w: f64) {
                $store(p, v.0)
            }
            #[inline(always)]
            fn scalar_in(self, _w: f64) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn scalar_out(v: f64, _w: f64) -> $t {
                v as $t
            }
            $(
            #[inline(always)]
            unsafe fn store_but_one(p: *mut $t, v: $lanes, _w: f64, skip_first: bool) {
                let all: $m = !0;
                $masked(p, if skip_first { all << 1 } else { all >> 1 }, v.0)
            }
            )?
        }
    };
}

impl Lanes for F64x1 {
    lane_arith!(
        1,
        false,
        f64,
        _mm_set1_pd,
        _mm_add_sd,
        _mm_sub_sd,
        _mm_mul_sd,
        _mm_div_sd
    );
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        Self(_mm_xor_pd(self.0, _mm_set1_pd(-0.0)))
    }
    #[inline(always)]
    unsafe fn with_first(self, v: f64) -> Self {
        Self(_mm_set_sd(v))
    }
    #[inline(always)]
    unsafe fn with_last(self, v: f64) -> Self {
        Self(_mm_set_sd(v))
    }
    #[inline(always)]
    unsafe fn lanes(self) -> [f64; 16] {
        let mut out = [0.0; 16];
        _mm_store_sd(out.as_mut_ptr(), self.0);
        out
    }
    #[inline(always)]
    unsafe fn from_f64(v: *const f64) -> Self {
        Self(_mm_load_sd(v))
    }
    #[inline(always)]
    unsafe fn store_xyz(x: Self, y: Self, z: Self, out: *mut f64) {
        _mm_store_sd(out, x.0);
        _mm_store_sd(out.add(1), y.0);
        _mm_store_sd(out.add(2), z.0);
    }
}

impl Lanes for F64x4 {
    lane_arith!(
        4,
        false,
        f64,
        _mm256_set1_pd,
        _mm256_add_pd,
        _mm256_sub_pd,
        _mm256_mul_pd,
        _mm256_div_pd
    );
    lane_edges_avx2!(f64, _mm256_set1_pd, _mm256_xor_pd, _mm256_blend_pd, 8);
    f64_lane_io!(_mm256_loadu_pd, _mm256_storeu_pd);
    #[inline(always)]
    unsafe fn store_xyz(x: Self, y: Self, z: Self, out: *mut f64) {
        transpose_store(x.0, y.0, z.0, out);
    }
}

impl Lanes for F64x8 {
    lane_arith!(
        8,
        false,
        f64,
        _mm512_set1_pd,
        _mm512_add_pd,
        _mm512_sub_pd,
        _mm512_mul_pd,
        _mm512_div_pd
    );
    lane_edges_avx512!(
        f64,
        _mm512_set1_pd,
        _mm512_mask_blend_pd,
        0x80,
        _mm512_set1_epi64(i64::MIN),
        _mm512_castpd_si512,
        _mm512_castsi512_pd
    );
    f64_lane_io!(_mm512_loadu_pd, _mm512_storeu_pd);
    #[inline(always)]
    unsafe fn store_xyz(x: Self, y: Self, z: Self, out: *mut f64) {
        // (macros, not closures: no SIMD values through a function without the
        // instruction set)
        macro_rules! lo {
            ($v:expr) => {
                _mm512_castpd512_pd256($v)
            };
        }
        macro_rules! hi {
            ($v:expr) => {
                _mm512_extractf64x4_pd::<1>($v)
            };
        }
        transpose_store(lo!(x.0), lo!(y.0), lo!(z.0), out);
        transpose_store(hi!(x.0), hi!(y.0), hi!(z.0), out.add(12));
    }
}

impl Lanes for F32x8 {
    lane_arith!(
        8,
        true,
        f32,
        _mm256_set1_ps,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps
    );
    lane_edges_avx2!(f32, _mm256_set1_ps, _mm256_xor_ps, _mm256_blend_ps, 128);
    #[inline(always)]
    unsafe fn lanes(self) -> [f64; 16] {
        let mut l = [0.0f32; 8];
        _mm256_storeu_ps(l.as_mut_ptr(), self.0);
        let mut out = [0.0; 16];
        for (o, v) in out.iter_mut().zip(l) {
            *o = v as f64;
        }
        out
    }
    #[inline(always)]
    unsafe fn from_f64(v: *const f64) -> Self {
        let lo = _mm256_cvtpd_ps(_mm256_loadu_pd(v));
        let hi = _mm256_cvtpd_ps(_mm256_loadu_pd(v.add(4)));
        Self(_mm256_set_m128(hi, lo))
    }
    #[inline(always)]
    unsafe fn store_xyz(x: Self, y: Self, z: Self, out: *mut f64) {
        macro_rules! lo {
            ($v:expr) => {
                _mm256_cvtps_pd(_mm256_castps256_ps128($v))
            };
        }
        macro_rules! hi {
            ($v:expr) => {
                _mm256_cvtps_pd(_mm256_extractf128_ps::<1>($v))
            };
        }
        transpose_store(lo!(x.0), lo!(y.0), lo!(z.0), out);
        transpose_store(hi!(x.0), hi!(y.0), hi!(z.0), out.add(12));
    }
}

impl Lanes for F32x16 {
    lane_arith!(
        16,
        true,
        f32,
        _mm512_set1_ps,
        _mm512_add_ps,
        _mm512_sub_ps,
        _mm512_mul_ps,
        _mm512_div_ps
    );
    lane_edges_avx512!(
        f32,
        _mm512_set1_ps,
        _mm512_mask_blend_ps,
        0x8000,
        _mm512_set1_epi32(i32::MIN),
        _mm512_castps_si512,
        _mm512_castsi512_ps
    );
    #[inline(always)]
    unsafe fn lanes(self) -> [f64; 16] {
        let mut l = [0.0f32; 16];
        _mm512_storeu_ps(l.as_mut_ptr(), self.0);
        l.map(f64::from)
    }
    #[inline(always)]
    unsafe fn from_f64(v: *const f64) -> Self {
        let lo = _mm512_cvtpd_ps(_mm512_loadu_pd(v));
        let hi = _mm512_cvtpd_ps(_mm512_loadu_pd(v.add(8)));
        Self(_mm512_castpd_ps(_mm512_insertf64x4::<1>(
            _mm512_castpd256_pd512(_mm256_castps_pd(lo)),
            _mm256_castps_pd(hi),
        )))
    }
    #[inline(always)]
    unsafe fn store_xyz(x: Self, y: Self, z: Self, out: *mut f64) {
        // two halves of eight lanes, as for eight f32 lanes
        macro_rules! half {
            ($v:expr, $k:literal) => {
                F32x8(_mm256_castpd_ps(_mm512_extractf64x4_pd::<$k>(
                    _mm512_castps_pd($v),
                )))
            };
        }
        F32x8::store_xyz(half!(x.0, 0), half!(y.0, 0), half!(z.0, 0), out);
        F32x8::store_xyz(half!(x.0, 1), half!(y.0, 1), half!(z.0, 1), out.add(24));
    }
}

plain_io!(F64x1, f64, _mm_load_sd, _mm_store_sd);
plain_io!(F64x4, f64, _mm256_loadu_pd, _mm256_storeu_pd);

/// f32 storage (deviations) with f64 arithmetic on the populations.
impl Io<F64x4> for f32 {
    #[inline(always)]
    unsafe fn load(p: *const f32, w: f64) -> F64x4 {
        F64x4(_mm256_add_pd(
            _mm256_cvtps_pd(_mm_loadu_ps(p)),
            _mm256_set1_pd(w),
        ))
    }
    #[inline(always)]
    unsafe fn store(p: *mut f32, v: F64x4, w: f64) {
        _mm_storeu_ps(p, _mm256_cvtpd_ps(_mm256_sub_pd(v.0, _mm256_set1_pd(w))))
    }
    #[inline(always)]
    fn scalar_in(self, w: f64) -> f64 {
        self as f64 + w
    }
    #[inline(always)]
    fn scalar_out(v: f64, w: f64) -> f32 {
        (v - w) as f32
    }
}

plain_io!(
    F64x8,
    f64,
    _mm512_loadu_pd,
    _mm512_storeu_pd,
    _mm512_mask_storeu_pd,
    __mmask8
);

plain_io!(
    /// f32 storage with f32 arithmetic, both on the deviations.
    F32x8, f32, _mm256_loadu_ps, _mm256_storeu_ps
);

plain_io!(
    F32x16,
    f32,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    _mm512_mask_storeu_ps,
    __mmask16
);

/// A row's pointers and the collision's constants, as lanes.
struct Ctx<L, U, T> {
    /// Source pointer of each population at x = 0 (with the pattern's shift).
    s: [*const U; Q],
    /// Destination pointer of each population at x = 0 (with the pattern's shift).
    d: [*mut T; Q],
    sp: *const U,
    op: *mut T,
    from: [usize; Q],
    to: [usize; Q],
    nx: usize,
    /// The end sites' populations replacing the wrapped sources (pattern 0).
    ends: Option<[[f64; Q]; 2]>,
    one: L,
    half: L,
    c15: L,
    c3: L,
    c9: L,
    ce: L,
    co: L,
    /// 1 - omega.
    kk: L,
    /// TRT: 1 - omega/2 - omega_odd/2 and omega_odd/2 - omega/2.
    ta: L,
    tb: L,
    /// omega w_i of the rest, axis and diagonal classes.
    ow0: L,
    ow1: L,
    ow2: L,
    /// 4.5 omega w_i.
    bw1: L,
    bw2: L,
    /// 3 omega_odd w_i.
    cw1: L,
    cw2: L,
    w0: L,
    w1: L,
    w2: L,
}

/// Collide the `L::N` sites from `x`. `first` / `last`: the group holds the row's
/// first / last site, whose lane takes the wrapped source (patterns 0 and 2) or writes
/// across the row's end (pattern 2). `mode` 0: store; 1: keep the results in `stash`
/// for the next group; 2: store the kept group's results and these together (whole
/// 64-byte lines for four-lane groups).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn chunk<
    L: Lanes,
    U: Io<L>,
    T: Io<L>,
    const FORCED: bool,
    const P: u8,
    const VEL: bool,
    const BGK: bool,
>(
    k: &Ctx<L, U, T>,
    x: usize,
    first: bool,
    last: bool,
    mode: u8,
    stash: &mut [L; Q],
    vel: &mut [[f64; 3]],
    force: Option<&[[f64; 3]]>,
) {
    let n = L::N;
    // the wrapped sources of the end sites: x = -1 (e_x = 1) and x = nx (e_x = -1)
    let wrapped = |i: usize| -> f64 {
        if let Some(e) = &k.ends {
            let v = if E[i][0] > 0 { e[0][i] } else { e[1][i] };
            return if L::DEVIATIONS { v - W[i] } else { v };
        }
        let at = if E[i][0] > 0 {
            k.from[i] + k.nx - 1
        } else {
            k.from[i]
        };
        (*k.sp.add(at)).scalar_in(W[i])
    };
    macro_rules! ld {
        ($i:expr) => {{
            let v = U::load(k.s[$i].add(x), W[$i]);
            if P != 1 && first && E[$i][0] > 0 {
                v.with_first(wrapped($i))
            } else if P != 1 && last && E[$i][0] < 0 {
                v.with_last(wrapped($i))
            } else {
                v
            }
        }};
    }
    macro_rules! st {
        ($i:expr, $val:expr) => {{
            let val: L = $val;
            if mode == 1 {
                stash[$i] = val;
            } else {
                if mode == 2 {
                    T::store(k.d[$i].add(x - n), stash[$i], W[$i]);
                }
                if P == 2 && ((first && E[$i][0] < 0) || (last && E[$i][0] > 0)) {
                    // one lane written across the row's end (lane 0 of the first group
                    // going back, the last lane of the last group going on): it lands at
                    // the row's other end, the others where they belong, together
                    let back = E[$i][0] < 0;
                    debug_assert!(if back { x == 0 } else { x + n == k.nx });
                    T::store_but_one(k.d[$i].add(x), val, W[$i], back);
                    let (lane, at) = if back { (0, k.nx - 1) } else { (n - 1, 0) };
                    *k.op.add(k.to[$i] + at) = T::scalar_out(val.lanes()[lane], W[$i]);
                } else {
                    T::store(k.d[$i].add(x), val, W[$i]);
                }
            }
        }};
    }
    // the second group of a pair lies on the line of the first one's (or the next, which
    // the first one's next pair asks for)
    if mode != 2 {
        let ahead = PF_BYTES / std::mem::size_of::<U>();
        for i in 0..Q {
            _mm_prefetch::<_MM_HINT_T0>(k.s[i].wrapping_add(x + ahead) as *const i8);
        }
    }
    let (f0, f1, f2, f3, f4, f5, f6) = (ld!(0), ld!(1), ld!(2), ld!(3), ld!(4), ld!(5), ld!(6));
    let (f7, f8, f9, f10, f11, f12) = (ld!(7), ld!(8), ld!(9), ld!(10), ld!(11), ld!(12));
    let (f13, f14, f15, f16, f17, f18) = (ld!(13), ld!(14), ld!(15), ld!(16), ld!(17), ld!(18));
    // the density and momentum from the sums over the populations with e_x = +1 and
    // -1 (and likewise for y and z) and the rest with e_x = 0, in the portable
    // kernel's order ([`crate::collision::collide`]); on the deviations (f32 lanes)
    // the sum is drho = rho - 1
    let xp = f1.add(f7).add(f8).add(f11).add(f13);
    let xm = f2.add(f9).add(f10).add(f12).add(f14);
    let yp = f3.add(f7).add(f9).add(f15).add(f16);
    let ym = f4.add(f8).add(f10).add(f17).add(f18);
    let zp = f5.add(f11).add(f12).add(f15).add(f17);
    let zm = f6.add(f13).add(f14).add(f16).add(f18);
    let r0 = f0
        .add(f3)
        .add(f4)
        .add(f5)
        .add(f6)
        .add(f15)
        .add(f16)
        .add(f17)
        .add(f18);
    let sum = xp.add(xm).add(r0);
    let rho = if L::DEVIATIONS { k.one.add(sum) } else { sum };
    let (mx, my, mz) = (xp.sub(xm), yp.sub(ym), zp.sub(zm));
    // the body force of the group's sites, by component (zero without)
    let zero = L::splat(0.0);
    let (gx, gy, gz) = match force {
        Some(g) if FORCED => {
            let g = &g[x..x + n];
            let mut v = [[0.0; 16]; 3];
            for (l, s) in g.iter().enumerate() {
                for c in 0..3 {
                    v[c][l] = s[c];
                }
            }
            (
                L::from_f64(v[0].as_ptr()),
                L::from_f64(v[1].as_ptr()),
                L::from_f64(v[2].as_ptr()),
            )
        }
        _ => (zero, zero, zero),
    };
    let inv = k.one.div(rho);
    let (ux, uy, uz) = if FORCED {
        (
            mx.add(k.half.mul(gx)).mul(inv),
            my.add(k.half.mul(gy)).mul(inv),
            mz.add(k.half.mul(gz)).mul(inv),
        )
    } else {
        (mx.mul(inv), my.mul(inv), mz.mul(inv))
    };
    let uu = ux.mul(ux).add(uy.mul(uy)).add(uz.mul(uz));
    if VEL {
        L::store_xyz(ux, uy, uz, vel[x..x + n].as_mut_ptr() as *mut f64);
    }
    // g = rho (1 - 1.5 u.u), or on the deviations drho - 1.5 rho u.u: omega w_i g is
    // the relaxed equilibrium's part without e_i . u
    let g = if L::DEVIATIONS {
        sum.sub(rho.mul(k.c15.mul(uu)))
    } else {
        rho.mul(k.one.sub(k.c15.mul(uu)))
    };
    let uf = if FORCED {
        ux.mul(gx).add(uy.mul(gy)).add(uz.mul(gz))
    } else {
        zero
    };
    // the rest population: (1 - omega) f0 + omega w0 g; Guo's source
    // - (1 - omega/2) 3 w0 u.F with a force
    let mut o0 = k.kk.mul(f0).add(k.ow0.mul(g));
    if FORCED {
        o0 = o0.sub(k.ce.mul(k.c3).mul(k.w0).mul(uf));
    }
    st!(0, o0);
    // per weight class: a = omega w g, b = 4.5 omega w rho, c = 3 omega_odd w rho
    let (a1, b1, c1) = (k.ow1.mul(g), k.bw1.mul(rho), k.cw1.mul(rho));
    let (a2, b2, c2) = (k.ow2.mul(g), k.bw2.mul(rho), k.cw2.mul(rho));
    macro_rules! pair {
        ($i:expr, $j:expr, $fi:expr, $fj:expr, $eu:expr, $ef:expr, $wq:expr, $a:expr, $b:expr, $c:expr) => {{
            let eu: L = $eu;
            let (fi, fj): (L, L) = ($fi, $fj);
            // the relaxed equilibria's even and odd parts
            let even_eq = $a.add($b.mul(eu.mul(eu)));
            let odd_eq = $c.mul(eu);
            let (qi, qj) = (even_eq.add(odd_eq), even_eq.sub(odd_eq));
            let (mut oi, mut oj) = if BGK {
                (k.kk.mul(fi).add(qi), k.kk.mul(fj).add(qj))
            } else {
                (
                    k.ta.mul(fi).add(k.tb.mul(fj)).add(qi),
                    k.ta.mul(fj).add(k.tb.mul(fi)).add(qj),
                )
            };
            if FORCED {
                // Guo's source, its even and odd parts weighted by (1 - omega/2)
                let ef: L = $ef;
                let sp = $wq.mul(k.c9.mul(eu).mul(ef).sub(k.c3.mul(uf)));
                let sm = $wq.mul(k.c3).mul(ef);
                let (pe, po) = (k.ce.mul(sp), k.co.mul(sm));
                oi = oi.add(pe.add(po));
                oj = oj.add(pe.sub(po));
            }
            st!($i, oi);
            st!($j, oj);
        }};
    }
    let (w1, w2) = (k.w1, k.w2);
    // e_i . u of each pair's first velocity
    pair!(1, 2, f1, f2, ux, gx, w1, a1, b1, c1);
    pair!(3, 4, f3, f4, uy, gy, w1, a1, b1, c1);
    pair!(5, 6, f5, f6, uz, gz, w1, a1, b1, c1);
    pair!(7, 10, f7, f10, ux.add(uy), gx.add(gy), w2, a2, b2, c2);
    pair!(
        8,
        9,
        f8,
        f9,
        ux.add(uy.neg()),
        gx.add(gy.neg()),
        w2,
        a2,
        b2,
        c2
    );
    pair!(11, 14, f11, f14, ux.add(uz), gx.add(gz), w2, a2, b2, c2);
    pair!(
        12,
        13,
        f12,
        f13,
        ux.neg().add(uz),
        gx.neg().add(gz),
        w2,
        a2,
        b2,
        c2
    );
    pair!(15, 18, f15, f18, uy.add(uz), gy.add(gz), w2, a2, b2, c2);
    pair!(
        16,
        17,
        f16,
        f17,
        uy.add(uz.neg()),
        gy.add(gz.neg()),
        w2,
        a2,
        b2,
        c2
    );
}

/// The kernel on raw rows, `L::N` sites per group: pattern `P` 0 (two arrays: site x
/// pulls population i from `sp[from[i] + x - e_ix]` and writes `op[to[i] + x]`, for x
/// in 0 .. nx, with periodic wrap at the row's ends where `wrap` (without, the end sites
/// get values the caller overwrites); the last group overlapping the one before it,
/// nx >= N), 1 (in place, the AA pattern's even step: reads `sp[from[i] + x]`, writes
/// `op[to[i] + x]`) or 2 (the AA odd step: reads `sp[from[i] + x - e_ix]`, writes
/// `op[to[i] + x + e_ix]`, x periodic). In place (1, 2) the groups start at `x0` and do
/// not overlap; the sites from the returned one on are left to the caller.
///
/// The operations, in order: those of [`crate::collision::collide`] (the density and
/// momentum from the sums over e_x = +1, -1 and 0, the velocity of Eq. (27), the
/// velocities stored, the rest population and each pair (i, opposite of i) from the
/// relaxed equilibria's even and odd parts, in the BGK form where `BGK` and the TRT
/// form otherwise), with Guo's source terms added last on a forced row (`FORCED`).
///
/// # Safety
/// The CPU has the lane type's instruction set; every index in bounds, no site's writes
/// overlapping another site's reads (for 1 and 2: each site reads and writes its own
/// slots).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn core<
    L: Lanes,
    U: Io<L>,
    T: Io<L>,
    const FORCED: bool,
    const P: u8,
    const VEL: bool,
    const BGK: bool,
>(
    sp: *const U,
    from: &[usize; Q],
    op: *mut T,
    to: &[usize; Q],
    vel: &mut [[f64; 3]],
    force: Option<&[[f64; 3]]>,
    nx: usize,
    wrap: bool,
    ends: Option<&[[f64; Q]; 2]>,
    omega: f64,
    omega_odd: f64,
    x0: usize,
) -> usize {
    let n = L::N;
    // rebuilt end sites take the place of the wrapped ones
    let wrap = wrap || ends.is_some();
    let rs = |i: usize| if P == 1 { 0 } else { -E[i][0] as isize };
    macro_rules! c {
        ($v:expr) => {
            L::splat($v)
        };
    }
    let s: [*const U; Q] = std::array::from_fn(|i| sp.add(from[i]).wrapping_offset(rs(i)));
    // in place (patterns 1 and 2) a site writes population i into the slot it read the
    // opposite population from (to[i] = from[OPP[i]], and the shifts are opposite): the
    // same pointers, so that the kernel keeps 19 of them, not 38
    debug_assert!(
        P == 0 || (std::ptr::eq(sp.cast::<T>(), op) && (0..Q).all(|i| to[i] == from[OPP[i]]))
    );
    let d: [*mut T; Q] = if P == 0 {
        std::array::from_fn(|i| op.add(to[i]))
    } else {
        std::array::from_fn(|i| s[OPP[i]].cast::<T>().cast_mut())
    };
    let k = Ctx::<L, U, T> {
        s,
        d,
        sp,
        op,
        from: *from,
        to: *to,
        nx,
        ends: ends.copied(),
        one: c!(1.0),
        half: c!(0.5),
        c15: c!(1.5),
        c3: c!(3.0),
        c9: c!(9.0),
        ce: c!(1.0 - 0.5 * omega),
        co: c!(1.0 - 0.5 * omega_odd),
        kk: c!(1.0 - omega),
        ta: c!(1.0 - 0.5 * omega - 0.5 * omega_odd),
        tb: c!(0.5 * omega_odd - 0.5 * omega),
        ow0: c!(omega * W[0]),
        ow1: c!(omega * W[1]),
        ow2: c!(omega * W[7]),
        bw1: c!(4.5 * omega * W[1]),
        bw2: c!(4.5 * omega * W[7]),
        cw1: c!(3.0 * omega_odd * W[1]),
        cw2: c!(3.0 * omega_odd * W[7]),
        w0: c!(W[0]),
        w1: c!(W[1]),
        w2: c!(W[7]),
    };
    // four-lane groups are stored in pairs (whole 64-byte lines of f64)
    let paired = n == 4;
    let mut stash = [c!(0.0); Q];
    macro_rules! group {
        ($x:expr, $first:expr, $last:expr, $mode:expr) => {
            chunk::<L, U, T, FORCED, P, VEL, BGK>(
                &k, $x, $first, $last, $mode, &mut stash, vel, force,
            )
        };
    }
    if P == 0 {
        let last = nx - n;
        if last == 0 {
            group!(0, wrap, wrap, 0);
            return nx;
        }
        if wrap {
            group!(0, true, false, 0);
        } else {
            group!(0, false, false, 0);
        }
        let mut x = n;
        if paired {
            while x + n < last {
                group!(x, false, false, 1);
                group!(x + n, false, false, 2);
                x += 2 * n;
            }
        }
        while x < last {
            group!(x, false, false, 0);
            x += n;
        }
        if wrap {
            group!(last, false, true, 0);
        } else {
            group!(last, false, false, 0);
        }
        return nx;
    }
    // in place: groups that do not overlap; the end fix-ups where a group touches the
    // row's first or last site
    let end = x0 + (nx - x0) / n * n;
    if end == x0 {
        return x0;
    }
    let mut x = x0;
    if x == 0 {
        if end == n {
            if end == nx {
                group!(0, true, true, 0);
            } else {
                group!(0, true, false, 0);
            }
            return end;
        }
        group!(0, true, false, 0);
        x = n;
    }
    if paired {
        while x + 2 * n < end {
            group!(x, false, false, 1);
            group!(x + n, false, false, 2);
            x += 2 * n;
        }
    }
    while x + n < end {
        group!(x, false, false, 0);
        x += n;
    }
    if end == nx {
        group!(x, false, true, 0);
    } else {
        group!(x, false, false, 0);
    }
    end
}

/// The core's arguments (see [`core`]), for the builds' signatures.
macro_rules! build {
    ($(#[$doc:meta])* $features:literal, $name:ident, $l:ty, $u:ty, $t:ty) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// The CPU has the instruction set; the rows as [`core`] requires.
        #[target_feature(enable = $features)]
        #[allow(clippy::too_many_arguments)]
        pub(crate) unsafe fn $name<
            const FORCED: bool,
            const P: u8,
            const VEL: bool,
            const BGK: bool,
        >(
            sp: *const $u,
            from: &[usize; Q],
            op: *mut $t,
            to: &[usize; Q],
            vel: &mut [[f64; 3]],
            force: Option<&[[f64; 3]]>,
            nx: usize,
            wrap: bool,
            ends: Option<&[[f64; Q]; 2]>,
            omega: f64,
            omega_odd: f64,
            x0: usize,
        ) -> usize {
            super::core::<$l, $u, $t, FORCED, P, VEL, BGK>(
                sp, from, op, to, vel, force, nx, wrap, ends, omega, omega_odd, x0,
            )
        }
    };
}

/// The AVX2 builds (with FMA detected, although no fused operation is used: the
/// reference's bits).
pub(crate) mod avx2 {
    use super::{F32x8, F64x1, F64x4};
    use crate::d3q19::Q;
    build!(
        /// f64 storage, one f64 lane (the in-place rows' last sites).
        "avx2,fma", f64x1_core, F64x1, f64, f64
    );
    build!(
        /// f64 storage, four f64 lanes.
        "avx2,fma", f64_core, F64x4, f64, f64
    );
    build!(
        /// f32 storage, four f64 lanes (rows too short for eight).
        "avx2,fma", f32_core, F64x4, f32, f32
    );
    build!(
        /// f32 storage from a row of already pulled f64 populations, four f64 lanes.
        "avx2,fma", f32_pulled_core, F64x4, f64, f32
    );
    build!(
        /// f32 storage, eight f32 lanes on the deviations.
        "avx2,fma", f32x8_core, F32x8, f32, f32
    );
}

/// The AVX-512F builds.
pub(crate) mod avx512 {
    use super::{F32x16, F64x8};
    use crate::d3q19::Q;
    build!(
        /// f64 storage, eight f64 lanes.
        "avx512f,avx2,fma", f64_core, F64x8, f64, f64
    );
    build!(
        /// f32 storage, sixteen f32 lanes on the deviations.
        "avx512f,avx2,fma", f32x16_core, F32x16, f32, f32
    );
}

/// Which vector build runs for a row of `nx` sites: the widest the CPU has ([`isa`])
/// whose group fits the row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pick {
    Avx512,
    Avx2,
    None,
}

fn pick(nx: usize, wide: usize, narrow: usize) -> Pick {
    match crate::isa::isa() {
        crate::isa::Isa::Avx512 if nx >= wide => Pick::Avx512,
        crate::isa::Isa::Avx512 | crate::isa::Isa::Avx2 if nx >= narrow => Pick::Avx2,
        _ => Pick::None,
    }
}

/// `$f::<FORCED, P, VEL, BGK>(args..)` with FORCED where the row carries a force, VEL
/// where it has velocities to store (a non-empty `vel`) and BGK where the odd rate is
/// the even one (`$bgk`).
macro_rules! forced_vel {
    ($($f:ident)::+, $p:tt, $force:expr, $vel:expr, $bgk:expr, ($($a:expr),* $(,)?)) => {
        match ($force.is_some(), !$vel.is_empty(), $bgk) {
            (true, true, true) => $($f)::+::<true, $p, true, true>($($a),*),
            (true, false, true) => $($f)::+::<true, $p, false, true>($($a),*),
            (false, true, true) => $($f)::+::<false, $p, true, true>($($a),*),
            (false, false, true) => $($f)::+::<false, $p, false, true>($($a),*),
            (true, true, false) => $($f)::+::<true, $p, true, false>($($a),*),
            (true, false, false) => $($f)::+::<true, $p, false, false>($($a),*),
            (false, true, false) => $($f)::+::<false, $p, true, false>($($a),*),
            (false, false, false) => $($f)::+::<false, $p, false, false>($($a),*),
        }
    };
}

/// `$core` (a two-array build, pattern 0) on the row `$row` with the relaxation rates
/// `$o`, `$oo`: the row's pointers, indices and flags as the core takes them.
macro_rules! on_row {
    ($($core:ident)::+, $row:expr, $o:expr, $oo:expr) => {{
        let r = &mut *$row;
        let (sp, op) = (r.src.as_ptr(), r.out.as_mut_ptr());
        let (from, to, nx, wrap, force) = (r.from, r.to, r.nx, r.wrap, r.force);
        let ends = r.ends.as_ref();
        let vel = &mut *r.vel;
        forced_vel!(
            $($core)::+,
            0,
            force,
            vel,
            $o == $oo,
            (sp, &from, op, &to, vel, force, nx, wrap, ends, $o, $oo, 0)
        )
    }};
}

/// Two-array row (pattern 0) of f64 storage; false where no vector build runs. An
/// empty `row.vel` stores no velocities.
pub(crate) fn f64_row(row: &mut Row<'_, f64>, omega: f64, omega_odd: f64) -> bool {
    let p = pick(row.nx, 8, 4);
    if p == Pick::None {
        return false;
    }
    assert!(row.in_bounds(), "row outside its arrays");
    // SAFETY: the CPU has the build's instruction set (`pick`); the row's indices are
    // checked (`in_bounds`), and the two arrays are distinct
    unsafe {
        if p == Pick::Avx512 {
            on_row!(avx512::f64_core, row, omega, omega_odd)
        } else {
            on_row!(avx2::f64_core, row, omega, omega_odd)
        };
    }
    true
}

/// Two-array row (pattern 0) of f32 storage: f32 arithmetic in groups of 16 or 8,
/// f64 arithmetic in groups of 4 for a shorter row; false where no vector build runs.
/// An empty `row.vel` stores no velocities.
pub(crate) fn f32_row(row: &mut Row<'_, f32>, omega: f64, omega_odd: f64) -> bool {
    let p = pick(row.nx, 16, 4);
    if p == Pick::None {
        return false;
    }
    assert!(row.in_bounds(), "row outside its arrays");
    // SAFETY: as for `f64_row`
    unsafe {
        match (p, row.nx >= 8) {
            (Pick::Avx512, _) => on_row!(avx512::f32x16_core, row, omega, omega_odd),
            (_, true) => on_row!(avx2::f32x8_core, row, omega, omega_odd),
            (_, false) => on_row!(avx2::f32_core, row, omega, omega_odd),
        };
    }
    true
}

/// f32 storage from a row of already pulled f64 populations (f64 arithmetic, four
/// lanes); false where no vector build runs. An empty `row.vel` stores no velocities.
pub(crate) fn f32_pulled_row(row: &mut Row<'_, f32, f64>, omega: f64, omega_odd: f64) -> bool {
    if pick(row.nx, usize::MAX, 4) == Pick::None {
        return false;
    }
    assert!(row.in_bounds(), "row outside its arrays");
    // SAFETY: as for `f64_row`
    unsafe {
        on_row!(avx2::f32_pulled_core, row, omega, omega_odd);
    }
    true
}

/// An in-place (AA) row kernel of one storage type, pattern `P` (1 or 2): the wide
/// build's groups from site 0, then the narrow build's on the rest, then (where given)
/// the single-lane build's on the sites left, unless the last site alone is left and
/// not wanted (`last` false: it is set after the step); returns the first site left to
/// the caller. An empty `vel` stores no velocities.
macro_rules! in_place {
    ($(#[$doc:meta])* $name:ident, $t:ty, $wide:ident, $wn:expr, $narrow:ident, $nn:expr
        $(, $single:ident)?) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// `a` and the rows as [`core`] requires for patterns 1 and 2.
        #[allow(clippy::too_many_arguments)]
        pub(crate) unsafe fn $name<const P: u8>(
            a: *mut $t,
            from: &[usize; Q],
            to: &[usize; Q],
            vel: &mut [[f64; 3]],
            force: Option<&[[f64; 3]]>,
            nx: usize,
            last: bool,
            omega: f64,
            omega_odd: f64,
        ) -> usize {
            let (o, oo) = (omega, omega_odd);
            let _ = last;
            let mut done = 0;
            if pick(nx, $wn, usize::MAX) == Pick::Avx512 {
                done = forced_vel!(avx512::$wide, P, force, vel, o == oo,
                    (a, from, a, to, vel, force, nx, true, None, o, oo, 0));
            }
            if pick(nx, usize::MAX, $nn) == Pick::Avx2 && nx - done >= $nn {
                done = forced_vel!(avx2::$narrow, P, force, vel, o == oo,
                    (a, from, a, to, vel, force, nx, true, None, o, oo, done));
            }
            $(
                // the last sites one lane at a time, by the groups' code (a site by the
                // portable kernel cost about three groups of eight: measured, Zen 5,
                // one thread, 57^3 against 56^3)
                if done > 0 && done < nx && (last || nx - done > 1) {
                    done = forced_vel!(avx2::$single, P, force, vel, o == oo,
                        (a, from, a, to, vel, force, nx, true, None, o, oo, done));
                }
            )?
            done
        }
    };
}

in_place!(
    /// f64 storage: groups of eight, then of four, then single sites.
    f64_in_place, f64, f64_core, 8, f64_core, 4, f64x1_core
);
in_place!(
    /// f32 storage: f32 arithmetic in groups of sixteen, then of eight (so that the
    /// sites computed in f32 are the same whichever build runs).
    f32_in_place, f32, f32x16_core, 16, f32x8_core, 8
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::d3q19::OPP;
    use crate::fused::row_portable;
    use crate::isa::Isa;

    /// A deterministic pseudo-random number in [-1, 1) from `k`.
    fn noise(k: usize) -> f64 {
        let h = (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let h = (h ^ (h >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        ((h >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// The builds this CPU runs, with a printed notice for the ones it lacks.
    fn builds() -> (bool, bool) {
        let isa = Isa::detected();
        let (avx2, avx512) = (isa >= Isa::Avx2, isa >= Isa::Avx512);
        if !avx2 {
            println!("notice: this CPU has no AVX2 and FMA: the AVX2 builds are not tested");
        }
        if !avx512 {
            println!("notice: this CPU has no AVX-512F: the AVX-512 builds are not tested");
        }
        (avx2, avx512)
    }

    /// Populations near rest with a flow of Mach ~0.1 (f64), or their deviations
    /// f_i - w_i (f32), for `rows` rows of `len` slots.
    fn populations<S: Copy>(len: usize, seed: usize, of: impl Fn(f64, f64) -> S) -> Vec<S> {
        (0..len)
            .map(|k| {
                let i = k % Q;
                of(W[i], W[i] * 0.1 * noise(seed + k))
            })
            .collect()
    }

    fn forces(nx: usize, seed: usize) -> Vec<[f64; 3]> {
        (0..nx)
            .map(|x| std::array::from_fn(|c| 1e-4 * noise(seed + 3 * x + c)))
            .collect()
    }

    /// The core over storage `S` (pattern 0) as a function pointer.
    type Core<S> = unsafe fn(
        *const S,
        &[usize; Q],
        *mut S,
        &[usize; Q],
        &mut [[f64; 3]],
        Option<&[[f64; 3]]>,
        usize,
        bool,
        Option<&[[f64; Q]; 2]>,
        f64,
        f64,
        usize,
    ) -> usize;
    type F64Core = Core<f64>;
    type F32Core = Core<f32>;

    /// `$f::<forced, 0, true, bgk>` (pattern 0, velocities stored) as a pointer.
    macro_rules! core_ptr {
        ($($f:ident)::+, $forced:expr, $bgk:expr) => {
            match ($forced, $bgk) {
                (false, false) => $($f)::+::<false, 0, true, false>,
                (true, false) => $($f)::+::<true, 0, true, false>,
                (false, true) => $($f)::+::<false, 0, true, true>,
                (true, true) => $($f)::+::<true, 0, true, true>,
            }
        };
    }

    /// Pattern 0 (two arrays): every f64 build gives the portable kernel's bits, for
    /// rows of 4 to 40 sites, periodic or not, with and without a body force, BGK and
    /// TRT, and a row without wrap given its end sites' populations (`Row::ends`, here
    /// the wrapped pulls) gives the wrapped row's bits; the f32 builds of eight and
    /// sixteen lanes give each other's bits.
    #[test]
    fn two_array_builds_give_the_portable_bits() {
        let (avx2, avx512) = builds();
        let mut checked = 0;
        for nx in 4..=40 {
            let from: [usize; Q] = std::array::from_fn(|i| 1 + i * nx);
            let len = Q * nx + 2;
            for (seed, wrap, forced) in [(0, true, false), (7, false, false), (11, true, true)] {
                for (omega, omega_odd) in [(1.25, 1.25), (1.7, 0.9)] {
                    let src = populations(len, 1000 * nx + seed, |w, d| w + d);
                    let g = forces(nx, 77 * nx + seed);
                    let force = forced.then_some(g.as_slice());
                    // the end sites' wrapped pulls, as a caller's rebuilt populations
                    let pulled = |x: usize| -> [f64; Q] {
                        std::array::from_fn(|i| {
                            src[from[i] + crate::fused::wrap(x as isize - E[i][0] as isize, nx)]
                        })
                    };
                    let wrapped_ends = [pulled(0), pulled(nx - 1)];
                    let run = |build: Option<F64Core>, ends: Option<&[[f64; Q]; 2]>| {
                        let mut out = vec![0.0; Q * nx];
                        let mut vel = vec![[0.0; 3]; nx];
                        let to: [usize; Q] = std::array::from_fn(|i| i * nx);
                        match build {
                            None => {
                                let mut row = Row {
                                    src: &src,
                                    from,
                                    out: &mut out,
                                    to,
                                    vel: &mut vel,
                                    nx,
                                    wrap,
                                    force,
                                    ends: None,
                                };
                                row_portable(&mut row, omega, omega_odd);
                            }
                            // SAFETY: the build's instruction set is detected; the rows
                            // are inside the arrays (padding of one slot at each end)
                            Some(core) => unsafe {
                                core(
                                    src.as_ptr(),
                                    &from,
                                    out.as_mut_ptr(),
                                    &to,
                                    &mut vel,
                                    force,
                                    nx,
                                    wrap && ends.is_none(),
                                    ends,
                                    omega,
                                    omega_odd,
                                    0,
                                );
                            },
                        }
                        // without wrap, the end sites are the caller's
                        let keep = |x: usize| wrap || (x > 0 && x + 1 < nx);
                        let p: Vec<u64> = (0..Q * nx)
                            .filter(|k| keep(k % nx))
                            .map(|k| out[k].to_bits())
                            .collect();
                        let v: Vec<u64> = (0..nx)
                            .filter(|x| keep(*x))
                            .flat_map(|x| vel[x].map(f64::to_bits))
                            .collect();
                        (p, v)
                    };
                    let reference = run(None, None);
                    let what = format!("nx {nx} wrap {wrap} forced {forced} omega {omega}");
                    let bgk = omega == omega_odd;
                    let forced_core = |wide: bool| -> F64Core {
                        if wide {
                            core_ptr!(avx512::f64_core, forced, bgk)
                        } else {
                            core_ptr!(avx2::f64_core, forced, bgk)
                        }
                    };
                    let ends = wrap.then_some(&wrapped_ends);
                    if avx2 {
                        let core = forced_core(false);
                        assert!(run(Some(core), None) == reference, "avx2 f64: {what}");
                        assert!(
                            ends.is_none() || run(Some(core), ends) == reference,
                            "avx2 f64 with the ends given: {what}"
                        );
                        checked += 1;
                    }
                    if avx512 && nx >= 8 {
                        let core = forced_core(true);
                        assert!(run(Some(core), None) == reference, "avx512 f64: {what}");
                        assert!(
                            ends.is_none() || run(Some(core), ends) == reference,
                            "avx512 f64 with the ends given: {what}"
                        );
                        checked += 1;
                    }
                    if avx2 && avx512 && nx >= 16 {
                        let src32 = populations(len, 1000 * nx + seed, |_, d| d as f32);
                        let run32 = |wide: bool| {
                            let mut out = vec![0.0f32; Q * nx];
                            let mut vel = vec![[0.0; 3]; nx];
                            let to: [usize; Q] = std::array::from_fn(|i| i * nx);
                            let (sp, op) = (src32.as_ptr(), out.as_mut_ptr());
                            let (o, oo) = (omega, omega_odd);
                            let core: F32Core = if wide {
                                core_ptr!(avx512::f32x16_core, forced, bgk)
                            } else {
                                core_ptr!(avx2::f32x8_core, forced, bgk)
                            };
                            // SAFETY: as above
                            unsafe {
                                core(
                                    sp, &from, op, &to, &mut vel, force, nx, wrap, None, o, oo, 0,
                                );
                            }
                            let bits: Vec<u32> = out.iter().map(|v| v.to_bits()).collect();
                            let vb: Vec<u64> = vel.iter().flatten().map(|v| v.to_bits()).collect();
                            (bits, vb)
                        };
                        assert!(run32(false) == run32(true), "f32 x8 vs x16: {what}");
                        checked += 1;
                    }
                }
            }
        }
        println!("two-array rows checked against the reference: {checked}");
    }

    /// Patterns 1 and 2 (in place): the AVX-512 builds followed by the AVX2 ones on
    /// the rest of the row (as `f64_in_place` and `f32_in_place` run them) give the
    /// bits of the AVX2 build alone, f64 and f32, on rows of 8 to 40 sites.
    #[test]
    fn in_place_builds_agree_bit_for_bit() {
        let (avx2, avx512) = builds();
        if !(avx2 && avx512) {
            return;
        }
        for nx in 8..=40 {
            // each population row padded by one slot at each end; population i read
            // from its own row and written to its opposite's (the AA pattern's swap)
            let from: [usize; Q] = std::array::from_fn(|i| 1 + i * (nx + 2));
            let to: [usize; Q] = std::array::from_fn(|i| from[OPP[i]]);
            let len = Q * (nx + 2);
            for forced in [false, true] {
                let g = forces(nx, 5 * nx);
                let force = forced.then_some(g.as_slice());
                let (o, oo) = (1.4, 1.1);
                macro_rules! both {
                    ($s:ty, $init:expr, $narrow:ident, $wide:ident, $p:literal, $f:literal) => {{
                        let start: Vec<$s> = populations(len, 31 * nx, $init);
                        // `stored`: with the velocities stored (VEL), or none
                        let run = |wide: bool, stored: bool| {
                            let mut a = start.clone();
                            let mut vel = vec![[0.0; 3]; if stored { nx } else { 0 }];
                            let p = a.as_mut_ptr();
                            // SAFETY: the builds' instruction sets are detected; the
                            // rows padded, each site reading and writing its own slots
                            let done = unsafe {
                                let mut done = 0;
                                if wide && stored {
                                    done = avx512::$wide::<$f, $p, true, false>(
                                        p, &from, p, &to, &mut vel, force, nx, true, None, o, oo, 0,
                                    );
                                } else if wide {
                                    done = avx512::$wide::<$f, $p, false, false>(
                                        p, &from, p, &to, &mut vel, force, nx, true, None, o, oo, 0,
                                    );
                                }
                                if stored {
                                    avx2::$narrow::<$f, $p, true, false>(
                                        p, &from, p, &to, &mut vel, force, nx, true, None, o, oo,
                                        done,
                                    )
                                } else {
                                    avx2::$narrow::<$f, $p, false, false>(
                                        p, &from, p, &to, &mut vel, force, nx, true, None, o, oo,
                                        done,
                                    )
                                }
                            };
                            let bits: Vec<u64> = a.iter().map(|v| (*v as f64).to_bits()).collect();
                            let vb: Vec<u64> = vel[..done.min(vel.len())]
                                .iter()
                                .flatten()
                                .map(|v| v.to_bits())
                                .collect();
                            (done, bits, vb)
                        };
                        let what =
                            format!("{} nx {nx} forced {forced} pattern {}", stringify!($s), $p);
                        let both = run(true, true);
                        assert!(run(false, true) == both, "{what}");
                        // storing no velocities changes no population
                        let bare = run(true, false);
                        assert!(
                            bare.0 == both.0 && bare.1 == both.1,
                            "{what}, no velocities"
                        );
                    }};
                }
                for p in [1u8, 2] {
                    match (p, forced) {
                        (1, false) => {
                            both!(f64, |w, d| w + d, f64_core, f64_core, 1, false);
                            both!(f32, |_, d| d as f32, f32x8_core, f32x16_core, 1, false);
                        }
                        (1, true) => {
                            both!(f64, |w, d| w + d, f64_core, f64_core, 1, true);
                            both!(f32, |_, d| d as f32, f32x8_core, f32x16_core, 1, true);
                        }
                        (_, false) => {
                            both!(f64, |w, d| w + d, f64_core, f64_core, 2, false);
                            both!(f32, |_, d| d as f32, f32x8_core, f32x16_core, 2, false);
                        }
                        (_, true) => {
                            both!(f64, |w, d| w + d, f64_core, f64_core, 2, true);
                            both!(f32, |_, d| d as f32, f32x8_core, f32x16_core, 2, true);
                        }
                    }
                }
            }
        }
    }
}
