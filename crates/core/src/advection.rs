//! How the membrane nodes are moved by the interpolated fluid velocity (the last stage
//! of an immersed-boundary step, seed Eq. 21).
//!
//! The seed advances the nodes by explicit Euler, X <- X + dt U(X). Over one step the
//! velocity field is that of the fluid just stepped; Euler integrates the node
//! trajectories through it to first order, which in a rotating flow is not volume
//! preserving: for a linear field U = A X with trace-free planar A, one Euler step maps
//! volumes by det(I + dt A) = 1 + dt^2 (w^2 - s^2) for the seed's flow (Eq. 3), a
//! growth of dt^2 (Xi^2 - 1) s^2 per step that vanishes in simple shear and is
//! first order in dt per unit time (docs/capsule.md, "Volume conservation").
//!
//! [`Advection::Heun`] takes the same field, frozen over the step, through Heun's
//! second-order predictor-corrector: X* = X + dt U(X), X <- X + dt (U(X) + U(X*)) / 2.
//! For the linear field the map is I + dt A + dt^2 A^2 / 2, whose determinant is
//! 1 + dt^4 (w^2 - s^2)^2 / 4 (A^2 = -det(A) I for a trace-free 2 x 2 A): the leak
//! falls from second to fourth order per step. The elastic forces are still taken at
//! X once per step, so the coupling's stability (the membrane number) is Euler's.
//! It costs one more kernel-stencil evaluation and interpolation per step.

use serde::{Deserialize, Serialize};

/// The node-advection scheme of a coupled step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Advection {
    /// Explicit Euler, X <- X + dt U(X): the seed's Eq. (21).
    Euler,
    /// Heun's predictor-corrector through the step's velocity field (the default):
    /// X* = X + dt U(X), X <- X + dt (U(X) + U(X*)) / 2.
    #[default]
    Heun,
}

impl Advection {
    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Advection::Euler => "euler",
            Advection::Heun => "heun",
        }
    }
}

/// Where a solver writes the velocities of one Heun step at the coupled points `X`
/// ([`crate::FluidSolver::interpolate_heun`]); the three slices have as many entries as
/// there are points.
#[derive(Debug)]
pub struct HeunReads<'a> {
    /// U(X), as [`crate::FluidSolver::interpolate_coupled`] gives it.
    pub velocities: &'a mut [glam::DVec3],
    /// The predicted points X* = X + dt U(X).
    pub predicted: &'a mut [glam::DVec3],
    /// U(X*), as [`crate::FluidSolver::interpolate`] gives it.
    pub predicted_velocities: &'a mut [glam::DVec3],
}
