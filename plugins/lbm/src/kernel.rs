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
//! Two builds of it: `site`, portable (one site at a time), and `avx2`, four sites
//! per instruction with explicit AVX2 intrinsics (eight for f32 storage, computed in
//! f32 on the stored deviations f_i - w_i), chosen at run time where the CPU has them. The vector build addresses the 19 source and destination rows by pointers
//! checked once per row (`Row::in_bounds`), prefetches the source rows ahead, and
//! writes each destination row in whole 64-byte lines (two groups of four sites).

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
    /// The row's velocities (nx entries).
    pub vel: &'a mut [[f64; 3]],
    /// Sites in the row (at least 4).
    pub nx: usize,
    /// Periodic x.
    pub wrap: bool,
    /// The row's body force (nx entries), for a row that carries one.
    pub force: Option<&'a [[f64; 3]]>,
}

impl<T, U> Row<'_, T, U> {
    /// Every index the kernel touches is inside its slice, and the destination rows
    /// are disjoint (in increasing order).
    pub(crate) fn in_bounds(&self) -> bool {
        let nx = self.nx;
        nx >= 4
            && self.vel.len() >= nx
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

/// Explicitly vectorised kernels (AVX2, four f64 lanes): the same operations as
/// [`sites`] in the same order, so bit-identical to it.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
pub(crate) mod avx2 {
    use super::{Row, OPP, PAIRS, Q, W};
    use crate::d3q19::E;
    use std::arch::x86_64::*;
    /// How far ahead (in sites) the source rows are prefetched: 64 measured best of
    /// 0, 32, 64, 128 (5-15 % faster than none at 128^3; the hardware prefetchers
    /// lose track of 19 interleaved streams).
    const PF: usize = 64;

    /// Collide a whole row four sites at a time (the last group overlapping the one before
    /// it when nx is not a multiple of 4; a site computed twice gets the same values),
    /// with the storage given by the load (`$p`: pointer to four stored populations, `$w`:
    /// their weight), scalar load (`$v`: one stored value) and store (`$o`: pointer,
    /// `$x`: the four values) expressions. Every step is written out (no loops over the
    /// velocity set) and the rows are addressed by pointers checked once per row, so
    /// that the work per site is the arithmetic and one load and store per population.
    macro_rules! row_kernel {
        ($name:ident, $core:ident, $t:ty, $u:ty, |$p:ident, $w:ident| $load:expr, |$v:ident, $w1:ident| $scalar:expr, |$o:ident, $x:ident, $w2:ident| $store:expr, |$sv:ident, $sw:ident| $sstore:expr) => {
            /// # Safety
            /// The CPU must support AVX2 and FMA ([`super::has_avx2`]).
            #[target_feature(enable = "avx2,fma")]
            pub(crate) unsafe fn $name<const FORCED: bool>(
                row: &mut Row<'_, $t, $u>,
                omega: f64,
                omega_odd: f64,
            ) {
                assert!(row.in_bounds(), "row outside its arrays");
                let (sp, op) = (row.src.as_ptr(), row.out.as_mut_ptr());
                let (from, to, nx, wrap, force) = (row.from, row.to, row.nx, row.wrap, row.force);
                $core::<FORCED, 0>(sp, &from, op, &to, row.vel, force, nx, wrap, omega, omega_odd);
            }

            /// The kernel on raw rows: pattern `P` 0 (two arrays: site x pulls population
            /// i from `sp[from[i] + x - e_ix]` and writes `op[to[i] + x]`, the last group
            /// overlapping the one before it), 1 (in place, the AA pattern's even step:
            /// reads `sp[from[i] + x]`, writes `op[to[i] + x]`) or 2 (the AA odd step:
            /// reads `sp[from[i] + x - e_ix]`, writes `op[to[i] + x + e_ix]`, x periodic);
            /// in place (1, 2) the groups do not overlap and the sites from the returned
            /// one on are left to the caller. Every index in bounds, no two sites' writes
            /// overlapping another site's reads (for 1 and 2: each site reads and writes
            /// its own slots).
            ///
            /// # Safety
            /// The CPU must support AVX2 and FMA; the pointers and indices as above.
            #[target_feature(enable = "avx2,fma")]
            #[allow(unused_assignments, unused_mut, clippy::too_many_arguments)]
            pub(crate) unsafe fn $core<const FORCED: bool, const P: u8>(
                sp: *const $u,
                from: &[usize; Q],
                op: *mut $t,
                to: &[usize; Q],
                vel: &mut [[f64; 3]],
                force: Option<&[[f64; 3]]>,
                nx: usize,
                wrap: bool,
                omega: f64,
                omega_odd: f64,
            ) -> usize {
                let zero = _mm256_setzero_pd();
                let one = _mm256_set1_pd(1.0);
                let half = _mm256_set1_pd(0.5);
                let c15 = _mm256_set1_pd(1.5);
                let c3 = _mm256_set1_pd(3.0);
                let c45 = _mm256_set1_pd(4.5);
                let c9 = _mm256_set1_pd(9.0);
                let ce = _mm256_set1_pd(1.0 - 0.5 * omega);
                let co = _mm256_set1_pd(1.0 - 0.5 * omega_odd);
                let om = _mm256_set1_pd(omega);
                let nom = _mm256_set1_pd(-omega);
                let nomo = _mm256_set1_pd(-omega_odd);
                let sign = _mm256_set1_pd(-0.0);
                let (w1, w2) = (_mm256_set1_pd(W[1]), _mm256_set1_pd(W[7]));
                // source and destination pointers at x = 0, with the pattern's shifts
                let rs = |i: usize| if P == 1 { 0 } else { -E[i][0] as isize };
                let ws = |i: usize| if P == 2 { E[i][0] as isize } else { 0 };
                let s: [*const $u; Q] = std::array::from_fn(|i| sp.add(from[i]).wrapping_offset(rs(i)));
                let d: [*mut $t; Q] = std::array::from_fn(|i| op.add(to[i]).wrapping_offset(ws(i)));
                // the wrapped sources of the end sites: x = -1 (e_x = 1) and x = nx (e_x = -1)
                let wrapped = |i: usize| -> f64 {
                    let k = if E[i][0] > 0 { from[i] + nx - 1 } else { from[i] };
                    let $v = *sp.add(k);
                    let $w1 = W[i];
                    $scalar
                };
                // (macros, not closures: the intrinsics must inline into this function)
                macro_rules! a {
                    ($l:expr, $r:expr) => {
                        _mm256_add_pd($l, $r)
                    };
                }
                macro_rules! sub {
                    ($l:expr, $r:expr) => {
                        _mm256_sub_pd($l, $r)
                    };
                }
                macro_rules! m {
                    ($l:expr, $r:expr) => {
                        _mm256_mul_pd($l, $r)
                    };
                }
                // collide the four sites at x; `$first`/`$last`: the group at a periodic
                // row end, whose lane 0 / 3 takes the wrapped source
                let mut stash = [zero; Q];
                macro_rules! chunk {
                    ($xx:expr, $first:expr, $last:expr) => {
                        chunk!($xx, $first, $last, 0)
                    };
                    ($xx:expr, $first:expr, $last:expr, $mode:expr) => {{
                        let x: usize = $xx;
                        macro_rules! ld {
                            ($i:expr) => {{
                                let $p = s[$i].add(x);
                                let $w = W[$i];
                                let v = $load;
                                if P != 1 && $first && E[$i][0] > 0 {
                                    _mm256_blend_pd::<1>(v, _mm256_set1_pd(wrapped($i)))
                                } else if P != 1 && $last && E[$i][0] < 0 {
                                    _mm256_blend_pd::<8>(v, _mm256_set1_pd(wrapped($i)))
                                } else {
                                    v
                                }
                            }};
                        }
                        // mode 0: store; 1: keep for the next group; 2: store the kept
                        // group's values and these together (whole cache lines)
                        macro_rules! st {
                            ($i:expr, $val:expr) => {{
                                if $mode == 1 {
                                    stash[$i] = $val;
                                } else {
                                    if $mode == 2 {
                                        let $o = d[$i].add(x - 4);
                                        let $x = stash[$i];
                                        let $w2 = W[$i];
                                        $store
                                    }
                                    if P == 2 && (($first && E[$i][0] < 0) || ($last && E[$i][0] > 0)) {
                                        // a lane written across the row's end: lane by lane
                                        let mut lanes = [0.0; 4];
                                        _mm256_storeu_pd(lanes.as_mut_ptr(), $val);
                                        for (l, value) in lanes.iter().enumerate() {
                                            let k = super::super::block::wrap((x + l) as isize + E[$i][0] as isize, nx);
                                            let $sv = *value;
                                            let $sw = W[$i];
                                            *op.add(to[$i] + k) = $sstore;
                                        }
                                    } else {
                                        let $o = d[$i].add(x);
                                        let $x = $val;
                                        let $w2 = W[$i];
                                        $store
                                    }
                                }
                            }};
                        }
                        if PF > 0 {
                            for i in 0..Q {
                                let p = s[i].wrapping_add(x + PF);
                                _mm_prefetch::<_MM_HINT_T0>(p as *const i8);
                            }
                        }
                        let f0 = ld!(0);
                        let f1 = ld!(1);
                        let f2 = ld!(2);
                        let f3 = ld!(3);
                        let f4 = ld!(4);
                        let f5 = ld!(5);
                        let f6 = ld!(6);
                        let f7 = ld!(7);
                        let f8 = ld!(8);
                        let f9 = ld!(9);
                        let f10 = ld!(10);
                        let f11 = ld!(11);
                        let f12 = ld!(12);
                        let f13 = ld!(13);
                        let f14 = ld!(14);
                        let f15 = ld!(15);
                        let f16 = ld!(16);
                        let f17 = ld!(17);
                        let f18 = ld!(18);
                        // in the portable build's order, f0 + f1 + ... + f18
                        let rho = a!(a!(a!(a!(a!(a!(a!(a!(a!(f0, f1), f2), f3), f4), f5), f6), f7), f8), f9);
                        let rho = a!(a!(a!(a!(a!(a!(a!(a!(a!(rho, f10), f11), f12), f13), f14), f15), f16), f17), f18);
                        let mx = a!(a!(sub!(f1, f2), sub!(sub!(a!(f7, f8), f9), f10)), sub!(a!(sub!(f11, f12), f13), f14));
                        let my = a!(a!(sub!(f3, f4), sub!(a!(sub!(f7, f8), f9), f10)), sub!(sub!(a!(f15, f16), f17), f18));
                        let mz = a!(a!(sub!(f5, f6), sub!(sub!(a!(f11, f12), f13), f14)), sub!(a!(sub!(f15, f16), f17), f18));
                        // the body force of the four sites, by component (zero without)
                        let (gx, gy, gz) = match force {
                            Some(g) if FORCED => {
                                let g = &g[x..x + 4];
                                (
                                    _mm256_setr_pd(g[0][0], g[1][0], g[2][0], g[3][0]),
                                    _mm256_setr_pd(g[0][1], g[1][1], g[2][1], g[3][1]),
                                    _mm256_setr_pd(g[0][2], g[1][2], g[2][2], g[3][2]),
                                )
                            }
                            _ => (zero, zero, zero),
                        };
                        let inv = _mm256_div_pd(one, rho);
                        let ux = m!(a!(mx, m!(half, gx)), inv);
                        let uy = m!(a!(my, m!(half, gy)), inv);
                        let uz = m!(a!(mz, m!(half, gz)), inv);
                        let uu = a!(a!(m!(ux, ux), m!(uy, uy)), m!(uz, uz));
                        let uf = a!(a!(m!(ux, gx), m!(uy, gy)), m!(uz, gz));
                        // the velocities, x y z per site: transpose the three vectors
                        // (x0 x1 x2 x3), (y0 ..), (z0 ..) into (x0 y0 z0 x1), (y1 z1 x2 y2),
                        // (z2 x3 y3 z3)
                        {
                            let xy_lo = _mm256_unpacklo_pd(ux, uy); // x0 y0 x2 y2
                            let yz_hi = _mm256_unpackhi_pd(uy, uz); // y1 z1 y3 z3
                            let zx = _mm256_blend_pd::<0b1010>(uz, ux); // z0 x1 z2 x3
                            let v0 = _mm256_permute2f128_pd::<0x20>(xy_lo, zx); // x0 y0 z0 x1
                            let v1 = _mm256_permute2f128_pd::<0x30>(yz_hi, xy_lo); // y1 z1 x2 y2
                            let v2 = _mm256_permute2f128_pd::<0x31>(zx, yz_hi); // z2 x3 y3 z3
                            let vp = vel[x..x + 4].as_mut_ptr() as *mut f64;
                            _mm256_storeu_pd(vp, v0);
                            _mm256_storeu_pd(vp.add(4), v1);
                            _mm256_storeu_pd(vp.add(8), v2);
                        }
                        let uu15 = m!(c15, uu);
                        let feq = m!(m!(_mm256_set1_pd(W[0]), rho), sub!(one, uu15));
                        if FORCED {
                            let src0 = m!(m!(m!(ce, c3), _mm256_set1_pd(W[0])), uf);
                            st!(0, sub!(sub!(f0, m!(om, sub!(f0, feq))), src0));
                        } else {
                            st!(0, sub!(f0, m!(om, sub!(f0, feq))));
                        }
                        let (wr1, wr2) = (m!(w1, rho), m!(w2, rho));
                        let (wr1_3, wr2_3) = (m!(wr1, c3), m!(wr2, c3));
                        macro_rules! pair {
                            ($i:expr, $j:expr, $fi:expr, $fj:expr, $eu:expr, $ef:expr, $wq:expr, $wr:expr, $wr3:expr) => {{
                                let eu = $eu;
                                let ep = m!($wr, sub!(a!(one, m!(m!(c45, eu), eu)), uu15));
                                let em = m!($wr3, eu);
                                let (fi, fj) = ($fi, $fj);
                                let fp = m!(half, a!(fi, fj));
                                let fm = m!(half, sub!(fi, fj));
                                let mut even = m!(nom, sub!(fp, ep));
                                let mut odd = m!(nomo, sub!(fm, em));
                                if FORCED {
                                    // Guo's source, as the row passes write it
                                    let ef = $ef;
                                    let sp = m!($wq, sub!(m!(m!(c9, eu), ef), m!(c3, uf)));
                                    let sm = m!(m!($wq, c3), ef);
                                    even = a!(even, m!(ce, sp));
                                    odd = a!(odd, m!(co, sm));
                                }
                                st!($i, a!(a!(fi, even), odd));
                                st!($j, sub!(a!(fj, even), odd));
                            }};
                        }
                        // e_i . u of each pair's first velocity (Eq. 17's ordering)
                        pair!(1, 2, f1, f2, ux, gx, w1, wr1, wr1_3);
                        pair!(3, 4, f3, f4, uy, gy, w1, wr1, wr1_3);
                        pair!(5, 6, f5, f6, uz, gz, w1, wr1, wr1_3);
                        pair!(7, 10, f7, f10, a!(ux, uy), a!(gx, gy), w2, wr2, wr2_3);
                        pair!(8, 9, f8, f9, a!(ux, _mm256_xor_pd(uy, sign)), a!(gx, _mm256_xor_pd(gy, sign)), w2, wr2, wr2_3);
                        pair!(11, 14, f11, f14, a!(ux, uz), a!(gx, gz), w2, wr2, wr2_3);
                        pair!(12, 13, f12, f13, a!(_mm256_xor_pd(ux, sign), uz), a!(_mm256_xor_pd(gx, sign), gz), w2, wr2, wr2_3);
                        pair!(15, 18, f15, f18, a!(uy, uz), a!(gy, gz), w2, wr2, wr2_3);
                        pair!(16, 17, f16, f17, a!(uy, _mm256_xor_pd(uz, sign)), a!(gy, _mm256_xor_pd(gz, sign)), w2, wr2, wr2_3);
                    }};
                }
                debug_assert_eq!(PAIRS, [1, 3, 5, 7, 8, 11, 12, 15, 16]);
                debug_assert_eq!([OPP[1], OPP[3], OPP[5], OPP[7], OPP[8]], [2, 4, 6, 10, 9]);
                debug_assert_eq!([OPP[11], OPP[12], OPP[15], OPP[16]], [14, 13, 18, 17]);
                if P == 0 {
                    let last = nx - 4;
                    if last == 0 {
                        chunk!(0, wrap, wrap);
                        return nx;
                    }
                    if wrap {
                        chunk!(0, true, false);
                    } else {
                        chunk!(0, false, false);
                    }
                    let mut x = 4;
                    while x + 4 < last {
                        chunk!(x, false, false, 1);
                        chunk!(x + 4, false, false, 2);
                        x += 8;
                    }
                    while x < last {
                        chunk!(x, false, false);
                        x += 4;
                    }
                    if wrap {
                        chunk!(last, false, true);
                    } else {
                        chunk!(last, false, false);
                    }
                    return nx;
                }
                // in place: groups that do not overlap; the end fix-ups where a group
                // touches the row's first or last site
                let end = nx - nx % 4;
                if end == 0 {
                    return 0;
                }
                if end == 4 {
                    if end == nx {
                        chunk!(0, true, true);
                    } else {
                        chunk!(0, true, false);
                    }
                    return end;
                }
                chunk!(0, true, false);
                let mut x = 4;
                while x + 8 < end {
                    chunk!(x, false, false, 1);
                    chunk!(x + 4, false, false, 2);
                    x += 8;
                }
                while x + 4 < end {
                    chunk!(x, false, false);
                    x += 4;
                }
                if end == nx {
                    chunk!(x, false, true);
                } else {
                    chunk!(x, false, false);
                }
                end
            }
        };
    }

    /// The f32-storage kernel with f32 arithmetic, eight sites per instruction, in the
    /// deviations d_i = f_i - w_i that the storage holds: rho = 1 + sum d_i, the first
    /// moments from the d_i (the weights cancel), and the equilibrium's deviation
    /// w_i (drho + rho (3 e.u + 4.5 (e.u)^2 - 1.5 u.u)), so that rounding acts on the
    /// deviations (of the order of the Mach number), not on f_i ~ w_i. The same
    /// contract and patterns as the f64 cores; without the f64 arithmetic it is not
    /// bit-identical to them (the tests bound the difference).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA; the pointers and indices as for `core_f64`
    /// (with eight-site groups: for `P` = 0, `nx` >= 8).
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(crate) unsafe fn core_f32x8<const FORCED: bool, const P: u8>(
        sp: *const f32,
        from: &[usize; Q],
        op: *mut f32,
        to: &[usize; Q],
        vel: &mut [[f64; 3]],
        force: Option<&[[f64; 3]]>,
        nx: usize,
        wrap: bool,
        omega: f64,
        omega_odd: f64,
    ) -> usize {
        let c = |v: f64| _mm256_set1_ps(v as f32);
        let (zero, one, half, c15, c3, c45, c9) =
            (c(0.0), c(1.0), c(0.5), c(1.5), c(3.0), c(4.5), c(9.0));
        let (ce, co) = (c(1.0 - 0.5 * omega), c(1.0 - 0.5 * omega_odd));
        let (om, nom, nomo) = (c(omega), c(-omega), c(-omega_odd));
        let sign = c(-0.0);
        let (w0, w1, w2) = (c(W[0]), c(W[1]), c(W[7]));
        let rs = |i: usize| if P == 1 { 0 } else { -E[i][0] as isize };
        let ws = |i: usize| if P == 2 { E[i][0] as isize } else { 0 };
        let s: [*const f32; Q] = std::array::from_fn(|i| sp.add(from[i]).wrapping_offset(rs(i)));
        let d: [*mut f32; Q] = std::array::from_fn(|i| op.add(to[i]).wrapping_offset(ws(i)));
        let wrapped = |i: usize| -> f32 {
            let k = if E[i][0] > 0 {
                from[i] + nx - 1
            } else {
                from[i]
            };
            *sp.add(k)
        };
        macro_rules! a {
            ($l:expr, $r:expr) => {
                _mm256_add_ps($l, $r)
            };
        }
        macro_rules! sub {
            ($l:expr, $r:expr) => {
                _mm256_sub_ps($l, $r)
            };
        }
        macro_rules! m {
            ($l:expr, $r:expr) => {
                _mm256_mul_ps($l, $r)
            };
        }
        macro_rules! chunk {
            ($xx:expr, $first:expr, $last:expr) => {{
                let x: usize = $xx;
                macro_rules! ld {
                    ($i:expr) => {{
                        let v = _mm256_loadu_ps(s[$i].add(x));
                        if P != 1 && $first && E[$i][0] > 0 {
                            _mm256_blend_ps::<1>(v, _mm256_set1_ps(wrapped($i)))
                        } else if P != 1 && $last && E[$i][0] < 0 {
                            _mm256_blend_ps::<128>(v, _mm256_set1_ps(wrapped($i)))
                        } else {
                            v
                        }
                    }};
                }
                macro_rules! st {
                    ($i:expr, $val:expr) => {{
                        let v = $val;
                        if P == 2 && (($first && E[$i][0] < 0) || ($last && E[$i][0] > 0)) {
                            // a lane written across the row's end: lane by lane
                            let mut lanes = [0.0f32; 8];
                            _mm256_storeu_ps(lanes.as_mut_ptr(), v);
                            for (l, value) in lanes.iter().enumerate() {
                                let k = super::super::block::wrap((x + l) as isize + E[$i][0] as isize, nx);
                                *op.add(to[$i] + k) = *value;
                            }
                        } else {
                            _mm256_storeu_ps(d[$i].add(x), v);
                        }
                    }};
                }
                for i in 0..Q {
                    _mm_prefetch::<_MM_HINT_T0>(s[i].wrapping_add(x + 2 * PF) as *const i8);
                }
                let (f0, f1, f2, f3, f4, f5, f6) = (ld!(0), ld!(1), ld!(2), ld!(3), ld!(4), ld!(5), ld!(6));
                let (f7, f8, f9, f10, f11, f12) = (ld!(7), ld!(8), ld!(9), ld!(10), ld!(11), ld!(12));
                let (f13, f14, f15, f16, f17, f18) = (ld!(13), ld!(14), ld!(15), ld!(16), ld!(17), ld!(18));
                // deviations of the density: pairwise, as there is no reference order to keep
                let drho = a!(
                    a!(a!(a!(f0, f1), a!(f2, f3)), a!(a!(f4, f5), a!(f6, f7))),
                    a!(a!(a!(f8, f9), a!(f10, f11)), a!(a!(a!(f12, f13), a!(f14, f15)), a!(f16, a!(f17, f18))))
                );
                let rho = a!(one, drho);
                let mx = a!(a!(sub!(f1, f2), sub!(sub!(a!(f7, f8), f9), f10)), sub!(a!(sub!(f11, f12), f13), f14));
                let my = a!(a!(sub!(f3, f4), sub!(a!(sub!(f7, f8), f9), f10)), sub!(sub!(a!(f15, f16), f17), f18));
                let mz = a!(a!(sub!(f5, f6), sub!(sub!(a!(f11, f12), f13), f14)), sub!(a!(sub!(f15, f16), f17), f18));
                let (gx, gy, gz) = match force {
                    Some(g) if FORCED => {
                        let g = &g[x..x + 8];
                        macro_rules! comp {
                            ($k:expr) => {
                                _mm256_setr_ps(
                                    g[0][$k] as f32, g[1][$k] as f32, g[2][$k] as f32, g[3][$k] as f32,
                                    g[4][$k] as f32, g[5][$k] as f32, g[6][$k] as f32, g[7][$k] as f32,
                                )
                            };
                        }
                        (comp!(0), comp!(1), comp!(2))
                    }
                    _ => (zero, zero, zero),
                };
                let inv = _mm256_div_ps(one, rho);
                let ux = m!(a!(mx, m!(half, gx)), inv);
                let uy = m!(a!(my, m!(half, gy)), inv);
                let uz = m!(a!(mz, m!(half, gz)), inv);
                let uu = a!(a!(m!(ux, ux), m!(uy, uy)), m!(uz, uz));
                let uf = a!(a!(m!(ux, gx), m!(uy, gy)), m!(uz, gz));
                // the velocities in f64, x y z per site (two groups of four)
                for (h, (vx, vy, vz)) in [
                    (_mm256_castps256_ps128(ux), _mm256_castps256_ps128(uy), _mm256_castps256_ps128(uz)),
                    (
                        _mm256_extractf128_ps::<1>(ux),
                        _mm256_extractf128_ps::<1>(uy),
                        _mm256_extractf128_ps::<1>(uz),
                    ),
                ]
                .into_iter()
                .enumerate()
                {
                    let (ux, uy, uz) = (_mm256_cvtps_pd(vx), _mm256_cvtps_pd(vy), _mm256_cvtps_pd(vz));
                    let xy_lo = _mm256_unpacklo_pd(ux, uy);
                    let yz_hi = _mm256_unpackhi_pd(uy, uz);
                    let zx = _mm256_blend_pd::<0b1010>(uz, ux);
                    let vp = vel[x + 4 * h..x + 4 * h + 4].as_mut_ptr() as *mut f64;
                    _mm256_storeu_pd(vp, _mm256_permute2f128_pd::<0x20>(xy_lo, zx));
                    _mm256_storeu_pd(vp.add(4), _mm256_permute2f128_pd::<0x30>(yz_hi, xy_lo));
                    _mm256_storeu_pd(vp.add(8), _mm256_permute2f128_pd::<0x31>(zx, yz_hi));
                }
                let uu15 = m!(c15, uu);
                // rest: d0 - omega (d0 - w0 (drho - 1.5 rho u.u)) [- (1 - omega/2) 3 w0 u.F]
                let deq0 = m!(w0, sub!(drho, m!(rho, uu15)));
                let mut o0 = sub!(f0, m!(om, sub!(f0, deq0)));
                if FORCED {
                    o0 = sub!(o0, m!(m!(m!(ce, c3), w0), uf));
                }
                st!(0, o0);
                let (wr1, wr2) = (m!(w1, rho), m!(w2, rho));
                let (wd1, wd2) = (m!(w1, drho), m!(w2, drho));
                macro_rules! pair {
                    ($i:expr, $j:expr, $fi:expr, $fj:expr, $eu:expr, $ef:expr, $wq:expr, $wr:expr, $wd:expr) => {{
                        let eu = $eu;
                        // the even equilibrium's deviation and the odd equilibrium
                        let epd = a!($wd, m!($wr, sub!(m!(m!(c45, eu), eu), uu15)));
                        let em = m!(m!($wr, c3), eu);
                        let (fi, fj) = ($fi, $fj);
                        let mut even = m!(nom, sub!(m!(half, a!(fi, fj)), epd));
                        let mut odd = m!(nomo, sub!(m!(half, sub!(fi, fj)), em));
                        if FORCED {
                            let ef = $ef;
                            let sp = m!($wq, sub!(m!(m!(c9, eu), ef), m!(c3, uf)));
                            even = a!(even, m!(ce, sp));
                            odd = a!(odd, m!(co, m!(m!($wq, c3), ef)));
                        }
                        st!($i, a!(a!(fi, even), odd));
                        st!($j, sub!(a!(fj, even), odd));
                    }};
                }
                macro_rules! n {
                    ($v:expr) => {
                        _mm256_xor_ps($v, sign)
                    };
                }
                pair!(1, 2, f1, f2, ux, gx, w1, wr1, wd1);
                pair!(3, 4, f3, f4, uy, gy, w1, wr1, wd1);
                pair!(5, 6, f5, f6, uz, gz, w1, wr1, wd1);
                pair!(7, 10, f7, f10, a!(ux, uy), a!(gx, gy), w2, wr2, wd2);
                pair!(8, 9, f8, f9, a!(ux, n!(uy)), a!(gx, n!(gy)), w2, wr2, wd2);
                pair!(11, 14, f11, f14, a!(ux, uz), a!(gx, gz), w2, wr2, wd2);
                pair!(12, 13, f12, f13, a!(n!(ux), uz), a!(n!(gx), gz), w2, wr2, wd2);
                pair!(15, 18, f15, f18, a!(uy, uz), a!(gy, gz), w2, wr2, wd2);
                pair!(16, 17, f16, f17, a!(uy, n!(uz)), a!(gy, n!(gz)), w2, wr2, wd2);
            }};
        }
        if P == 0 {
            let last = nx - 8;
            if last == 0 {
                chunk!(0, wrap, wrap);
                return nx;
            }
            if wrap {
                chunk!(0, true, false);
            } else {
                chunk!(0, false, false);
            }
            let mut x = 8;
            while x < last {
                chunk!(x, false, false);
                x += 8;
            }
            if wrap {
                chunk!(last, false, true);
            } else {
                chunk!(last, false, false);
            }
            return nx;
        }
        let end = nx - nx % 8;
        if end == 0 {
            return 0;
        }
        if end == 8 {
            if end == nx {
                chunk!(0, true, true);
            } else {
                chunk!(0, true, false);
            }
            return end;
        }
        chunk!(0, true, false);
        let mut x = 8;
        while x + 8 < end {
            chunk!(x, false, false);
            x += 8;
        }
        if end == nx {
            chunk!(x, false, true);
        } else {
            chunk!(x, false, false);
        }
        end
    }

    row_kernel!(
        row_f64,
        core_f64,
        f64,
        f64,
        |p, w| {
            let _ = w;
            _mm256_loadu_pd(p)
        },
        |v, w| {
            let _ = w;
            v
        },
        |o, v, w| {
            let _ = w;
            _mm256_storeu_pd(o, v)
        },
        |v, w| {
            let _ = w;
            v
        }
    );
    row_kernel!(
        row_f32,
        core_f32,
        f32,
        f32,
        |p, w| _mm256_add_pd(_mm256_cvtps_pd(_mm_loadu_ps(p)), _mm256_set1_pd(w)),
        |v, w| v as f64 + w,
        |o, v, w| _mm_storeu_ps(o, _mm256_cvtpd_ps(_mm256_sub_pd(v, _mm256_set1_pd(w)))),
        |v, w| (v - w) as f32
    );
    // f32 storage collided from a row of already pulled (f64) populations
    row_kernel!(
        row_f32_pulled,
        core_f32_pulled,
        f32,
        f64,
        |p, w| {
            let _ = w;
            _mm256_loadu_pd(p)
        },
        |v, w| {
            let _ = w;
            v
        },
        |o, v, w| _mm_storeu_ps(o, _mm256_cvtpd_ps(_mm256_sub_pd(v, _mm256_set1_pd(w)))),
        |v, w| (v - w) as f32
    );
}

/// Whether the AVX2 kernels may run on this CPU (AVX2 and FMA detected at run time).
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
