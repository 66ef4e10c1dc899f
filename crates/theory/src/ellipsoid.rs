//! Ellipsoid integrals of the seed's Appendix A, Eq. (A.8), and the ellipsoid's surface
//! area and excess area.
//!
//! With x_i = alpha_i^2 (alpha_i = a_i / a0, a0 = (a1 a2 a3)^(1/3), Eq. A.9) and
//! Delta(t) = sqrt((x1+t)(x2+t)(x3+t)):
//!
//! - g_i   = int_0^inf dt / ((x_i + t) Delta)              = (2/3) R_D(x_j, x_k, x_i);
//! - g_i'  = int_0^inf dt / ((x_j + t)(x_k + t) Delta)     = (g_j - g_k) / (x_k - x_j);
//! - g_i'' = int_0^inf t dt / ((x_j + t)(x_k + t) Delta)   = g_k - x_j g_i';
//!
//! where (i, j, k) is a cyclic permutation of (1, 2, 3). The second line follows from
//! partial fractions and cancels when x_j and x_k are close (a spheroid with its two
//! equal axes j and k, or a near-sphere). There, with m = (x_j + x_k)/2 and
//! d = (x_k - x_j)/2, the integrand is expanded in d^2:
//! g_i' = J3 + (3/2) d^2 J5 + (15/8) d^4 J7 + O(d^6), J_n = int dt / ((m+t)^n sqrt(x_i+t)),
//! used when |d| < 1e-3 m (truncation below 1e-18). J_n comes from a series in
//! (x_i - m)/m when x_i is near m, and otherwise from J_1 = 2 R_C(x_i, m) = 2 R_F(x_i, m, m) by
//! the recurrence n (x - m) J_{n+1} = sqrt(x)/m^n - (n - 1/2) J_n (integration by parts),
//! whose error grows by at most a factor 2 per step when |x - m| >= m/2.
//!
//! Identities checked in the tests: g1 + g2 + g3 = 2 (since alpha1 alpha2 alpha3 = 1),
//! a sphere has g_i = 2/3, g_i' = 2/5, g_i'' = 4/15, and adaptive quadrature agrees to 1e-10.

use crate::carlson::{rd, rf, rg};
use std::f64::consts::PI;

/// Semi-axes (a1, a2, a3) of an ellipsoid; a1 and a2 lie in the flow plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipsoid {
    /// Semi-axes.
    pub a: [f64; 3],
}

/// The integrals g_i, g_i', g_i'' of Eq. (A.8), index 0 for i = 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllipsoidIntegrals {
    /// g_i.
    pub g: [f64; 3],
    /// g_i'.
    pub gp: [f64; 3],
    /// g_i''.
    pub gpp: [f64; 3],
}

impl Ellipsoid {
    /// The ellipsoid of shape (r2, r3) = (a2/a1, a3/a1) with the volume of the unit
    /// sphere (R0 = 1): a = (1, r2, r3) / (r2 r3)^(1/3).
    pub fn equal_volume(r2: f64, r3: f64) -> Self {
        let c = (r2 * r3).cbrt();
        Self {
            a: [1.0 / c, r2 / c, r3 / c],
        }
    }

    /// Radius R0 of the sphere of equal volume.
    pub fn equivalent_radius(&self) -> f64 {
        (self.a[0] * self.a[1] * self.a[2]).cbrt()
    }

    /// The dimensionless axes alpha_i = a_i / a0 (Eq. A.9).
    pub fn alpha(&self) -> [f64; 3] {
        let a0 = self.equivalent_radius();
        self.a.map(|a| a / a0)
    }

    /// Exact surface area, S = 4 pi a1 a2 a3 R_G(a1^-2, a2^-2, a3^-2) (DLMF 19.33.1).
    pub fn surface_area(&self) -> f64 {
        let [a, b, c] = self.a;
        4.0 * PI * a * b * c * rg(1.0 / (a * a), 1.0 / (b * b), 1.0 / (c * c))
    }

    /// Excess area Delta of S_c = (4 pi + Delta) R0^2 (seed, after Eq. 11).
    pub fn excess_area(&self) -> f64 {
        let r0 = self.equivalent_radius();
        // For near-spheres S / R0^2 - 4 pi loses digits; the absolute error is ~1e-15.
        (self.surface_area() / (r0 * r0) - 4.0 * PI).max(0.0)
    }

    /// The integrals of Eq. (A.8) for this shape.
    pub fn integrals(&self) -> EllipsoidIntegrals {
        let x = self.alpha().map(|a| a * a);
        let g = [
            2.0 / 3.0 * rd(x[1], x[2], x[0]),
            2.0 / 3.0 * rd(x[2], x[0], x[1]),
            2.0 / 3.0 * rd(x[0], x[1], x[2]),
        ];
        let mut gp = [0.0; 3];
        let mut gpp = [0.0; 3];
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            gp[i] = g_prime(x[i], x[j], x[k], g[j], g[k]);
            gpp[i] = g[k] - x[j] * gp[i];
        }
        EllipsoidIntegrals { g, gp, gpp }
    }
}

/// g_i' for x_i = `xi` and the pair (`xj`, `xk`) with g_j = `gj`, g_k = `gk`.
fn g_prime(xi: f64, xj: f64, xk: f64, gj: f64, gk: f64) -> f64 {
    let m = 0.5 * (xj + xk);
    let d = 0.5 * (xk - xj);
    if d.abs() >= 1e-3 * m {
        (gj - gk) / (xk - xj)
    } else {
        let d2 = d * d;
        j_n(3, xi, m) + 1.5 * d2 * j_n(5, xi, m) + 15.0 / 8.0 * d2 * d2 * j_n(7, xi, m)
    }
}

/// J_n(x, m) = int_0^inf dt / ((m + t)^n sqrt(x + t)), n >= 1.
fn j_n(n: u32, x: f64, m: f64) -> f64 {
    let e = (x - m) / m;
    if e.abs() < 0.5 {
        // (x+t)^-1/2 = (m+t)^-1/2 sum_k c_k (x-m)^k (m+t)^-k, c_k = binom(-1/2, k);
        // int_0^inf (m+t)^-(n+k+1/2) dt = m^-(n+k-1/2) / (n+k-1/2).
        let nf = n as f64;
        let mut c = 1.0;
        let mut ek = 1.0;
        let mut sum = 0.0;
        for k in 0..200 {
            let kf = k as f64;
            let term = c * ek / (nf + kf - 0.5);
            sum += term;
            if term.abs() < 1e-18 * sum.abs() {
                break;
            }
            c *= -(kf + 0.5) / (kf + 1.0);
            ek *= e;
        }
        sum * m.powf(0.5 - nf)
    } else {
        let mut j = 2.0 * rf(x, m, m);
        for k in 1..n {
            let kf = k as f64;
            j = (x.sqrt() / m.powi(k as i32) - (kf - 0.5) * j) / (kf * (x - m));
        }
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Adaptive Gauss-Kronrod (7, 15) on [0, 1) after t = u / (1 - u): a reference
    /// independent of Carlson's algorithms.
    fn quad(f: &dyn Fn(f64) -> f64) -> f64 {
        const XK: [f64; 8] = [
            0.991_455_371_120_812_6,
            0.949_107_912_342_758_5,
            0.864_864_423_359_769_1,
            0.741_531_185_599_394_4,
            0.586_087_235_467_691_1,
            0.405_845_151_377_397_2,
            0.207_784_955_007_898_5,
            0.0,
        ];
        const WK: [f64; 8] = [
            0.022_935_322_010_529_22,
            0.063_092_092_629_978_55,
            0.104_790_010_322_250_2,
            0.140_653_259_715_525_9,
            0.169_004_726_639_267_9,
            0.190_350_578_064_785_4,
            0.204_432_940_075_298_9,
            0.209_482_141_084_727_8,
        ];
        const WG: [f64; 4] = [
            0.129_484_966_168_869_7,
            0.279_705_391_489_276_7,
            0.381_830_050_505_118_9,
            0.417_959_183_673_469_4,
        ];
        let g = |u: f64| {
            let t = u / (1.0 - u);
            f(t) / ((1.0 - u) * (1.0 - u))
        };
        fn rec(
            g: &dyn Fn(f64) -> f64,
            a: f64,
            b: f64,
            depth: u32,
            wk: &[f64; 8],
            wg: &[f64; 4],
            xk: &[f64; 8],
        ) -> f64 {
            let c = 0.5 * (a + b);
            let h = 0.5 * (b - a);
            let (mut k, mut gs) = (wk[7] * g(c), wg[3] * g(c));
            for i in 0..7 {
                let pair = g(c - h * xk[i]) + g(c + h * xk[i]);
                k += wk[i] * pair;
                if i % 2 == 1 {
                    gs += wg[i / 2] * pair;
                }
            }
            let (k, gs) = (k * h, gs * h);
            if depth == 0 || (k - gs).abs() < 1e-14 * k.abs().max(1e-300) {
                k
            } else {
                rec(g, a, c, depth - 1, wk, wg, xk) + rec(g, c, b, depth - 1, wk, wg, xk)
            }
        }
        rec(&g, 0.0, 1.0, 30, &WK, &WG, &XK)
    }

    fn by_quadrature(e: &Ellipsoid) -> EllipsoidIntegrals {
        let x = e.alpha().map(|a| a * a);
        let delta = |t: f64| ((x[0] + t) * (x[1] + t) * (x[2] + t)).sqrt();
        let mut out = EllipsoidIntegrals {
            g: [0.0; 3],
            gp: [0.0; 3],
            gpp: [0.0; 3],
        };
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            out.g[i] = quad(&|t| 1.0 / ((x[i] + t) * delta(t)));
            out.gp[i] = quad(&|t| 1.0 / ((x[j] + t) * (x[k] + t) * delta(t)));
            out.gpp[i] = quad(&|t| t / ((x[j] + t) * (x[k] + t) * delta(t)));
        }
        out
    }

    fn shapes() -> Vec<(f64, f64)> {
        vec![
            (0.5, 1.0),         // docs/references.md's oblate case
            (10.0 / 11.0, 1.0), // the seed's capsule
            (0.3, 1.0),
            (0.3, 0.6), // general triaxial
            (0.9, 0.45),
            (1.0, 1.0),        // sphere
            (1.0, 1.0 + 1e-5), // near-sphere
            (1.0 - 2e-4, 1.0), // near-sphere, oblate
            (0.7, 0.7),        // prolate: a2 = a3
            (0.7, 0.7 + 1e-6), // near-prolate
            (0.1, 1.0),        // thin disc
            (2.0, 0.2),
        ]
    }

    #[test]
    fn carlson_matches_quadrature() {
        for (r2, r3) in shapes() {
            let e = Ellipsoid::equal_volume(r2, r3);
            let c = e.integrals();
            let q = by_quadrature(&e);
            for i in 0..3 {
                for (a, b, what) in [
                    (c.g[i], q.g[i], "g"),
                    (c.gp[i], q.gp[i], "g'"),
                    (c.gpp[i], q.gpp[i], "g''"),
                ] {
                    assert!(
                        (a - b).abs() <= 1e-10 * b.abs(),
                        "{what}_{} for ({r2}, {r3}): {a} vs {b}",
                        i + 1
                    );
                }
            }
        }
    }

    #[test]
    fn identities_and_reference_values() {
        for (r2, r3) in shapes() {
            let c = Ellipsoid::equal_volume(r2, r3).integrals();
            assert!((c.g.iter().sum::<f64>() - 2.0).abs() < 1e-13);
        }
        let s = Ellipsoid::equal_volume(1.0, 1.0).integrals();
        for i in 0..3 {
            assert!((s.g[i] - 2.0 / 3.0).abs() < 1e-14);
            assert!((s.gp[i] - 0.4).abs() < 1e-14);
            assert!((s.gpp[i] - 4.0 / 15.0).abs() < 1e-14);
        }
        // docs/references.md section 2, (a1, a2, a3) = (1, 0.5, 1), five digits.
        let c = Ellipsoid { a: [1.0, 0.5, 1.0] }.integrals();
        let want_g = [0.47280, 1.05440, 0.47280];
        let want_gp = [0.48851, 0.19285, 0.48851];
        for i in 0..3 {
            assert!((c.g[i] - want_g[i]).abs() < 6e-6, "g{}: {}", i + 1, c.g[i]);
            assert!(
                (c.gp[i] - want_gp[i]).abs() < 6e-6,
                "g'{}: {}",
                i + 1,
                c.gp[i]
            );
        }
    }

    #[test]
    fn surface_area_closed_forms() {
        // Sphere, oblate and prolate spheroids (textbook closed forms).
        assert!((Ellipsoid { a: [2.0; 3] }.surface_area() - 16.0 * PI).abs() < 1e-12);
        let (a, c) = (1.0_f64, 0.4_f64); // oblate: a = b > c
        let e = (1.0 - c * c / (a * a)).sqrt();
        let s = 2.0 * PI * a * a * (1.0 + (1.0 - e * e) / e * e.atanh());
        assert!((Ellipsoid { a: [a, c, a] }.surface_area() - s).abs() < 1e-12 * s);
        let (a, c) = (1.0_f64, 3.0_f64); // prolate: a = b < c
        let e = (1.0 - a * a / (c * c)).sqrt();
        let s = 2.0 * PI * a * a * (1.0 + c / (a * e) * e.asin());
        assert!((Ellipsoid { a: [a, c, a] }.surface_area() - s).abs() < 1e-12 * s);
        assert!(Ellipsoid::equal_volume(1.0, 1.0).excess_area() < 1e-13);
    }
}
