//! The reduced-order model against limits and published models.

use capflow::theory::ode::{integrate, Integrator};
use capflow::theory::{solve, Coefficients, Model, Regime, SolveOptions};
use std::f64::consts::{FRAC_PI_4, PI};

fn opts(t_end: f64, t_transient: f64, t_average: f64) -> SolveOptions {
    SolveOptions {
        theta0: FRAC_PI_4,
        phi0: 0.0,
        t_end,
        t_transient,
        t_average,
        sample_dt: 0.01,
        integrator: Integrator::Dopri5 {
            tol: 1e-10,
            h_max: 0.05,
        },
    }
}

/// Keller-Skalak's shear-flow equations with Skotheim-Secomb's elastic energy
/// E0 sin^2 phi, in dimensional form: shear rate gdot, viscosity mu, volume V:
///   (f2 - lambda f1) phi' = -gdot f3 cos 2theta + E0 sin 2phi / (V mu)
///   theta' = -gdot/2 + (gdot/2) (a1^2 - a2^2)/(a1^2 + a2^2) cos 2theta - 2 a1 a2/(a1^2 + a2^2) phi'
/// with E0 = (2/3) E S_c z1^2 for the neo-Hookean membrane (seed Appendix B). capflow's
/// Eq. (11) with Xi = 1 must reproduce it after t = T / gdot and Lambda of Eq. (12).
#[test]
fn simple_shear_reproduces_skotheim_secomb() {
    let (r2, r3, visc) = (0.6, 1.0, 1.0);
    let c = Coefficients::new(r2, r3, visc).unwrap();
    // Dimensional parameters, all different from one.
    let (mu, r0, gdot) = (1.7, 0.8, 0.6);
    let s = gdot / 2.0;
    let (a1, a2) = (1.0, r2);
    let s_c = (4.0 * PI + c.delta) * r0 * r0;
    let vol = 4.0 / 3.0 * PI * r0.powi(3);
    for e_mod in [0.05, 0.4, 2.0] {
        // Eq. (12) as printed.
        let lambda = -(4.0 * PI + c.delta) * e_mod * c.z1 * c.z1 / (4.0 * PI * r0 * mu * c.f3 * s);
        let e0 = 2.0 / 3.0 * e_mod * s_c * c.z1 * c.z1;
        struct Ss {
            gdot: f64,
            f: (f64, f64, f64),
            lam: f64,
            e0_vmu: f64,
            a: (f64, f64),
        }
        impl capflow::theory::ode::System<2> for Ss {
            fn rhs(&self, _t: f64, y: &[f64; 2]) -> [f64; 2] {
                let (f1, f2, f3) = self.f;
                let (a1, a2) = self.a;
                let dphi = (-self.gdot * f3 * (2.0 * y[1]).cos()
                    + self.e0_vmu * (2.0 * y[0]).sin())
                    / (f2 - self.lam * f1);
                let dtheta = -self.gdot / 2.0
                    + self.gdot / 2.0 * (a1 * a1 - a2 * a2) / (a1 * a1 + a2 * a2)
                        * (2.0 * y[1]).cos()
                    - 2.0 * a1 * a2 / (a1 * a1 + a2 * a2) * dphi;
                [dphi, dtheta]
            }
        }
        let ss = Ss {
            gdot,
            f: (c.f1, c.f2, c.f3),
            lam: visc,
            e0_vmu: e0 / (vol * mu),
            a: (a1, a2),
        };
        let t_end_dim = 30.0 / gdot;
        let mut reference = Vec::new();
        integrate(
            &ss,
            [0.0, FRAC_PI_4],
            0.0,
            t_end_dim,
            Integrator::Rk4 { dt: 1e-4 },
            1.0 / gdot,
            |t, y| reference.push((t * gdot, *y)),
        )
        .unwrap();
        let model = Model::new(c, 1.0, lambda);
        let (traj, _) = solve(
            &model,
            &SolveOptions {
                sample_dt: 1.0,
                ..opts(30.0, 0.0, 30.0)
            },
            true,
        )
        .unwrap();
        assert_eq!(traj.t.len(), reference.len());
        for (i, (t, y)) in reference.iter().enumerate() {
            assert!((traj.t[i] - t).abs() < 1e-9);
            // Both integrations are accurate to ~1e-9; 1e-7 leaves room for round-off
            // growth over 30 time units.
            assert!(
                (traj.phi[i] - y[0]).abs() < 1e-7,
                "E = {e_mod}, T = {t}: phi {} vs {}",
                traj.phi[i],
                y[0]
            );
            assert!(
                (traj.theta[i] - y[1]).abs() < 1e-7,
                "E = {e_mod}, T = {t}: theta {} vs {}",
                traj.theta[i],
                y[1]
            );
        }
    }
}

/// A very stiff membrane locks phi, and theta follows Jeffery: in simple shear
/// tan theta = -(1/r) tan(T / (r + 1/r)) (docs/references.md section 2, T = gdot t), with
/// period 2 pi (r + 1/r) for a full turn; in general flow the half-turn takes
/// pi / sqrt(Xi^2/4 - h3^2). Lambda = 2000: the locked phase deviates by O(1/Lambda),
/// so the tolerances are 2e-3 relative.
#[test]
fn stiff_membrane_follows_jeffery() {
    let r2 = 0.5;
    let r = 1.0 / r2;
    let c = Coefficients::new(r2, 1.0, 1.0).unwrap();
    let lambda = 2000.0;
    let period = 2.0 * PI * (r + 1.0 / r);
    let o = SolveOptions {
        theta0: 0.0,
        sample_dt: 0.001,
        ..opts(period * 1.2, 0.0, period * 1.2)
    };
    let (traj, _) = solve(&Model::new(c, 1.0, lambda), &o, true).unwrap();
    for (i, &t) in traj.t.iter().enumerate() {
        let u = t / (r + 1.0 / r);
        if u.cos() > 0.2 {
            // within one branch of tan: theta = -atan(tan(u)/r) (+ k pi)
            let k = ((u + PI / 2.0) / PI).floor();
            let want = -(u.tan() / r).atan() - k * PI;
            assert!(
                (traj.theta[i] - want).abs() < 2e-3,
                "T = {t}: theta {} vs Jeffery {want}",
                traj.theta[i]
            );
        }
    }
    // the time theta needs to turn by 2 pi
    let i = traj.theta.iter().position(|&th| th <= -2.0 * PI).unwrap();
    let t_turn = traj.t[i];
    assert!(
        (t_turn - period).abs() < 2e-3 * period,
        "period {t_turn} vs {period}"
    );

    for xi in [2.0, 3.0] {
        let half = PI / (xi * xi / 4.0 - c.h3 * c.h3).sqrt();
        let o = SolveOptions {
            theta0: 0.0,
            sample_dt: 0.001,
            ..opts(half * 2.2, 0.0, half * 2.2)
        };
        let (traj, _) = solve(&Model::new(c, xi, lambda), &o, true).unwrap();
        let i = traj.theta.iter().position(|&th| th <= -2.0 * PI).unwrap();
        assert!(
            (traj.t[i] - 2.0 * half).abs() < 2e-3 * half,
            "Xi = {xi}: full turn {} vs {}",
            traj.t[i],
            2.0 * half
        );
    }
}

/// The deformation period: T_D Xi is close to 2 pi (the seed's Eq. 29 reports 1/C0 = 6.4,
/// 1.9 % above 2 pi), across Xi and Lambda, in swinging and tumbling. The tolerance, 3 %
/// of 2 pi, covers the seed's own value.
#[test]
fn deformation_period_times_xi_is_two_pi() {
    let c = Coefficients::new(10.0 / 11.0, 1.0, 1.0).unwrap();
    for (xi, lambda) in [
        (2.0, 0.2),
        (4.0, 0.2),
        (6.0, 0.2),
        (8.0, 0.2),
        (4.0, 1.0),
        (8.0, 0.8),
    ] {
        let (_, s) = solve(&Model::new(c, xi, lambda), &opts(0.0, 50.0, 100.0), false).unwrap();
        let td = s.deformation_period.expect("R oscillates");
        let rel = (td * xi - 2.0 * PI).abs() / (2.0 * PI);
        assert!(
            rel < 0.03,
            "Xi = {xi}, Lambda = {lambda}: T_D Xi = {} ({} regime)",
            td * xi,
            s.regime
        );
    }
}

/// Einstein's 5/2 in the sphere limit: a near-sphere whose stiff membrane is locked
/// (Lambda > 1, so the phase has a fixed point) adds 5/2 (1 + O(1 - r2)) to the
/// viscosity at every orientation, and so on average.
#[test]
fn sphere_limit_of_intrinsic_viscosity_is_einstein() {
    for r2 in [0.999, 0.99] {
        let c = Coefficients::new(r2, 1.0, 1.0).unwrap();
        let lambda = 5.0;
        let model = Model::new(c, 1.0, lambda);
        for theta in [0.0, 0.4, FRAC_PI_4, 1.1, 2.0] {
            // the fixed point of Eq. (11): Lambda sin 2phi = -cos 2theta
            let phi = 0.5 * (-(2.0 * theta).cos() / lambda).asin();
            let eta = model.intrinsic_viscosity(phi, theta);
            assert!(
                (eta - 2.5).abs() < 5.0 * (1.0 - r2),
                "r2 = {r2}, theta = {theta}: [eta] = {eta}"
            );
        }
        let o = SolveOptions {
            integrator: Integrator::Dopri5 {
                tol: 1e-9,
                h_max: 0.01,
            },
            ..opts(0.0, 5.0, 30.0)
        };
        let (_, s) = solve(&model, &o, false).unwrap();
        assert_eq!(s.regime, Regime::TU);
        assert!(
            (s.mean_eta - 2.5).abs() < 5.0 * (1.0 - r2),
            "r2 = {r2}: mean [eta] = {}",
            s.mean_eta
        );
    }
}

/// RK4 (the seed's scheme) and Dopri5 give the same trajectory and regimes.
#[test]
fn rk4_and_dopri5_agree() {
    let c = Coefficients::new(10.0 / 11.0, 1.0, 1.0).unwrap();
    for (xi, lambda) in [(5.0, 0.1), (2.0, 1.1), (9.5, 0.45)] {
        let model = Model::new(c, xi, lambda);
        let a = solve(&model, &opts(20.0, 100.0, 400.0), true).unwrap();
        let rk = SolveOptions {
            integrator: Integrator::Rk4 { dt: 0.002 },
            ..opts(20.0, 100.0, 400.0)
        };
        let b = solve(&model, &rk, true).unwrap();
        assert_eq!(a.1.regime, b.1.regime, "Xi = {xi}, Lambda = {lambda}");
        assert!((a.1.tumbling_rate - b.1.tumbling_rate).abs() < 1e-4);
        for i in 0..a.0.t.len() {
            assert!(
                (a.0.theta[i] - b.0.theta[i]).abs() < 1e-6,
                "theta at T = {}",
                a.0.t[i]
            );
            assert!(
                (a.0.phi[i] - b.0.phi[i]).abs() < 1e-6,
                "phi at T = {}",
                a.0.t[i]
            );
        }
    }
}

/// Limits of the regimes: a soft membrane (Lambda = 0) tank-treads in shear (Keller-
/// Skalak: lambda = 1 < the critical ratio for this shape), a stiff one tumbles, and
/// strong rotation (large Xi) makes tumbling easier (the seed's Fig. 5 trend).
#[test]
fn regime_limits() {
    let c = Coefficients::new(10.0 / 11.0, 1.0, 1.0).unwrap();
    let o = opts(0.0, 100.0, 500.0);
    let regime = |xi: f64, l: f64| solve(&Model::new(c, xi, l), &o, false).unwrap().1;
    let soft = regime(1.0, 0.0);
    assert_eq!(soft.regime, Regime::SW);
    assert!(soft.tumbling_rate.abs() < 1e-2);
    let stiff = regime(1.0, 1.2);
    assert_eq!(stiff.regime, Regime::TU);
    assert!((stiff.tumbling_rate - 1.0).abs() < 1e-2);
    // Lambda = 0.7 swings at Xi = 1 and tumbles at Xi = 10.
    assert_eq!(regime(1.0, 0.7).regime, Regime::SW);
    assert_eq!(regime(10.0, 0.7).regime, Regime::TU);
    // Planar extension (Xi = 0) with a locked membrane: both angles settle (ST).
    assert_eq!(regime(0.0, 2.0).regime, Regime::ST);
}
