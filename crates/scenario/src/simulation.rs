//! `[simulation]`: the numerical knobs of a full capsule simulation (the table's schema,
//! its defaults and checks of each field alone); what follows from them for one case is
//! `crate::lattice`'s [`crate::SimulationCase`].

use crate::ScenarioError;
use capflow_core::{Advection, FluidSpec, KernelSpec};
use serde::Deserialize;
use std::path::Path;

/// Highest corner Mach number accepted (checked by [`crate::SimulationCase::new`]).
pub const MACH_LIMIT: f64 = 0.1;
/// The capsule must fit stretched to this factor times its largest semi-axis.
pub const ROOM_FACTOR: f64 = 1.5;
/// Accepted range of tau.
pub const TAU_RANGE: (f64, f64) = (0.5, 3.0);

/// `[simulation]`: the numerics of `capflow run`. Every field has a default.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// R0 (the radius of the sphere of equal volume) in lattice spacings. Default 8,
    /// >= 3 (the kernel's support is 2 to 4 spacings).
    pub r0_cells: f64,
    /// Side of the cubic box in units of R0. Default 10 (the seed's).
    #[serde(rename = "box")]
    pub box_r0: f64,
    /// Reynolds number Re = 2 s R0^2 / nu (rho = 1). Default 0.01 (the seed's); > 0.
    /// With tau it fixes the strain rate per step, hence the number of steps.
    pub reynolds: f64,
    /// Relaxation time tau, in (0.5, 3]. Default 1.
    pub tau: f64,
    /// Fluid solver, any registered fluid plugin. Default `{ type = "lbm_uniform" }`
    /// (TRT 3/16, f64, Zou-He faces carrying Eq. 3).
    pub fluid: Option<Box<dyn FluidSpec>>,
    /// Delta kernel, any registered kernel plugin. Default `{ type = "cosine" }` (Eq. 24).
    pub kernel: Option<Box<dyn KernelSpec>>,
    /// The membrane mesh.
    pub mesh: MeshSpec,
    /// How the membrane nodes move through the fluid's velocity: `"heun"` (default,
    /// second order, volume kept in rotating flows) or `"euler"` (the seed's Eq. 21,
    /// first order: its volume leak grows as dt (Xi^2 - 1) per unit time;
    /// [`capflow_core::advection`]).
    pub advection: Advection,
    /// Bounds on the run's drift (what a run reports and where it stops).
    pub guard: GuardSpec,
    /// Output intervals.
    pub output: OutputSpec,
    /// The accuracy a question needs: the largest relative error of the steady D_xy
    /// against its converged estimate, e.g. 0.05. Where given, `capflow check` and
    /// `capflow run` choose the numerical set-up the file leaves out (R0, lattice,
    /// precision, Re, tau, box, kernel) as the cheapest one an error model fitted to
    /// committed studies predicts to meet it (capflow-driver's `target` module). In
    /// (0, 1); default none.
    pub target_error: Option<f64>,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            r0_cells: 8.0,
            box_r0: 10.0,
            reynolds: 0.01,
            tau: 1.0,
            fluid: None,
            kernel: None,
            mesh: MeshSpec::default(),
            advection: Advection::default(),
            guard: GuardSpec::default(),
            output: OutputSpec::default(),
            target_error: None,
        }
    }
}

/// `[simulation.guard]`: when a run's volume drift |V/V0 - 1| is reported and when it
/// ends the run.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GuardSpec {
    /// Above this drift the run warns (progress line, stderr, `warnings` in
    /// summary.json) and goes on. Default 0.01, > 0.
    pub volume_warn: f64,
    /// Above this drift the run stops with exit code 1 and one line, keeping its rows,
    /// summary and a checkpoint of the last sampled state. Default 0.05, at least
    /// `volume_warn`.
    pub volume_stop: f64,
    /// A runaway fluid: past this largest Mach number of the lattice (sampled with the
    /// rows) the run stops with exit code 1 and one line, keeping its rows and summary
    /// and the last periodic checkpoint (the state past it is not saved). Default 0.3
    /// (three times the set-up's corner limit; the lattice Boltzmann method is no
    /// longer an incompressible fluid there), > 0.
    pub mach_stop: f64,
    /// A collapsing membrane: when an element's area falls below this fraction of its
    /// reference area the run stops as for `mach_stop`, naming the element. Default
    /// 0.05, in (0, 1).
    pub min_area_ratio: f64,
    /// The largest element area over its reference area before the run stops as for
    /// `mach_stop`. Default 20, > 1.
    pub max_area_ratio: f64,
    /// A degraded mesh: when the smallest element angle (the `min_angle` column,
    /// degrees) falls below this, the run warns as for `volume_warn` and goes on.
    /// Default 10 (the seed's icosahedral mesh starts near 31); 0 turns it off; below 60.
    pub min_angle_warn: f64,
}

impl Default for GuardSpec {
    fn default() -> Self {
        Self {
            volume_warn: 0.01,
            volume_stop: 0.05,
            mach_stop: 0.3,
            min_area_ratio: 0.05,
            max_area_ratio: 20.0,
            min_angle_warn: 10.0,
        }
    }
}

/// Which sphere triangulation the capsule mesh starts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshKind {
    /// The seed's: a regular octahedron, 8 * 4^n elements.
    Octahedron,
    /// An icosahedron, 20 * 4^n elements (more uniform elements).
    Icosahedron,
}

/// `[simulation.mesh]`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshSpec {
    /// `"octahedron"` (default, the seed's) or `"icosahedron"`.
    pub kind: MeshKind,
    /// Subdivision level n, 1 to 7. Default 5 (8192 elements, 4098 nodes).
    pub subdivision: u32,
}

impl Default for MeshSpec {
    fn default() -> Self {
        Self {
            kind: MeshKind::Octahedron,
            subdivision: 5,
        }
    }
}

/// `[simulation.output]`. Times in the seed's unit 1/(2s).
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Interval of the rows of timeseries.csv. Default 0.05, > 0.
    pub timeseries_dt: f64,
    /// Interval of the membrane VTK files; 0 writes none. Default 1.
    pub vtk_dt: f64,
    /// Also write the fluid's mid-plane (x3 = 0) velocity as VTK image data at
    /// `vtk_dt`. Default false.
    pub fluid_slices: bool,
    /// Wall-clock seconds between checkpoints (one is also written at the end).
    /// Default 300, > 0.
    pub checkpoint_wall_s: f64,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            timeseries_dt: 0.05,
            vtk_dt: 1.0,
            fluid_slices: false,
            checkpoint_wall_s: 300.0,
        }
    }
}

impl SimulationSpec {
    /// Range checks of the fields themselves (the derived checks are in
    /// [`SimulationCase::new`]).
    pub(crate) fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        let err = |k: &str, r: String| Err(ScenarioError::at(file, k, r));
        if !(self.r0_cells.is_finite() && self.r0_cells >= 3.0) {
            return err(
                "simulation.r0_cells",
                format!("must be >= 3 lattice spacings (got {})", self.r0_cells),
            );
        }
        if !(self.box_r0.is_finite() && self.box_r0 > 0.0) {
            return err(
                "simulation.box",
                format!("must be > 0 (got {})", self.box_r0),
            );
        }
        if !(self.reynolds.is_finite() && self.reynolds > 0.0) {
            return err(
                "simulation.reynolds",
                format!("must be > 0 (got {})", self.reynolds),
            );
        }
        let (lo, hi) = TAU_RANGE;
        if !(self.tau > lo && self.tau <= hi) {
            return err(
                "simulation.tau",
                format!("must be in ({lo}, {hi}] (got {}); see `capflow check`'s documentation of the limits", self.tau),
            );
        }
        if let Some(t) = self.target_error {
            if !(t > 0.0 && t < 1.0) {
                return err(
                    "simulation.target_error",
                    format!("must be a relative error in (0, 1), e.g. 0.05 (got {t})"),
                );
            }
        }
        if !(1..=7).contains(&self.mesh.subdivision) {
            return err(
                "simulation.mesh.subdivision",
                format!("must be 1 to 7 (got {})", self.mesh.subdivision),
            );
        }
        let g = &self.guard;
        if !(g.volume_warn.is_finite() && g.volume_warn > 0.0) {
            return err(
                "simulation.guard.volume_warn",
                format!("must be > 0 (got {})", g.volume_warn),
            );
        }
        if !(g.volume_stop.is_finite() && g.volume_stop >= g.volume_warn) {
            return err(
                "simulation.guard.volume_stop",
                format!(
                    "must be finite and at least volume_warn = {} (got {})",
                    g.volume_warn, g.volume_stop
                ),
            );
        }
        if !(g.mach_stop.is_finite() && g.mach_stop > 0.0) {
            return err(
                "simulation.guard.mach_stop",
                format!("must be > 0 (got {})", g.mach_stop),
            );
        }
        if !(g.min_angle_warn >= 0.0 && g.min_angle_warn < 60.0) {
            return err(
                "simulation.guard.min_angle_warn",
                format!("must be in [0, 60) degrees (got {})", g.min_angle_warn),
            );
        }
        if !(g.min_area_ratio > 0.0 && g.min_area_ratio < 1.0) {
            return err(
                "simulation.guard.min_area_ratio",
                format!("must be in (0, 1) (got {})", g.min_area_ratio),
            );
        }
        if !(g.max_area_ratio.is_finite() && g.max_area_ratio > 1.0) {
            return err(
                "simulation.guard.max_area_ratio",
                format!("must be finite and > 1 (got {})", g.max_area_ratio),
            );
        }
        let o = &self.output;
        if !(o.timeseries_dt.is_finite() && o.timeseries_dt > 0.0) {
            return err(
                "simulation.output.timeseries_dt",
                format!("must be > 0 (got {})", o.timeseries_dt),
            );
        }
        if !(o.vtk_dt.is_finite() && o.vtk_dt >= 0.0) {
            return err(
                "simulation.output.vtk_dt",
                format!("must be >= 0 (got {})", o.vtk_dt),
            );
        }
        if !(o.checkpoint_wall_s.is_finite() && o.checkpoint_wall_s > 0.0) {
            return err(
                "simulation.output.checkpoint_wall_s",
                format!("must be > 0 (got {})", o.checkpoint_wall_s),
            );
        }
        Ok(())
    }
}
