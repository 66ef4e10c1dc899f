//! Fluid solvers: the Eulerian side of the immersed-boundary coupling.

use crate::{BuildContext, CoreError, DeltaKernel, FlowField, HeunReads};
use glam::DVec3;
use std::io::{Read, Write};

/// The uniform grid on which a solver accepts body forces and returns velocities
/// (for a multi-block solver: the fine block that holds the capsule).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridGeometry {
    /// Position of the node with index (0, 0, 0).
    pub origin: DVec3,
    /// Grid spacing (equal along the three axes).
    pub spacing: f64,
    /// Number of nodes along each axis.
    pub dims: [usize; 3],
}

impl GridGeometry {
    /// Position of the last node (index `dims - 1` along each axis).
    pub fn far_corner(&self) -> DVec3 {
        let last = |a: usize| self.dims[a] as f64 - 1.0;
        self.origin + DVec3::new(last(0), last(1), last(2)) * self.spacing
    }

    /// Whether `p` is finite and within the grid's nodes (faces included).
    pub fn contains(&self, p: DVec3) -> bool {
        p.is_finite() && !(p.cmplt(self.origin).any() || p.cmpgt(self.far_corner()).any())
    }
}

/// Scalar health figures of a fluid state, sampled by the engine's observers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FluidDiagnostics {
    /// Total mass (sum of densities times cell volume).
    pub mass: f64,
    /// Total momentum.
    pub momentum: [f64; 3],
    /// Largest |u| / c_s over the domain.
    pub max_mach: f64,
}

/// The lattice a fluid solver is built on, derived by the scenario layer from the
/// physical set-up (box size in R0, R0 in cells, Reynolds number). All in the units of
/// the coupling grid (the finest lattice).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSetup {
    /// Sites along each axis of the whole box at the coupling grid's spacing.
    pub dims: [usize; 3],
    /// Relaxation time tau (> 1/2) on the coupling grid; the kinematic viscosity is
    /// (tau - 1/2)/3.
    pub tau: f64,
    /// Lattice spacings per R0 on the coupling grid (sizes given in R0, such as a fine
    /// block's, are converted with it).
    pub r0_cells: f64,
}

/// One block of a fluid solver's lattice, as reported by [`FluidSpec::layout`].
#[derive(Clone, Debug, PartialEq)]
pub struct BlockLayout {
    /// What the block is ("uniform", "fine", "coarse").
    pub name: &'static str,
    /// Sites along each axis.
    pub dims: [usize; 3],
    /// Spacing in coupling-grid units (1 for the fine grid, 2 for a coarse block).
    pub spacing: f64,
    /// Site updates per coupling-grid time step, as a fraction of the block's sites
    /// (1 for a block stepped every step, 1/2 for a coarse block of lattice ratio 2).
    pub rate: f64,
}

/// How a fluid solver lays out its lattice for a set-up: reported by `capflow check`
/// and used by the scenario layer's checks.
#[derive(Clone, Debug, PartialEq)]
pub struct FluidLayout {
    /// The blocks.
    pub blocks: Vec<BlockLayout>,
    /// Sites of the coupling grid along each axis (where the capsule must fit).
    pub coupling_dims: [usize; 3],
    /// The scenario key that sizes the coupling grid (named when it is too small).
    pub coupling_key: &'static str,
    /// Memory of the populations, velocity and force fields, in bytes.
    pub bytes: usize,
}

impl FluidLayout {
    /// One uniform block of `dims` sites, with `bytes_per_site` of storage.
    pub fn uniform(dims: [usize; 3], bytes_per_site: usize) -> Self {
        Self {
            blocks: vec![BlockLayout {
                name: "uniform",
                dims,
                spacing: 1.0,
                rate: 1.0,
            }],
            coupling_dims: dims,
            coupling_key: "simulation.box",
            bytes: dims.iter().product::<usize>() * bytes_per_site,
        }
    }

    /// Sites in all blocks.
    pub fn sites(&self) -> usize {
        self.blocks
            .iter()
            .map(|b| b.dims.iter().product::<usize>())
            .sum()
    }

    /// Site updates per coupling-grid time step (what MLUPS figures count).
    pub fn updates_per_step(&self) -> f64 {
        self.blocks
            .iter()
            .map(|b| b.rate * b.dims.iter().product::<usize>() as f64)
            .sum()
    }
}

/// Scenario-side description of a fluid solver (deserialised by tag).
#[typetag::serde(tag = "type")]
pub trait FluidSpec: std::fmt::Debug + Send + Sync {
    /// Build the solver on `grid`, initialised to the imposed flow `flow` (which also
    /// drives the velocity boundaries). The flow's lengths and velocities are in
    /// lattice units (`ctx.strain_rate` per time step) with its origin at the block's
    /// centre; it is asked at the scenario's time T (a solver that counts steps wraps it
    /// in [`crate::InSteps`]).
    fn build(
        &self,
        ctx: &BuildContext,
        grid: &GridSetup,
        flow: Box<dyn FlowField>,
    ) -> Result<Box<dyn FluidSolver>, CoreError>;

    /// The lattice [`FluidSpec::build`] would make on `grid`, without building it (its
    /// errors are those of `build`). Default: one uniform block of `grid.dims` with two
    /// f64 population arrays and f64 velocity and force fields.
    fn layout(&self, grid: &GridSetup) -> Result<FluidLayout, CoreError> {
        Ok(FluidLayout::uniform(grid.dims, 2 * 19 * 8 + 48))
    }
}

/// Where a fluid solver's next steps must store the fluid velocity
/// ([`FluidSolver::set_velocity_demand`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum VelocityDemand {
    /// At every site, after every step (the default): every read of the velocity
    /// ([`FluidSolver::interpolate`] at any point, [`FluidSolver::max_mach`], output of
    /// the field) is served from what the step computed.
    #[default]
    Everywhere,
    /// Only where [`FluidSolver::interpolate_coupled`] after the step reads it: near the
    /// coupling points spread on before the step (the coupled step's own read). A
    /// solver may then skip storing the rest; a whole-field read after such a step is
    /// still correct but may recompute the velocities from the fluid's state (slower,
    /// and not necessarily the same bits). A driver sets `Everywhere` before the steps
    /// whose end it samples or writes.
    Stencils,
}

/// A fluid solver advanced one (fine) time step at a time.
///
/// What any fluid solver does for a capsule run, grid or not: it takes the membrane
/// nodes as coupling points, point forces there, and gives velocities there; it steps,
/// checkpoints and reports diagnostics. Lifecycle per step, as driven by the engine
/// (docs/capsule.md, "One time step"): [`FluidSolver::couple`] at the nodes,
/// [`FluidSolver::clear_forces`], [`FluidSolver::spread_coupled`] of the membrane
/// forces (seed Eq. 22), [`FluidSolver::step`] (for the LBM: collision with forcing,
/// Eq. 26, streaming, boundaries), then [`FluidSolver::interpolate_coupled`] of the
/// half-force-corrected velocity (Eq. 25, 27) at the nodes. The grid-based
/// immersed-boundary transfers that grid solvers use for this (stencils, spreading,
/// interpolation, the kernel-width contract) are the separate [`crate::stencil`]
/// module, not part of this trait. Results must not depend on the thread count.
///
/// Contract, checked for every registered solver by the conformance tests: an imposed
/// linear flow stays that flow, mass is conserved, and a known decaying flow decays at
/// the analytic rate.
pub trait FluidSolver: Send {
    /// The coupling grid.
    fn geometry(&self) -> GridGeometry;
    /// Current time.
    fn time(&self) -> f64;
    /// Time step.
    fn dt(&self) -> f64;
    /// Zero the body-force field.
    fn clear_forces(&mut self);
    /// Take `points` as the coupling points of the coming step, with the delta
    /// `kernel`: [`FluidSolver::spread_coupled`] puts forces there and
    /// [`FluidSolver::interpolate_coupled`] reads velocities there, until the next call.
    /// What a solver keeps is its own: a grid solver the kernel stencils
    /// ([`crate::stencil::UniformGrid::stencils`], computed once, so that spreading and
    /// interpolation are exact adjoints); a boundary-integral or GPU solver the points
    /// in its own form. The points lie within [`FluidSolver::geometry`]'s region (the
    /// engine stops a run whose node leaves it); a grid solver leaves out the stencil
    /// sites beyond a non-periodic face.
    fn couple(&mut self, kernel: &dyn DeltaKernel, points: &[DVec3]);
    /// Add the point forces `forces[k]` at the coupled points to the fluid's body force
    /// (Eq. 22), in point order (deterministic).
    fn spread_coupled(&mut self, forces: &[DVec3]);
    /// Velocity (half-force corrected, Eq. 27) at the coupled points (Eq. 25), written
    /// to `out`.
    fn interpolate_coupled(&self, out: &mut [DVec3]);
    /// Spread point forces at `points` (coupling them first: the points replace the
    /// coupled ones).
    fn spread(&mut self, kernel: &dyn DeltaKernel, points: &[DVec3], forces: &[DVec3]) {
        self.couple(kernel, points);
        self.spread_coupled(forces);
    }
    /// Velocity at any `points` with `kernel`, leaving the coupled points as they are
    /// (Heun's predictor, output slices): the values [`FluidSolver::interpolate_coupled`]
    /// gives at the same points, bit for bit.
    fn interpolate(&self, kernel: &dyn DeltaKernel, points: &[DVec3], out: &mut [DVec3]);
    /// Heun's reads of one step in one call ([`crate::Advection::Heun`]): U(X) at the
    /// coupled points X (`points`, as passed to [`FluidSolver::couple`]), the predicted
    /// points X* = X + dt U(X) and U(X*) with `kernel`, written to `out`: bit for bit
    /// [`FluidSolver::interpolate_coupled`], the sums `points[k] + dt * velocities[k]`
    /// and [`FluidSolver::interpolate`] at X*. A solver may do them in one pass (a grid
    /// solver reads the predictor's stencil rows while the first sums' are still in
    /// cache). Where a predicted point is not [`GridGeometry::contains`]ed, the
    /// predicted velocities are unspecified (the engine stops the run on that point).
    /// Default: [`heun_reads_in_turn`], the three calls.
    fn interpolate_heun(
        &self,
        kernel: &dyn DeltaKernel,
        points: &[DVec3],
        dt: f64,
        out: HeunReads<'_>,
    ) {
        heun_reads_in_turn(self, kernel, points, dt, out);
    }
    /// Advance one time step.
    fn step(&mut self) -> Result<(), CoreError>;
    /// Where the following steps must store the velocity ([`VelocityDemand`]); a solver
    /// that always stores it everywhere ignores this (the default).
    fn set_velocity_demand(&mut self, demand: VelocityDemand) {
        let _ = demand;
    }
    /// Mass, momentum and Mach number of the current state.
    fn diagnostics(&self) -> FluidDiagnostics;
    /// The largest Mach number of the current state, as [`FluidSolver::diagnostics`]
    /// gives it (a solver may find it without the sums over every site that the mass
    /// and momentum take: a run samples it often).
    fn max_mach(&self) -> f64 {
        self.diagnostics().max_mach
    }
    /// Write the complete state, bit for bit, for a later [`FluidSolver::restore`].
    fn checkpoint(&self, out: &mut dyn Write) -> std::io::Result<()>;
    /// Restore a state written by [`FluidSolver::checkpoint`].
    fn restore(&mut self, input: &mut dyn Read) -> std::io::Result<()>;
}

/// [`FluidSolver::interpolate_heun`] as its three calls in turn (the trait's default,
/// and a solver's fallback where its one pass cannot serve): U(X) by
/// [`FluidSolver::interpolate_coupled`], X* = X + dt U(X), U(X*) by
/// [`FluidSolver::interpolate`], left at zero when a predicted point is not
/// [`GridGeometry::contains`]ed (the engine stops the run on that point).
pub fn heun_reads_in_turn<S: FluidSolver + ?Sized>(
    solver: &S,
    kernel: &dyn DeltaKernel,
    points: &[DVec3],
    dt: f64,
    out: HeunReads<'_>,
) {
    solver.interpolate_coupled(out.velocities);
    for ((p, x), u) in out.predicted.iter_mut().zip(points).zip(&*out.velocities) {
        *p = *x + dt * *u;
    }
    let g = solver.geometry();
    if out.predicted.iter().all(|p| g.contains(*p)) {
        solver.interpolate(kernel, out.predicted, out.predicted_velocities);
    } else {
        out.predicted_velocities.fill(DVec3::ZERO);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stencil::tests::Hat;

    /// A solver of a frozen linear velocity field u = A x on a 9^3 grid, without a
    /// lattice: what the default `interpolate_heun` sees of any solver.
    struct Linear {
        coupled: Vec<DVec3>,
    }

    const A: [[f64; 3]; 3] = [[0.0, 0.3, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, -0.05]];

    fn u(x: DVec3) -> DVec3 {
        DVec3::from_array(A.map(|r| r[0] * x.x + r[1] * x.y + r[2] * x.z))
    }

    impl FluidSolver for Linear {
        fn geometry(&self) -> GridGeometry {
            GridGeometry {
                origin: DVec3::splat(-4.0),
                spacing: 1.0,
                dims: [9; 3],
            }
        }
        fn time(&self) -> f64 {
            0.0
        }
        fn dt(&self) -> f64 {
            1.0
        }
        fn clear_forces(&mut self) {}
        fn couple(&mut self, _: &dyn DeltaKernel, points: &[DVec3]) {
            self.coupled = points.to_vec();
        }
        fn spread_coupled(&mut self, _: &[DVec3]) {}
        fn interpolate_coupled(&self, out: &mut [DVec3]) {
            for (o, x) in out.iter_mut().zip(&self.coupled) {
                *o = u(*x);
            }
        }
        fn interpolate(&self, _: &dyn DeltaKernel, points: &[DVec3], out: &mut [DVec3]) {
            for (o, x) in out.iter_mut().zip(points) {
                *o = u(*x);
            }
        }
        fn step(&mut self) -> Result<(), CoreError> {
            Ok(())
        }
        fn diagnostics(&self) -> FluidDiagnostics {
            FluidDiagnostics::default()
        }
        fn checkpoint(&self, _: &mut dyn Write) -> std::io::Result<()> {
            Ok(())
        }
        fn restore(&mut self, _: &mut dyn Read) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// The default Heun reads are the three calls' values; a predicted point outside
    /// the grid (or not finite) leaves the predicted velocities at zero and is reported
    /// by `GridGeometry::contains`, whose faces are inside.
    #[test]
    fn default_heun_reads_are_the_three_calls() {
        let points = [DVec3::new(1.0, -2.0, 0.5), DVec3::new(-3.0, 3.5, 2.0)];
        let mut s = Linear { coupled: vec![] };
        s.couple(&Hat, &points);
        let run = |dt: f64| {
            let (mut v, mut p, mut w) = ([DVec3::ZERO; 2], [DVec3::ZERO; 2], [DVec3::ONE; 2]);
            let out = HeunReads {
                velocities: &mut v,
                predicted: &mut p,
                predicted_velocities: &mut w,
            };
            s.interpolate_heun(&Hat, &points, dt, out);
            (v, p, w)
        };
        let (v, p, w) = run(0.5);
        for k in 0..2 {
            assert_eq!(v[k], u(points[k]));
            assert_eq!(p[k], points[k] + 0.5 * u(points[k]));
            assert_eq!(w[k], u(p[k]));
        }
        // dt 20 takes the second point (u_x = 1.05) out of the grid along x
        let (_, p, w) = run(20.0);
        assert!(!s.geometry().contains(p[1]));
        assert_eq!(w, [DVec3::ZERO; 2]);
        let g = s.geometry();
        assert!(g.contains(DVec3::splat(4.0)) && g.contains(DVec3::splat(-4.0)));
        assert!(!g.contains(DVec3::new(0.0, 4.0 + 1e-12, 0.0)));
        assert!(!g.contains(DVec3::new(f64::NAN, 0.0, 0.0)));
        assert_eq!(g.far_corner(), DVec3::splat(4.0));
    }
}
