//! # capflow-theory
//!
//! The reduced-order model of the seed ("Dynamics of a nonspherical capsule in general
//! flow", section 2.1 and appendices A-B): a capsule held at a fixed ellipsoidal shape
//! with semi-axes (a1, a2, a3), a1 > a2 in the flow plane, whose membrane tank-treads
//! along the ellipsoid (Keller & Skalak 1982) and stores the neo-Hookean energy of
//! Appendix B (the energy barrier of Skotheim & Secomb 2007), in the general planar
//! flow of Eq. (3). In the time unit 1/(2s) it reads (Eq. 11)
//!
//! ```text
//! dphi/dT   = h1 (Lambda sin 2phi + cos 2theta)
//! dtheta/dT = -Xi/2 - h2 dphi/dT + h3 cos 2theta
//! ```
//!
//! with h1 = -f3/(f2 - lambda f1), h2 = 2 a1 a2/(a1^2 + a2^2), h3 = (a1^2 - a2^2)/(2(a1^2 + a2^2)),
//! the coefficients f_i, z_i of (A.10) and the ellipsoid integrals of (A.8)
//! ([`ellipsoid`], computed with Carlson's R_D, [`carlson`]).
//!
//! ## Readings of the OCR text, and why
//!
//! - **Signs and the flow.** Eq. (1)'s w is minus half the curl, so Xi > 0 turns the
//!   fluid clockwise and Xi = 1 is simple shear u1 = 2 s x2 (shear rate 2 s). theta is
//!   measured counter-clockwise from x1; it decreases while tumbling and phi decreases
//!   while tank-treading (h1 < 0). Eq. (4) follows from the torque balance A12* = A21*
//!   of (A.4) (checked symbolically below), which fixes eps_123 = +1 and the sign of
//!   zeta*.
//! - **"E s" in Eq. (8)** is E_s, the surface Young's modulus E of Eq. (7) (= 3 G_s):
//!   Appendix B, Eq. (B.8), writes the same energy as (2/3) z1^2 E sin^2 phi, and the
//!   energy balance (9)-(10) then gives Eq. (11)-(12) exactly (re-derived: dividing (10)
//!   by V mu dphi/dt, with V = 4 pi R0^3/3 and S_c = (4 pi + Delta) R0^2).
//!   Eq. (12) simplifies, with f3 = -4 z1/z2, to Lambda = (4 pi + Delta) E z1 z2 / (16 pi mu s R0).
//! - **The third semi-axis.** The seed makes its oblate capsule by scaling one
//!   coordinate of a sphere, so two axes stay equal: a3 = a1, r3 = 1, with the short
//!   axis a2 in the flow plane (the discocyte orientation of Keller-Skalak and
//!   Skotheim-Secomb). `r3` is a free parameter with default 1. The capsule has the
//!   volume of the sphere of radius R0.
//! - **Primes in (A.4).** The normal component A11* printed with g_i and
//!   g2 g3' + g3 g1' + g1 g2' gives 10/3 e11 for a sphere instead of the isotropic 5 e11;
//!   Jeffery's (1922) normal-strain solution uses the double-primed integrals, and
//!   A11* = (4/3)(2 g1'' e11* - g2'' e22* - g3'' e33*)/(g2'' g3'' + g3'' g1'' + g1'' g2'')
//!   gives 5 e11 for a sphere. That reading is used.
//! - **The shape equation (34).** Projecting Eq. (32) with f22 = R exp(-2i theta) gives
//!   dR/dT = Gamma sin 2theta - Pi R + Pi Re(g22 exp(2i theta)). As printed, the last
//!   term is (1/2) Pi sqrt(Delta) cos(2 phi - 2 theta), i.e. a stress-free shape fixed at
//!   angle phi in the lab, so that a capsule at rest with phi = 0 relaxes to a shape
//!   that depends on its orientation theta. With the stress-free shape carried by the
//!   membrane (long axis at theta + phi, KS kinematics B.1), the term is
//!   (1/2) Pi sqrt(Delta) cos 2 phi, and R = sqrt(Delta)/2 at rest. This frame-indifferent
//!   reading is the default ([`model::ShapeRelaxation::Material`]); the printed one is
//!   available as `shape_relaxation = "as_printed"`. The amplitude sqrt(Delta)/2 is kept
//!   as printed in both (it is small against Gamma, so R is set by Gamma sin 2theta - Pi R).
//!   R(0) is the value for which Eq. (35) returns the stress-free shape's D_xy,
//!   (1 - r2)/(1 + r2), so theory and simulation start from the same deformation.
//! - **Intrinsic viscosity (39)-(40).** As printed, (40) divides by the concentration
//!   Omega a second time (an intrinsic viscosity is concentration-free) and by
//!   2 s cos 2theta, the body-frame strain rate, so it is singular at theta = pi/4 and
//!   mixes frames. Re-derived: with the exterior traction of a uniform stress
//!   -p + mu(A* + 2 e^m) on the surface (Jeffery), the particle stresslet is V mu A*_sym
//!   and \[eta\] = sigma_12^particle / (2 mu s Omega) in the *lab* frame:
//!   \[eta\] = (cos 2theta A12* + (1/2) sin 2theta (A11* - A22*)) / (2s). The torque balance
//!   A12* = A21* gives A12* = 4 e12*/z2 with e12* = s cos 2theta + z1 dphi/dt (this
//!   reproduces KS's W_p of Eq. 6 exactly: a check of the reading), and the double-primed
//!   A11* gives A11* - A22* = 4 s sin 2theta (g1'' + g2'')/D''. Hence, with dphi/dT from (11),
//!   `[eta] = (2/z2) cos 2theta (cos 2theta + 2 z1 dphi/dT) + (g1''+g2'')/D'' sin^2 2theta`,
//!   D'' = g2''g3'' + g3''g1'' + g1''g2''. For a sphere with a locked membrane this is
//!   5/2 at every theta (Einstein); for lambda = 1 and a soft membrane the tank-treading
//!   part cancels the shear component, as for a drop of the suspending fluid.
//! - **Gamma and Pi** are used as printed after Eq. (32), with E/(mu s R0) from Lambda.
//!
//! ## Mean tumbling rate and regimes
//!
//! Eq. (36)-(37) are evaluated as net changes of the unwrapped angles over a window
//! after a transient; see [`analysis::Regime`] for the classification.
#![warn(missing_docs)]

pub mod analysis;
pub mod carlson;
pub mod ellipsoid;
pub mod error;
pub mod model;
pub mod ode;

pub use analysis::{solve, Regime, SolveOptions, Summary, Trajectory};
pub use ellipsoid::{Ellipsoid, EllipsoidIntegrals};
pub use error::TheoryError;
pub use model::{Coefficients, Model, ShapeRelaxation};
pub use ode::{Integrator, OdeError};
