//! The collision: BGK (Eq. 16) or TRT relaxation with Guo's forcing (Eq. 26-27, in the
//! standard form of docs/references.md section 3), for one site (`collide`, the
//! fused kernel's) and for a pulled row (`collide_row`, the row passes'). Both compute
//! the same operations in the same order, as do the vector builds (`simd.rs`),
//! so they give the same bits (tested in [`crate::block`] and `simd.rs`).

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

/// The sums that give the density and momentum ([`collide`]'s order, which every
/// kernel keeps): over the populations with e_x = +1 and with e_x = -1, likewise for y
/// and z, and over those with e_x = 0. rho = (x+ + x-) + r0, m_x = x+ - x-, and so on.
#[inline(always)]
fn moments(f: impl Fn(usize) -> f64) -> (f64, [f64; 3]) {
    let xp = f(1) + f(7) + f(8) + f(11) + f(13);
    let xm = f(2) + f(9) + f(10) + f(12) + f(14);
    let yp = f(3) + f(7) + f(9) + f(15) + f(16);
    let ym = f(4) + f(8) + f(10) + f(17) + f(18);
    let zp = f(5) + f(11) + f(12) + f(15) + f(17);
    let zm = f(6) + f(13) + f(14) + f(16) + f(18);
    let r0 = f(0) + f(3) + f(4) + f(5) + f(6) + f(15) + f(16) + f(17) + f(18);
    (xp + xm + r0, [xp - xm, yp - ym, zp - zm])
}

/// e_i . v over the nonzero components only, in the order x, y, z.
#[inline(always)]
fn dot(e: [i32; 3], v: [f64; 3]) -> f64 {
    let mut acc: Option<f64> = None;
    for k in 0..3 {
        if e[k] != 0 {
            let t = if e[k] > 0 { v[k] } else { -v[k] };
            acc = Some(acc.map_or(t, |a| a + t));
        }
    }
    acc.unwrap_or(0.0)
}

/// The rates of a collision as the pair update takes them.
#[derive(Clone, Copy)]
struct Rates {
    omega: f64,
    omega_odd: f64,
    /// 1 - omega (BGK).
    kk: f64,
    /// 1 - omega/2 - omega_odd/2 and omega_odd/2 - omega/2 (TRT).
    ta: f64,
    tb: f64,
    /// 1 - omega/2 and 1 - omega_odd/2 (Guo's source).
    ce: f64,
    co: f64,
    /// omega_odd = omega: the BGK form.
    bgk: bool,
}

impl Rates {
    fn new(omega: f64, omega_odd: f64) -> Self {
        Self {
            omega,
            omega_odd,
            kk: 1.0 - omega,
            ta: 1.0 - 0.5 * omega - 0.5 * omega_odd,
            tb: 0.5 * omega_odd - 0.5 * omega,
            ce: 1.0 - 0.5 * omega,
            co: 1.0 - 0.5 * omega_odd,
            bgk: omega_odd == omega,
        }
    }

    /// The rest population after the collision: (1 - omega) f0 + (omega w0) g, less
    /// (1 - omega/2) 3 w0 u.F with a force (`uf`).
    #[inline(always)]
    fn rest(&self, f0: f64, g: f64, uf: Option<f64>) -> f64 {
        let w = W[0];
        let mut o = self.kk * f0 + (self.omega * w) * g;
        if let Some(uf) = uf {
            o -= self.ce * 3.0 * w * uf;
        }
        o
    }

    /// The pair (i, opposite j) of weight `w` after the collision ([`collide`]'s
    /// operations), from e_i.u, g and rho; with a force, `source` = (e_i.F, u.F).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn pair(
        &self,
        w: f64,
        fi: f64,
        fj: f64,
        eu: f64,
        g: f64,
        rho: f64,
        source: Option<(f64, f64)>,
    ) -> (f64, f64) {
        let even_eq = (self.omega * w) * g + (4.5 * self.omega * w) * rho * (eu * eu);
        let odd_eq = (3.0 * self.omega_odd * w) * rho * eu;
        let (qi, qj) = (even_eq + odd_eq, even_eq - odd_eq);
        let (mut oi, mut oj) = if self.bgk {
            (self.kk * fi + qi, self.kk * fj + qj)
        } else {
            (
                self.ta * fi + self.tb * fj + qi,
                self.ta * fj + self.tb * fi + qj,
            )
        };
        if let Some((ef, uf)) = source {
            let sp = w * (9.0 * eu * ef - 3.0 * uf);
            let sm = w * 3.0 * ef;
            let (pe, po) = (self.ce * sp, self.co * sm);
            oi += pe + po;
            oj += pe - po;
        }
        (oi, oj)
    }
}

/// The collision of one site's (pre-collision) populations `f`, with the body force
/// `force` where its row carries one: the post-collision populations and the velocity
/// of Eq. (27). Every kernel computes these operations in this order (the reference
/// of the vector builds and of [`collide_row`]):
///
/// - rho and m from [`moments`]; u = m / rho, or (m + F/2) / rho with a force;
/// - g = rho (1 - 1.5 u.u); the rest population (1 - omega) f_0 + (omega w_0) g;
/// - per pair (i, opposite j) with weight w: the relaxed equilibria's even part
///   E = (omega w) g + (4.5 omega w) rho (e_i.u)^2 and odd part O = (3 omega_odd w) rho
///   (e_i.u); BGK (omega_odd = omega): f_i' = (1 - omega) f_i + (E + O), f_j' = (1 -
///   omega) f_j + (E - O); TRT: f_i' = (a f_i + b f_j) + (E + O) and f_j' = (a f_j +
///   b f_i) + (E - O), with a = 1 - omega/2 - omega_odd/2 and b = omega_odd/2 - omega/2
///   (the even and odd parts f_i +- f_j relaxed at their rates; as many additions as
///   multiplications, which AMD's separate adder and multiplier pipes want);
/// - with a force, Guo's source added last: its even part (1 - omega/2) w (9 (e_i.u)
///   (e_i.F) - 3 u.F) plus (minus, for j) its odd part (1 - omega_odd/2) 3 w (e_i.F),
///   and - (1 - omega/2) 3 w_0 u.F on the rest population; a zero force then gives the
///   unforced bits.
///
/// These are the standard BGK/TRT updates (Eq. 16; docs/references.md section 3)
/// factored so that the per-site work is about 150 operations (BGK).
#[inline(always)]
pub(crate) fn collide(
    f: &[f64; Q],
    force: Option<[f64; 3]>,
    omega: f64,
    omega_odd: f64,
) -> ([f64; Q], [f64; 3]) {
    let mut post = [0.0; Q];
    let (rho, [mx, my, mz]) = moments(|i| f[i]);
    let inv = 1.0 / rho;
    let u = match force {
        Some([gx, gy, gz]) => [
            (mx + 0.5 * gx) * inv,
            (my + 0.5 * gy) * inv,
            (mz + 0.5 * gz) * inv,
        ],
        None => [mx * inv, my * inv, mz * inv],
    };
    let [ux, uy, uz] = u;
    let uu = ux * ux + uy * uy + uz * uz;
    let g = rho * (1.0 - 1.5 * uu);
    let rates = Rates::new(omega, omega_odd);
    let uf = force.map(|[gx, gy, gz]| ux * gx + uy * gy + uz * gz);
    post[0] = rates.rest(f[0], g, uf);
    for i in PAIRS {
        let j = OPP[i];
        let eu = dot(E[i], u);
        let source = force.zip(uf).map(|(gv, uf)| (dot(E[i], gv), uf));
        (post[i], post[j]) = rates.pair(W[i], f[i], f[j], eu, g, rho, source);
    }
    (post, u)
}

/// Collide one pulled row of `nx` sites and write it to `out` (row `i` of the output
/// at `dst(i)`): [`collide`]'s operations in its order, site by site within each loop
/// (so each loop runs along x over plain arrays and vectorises). A row whose force is
/// zero everywhere takes the unforced update (the same bits, see [`collide`]).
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
    let (gq, uf) = rest.split_at_mut(nx);
    let uf = &mut uf[..nx];
    let forced = force.is_some_and(|r| r.iter().any(|f| f[0] != 0.0 || f[1] != 0.0 || f[2] != 0.0));
    if let Some(r) = force.filter(|_| forced) {
        for x in 0..nx {
            (fx[x], fy[x], fz[x]) = (r[x][0], r[x][1], r[x][2]);
        }
    }
    let p: [&[f64]; Q] = std::array::from_fn(|i| &f[i * nx..(i + 1) * nx]);
    let (rho, ux, uy, uz) = (&mut rho[..nx], &mut ux[..nx], &mut uy[..nx], &mut uz[..nx]);
    for x in 0..nx {
        let (r, [mx, my, mz]) = moments(|i| p[i][x]);
        (rho[x], ux[x], uy[x], uz[x]) = (r, mx, my, mz);
    }
    let gq = &mut gq[..nx];
    if forced {
        for x in 0..nx {
            let inv = 1.0 / rho[x];
            ux[x] = (ux[x] + 0.5 * fx[x]) * inv;
            uy[x] = (uy[x] + 0.5 * fy[x]) * inv;
            uz[x] = (uz[x] + 0.5 * fz[x]) * inv;
            uf[x] = ux[x] * fx[x] + uy[x] * fy[x] + uz[x] * fz[x];
        }
    } else {
        for x in 0..nx {
            let inv = 1.0 / rho[x];
            ux[x] *= inv;
            uy[x] *= inv;
            uz[x] *= inv;
        }
    }
    for x in 0..nx {
        let uu = ux[x] * ux[x] + uy[x] * uy[x] + uz[x] * uz[x];
        gq[x] = rho[x] * (1.0 - 1.5 * uu);
        vel[x] = [ux[x], uy[x], uz[x]];
    }
    let rates = Rates::new(omega, omega_odd);
    {
        let f0 = &f[..nx];
        let o = &mut out[dst(0)];
        for x in 0..nx {
            o[x] = S::store(rates.rest(f0[x], gq[x], forced.then(|| uf[x])), W[0]);
        }
    }
    for i in PAIRS {
        let j = OPP[i];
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
        let (rho, ux, uy, uz, gq) = (&rho[..nx], &ux[..nx], &uy[..nx], &uz[..nx], &gq[..nx]);
        let e = E[i];
        for x in 0..nx {
            let eu = dot(e, [ux[x], uy[x], uz[x]]);
            let source = forced.then(|| (dot(e, [fx[x], fy[x], fz[x]]), uf[x]));
            let (va, vb) = rates.pair(w, fi[x], fj[x], eu, gq[x], rho[x], source);
            oi[x] = S::store(va, w);
            oj[x] = S::store(vb, w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook operator, written as Eq. (16) and the TRT/Guo form of
    /// docs/references.md section 3 state it: f_i' = f_i - omega (f+_i - feq+_i) -
    /// omega_odd (f-_i - feq-_i) + (1 - omega/2) S+_i + (1 - omega_odd/2) S-_i, with
    /// feq_i = w_i rho (1 + 3 e.u + 4.5 (e.u)^2 - 1.5 u.u), u = (m + F/2) / rho and Guo's
    /// S_i = w_i (3 (e_i - u) + 9 (e_i.u) e_i) . F.
    fn textbook(f: &[f64; Q], g: [f64; 3], omega: f64, omega_odd: f64) -> [f64; Q] {
        let rho: f64 = f.iter().sum();
        let m: [f64; 3] =
            std::array::from_fn(|a| (0..Q).map(|i| f[i] * E[i][a] as f64).sum::<f64>());
        let u: [f64; 3] = std::array::from_fn(|a| (m[a] + 0.5 * g[a]) / rho);
        let dot3 = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let e = |i: usize| E[i].map(|v| v as f64);
        let feq = |i: usize| {
            let eu = dot3(e(i), u);
            W[i] * rho * (1.0 + 3.0 * eu + 4.5 * eu * eu - 1.5 * dot3(u, u))
        };
        let s = |i: usize| {
            let c: [f64; 3] = std::array::from_fn(|a| 3.0 * (e(i)[a] - u[a]));
            W[i] * (dot3(c, g) + 9.0 * dot3(e(i), u) * dot3(e(i), g))
        };
        std::array::from_fn(|i| {
            let j = OPP[i];
            let (fp, fm) = (0.5 * (f[i] + f[j]), 0.5 * (f[i] - f[j]));
            let (ep, em) = (0.5 * (feq(i) + feq(j)), 0.5 * (feq(i) - feq(j)));
            let (sp, sm) = (0.5 * (s(i) + s(j)), 0.5 * (s(i) - s(j)));
            f[i] - omega * (fp - ep) - omega_odd * (fm - em)
                + (1.0 - 0.5 * omega) * sp
                + (1.0 - 0.5 * omega_odd) * sm
        })
    }

    /// The factored update is the textbook one: for populations near a flow of Mach
    /// ~0.1, with and without a force, BGK and TRT (and at the rest population, i = 0,
    /// where the pair rule degenerates to the BGK relaxation), every post-collision
    /// population within 1e-15 of the textbook operator's (the two orders of about 150
    /// operations on values of order 0.05 differ by a few ulps; an error in a
    /// coefficient or a sign is of order 1e-3; flipping the sign of the TRT
    /// coefficient b fails it). The velocity is (m + F/2) / rho.
    #[test]
    fn factored_update_is_the_textbook_operator() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut noise = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for case in 0..200 {
            let f: [f64; Q] = std::array::from_fn(|i| W[i] * (1.0 + 0.2 * noise()));
            let g = [1e-3 * noise(), 1e-3 * noise(), 1e-3 * noise()];
            let omega = 0.6 + 1.3 * (noise() + 1.0) / 2.0;
            let trt = 1.0 / (0.5 + (3.0 / 16.0) / (1.0 / omega - 0.5));
            for (omega_odd, force) in [(omega, None), (omega, Some(g)), (trt, None), (trt, Some(g))]
            {
                let (post, u) = collide(&f, force, omega, omega_odd);
                let want = textbook(&f, force.unwrap_or([0.0; 3]), omega, omega_odd);
                for i in 0..Q {
                    assert!(
                        (post[i] - want[i]).abs() < 1e-15,
                        "case {case}, omega {omega} / {omega_odd}, force {force:?}, i {i}: \
                         {} against {}",
                        post[i],
                        want[i]
                    );
                }
                let rho: f64 = f.iter().sum();
                let half = force.map_or([0.0; 3], |g| g.map(|v| 0.5 * v));
                for a in 0..3 {
                    let m: f64 = (0..Q).map(|i| f[i] * E[i][a] as f64).sum();
                    assert!((u[a] - (m + half[a]) / rho).abs() < 1e-15);
                }
            }
        }
    }
}
