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
//! stored deviations f_i - w_i), the widest the CPU has chosen at run time ([`isa`]).
//! The vector builds address the 19 source and destination rows by pointers checked
//! once per row (`Row::in_bounds`), prefetch the source rows ahead, and write each
//! destination row in whole 64-byte lines where a group is narrower.

use crate::d3q19::{E, OPP, Q, W};
use crate::Storage;

/// The pairs (i, opposite of i) that the collision updates together.
const PAIRS: [usize; 9] = [1, 3, 5, 7, 8, 11, 12, 15, 16];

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

/// The collision of one site's (pre-collision) populations `f`, with the body force
/// `force` where its row carries one: the post-collision populations and the velocity
/// of Eq. (27), in the order of operations of the row passes.
#[inline(always)]
pub(crate) fn collide(
    f: &[f64; Q],
    force: Option<[f64; 3]>,
    omega: f64,
    omega_odd: f64,
) -> ([f64; Q], [f64; 3]) {
    let mut post = [0.0; Q];
    let (f1, f2, f3, f4, f5, f6) = (f[1], f[2], f[3], f[4], f[5], f[6]);
    let (f7, f8, f9, f10) = (f[7], f[8], f[9], f[10]);
    let (f11, f12, f13, f14) = (f[11], f[12], f[13], f[14]);
    let (f15, f16, f17, f18) = (f[15], f[16], f[17], f[18]);
    let rho = f[0]
        + f1
        + f2
        + f3
        + f4
        + f5
        + f6
        + f7
        + f8
        + f9
        + f10
        + f11
        + f12
        + f13
        + f14
        + f15
        + f16
        + f17
        + f18;
    let mx = (f1 - f2) + (f7 + f8 - f9 - f10) + (f11 - f12 + f13 - f14);
    let my = (f3 - f4) + (f7 - f8 + f9 - f10) + (f15 + f16 - f17 - f18);
    let mz = (f5 - f6) + (f11 + f12 - f13 - f14) + (f15 - f16 + f17 - f18);
    // (m + F/2) / rho; without force the `+ 0.0` keeps the row passes' bits (it turns
    // a -0.0 into +0.0)
    let [gx, gy, gz] = force.unwrap_or([0.0; 3]);
    let inv = 1.0 / rho;
    let ux = (mx + 0.5 * gx) * inv;
    let uy = (my + 0.5 * gy) * inv;
    let uz = (mz + 0.5 * gz) * inv;
    let uu = ux * ux + uy * uy + uz * uz;
    let uf = ux * gx + uy * gy + uz * gz;
    let (ce, co) = (1.0 - 0.5 * omega, 1.0 - 0.5 * omega_odd);
    {
        let w = W[0];
        let feq = w * rho * (1.0 - 1.5 * uu);
        let mut o = f[0] - omega * (f[0] - feq);
        if force.is_some() {
            o -= ce * 3.0 * w * uf;
        }
        post[0] = o;
    }
    // e_i . v over the nonzero components only (the row passes' products with zero
    // components add signed zeros, which change no bit here)
    let dot = |e: [i32; 3], v: [f64; 3]| -> f64 {
        let mut acc: Option<f64> = None;
        for k in 0..3 {
            if e[k] != 0 {
                let t = if e[k] > 0 { v[k] } else { -v[k] };
                acc = Some(acc.map_or(t, |a| a + t));
            }
        }
        acc.unwrap_or(0.0)
    };
    for i in PAIRS {
        let j = OPP[i];
        let w = W[i];
        let eu = dot(E[i], [ux, uy, uz]);
        let ep = w * rho * (1.0 + 4.5 * eu * eu - 1.5 * uu);
        let em = w * rho * 3.0 * eu;
        let (fi, fj) = (f[i], f[j]);
        let (fp, fm) = (0.5 * (fi + fj), 0.5 * (fi - fj));
        let mut even = -omega * (fp - ep);
        let mut odd = -omega_odd * (fm - em);
        if force.is_some() {
            let ef = dot(E[i], [gx, gy, gz]);
            let sp = w * (9.0 * eu * ef - 3.0 * uf);
            let sm = w * 3.0 * ef;
            even += ce * sp;
            odd += co * sm;
        }
        post[i] = fi + even + odd;
        post[j] = fj + even - odd;
    }
    (post, [ux, uy, uz])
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
        let from = std::array::from_fn(|i| crate::block::wrap(x as isize - E[i][0] as isize, nx));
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

/// The instruction sets the vector builds of the kernel use, in increasing width.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// No vector build: the portable kernel (site by site).
    Portable,
    /// AVX2 with FMA: four f64 or eight f32 lanes.
    Avx2,
    /// AVX-512F: eight f64 or sixteen f32 lanes.
    Avx512,
}

impl Isa {
    /// The name used by the CLI and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// The widest instruction set this CPU has (detected at run time).
    pub fn detected() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 =
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
            if avx2 && std::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if avx2 {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }
}

/// The widest instruction set the kernels may use, as set by [`limit_isa`] (none: the
/// widest detected).
static LIMIT: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(u8::MAX);

/// Limit the kernels of this process to `isa` or narrower (benchmarks compare the
/// builds on one machine this way). The f64 results do not depend on it (every build
/// gives the reference's bits), nor do the f32 results between the AVX2 and AVX-512
/// builds; the portable kernel's f32 results are rounded differently (f64 arithmetic).
pub fn limit_isa(isa: Isa) {
    LIMIT.store(isa as u8, std::sync::atomic::Ordering::Relaxed);
}

/// The instruction set the kernels use: the widest detected, within [`limit_isa`].
pub fn isa() -> Isa {
    let limit = LIMIT.load(std::sync::atomic::Ordering::Relaxed);
    let detected = Isa::detected();
    [Isa::Portable, Isa::Avx2, Isa::Avx512]
        .into_iter()
        .filter(|i| *i <= detected && (*i as u8) <= limit)
        .max()
        .unwrap_or(Isa::Portable)
}

/// Whether the vector kernels may run on this CPU (AVX2 and FMA detected at run time,
/// within [`limit_isa`]).
pub fn has_avx2() -> bool {
    isa() >= Isa::Avx2
}
