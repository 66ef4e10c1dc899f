//! The fixed-shape model: coefficients (A.10), Eq. (11)-(12), the shape equation (34)
//! and the intrinsic viscosity (39)-(40) as re-derived in the crate docs.

use crate::ellipsoid::{Ellipsoid, EllipsoidIntegrals};
use crate::error::TheoryError;
use crate::ode::System;
use std::f64::consts::PI;

/// Every shape coefficient of the model for one capsule (r2, r3) and viscosity ratio.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coefficients {
    /// a2 / a1 (a1 the major semi-axis in the flow plane), 0 < r2 < 1.
    pub r2: f64,
    /// a3 / a1 (a3 along the vorticity).
    pub r3: f64,
    /// Viscosity ratio lambda = mu' / mu.
    pub viscosity_ratio: f64,
    /// The equal-volume ellipsoid (R0 = 1).
    pub shape: Ellipsoid,
    /// g_i, g_i', g_i'' of Eq. (A.8).
    pub integrals: EllipsoidIntegrals,
    /// Excess area Delta, S_c = (4 pi + Delta) R0^2.
    pub delta: f64,
    /// z1 = (1/r2 - r2)/2 (A.10).
    pub z1: f64,
    /// z2 = g3' (alpha1^2 + alpha2^2) (A.10).
    pub z2: f64,
    /// f1 = (r2 - 1/r2)^2 (A.10).
    pub f1: f64,
    /// f2 = 4 z1^2 (1 - 2/z2) (A.10).
    pub f2: f64,
    /// f3 = -4 z1 / z2 (A.10).
    pub f3: f64,
    /// h1 = -f3 / (f2 - lambda f1) (Eq. 11).
    pub h1: f64,
    /// h2 = 2 a1 a2 / (a1^2 + a2^2) (Eq. 11).
    pub h2: f64,
    /// h3 = (a1^2 - a2^2) / (2 (a1^2 + a2^2)) (Eq. 11).
    pub h3: f64,
}

impl Coefficients {
    /// The coefficients of a capsule with axis ratios `r2`, `r3` and viscosity ratio
    /// `viscosity_ratio`. Refuses r2 outside (0, 1) (the phase angle is undefined for
    /// a1 = a2, and a1 is the major axis by convention), r3 <= 0, and a viscosity ratio
    /// that makes f2 - lambda f1 vanish or non-positive ratios.
    pub fn new(r2: f64, r3: f64, viscosity_ratio: f64) -> Result<Self, TheoryError> {
        if !(r2 > 0.0 && r2 < 1.0) {
            return Err(TheoryError::bad(
                "capsule.r2",
                format!("the fixed-shape model needs 0 < r2 < 1 (got {r2}): a1 is the major axis in the flow plane, and a sphere has no tank-treading phase"),
            ));
        }
        if !(r3 > 0.0 && r3.is_finite()) {
            return Err(TheoryError::bad(
                "capsule.r3",
                format!("must be > 0 (got {r3})"),
            ));
        }
        if !(viscosity_ratio > 0.0 && viscosity_ratio.is_finite()) {
            return Err(TheoryError::bad(
                "capsule.viscosity_ratio",
                format!("must be > 0 (got {viscosity_ratio})"),
            ));
        }
        let shape = Ellipsoid::equal_volume(r2, r3);
        let integrals = shape.integrals();
        let alpha = shape.alpha();
        let z1 = 0.5 * (1.0 / r2 - r2);
        let z2 = integrals.gp[2] * (alpha[0] * alpha[0] + alpha[1] * alpha[1]);
        let f1 = (r2 - 1.0 / r2).powi(2);
        let f2 = 4.0 * z1 * z1 * (1.0 - 2.0 / z2);
        let f3 = -4.0 * z1 / z2;
        let denom = f2 - viscosity_ratio * f1;
        if denom.abs() < 1e-300 {
            return Err(TheoryError::bad(
                "capsule.viscosity_ratio",
                "makes f2 - lambda f1 vanish",
            ));
        }
        let h1 = -f3 / denom;
        let (a1, a2) = (1.0, r2);
        let h2 = 2.0 * a1 * a2 / (a1 * a1 + a2 * a2);
        let h3 = (a1 * a1 - a2 * a2) / (2.0 * (a1 * a1 + a2 * a2));
        Ok(Self {
            r2,
            r3,
            viscosity_ratio,
            shape,
            integrals,
            delta: shape.excess_area(),
            z1,
            z2,
            f1,
            f2,
            f3,
            h1,
            h2,
            h3,
        })
    }

    /// Lambda of Eq. (12) for the modulus group kappa = E / (mu s R0):
    /// Lambda = -(4 pi + Delta) kappa z1^2 / (4 pi f3) = (4 pi + Delta) kappa z1 z2 / (16 pi).
    pub fn lambda_from_modulus(&self, kappa: f64) -> f64 {
        (4.0 * PI + self.delta) * kappa * self.z1 * self.z2 / (16.0 * PI)
    }

    /// The modulus group kappa = E / (mu s R0) of a given Lambda (inverse of Eq. 12).
    pub fn modulus_from_lambda(&self, lambda: f64) -> f64 {
        lambda * 16.0 * PI / ((4.0 * PI + self.delta) * self.z1 * self.z2)
    }

    /// Lambda for a capillary number Ca = mu (2 s) R0 / E, i.e. kappa = 2 / Ca.
    pub fn lambda_from_capillary(&self, ca: f64) -> f64 {
        self.lambda_from_modulus(2.0 / ca)
    }

    /// (g1'' + g2'') / (g2'' g3'' + g3'' g1'' + g1'' g2''): the body-frame response to the
    /// normal-strain part, (A11* - A22*) = 4 s sin 2 theta times this (see crate docs).
    pub fn normal_stress_coefficient(&self) -> f64 {
        let g = self.integrals.gpp;
        (g[0] + g[1]) / (g[1] * g[2] + g[2] * g[0] + g[0] * g[1])
    }
}

/// How the relaxation term of the shape equation (34) orients the stress-free shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeRelaxation {
    /// The stress-free shape is carried by the membrane material: its long axis sits at
    /// theta + phi, g22 = (sqrt(Delta)/2) exp(-2i(theta + phi)), and the term reads
    /// (1/2) Pi sqrt(Delta) cos 2 phi. The rest shape then does not depend on the
    /// capsule's orientation (frame indifference). Default.
    Material,
    /// The seed's Eq. (34) as printed: (1/2) Pi sqrt(Delta) cos(2 phi - 2 theta), which
    /// relaxes a capsule at rest towards a shape that depends on theta.
    AsPrinted,
}

/// One case of the model: a capsule in a planar flow, in the seed's time unit 1/(2s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Model {
    /// Shape coefficients.
    pub c: Coefficients,
    /// Xi = w / s (Eq. 2).
    pub xi: f64,
    /// Lambda (Eq. 12).
    pub lambda: f64,
    /// Gamma = 8 sqrt(30 pi) / ((23 lambda + 32) sqrt(Delta)) (after Eq. 32).
    pub gamma: f64,
    /// Pi = 16 E / (6 (23 lambda + 32) mu s R0) (after Eq. 32), with E from Lambda.
    pub pi: f64,
    /// Orientation of the stress-free shape in Eq. (34).
    pub relaxation: ShapeRelaxation,
    /// (g1'' + g2'') / D'', cached from [`Coefficients::normal_stress_coefficient`].
    normal: f64,
    /// sqrt(Delta), cached.
    sqrt_delta: f64,
}

/// Components of the model's state vector.
pub mod state {
    /// Tank-treading phase phi.
    pub const PHI: usize = 0;
    /// Inclination theta (unwrapped).
    pub const THETA: usize = 1;
    /// Shape amplitude R of Eq. (33)-(34).
    pub const R: usize = 2;
    /// Running integral of R.
    pub const INT_R: usize = 3;
    /// Running integral of the intrinsic viscosity.
    pub const INT_ETA: usize = 4;
}

impl Model {
    /// The model for coefficients `c`, Xi and Lambda, with the default shape relaxation.
    pub fn new(c: Coefficients, xi: f64, lambda: f64) -> Self {
        let l = c.viscosity_ratio;
        let gamma = 8.0 * (30.0 * PI).sqrt() / ((23.0 * l + 32.0) * c.delta.sqrt());
        let pi = 16.0 * c.modulus_from_lambda(lambda) / (6.0 * (23.0 * l + 32.0));
        Self {
            c,
            xi,
            lambda,
            gamma,
            pi,
            relaxation: ShapeRelaxation::Material,
            normal: c.normal_stress_coefficient(),
            sqrt_delta: c.delta.sqrt(),
        }
    }

    /// The same model with another reading of Eq. (34).
    pub fn with_relaxation(mut self, relaxation: ShapeRelaxation) -> Self {
        self.relaxation = relaxation;
        self
    }

    /// dphi/dT and dtheta/dT of Eq. (11).
    #[inline]
    pub fn angular_rates(&self, phi: f64, theta: f64) -> (f64, f64) {
        let c2t = (2.0 * theta).cos();
        let dphi = self.c.h1 * (self.lambda * (2.0 * phi).sin() + c2t);
        let dtheta = -0.5 * self.xi - self.c.h2 * dphi + self.c.h3 * c2t;
        (dphi, dtheta)
    }

    /// The intrinsic viscosity \[eta\] at one instant (Eq. 39 with the stresslet projected
    /// on the lab frame; see the crate docs for the derivation):
    /// \[eta\] = (2/z2) cos 2theta (cos 2theta + 2 z1 dphi/dT) + N'' sin^2 2theta.
    #[inline]
    pub fn intrinsic_viscosity(&self, phi: f64, theta: f64) -> f64 {
        let (dphi, _) = self.angular_rates(phi, theta);
        let (s2, c2) = (2.0 * theta).sin_cos();
        self.eta(s2, c2, dphi)
    }

    #[inline]
    fn eta(&self, s2t: f64, c2t: f64, dphi: f64) -> f64 {
        2.0 / self.c.z2 * c2t * (c2t + 2.0 * self.c.z1 * dphi) + self.normal * s2t * s2t
    }

    /// R at T = 0: the value for which Eq. (35) gives the stress-free shape's Taylor
    /// deformation in the flow plane, D0 = (a1 - a2)/(a1 + a2) (Eq. 28), so that the
    /// theory starts from the same D_xy as a full simulation of the same capsule.
    pub fn initial_r(&self) -> f64 {
        let d0 = (1.0 - self.c.r2) / (1.0 + self.c.r2);
        8.0 * d0 / (15.0 * self.c.delta / PI).sqrt()
    }

    /// Taylor deformation from R, Eq. (35): D_xy = (R/8) sqrt(15 Delta / pi).
    pub fn taylor_deformation(&self, r: f64) -> f64 {
        r / 8.0 * (15.0 * self.c.delta / PI).sqrt()
    }
}

impl System<5> for Model {
    fn rhs(&self, _t: f64, y: &[f64; 5]) -> [f64; 5] {
        let (phi, theta, r) = (y[state::PHI], y[state::THETA], y[state::R]);
        let (s2t, c2t) = (2.0 * theta).sin_cos();
        let (s2p, c2p) = (2.0 * phi).sin_cos();
        let dphi = self.c.h1 * (self.lambda * s2p + c2t);
        let dtheta = -0.5 * self.xi - self.c.h2 * dphi + self.c.h3 * c2t;
        let orient = match self.relaxation {
            ShapeRelaxation::Material => c2p,
            ShapeRelaxation::AsPrinted => c2p * c2t + s2p * s2t, // cos(2 phi - 2 theta)
        };
        let dr = self.gamma * s2t - self.pi * r + 0.5 * self.pi * self.sqrt_delta * orient;
        [dphi, dtheta, dr, r, self.eta(s2t, c2t, dphi)]
    }

    fn controlled(&self) -> usize {
        3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambda_and_modulus_are_inverse() {
        let c = Coefficients::new(10.0 / 11.0, 1.0, 1.0).unwrap();
        for kappa in [0.1, 3.0, 40.0] {
            let l = c.lambda_from_modulus(kappa);
            assert!((c.modulus_from_lambda(l) - kappa).abs() < 1e-12 * kappa);
            // Eq. (12) as printed, with f3 rather than the simplified z2 form.
            let printed = -(4.0 * PI + c.delta) * kappa * c.z1 * c.z1 / (4.0 * PI * c.f3);
            assert!((l - printed).abs() < 1e-12 * l);
        }
    }

    /// For lambda = 1, h1 = -1/(2 z1) for every shape: f2 - f1 = -8 z1^2 / z2.
    #[test]
    fn unit_viscosity_ratio_h1() {
        for (r2, r3) in [(0.3, 1.0), (10.0 / 11.0, 1.0), (0.5, 0.7)] {
            let c = Coefficients::new(r2, r3, 1.0).unwrap();
            assert!((c.h1 + 0.5 / c.z1).abs() < 1e-12 * c.h1.abs());
        }
    }

    /// Einstein's 5/2: for a sphere, when the membrane does not move relative to the
    /// body (dphi/dT = 0, as for a stiff membrane at its fixed point), \[eta\] = 5/2 at
    /// every orientation; with the sphere's integrals 2/z2 = N'' = 5/2.
    #[test]
    fn sphere_intrinsic_viscosity_is_einstein() {
        let s = Ellipsoid::equal_volume(1.0, 1.0).integrals();
        let z2 = s.gp[2] * 2.0;
        let g = s.gpp;
        let n = (g[0] + g[1]) / (g[1] * g[2] + g[2] * g[0] + g[0] * g[1]);
        for theta in [0.0, 0.3, 0.785, 1.2] {
            let (s2, c2) = (2.0_f64 * theta).sin_cos();
            let eta = 2.0 / z2 * c2 * c2 + n * s2 * s2;
            assert!((eta - 2.5).abs() < 1e-13);
        }
    }
}
