//! The lattice quantities derived from a scenario (what `capflow check` prints and
//! `capflow run` uses): [`SimulationCase`], and the scenario's plugins built for it.
//!
//! ## From the dimensionless scenario to lattice units
//!
//! Lattice units: spacing dx = 1, time step dt = 1, density 1 (so mu = nu).
//!
//! | quantity | lattice value |
//! |---|---|
//! | R0 | `r0_cells` |
//! | box side (sites) | round(`box` R0) |
//! | viscosity | nu = (tau - 1/2)/3 (seed Eq. 19) |
//! | strain rate s | from Re = 2 s R0^2 / nu (the shear rate 2 s of Xi = 1, the seed's Re) |
//! | modulus E | mu 2s R0 / Ca, or from Lambda by Eq. (12) (needs r2 < 1) |
//! | steps | ceil(t_end / (2 s)): the seed's time unit is 1/(2 s) |
//!
//! ## What is refused, and why (each a one-line error naming the key)
//!
//! - `tau` outside (0.5, 3]: at or below 1/2 the viscosity is not positive; above 3 the
//!   immersed boundary's interpolation error and the Zou-He faces' error grow with
//!   (tau - 1/2)^2 (Kruger et al. 2011; the boundary deviation measured in docs/lbm.md).
//! - Mach number |u|/c_s of the imposed flow at the box corners above
//!   [`MACH_LIMIT`] = 0.1: the lattice Boltzmann compressibility error grows as Ma^2 and
//!   the flow would no longer be the incompressible Eq. (3) (1 % at 0.1).
//! - A box in which the capsule, stretched to 1.5 times its largest semi-axis, plus the
//!   kernel's support and one site of margin does not fit ([`ROOM_FACTOR`]).
//! - A membrane number E dt / (mu dx) above the kernel's
//!   [`capflow_core::KernelProperties::membrane_number_limit`]: the explicit node
//!   update (Eq. 21) then amplifies grid-scale membrane modes. E / mu is the speed at
//!   which an elastic tension relaxes against the viscosity; per time step it must stay
//!   bounded in grid spacings (measured per kernel: 20 for the cosine and Peskin
//!   kernels, 2.5 for Roma's 3-point, 0.25 for the linear one; docs/capsule.md).
//! - A viscosity ratio other than 1: the simulation, like the seed's, has the same
//!   fluid inside and outside (no indicator field).

use crate::error::core_error;
use crate::simulation::{GuardSpec, MeshSpec, OutputSpec, SimulationSpec, MACH_LIMIT, ROOM_FACTOR};
use crate::spec::Scenario;
use crate::theory_case::theory_error;
use crate::ScenarioError;
use capflow_core::{
    Advection, BuildContext, DeltaKernel, FlowField, FluidSpec, KernelSpec, LawSpec,
};
use std::path::Path;

/// The lattice quantities of one simulation case, derived and checked.
#[derive(Debug)]
pub struct SimulationCase {
    /// R0 in lattice spacings.
    pub r0: f64,
    /// Sites per axis.
    pub dims: [usize; 3],
    /// Relaxation time.
    pub tau: f64,
    /// Kinematic viscosity = dynamic viscosity (rho = 1).
    pub nu: f64,
    /// Strain rate s per step.
    pub strain_rate: f64,
    /// Modulus E (= E_s = 3 G_s) in lattice units.
    pub modulus: f64,
    /// Capillary number mu 2s R0 / E (given or derived).
    pub capillary: f64,
    /// Steps to reach `run.t_end`.
    pub steps: u64,
    /// Mach number of the imposed flow at the box corners.
    pub corner_mach: f64,
    /// E dt / (mu dx).
    pub membrane_number: f64,
    /// Largest semi-axis of the capsule, lattice units.
    pub max_semi_axis: f64,
    /// Half-width of the kernel's support.
    pub kernel_half_width: usize,
    /// The fluid solver's lattice (blocks, coupling grid, memory).
    pub layout: capflow_core::FluidLayout,
    /// The fluid plugin's tag.
    pub fluid_tag: String,
    /// The other lattice the scene could use (the uniform block for a two-level run and
    /// the default two-level lattice for a uniform one), with its tag, when it fits.
    pub alternative: Option<(String, capflow_core::FluidLayout)>,
    /// Steps between timeseries rows.
    pub timeseries_every: u64,
    /// Steps between VTK files (0: none).
    pub vtk_every: u64,
    /// Mesh kind and level.
    pub mesh: MeshSpec,
    /// Node advection scheme.
    pub advection: Advection,
    /// The relative volume change per unit T that the seed's Euler advection makes in
    /// the imposed flow alone, (det(I + dt G) - 1) / (2 s dt) with G the flow's
    /// gradient at the centre: (Xi^2 - 1) s dt / 2 for Eq. (3) ([`capflow_core::advection`]).
    pub euler_leak_per_t: f64,
    /// The kernel's largest first moment in grid spacings
    /// ([`capflow_core::first_moment_error`]; 0 for kernels with the condition).
    pub kernel_first_moment: f64,
    /// The drift bound that moment allows over the run, in units of R0: the membrane
    /// near the vorticity axis may move by up to sqrt(2) (s + |w|) m steps / R0
    /// (docs/capsule.md, "The kernel's first moment").
    pub kernel_drift: f64,
    /// Drift bounds.
    pub guard: GuardSpec,
    /// Output options.
    pub output: OutputSpec,
}

impl SimulationCase {
    /// Derive and check the simulation of scenario `sc` (read from `file`).
    pub fn new(file: &Path, sc: &Scenario) -> Result<Self, ScenarioError> {
        let default = SimulationSpec::default();
        let sim = sc.simulation.as_ref().unwrap_or(&default);
        let c = &sc.capsule;
        let err = |k: &str, r: String| Err(ScenarioError::at(file, k, r));
        if c.viscosity_ratio != 1.0 {
            return err(
                "capsule.viscosity_ratio",
                format!("the simulation has the same fluid inside and outside (viscosity ratio 1, the seed's case); got {} (the reduced-order theory takes any ratio)", c.viscosity_ratio),
            );
        }
        let r0 = sim.r0_cells;
        let n = (sim.box_r0 * r0).round() as usize;
        let nu = (sim.tau - 0.5) / 3.0;
        let two_s = sim.reynolds * nu / (r0 * r0);
        let s = 0.5 * two_s;
        let modulus = match (c.capillary, c.lambda) {
            (Some(ca), _) => nu * two_s * r0 / ca,
            (None, Some(l)) => {
                if !(c.r2 > 0.0 && c.r2 < 1.0) {
                    return err(
                        "capsule.Lambda",
                        "Lambda (Eq. 12) is defined for a nonspherical capsule (0 < r2 < 1); give `capillary` instead".into(),
                    );
                }
                let k = capflow_theory::Coefficients::new(c.r2, c.r3, c.viscosity_ratio)
                    .map_err(|e| theory_error(file, e))?;
                k.modulus_from_lambda(l) * nu * s * r0
            }
            (None, None) => unreachable!("validated: exactly one of Lambda and capillary"),
        };
        if !(modulus.is_finite() && modulus > 0.0) {
            return err(
                "capsule.Lambda",
                "the membrane needs a positive modulus (Lambda > 0)".into(),
            );
        }
        let ctx = BuildContext {
            strain_rate: s,
            modulus,
        };
        let flow = sc
            .flow
            .build(&ctx)
            .map_err(|e| core_error(file, "flow", e))?;
        let steps = (sc.run.t_end / two_s).ceil() as u64;
        let corner_mach = corner_mach(&*flow, n, steps as f64 * two_s);
        // Euler's volume factor per step for the imposed flow, det(I + dt G) (dt = 1)
        let g = flow.gradient(capflow_core::glam::DVec3::ZERO, 0.0);
        let euler_leak_per_t =
            ((capflow_core::glam::DMat3::IDENTITY + g).determinant() - 1.0) / two_s;
        if corner_mach > MACH_LIMIT {
            return err(
                "simulation.reynolds",
                format!("the imposed flow reaches Mach {corner_mach:.3} at the box corners, above the limit {MACH_LIMIT} (compressibility error ~ Ma^2); lower the Reynolds number, raise tau or shrink the box"),
            );
        }
        let kernel = build_kernel(file, sim.kernel.as_deref(), &ctx)?;
        let h = kernel.half_width();
        if !(1..=capflow_core::MAX_HALF_WIDTH).contains(&h) {
            return err(
                "simulation.kernel",
                format!(
                    "the kernel's support half-width is {h} grid spacings; the fluid solvers take 1 to {} (up to 8-point kernels)",
                    capflow_core::MAX_HALF_WIDTH
                ),
            );
        }
        // semi-axes of the equal-volume ellipsoid, Mesh::shaped
        let cr = (c.r2 * c.r3).cbrt();
        let max_semi_axis = r0 * 1f64.max(c.r2).max(c.r3) / cr;
        let grid = capflow_core::GridSetup {
            dims: [n; 3],
            tau: sim.tau,
            r0_cells: r0,
        };
        let (layout, fluid_tag) = with_fluid_spec(file, sc, |spec| {
            (spec.layout(&grid), spec.typetag_name().to_string())
        })?;
        let layout = layout.map_err(|e| core_error(file, "simulation.fluid", e))?;
        if let Some(available) = available_memory() {
            let mib = |b: f64| b / (1u64 << 20) as f64;
            if layout.bytes as f64 > available {
                return err(
                    "simulation",
                    format!(
                        "the lattice ({fluid_tag}, {:.0} M sites) needs about {:.0} MiB, more than this machine's available memory ({:.0} MiB): lower `r0_cells` or `box`{}",
                        layout.sites() as f64 * 1e-6,
                        mib(layout.bytes as f64),
                        mib(available),
                        if fluid_tag == "lbm_two_level" {
                            ", or store f32 populations (the fluid's precision = \"f32\")"
                        } else {
                            ", or use the two-level lattice (fluid = { type = \"lbm_two_level\" })"
                        }
                    ),
                );
            }
        }
        let other = if fluid_tag == "lbm_two_level" {
            "lbm_uniform"
        } else {
            "lbm_two_level"
        };
        let alternative = default_plugin::<dyn FluidSpec>(file, "simulation.fluid", other)
            .ok()
            .and_then(|s| s.layout(&grid).ok())
            .map(|l| (other.to_string(), l));
        let need = ROOM_FACTOR * max_semi_axis + h as f64 + 1.0;
        let m = layout.coupling_dims.iter().copied().min().unwrap_or(0);
        let have = (m as f64 - 1.0) / 2.0;
        if need > have {
            let (what, fix) = if layout.coupling_key == "simulation.box" {
                ("the box", "enlarge `box` (in R0)")
            } else {
                ("the fine block", "enlarge the fluid's `fine_block` (in R0)")
            };
            return err(
                layout.coupling_key,
                format!("{what} ({m} sites, half-width {have:.1}) is too small for the capsule: {ROOM_FACTOR} x its largest semi-axis ({max_semi_axis:.2}) + the kernel's support ({h}) + 1 = {need:.1} sites; {fix}"),
            );
        }
        let membrane_number = modulus / nu;
        let limit = kernel.properties().membrane_number_limit;
        if membrane_number > limit {
            return err(
                "capsule",
                format!("membrane number E dt/(mu dx) = {membrane_number:.3} exceeds {limit}, the explicit coupling's limit with this kernel: the membrane is too stiff for this time step; lower the Reynolds number (smaller steps), raise r0_cells or use a wider kernel"),
            );
        }
        let kernel_first_moment = capflow_core::first_moment_error(&*kernel);
        // the gradient's largest entry: s + |w| for the planar flow of Eq. (3)
        let g_max = g
            .to_cols_array()
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        let kernel_drift =
            std::f64::consts::SQRT_2 * g_max * kernel_first_moment * steps as f64 / r0;
        let every = |dt: f64| ((dt / two_s).round() as u64).max(1);
        Ok(Self {
            r0,
            dims: [n; 3],
            tau: sim.tau,
            nu,
            strain_rate: s,
            modulus,
            capillary: nu * two_s * r0 / modulus,
            steps,
            corner_mach,
            membrane_number,
            max_semi_axis,
            kernel_half_width: h,
            layout,
            fluid_tag,
            alternative,
            timeseries_every: every(sim.output.timeseries_dt),
            vtk_every: if sim.output.vtk_dt > 0.0 {
                every(sim.output.vtk_dt)
            } else {
                0
            },
            mesh: sim.mesh,
            advection: sim.advection,
            euler_leak_per_t,
            kernel_first_moment,
            kernel_drift,
            guard: sim.guard,
            output: sim.output,
        })
    }

    /// The build context of the plugins: strain rate and modulus in lattice units.
    pub fn context(&self) -> BuildContext {
        BuildContext {
            strain_rate: self.strain_rate,
            modulus: self.modulus,
        }
    }

    /// Warnings about the set-up itself (not errors: the run is possible but a part of
    /// its result is known to be off or at risk): the kernel's first-moment drift above
    /// [`KERNEL_DRIFT_WARN`] R0, and tau below [`TAU_WARN`].
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.tau < TAU_WARN {
            w.push(format!(
                "simulation.tau: {} is close to 1/2: the lattice viscosity is small and the membrane's forces excite waves it barely damps; a capsule run at tau = 0.51 became unstable after 8,805 steps where 0.55 and 0.6 ran stable past 10,000 (docs/hard_cases.md); tau >= {TAU_WARN} is safer",
                self.tau
            ));
        }
        if self.kernel_drift > KERNEL_DRIFT_WARN {
            w.push(format!(
                "simulation.kernel: the kernel has no first moment (error {:.4} spacings): near the vorticity axis the membrane may drift by up to {:.2} R0 over this run and pile up at the poles; a kernel with the first-moment condition (peskin4, roma3) removes it (docs/capsule.md)",
                self.kernel_first_moment, self.kernel_drift
            ));
        }
        w
    }

    /// The time step in the seed's unit 1/(2s).
    pub fn dt_seed(&self) -> f64 {
        2.0 * self.strain_rate
    }

    /// Lattice sites of all blocks.
    pub fn sites(&self) -> usize {
        self.layout.sites()
    }

    /// Site updates per (coupling-grid) time step, over all blocks.
    pub fn updates_per_step(&self) -> f64 {
        self.layout.updates_per_step()
    }
}

/// The fluid solver of a scenario (the default `lbm_uniform` when none is given),
/// built on `grid` and initialised to `flow`.
pub fn fluid(
    file: &Path,
    sc: &Scenario,
    ctx: &BuildContext,
    grid: &capflow_core::GridSetup,
    flow: Box<dyn FlowField>,
) -> Result<Box<dyn capflow_core::FluidSolver>, ScenarioError> {
    with_fluid_spec(file, sc, |spec| spec.build(ctx, grid, flow))?
        .map_err(|e| core_error(file, "simulation.fluid", e))
}

/// Call `f` with the fluid spec of a scenario (the given one, or the default
/// `lbm_uniform`).
fn with_fluid_spec<R>(
    file: &Path,
    sc: &Scenario,
    f: impl FnOnce(&dyn FluidSpec) -> R,
) -> Result<R, ScenarioError> {
    match sc.simulation.as_ref().and_then(|s| s.fluid.as_deref()) {
        Some(spec) => Ok(f(spec)),
        None => {
            let d: Box<dyn FluidSpec> = default_plugin(file, "simulation.fluid", "lbm_uniform")?;
            Ok(f(&*d))
        }
    }
}

/// The kernel of a scenario (the default `cosine` when none is given).
pub fn kernel(
    file: &Path,
    sc: &Scenario,
    ctx: &BuildContext,
) -> Result<Box<dyn DeltaKernel>, ScenarioError> {
    build_kernel(
        file,
        sc.simulation.as_ref().and_then(|s| s.kernel.as_deref()),
        ctx,
    )
}

/// The kernel first-moment drift bound (units of R0) above which a set-up is warned
/// about ([`SimulationCase::warnings`]). Measured (docs/capsule.md): below it no pole
/// tether was seen (Xi = 1 to T = 40, bounds 0.15 and 0.20 R0); above it, at Xi = 5 and
/// 10 (bounds 0.45 to 1.1 R0), tethers of 0.25 to 0.5 R0 formed.
pub const KERNEL_DRIFT_WARN: f64 = 0.25;

/// The relaxation time below which a set-up is warned about
/// ([`SimulationCase::warnings`]). Measured (docs/hard_cases.md, scenarios/hard/tau_low.toml):
/// the oblate capsule at Xi = 5, R0 = 4, ran unstable at tau = 0.51 (a Mach spike 40
/// times the imposed flow's, then a node out of the grid at step 8,805) and stable at
/// 0.55 and 0.6 over 10,500 steps.
pub const TAU_WARN: f64 = 0.55;

/// The membrane law of a scenario (the default `neo_hookean` when none is given).
pub fn law(
    file: &Path,
    sc: &Scenario,
    ctx: &BuildContext,
) -> Result<Box<dyn capflow_core::ConstitutiveLaw>, ScenarioError> {
    let spec: Box<dyn LawSpec> = match &sc.capsule.law {
        Some(l) => return l.build(ctx).map_err(|e| core_error(file, "capsule.law", e)),
        None => default_plugin(file, "capsule.law", "neo_hookean")?,
    };
    spec.build(ctx)
        .map_err(|e| core_error(file, "capsule.law", e))
}

/// The bending model of a scenario on the reference surface (`nodes`, `triangles`) of
/// a capsule of radius `r0` (lattice units), or `None` when the scenario has none.
pub fn bending(
    file: &Path,
    sc: &Scenario,
    ctx: &BuildContext,
    r0: f64,
    nodes: &[capflow_core::glam::DVec3],
    triangles: &[[u32; 3]],
) -> Result<Option<Box<dyn capflow_core::BendingModel>>, ScenarioError> {
    let Some(spec) = &sc.capsule.bending else {
        return Ok(None);
    };
    let bctx = capflow_core::BendingContext {
        modulus: ctx.modulus,
        length: r0,
        nodes,
        triangles,
    };
    spec.build(&bctx)
        .map(Some)
        .map_err(|e| core_error(file, "capsule.bending", e))
}

fn build_kernel(
    file: &Path,
    spec: Option<&dyn KernelSpec>,
    ctx: &BuildContext,
) -> Result<Box<dyn DeltaKernel>, ScenarioError> {
    match spec {
        Some(k) => k
            .build(ctx)
            .map_err(|e| core_error(file, "simulation.kernel", e)),
        None => {
            let k: Box<dyn KernelSpec> = default_plugin(file, "simulation.kernel", "cosine")?;
            k.build(ctx)
                .map_err(|e| core_error(file, "simulation.kernel", e))
        }
    }
}

/// A default plugin spec, deserialised from its tag alone (so that the scenario crate
/// needs no plugin crate; the binary links them all).
fn default_plugin<T: ?Sized>(file: &Path, key: &str, tag: &str) -> Result<Box<T>, ScenarioError>
where
    Box<T>: serde::de::DeserializeOwned,
{
    let mut t = toml::Table::new();
    t.insert("type".into(), toml::Value::String(tag.into()));
    toml::Value::Table(t).try_into().map_err(|e| {
        ScenarioError::at(
            file,
            key,
            format!("the default plugin `{tag}` is not available in this build: {e}"),
        )
    })
}

/// Largest Mach number of `flow` over the corners of an n^3 box centred on its origin,
/// over the run's time 0 to `t_end` (the scenario's T).
fn corner_mach(flow: &dyn FlowField, n: usize, t_end: f64) -> f64 {
    let h = (n as f64 - 1.0) / 2.0;
    // a steady flow once; an unsteady one at 257 times over the run
    let times: Vec<f64> = if flow.steady() {
        vec![0.0]
    } else {
        (0..=256).map(|k| k as f64 * t_end / 256.0).collect()
    };
    let mut m: f64 = 0.0;
    for &t in &times {
        for sx in [-h, h] {
            for sy in [-h, h] {
                for sz in [-h, h] {
                    let u = flow.velocity(capflow_core::glam::DVec3::new(sx, sy, sz), t);
                    m = m.max(u.length() * 3f64.sqrt());
                }
            }
        }
    }
    m
}

/// The memory this machine has available for a run (bytes): `MemAvailable` of
/// /proc/meminfo on Linux; None where it cannot be read (the check is then skipped).
fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}
