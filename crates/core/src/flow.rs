//! Imposed flows: the undisturbed velocity field u^0 of the seed's Eq. (1)-(3).

use crate::CoreError;
use glam::{DMat3, DVec3};

/// What a spec needs from the run to build its compute object.
///
/// All quantities are in the units of the run that builds the plugin: lattice units
/// for a lattice Boltzmann run, the seed's time unit 1/(2s) for the reduced-order
/// model (where `strain_rate = 0.5`, so that 2 s = 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildContext {
    /// The strain rate s = sqrt(tr(e^2)/2) of the imposed flow (seed, after Eq. 1).
    pub strain_rate: f64,
    /// The membrane modulus E of Eq. (7) (force per length), used by membrane laws.
    pub modulus: f64,
}

impl Default for BuildContext {
    /// The reduced-order model's units: time 1/(2s), lengths R0, stresses mu s.
    fn default() -> Self {
        Self {
            strain_rate: 0.5,
            modulus: 1.0,
        }
    }
}

/// The strain rate and vorticity of a planar linear flow in the seed's convention.
///
/// The seed writes the velocity gradient as d_i u_j = s_ij - eps_ijk w_k (Eq. 1) and the
/// flow as u1 = (s + w) x2, u2 = (s - w) x1 (Eq. 3). So `w` is *minus half* the usual
/// curl: a positive `w` turns fluid clockwise in the (x1, x2) plane, and
/// Xi = w / s (Eq. 2) is 1 for simple shear u1 = 2 s x2 and 0 for planar extension.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarRates {
    /// Strain rate s (1/time), s >= 0.
    pub s: f64,
    /// Vorticity w of Eq. (1) (1/time), positive for clockwise rotation.
    pub w: f64,
}

impl PlanarRates {
    /// Xi = w / s (Eq. 2).
    pub fn xi(&self) -> f64 {
        self.w / self.s
    }

    /// Recover (s, w) from a velocity gradient `g` with `g.col(j)[i] = d u_i / d x_j`.
    ///
    /// The reduced-order model of the seed (Eq. 4, 11) assumes that the flow lies in the
    /// (x1, x2) plane and that its extensional axis is at 45 degrees to x1, as in
    /// Eq. (3). Any other gradient is refused with a reason.
    pub fn from_gradient(g: DMat3) -> Result<Self, CoreError> {
        let at = |i: usize, j: usize| g.col(j)[i];
        let scale = (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| at(i, j).abs())
            .fold(0.0_f64, f64::max)
            .max(f64::MIN_POSITIVE);
        let tol = 1e-12 * scale;
        let off_plane = [at(0, 2), at(1, 2), at(2, 0), at(2, 1), at(2, 2)];
        if off_plane.iter().any(|v| v.abs() > tol) {
            return Err(CoreError::Unsupported(
                "the flow is not planar in (x1, x2): the reduced-order model needs u3 = 0 and no x3 dependence".into(),
            ));
        }
        if at(0, 0).abs() > tol || at(1, 1).abs() > tol {
            return Err(CoreError::Unsupported(
                "the flow's extensional axis is not at 45 degrees (d u1/d x1 != 0): write it in the frame of Eq. (3)".into(),
            ));
        }
        let s = 0.5 * (at(0, 1) + at(1, 0));
        let w = 0.5 * (at(0, 1) - at(1, 0));
        if s <= 0.0 {
            return Err(CoreError::Unsupported(
                "the flow has no strain (s <= 0): the seed's time unit 1/(2s) is undefined".into(),
            ));
        }
        Ok(Self { s, w })
    }
}

/// Scenario-side description of an imposed flow (deserialised by tag).
///
/// Implementors pin their tag with `#[typetag::serde(name = "...")]` and register a
/// [`crate::PluginDescriptor`] of family [`crate::Family::Flow`].
#[typetag::serde(tag = "type")]
pub trait FlowSpec: std::fmt::Debug + Send + Sync {
    /// Build the compute object in the run's units (`ctx.strain_rate` sets s).
    fn build(&self, ctx: &BuildContext) -> Result<Box<dyn FlowField>, CoreError>;
}

/// An imposed (undisturbed) velocity field u^0(x, t).
///
/// Units: lengths and velocities in the run's (the fluid's lattice units of the
/// coupling grid: lengths in its spacings, velocities per step; `BuildContext::
/// strain_rate` is s per step); **time in the scenario's unit**, the seed's T = 2 s t
/// (the `T` of timeseries.csv and of `run.t_end`), whatever solver asks: a solver that
/// counts its own steps converts them with [`InSteps`], so that an unsteady flow's
/// period in T does not depend on the lattice, the Reynolds number or tau. A fluid
/// block of another spacing sees the field through a wrapper that rescales lengths and
/// velocities.
///
/// Contract, checked for every registered flow by the conformance tests:
/// the field is divergence free, [`FlowField::gradient`] is the derivative of
/// [`FlowField::velocity`], a flow that says it is steady does not change in time, and
/// one that says it is planar has the gradient of Eq. (3) at the origin. Boundary
/// conditions of fluid solvers and the initial state of a run are taken from this
/// field; the reduced-order model takes (s, w) from [`FlowField::planar_rates`], and
/// only from a flow that is steady and planar (an unsteady or non-planar flow is
/// refused by `capflow theory` with one line).
pub trait FlowField: std::fmt::Debug + Send + Sync {
    /// Velocity at position `x` and time `t` (the scenario's T).
    fn velocity(&self, x: DVec3, t: f64) -> DVec3;

    /// Velocity gradient at `x` and time `t` (the scenario's T), with
    /// `col(j)[i] = d u_i / d x_j`.
    fn gradient(&self, x: DVec3, t: f64) -> DMat3;

    /// Whether the field is the same at every time. Required (no default), so that an
    /// unsteady flow cannot pass for a steady one by omission.
    fn steady(&self) -> bool;

    /// Whether the field is a planar linear flow in the (x1, x2) plane of the form of
    /// Eq. (3) at every time (the reduced-order model's assumption). Required.
    fn planar(&self) -> bool;

    /// Strain rate and vorticity at the origin at time `t` (the scenario's T; Eq. 1-2).
    fn planar_rates(&self, t: f64) -> Result<PlanarRates, CoreError> {
        PlanarRates::from_gradient(self.gradient(DVec3::ZERO, t))
    }
}

/// A flow field asked at a solver's step count instead of the scenario's time: step n
/// is T = n dT with dT = 2 s (s the strain rate per step of the run's
/// [`BuildContext`]). Grid solvers wrap the imposed flow in it once, at build, and keep
/// counting steps.
#[derive(Debug)]
pub struct InSteps {
    flow: Box<dyn FlowField>,
    t_per_step: f64,
}

impl InSteps {
    /// `flow` seen at step counts of a run with `ctx`.
    pub fn new(flow: Box<dyn FlowField>, ctx: &BuildContext) -> Self {
        Self {
            flow,
            t_per_step: 2.0 * ctx.strain_rate,
        }
    }
}

impl FlowField for InSteps {
    fn velocity(&self, x: DVec3, steps: f64) -> DVec3 {
        self.flow.velocity(x, steps * self.t_per_step)
    }
    fn gradient(&self, x: DVec3, steps: f64) -> DMat3 {
        self.flow.gradient(x, steps * self.t_per_step)
    }
    fn steady(&self) -> bool {
        self.flow.steady()
    }
    fn planar(&self) -> bool {
        self.flow.planar()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flow whose velocity is its time, to see which time it is asked at.
    #[derive(Debug)]
    struct Clock;

    impl FlowField for Clock {
        fn velocity(&self, _: DVec3, t: f64) -> DVec3 {
            DVec3::new(t, 0.0, 0.0)
        }
        fn gradient(&self, _: DVec3, _: f64) -> DMat3 {
            DMat3::ZERO
        }
        fn steady(&self) -> bool {
            false
        }
        fn planar(&self) -> bool {
            false
        }
    }

    /// Step n of a run with strain rate s per step is the scenario's T = 2 s n (the
    /// seed's unit 1/(2s)); steadiness and planarity pass through.
    #[test]
    fn in_steps_asks_the_flow_at_the_scenarios_time() {
        let ctx = BuildContext {
            strain_rate: 1.25e-3,
            modulus: 1.0,
        };
        let f = InSteps::new(Box::new(Clock), &ctx);
        assert_eq!(f.velocity(DVec3::ZERO, 400.0).x, 1.0);
        assert_eq!(f.velocity(DVec3::ZERO, 0.0).x, 0.0);
        assert!(!f.steady() && !f.planar());
    }
}
