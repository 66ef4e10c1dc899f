//! The collision: BGK (Eq. 16) or TRT relaxation with Guo's forcing (Eq. 26-27, in the
//! standard form of docs/references.md section 3), for one site (`collide`, the
//! fused kernel's) and for a pulled row (`collide_row`, the row passes'). Both compute
//! the same operations in the same order, so they give the same bits (tested in
//! [`crate::block`]).

use crate::d3q19::{E, OPP, Q, W};
use crate::storage::Storage;

/// The collision operator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Collision {
    /// Single relaxation time tau (Eq. 16).
    Bgk,
    /// Two relaxation times: tau for the even moments (viscosity), and the odd rate set by
    /// the "magic" product Lambda = (tau - 1/2)(tau_odd - 1/2) (3/16 puts half-way
    /// bounce-back walls exactly in place for Poiseuille flow).
    Trt {
        /// Lambda = (tau - 1/2)(tau_odd - 1/2).
        magic: f64,
    },
}

/// The pairs (i, opposite of i) that the collision updates together.
const PAIRS: [usize; 9] = [1, 3, 5, 7, 8, 11, 12, 15, 16];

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

/// Collide one pulled row of `nx` sites and write it to `out` (row `i` of the output
/// at `dst(i)`): relaxation of the even part with `omega`, of the odd part with
/// `omega_odd` (equal for BGK), and Guo's source term
/// S_i = w_i [(e_i - u)/c_s^2 + (e_i.u) e_i / c_s^4] . F weighted by (1 - omega/2) per
/// part. Every loop runs along x over plain arrays, so it vectorises; the pairs
/// (i, opposite of i) are updated together from their even and odd parts.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn collide_row<S: Storage>(
    f: &[f64],
    work: &mut [f64],
    force: Option<&[[f64; 3]]>,
    nx: usize,
    omega: f64,
    omega_odd: f64,
    dst: impl Fn(usize) -> std::ops::Range<usize>,
    out: &mut [S],
    vel: &mut [[f64; 3]],
) {
    let (rho, rest) = work.split_at_mut(nx);
    let (ux, rest) = rest.split_at_mut(nx);
    let (uy, rest) = rest.split_at_mut(nx);
    let (uz, rest) = rest.split_at_mut(nx);
    let (fx, rest) = rest.split_at_mut(nx);
    let (fy, rest) = rest.split_at_mut(nx);
    let (fz, rest) = rest.split_at_mut(nx);
    let (uu, uf) = rest.split_at_mut(nx);
    let uf = &mut uf[..nx];
    let forced = force.is_some_and(|r| r.iter().any(|f| f[0] != 0.0 || f[1] != 0.0 || f[2] != 0.0));
    match force {
        Some(r) if forced => {
            for x in 0..nx {
                (fx[x], fy[x], fz[x]) = (r[x][0], r[x][1], r[x][2]);
            }
        }
        _ => {
            fx.fill(0.0);
            fy.fill(0.0);
            fz.fill(0.0);
        }
    }
    // Moments in one pass: the velocity components as explicit sums over the
    // populations with e = +1 minus those with e = -1 (Eq. 17's ordering).
    let p: [&[f64]; Q] = std::array::from_fn(|i| &f[i * nx..(i + 1) * nx]);
    let (rho, ux, uy, uz) = (&mut rho[..nx], &mut ux[..nx], &mut uy[..nx], &mut uz[..nx]);
    for x in 0..nx {
        let g = |i: usize| p[i][x];
        let (f1, f2, f3, f4, f5, f6) = (g(1), g(2), g(3), g(4), g(5), g(6));
        let (f7, f8, f9, f10) = (g(7), g(8), g(9), g(10));
        let (f11, f12, f13, f14) = (g(11), g(12), g(13), g(14));
        let (f15, f16, f17, f18) = (g(15), g(16), g(17), g(18));
        rho[x] = g(0)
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
        ux[x] = (f1 - f2) + (f7 + f8 - f9 - f10) + (f11 - f12 + f13 - f14);
        uy[x] = (f3 - f4) + (f7 - f8 + f9 - f10) + (f15 + f16 - f17 - f18);
        uz[x] = (f5 - f6) + (f11 + f12 - f13 - f14) + (f15 - f16 + f17 - f18);
    }
    for x in 0..nx {
        let inv = 1.0 / rho[x];
        ux[x] = (ux[x] + 0.5 * fx[x]) * inv;
        uy[x] = (uy[x] + 0.5 * fy[x]) * inv;
        uz[x] = (uz[x] + 0.5 * fz[x]) * inv;
        uu[x] = ux[x] * ux[x] + uy[x] * uy[x] + uz[x] * uz[x];
        uf[x] = ux[x] * fx[x] + uy[x] * fy[x] + uz[x] * fz[x];
    }
    for x in 0..nx {
        vel[x] = [ux[x], uy[x], uz[x]];
    }
    let (ce, co) = (1.0 - 0.5 * omega, 1.0 - 0.5 * omega_odd);
    {
        let f0 = &f[..nx];
        let o = &mut out[dst(0)];
        let w = W[0];
        for x in 0..nx {
            let feq = w * rho[x] * (1.0 - 1.5 * uu[x]);
            o[x] = S::store(f0[x] - omega * (f0[x] - feq) - ce * 3.0 * w * uf[x], w);
        }
    }
    for i in PAIRS {
        let j = OPP[i];
        let [ex, ey, ez] = E[i].map(|v| v as f64);
        let w = W[i];
        let (fi, fj) = (&f[i * nx..(i + 1) * nx], &f[j * nx..(j + 1) * nx]);
        let (ri, rj) = (dst(i), dst(j));
        let (oi, oj) = if ri.start < rj.start {
            let (a, b) = out.split_at_mut(rj.start);
            (&mut a[ri], &mut b[..nx])
        } else {
            let (a, b) = out.split_at_mut(ri.start);
            (&mut b[..nx], &mut a[rj])
        };
        let (fi, fj, oi, oj) = (&fi[..nx], &fj[..nx], &mut oi[..nx], &mut oj[..nx]);
        let (rho, ux, uy, uz, uu) = (&rho[..nx], &ux[..nx], &uy[..nx], &uz[..nx], &uu[..nx]);
        if forced {
            let (fx, fy, fz, uf) = (&fx[..nx], &fy[..nx], &fz[..nx], &uf[..nx]);
            for x in 0..nx {
                let eu = ex * ux[x] + ey * uy[x] + ez * uz[x];
                let ef = ex * fx[x] + ey * fy[x] + ez * fz[x];
                let ep = w * rho[x] * (1.0 + 4.5 * eu * eu - 1.5 * uu[x]);
                let em = w * rho[x] * 3.0 * eu;
                let sp = w * (9.0 * eu * ef - 3.0 * uf[x]);
                let sm = w * 3.0 * ef;
                let (fp, fm) = (0.5 * (fi[x] + fj[x]), 0.5 * (fi[x] - fj[x]));
                let even = -omega * (fp - ep) + ce * sp;
                let odd = -omega_odd * (fm - em) + co * sm;
                oi[x] = S::store(fi[x] + even + odd, w);
                oj[x] = S::store(fj[x] + even - odd, w);
            }
        } else {
            // no force on this row: the same update without the source terms
            for x in 0..nx {
                let eu = ex * ux[x] + ey * uy[x] + ez * uz[x];
                let ep = w * rho[x] * (1.0 + 4.5 * eu * eu - 1.5 * uu[x]);
                let em = w * rho[x] * 3.0 * eu;
                let (fp, fm) = (0.5 * (fi[x] + fj[x]), 0.5 * (fi[x] - fj[x]));
                let even = -omega * (fp - ep);
                let odd = -omega_odd * (fm - em);
                oi[x] = S::store(fi[x] + even + odd, w);
                oj[x] = S::store(fj[x] + even - odd, w);
            }
        }
    }
}
