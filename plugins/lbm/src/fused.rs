//! The fused kernel of the uniform block: pull-stream and collide site by site, each
//! site's 19 populations and moments held in registers, for the rows without body
//! force whose pull crosses no y or z boundary (the bulk of a block).
//!
//! It computes exactly what the row-wise path of [`crate::block`] computes for such a
//! site (the same operations in the same order, so the two are bit-identical, which
//! the tests check; f32 storage's vector build excepted, see below): the moments as explicit sums in the order of Eq. (17), the
//! velocity of Eq. (27) with zero force, and the BGK/TRT relaxation of each pair
//! (i, opposite of i) from its even and odd parts. The difference is the shape of the
//! work: the row-wise path makes one pass over a row per quantity (pull, moments,
//! velocity, nine pairs), each intermediate stored in a row buffer; this kernel makes
//! one pass, each site's sources loaded once and its results stored once.
//!
//! Builds of it: `site`, portable (one site at a time), and the vector builds of
//! `crate::simd`, one generic core over a lane type: AVX2 (four f64 or eight f32 lanes)
//! and AVX-512F (eight f64 or sixteen f32 lanes, the f32 ones computed in f32 on the
//! stored deviations f_i - w_i), the widest the CPU has chosen at run time
//! ([`crate::isa`]), reached through `crate::vector` for any storage type.
//! The vector builds address the 19 source and destination rows by pointers checked
//! once per row (`Row::in_bounds`), prefetch the source rows ahead, and write each
//! destination row in whole 64-byte lines where a group is narrower.

use crate::collision::collide;
use crate::d3q19::{E, Q, W};
use crate::storage::Storage;

/// How the step sweeps the block (all three give the same populations, bit for bit).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Sweep {
    /// Every row by passes over the row, one per quantity (pull, moments, velocity,
    /// nine pairs), each stored in a row buffer: the reference, and the path of rows
    /// with body force or on y and z boundaries under the other kernels.
    Passes,
    /// Rows without force whose pull crosses no y or z boundary by the fused kernel,
    /// one site at a time (portable).
    Fused,
    /// As `Fused`, four sites per instruction with AVX2 where the CPU has it; `Passes`
    /// elsewhere (the portable fused kernel is slower than the row passes).
    #[default]
    FusedSimd,
}

/// Pull and collide one site (the portable build of the fused kernel).
///
/// `src[i]` is the source row of population `i` and `from[i]` the index in it of the
/// site's source; `out[i]` is the destination row of population `i`, written at `at`;
/// `vel` receives the site's velocity. `force`: the site's body force, for a row that
/// carries one (Guo's source terms as in the row passes, which take them on every site
/// of such a row).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn site<S: Storage>(
    src: &[&[S]; Q],
    from: &[usize; Q],
    out: &mut [&mut [S]; Q],
    at: usize,
    vel: &mut [f64; 3],
    force: Option<[f64; 3]>,
    omega: f64,
    omega_odd: f64,
) {
    let f: [f64; Q] = std::array::from_fn(|i| src[i][from[i]].load(W[i]));
    let (post, v) = collide(&f, force, omega, omega_odd);
    *vel = v;
    for i in 0..Q {
        out[i][at] = S::store(post[i], W[i]);
    }
}

/// Pull and collide a whole row site by site (the portable build of the fused kernel),
/// with the same contract as the vector build: `row.wrap` or not, the sources beyond the
/// row's ends are taken with periodic wrap (without `wrap`, the caller overwrites the
/// two end sites).
pub(crate) fn row_portable<S: Storage>(row: &mut Row<'_, S>, omega: f64, omega_odd: f64) {
    let nx = row.nx;
    let src: [&[S]; Q] = std::array::from_fn(|i| &row.src[row.from[i]..row.from[i] + nx]);
    let mut rest = &mut *row.out;
    let mut taken = 0;
    let mut dst: [&mut [S]; Q] = std::array::from_fn(|i| {
        let (_, tail) = std::mem::take(&mut rest).split_at_mut(row.to[i] - taken);
        let (r, tail) = tail.split_at_mut(nx);
        rest = tail;
        taken = row.to[i] + nx;
        r
    });
    for x in 0..nx {
        let from = std::array::from_fn(|i| wrap(x as isize - E[i][0] as isize, nx));
        let force = row.force.map(|f| f[x]);
        site::<S>(
            &src,
            &from,
            &mut dst,
            x,
            &mut row.vel[x],
            force,
            omega,
            omega_odd,
        );
    }
}

/// Where a row's populations come from and go to: site x pulls population i from
/// `src[from[i] + x - e_ix]` and writes it to `out[to[i] + x]`, for x in 0 .. nx;
/// with `wrap`, the sources beyond the row's ends wrap around (periodic x), without,
/// the two end sites get values the caller overwrites.
pub struct Row<'a, T, U = T> {
    /// The whole source array.
    pub src: &'a [U],
    /// Index in `src` of each population's source row.
    pub from: [usize; Q],
    /// The destination (a plane).
    pub out: &'a mut [T],
    /// Index in `out` of each population's destination row.
    pub to: [usize; Q],
    /// The row's velocities (nx entries); empty: none stored (the vector builds only,
    /// the portable kernel needs the nx entries).
    pub vel: &'a mut [[f64; 3]],
    /// Sites in the row (at least 4).
    pub nx: usize,
    /// Periodic x.
    pub wrap: bool,
    /// The row's body force (nx entries), for a row that carries one.
    pub force: Option<&'a [[f64; 3]]>,
    /// For a row without periodic wrap: the populations of its first and last site as
    /// the face or wall rules pulled them (f64). The vector builds then take the lanes
    /// that a wrapped row takes from beyond its ends (site 0's e_x > 0, site nx - 1's
    /// e_x < 0) from these and collide the end sites with the others; the portable
    /// kernel leaves the ends to the caller either way.
    pub ends: Option<[[f64; Q]; 2]>,
}

impl<T, U> Row<'_, T, U> {
    /// Every index the kernel touches is inside its slice, and the destination rows
    /// are disjoint (in increasing order).
    pub(crate) fn in_bounds(&self) -> bool {
        let nx = self.nx;
        nx >= 4
            && (self.vel.is_empty() || self.vel.len() >= nx)
            && (0..Q).all(|i| {
                let lo = self.from[i] as isize - E[i][0] as isize;
                lo >= 0
                    && lo as usize + nx <= self.src.len()
                    && self.from[i] + nx <= self.src.len()
                    && self.to[i] + nx <= self.out.len()
            })
            && (1..Q).all(|i| self.to[i] >= self.to[i - 1] + nx)
    }
}

/// Coordinate `c` of an axis of `n` sites wrapped around periodically, for `c` at most
/// one site outside (-1 ..= n): the pull's neighbours (no division, unlike
/// `rem_euclid`, which cost a fifth of a step when computed per row and population).
#[inline(always)]
pub(crate) fn wrap(c: isize, n: usize) -> usize {
    if c < 0 {
        (c + n as isize) as usize
    } else if c as usize >= n {
        c as usize - n
    } else {
        c as usize
    }
}
