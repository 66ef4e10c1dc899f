//! The uniform block as a registered `FluidSolver` plugin, `type = "lbm_uniform"`, with
//! the immersed-boundary transfers: spreading of point forces (seed Eq. 22) and
//! interpolation of the half-force-corrected velocity (Eq. 25, 27) with any
//! [`DeltaKernel`], as tensor products (Eq. 23), by the grid-generic transfers of
//! [`capflow_core::stencil`] on the lattice's own grid.
//!
//! The coupling grid is the lattice itself (spacing 1), centred on the origin of the
//! imposed flow. Spreading runs over the points in order, so the force field does not
//! depend on the thread count. Near a `Velocity` face the stencil's nodes outside the
//! block are dropped (the capsule must stay clear of the faces: the scenario layer
//! checks the fine block against the capsule and the kernel's support); on a periodic
//! axis they wrap.

use crate::block::UniformBlock;
use crate::boundary::AxisBoundary;
use crate::collision::Collision;
use crate::d3q19::{CS2, Q};
use crate::facemass::{rest_slots, FaceMass};
use crate::inplace::InPlaceBlock;
use crate::options::{
    default_face_mass_correction, default_magic, Choices, CollisionChoice, Faces, Precision,
};
use crate::rows::SiteFields;
use crate::storage::Storage;
use capflow_core::glam::DVec3;
use capflow_core::{
    BuildContext, CoreError, DeltaKernel, Family, FlowField, FluidDiagnostics, FluidLayout,
    FluidSolver, FluidSpec, GridGeometry, GridSetup, HeunReads, PluginDescriptor, Stencils,
    UniformGrid, VelocityDemand,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Scenario spec of the uniform D3Q19 block.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UniformLbmSpec {
    /// `"trt"` (default) or `"bgk"`.
    #[serde(default)]
    pub collision: CollisionChoice,
    /// TRT magic parameter Lambda = (tau - 1/2)(tau_odd - 1/2), > 0; default 3/16.
    #[serde(default = "default_magic")]
    pub magic: f64,
    /// Population storage `"f64"` (default) or `"f32"` (f_i - w_i in single precision).
    #[serde(default)]
    pub precision: Precision,
    /// `"zou_he"` (default: the imposed flow on all six faces, the seed's set-up) or
    /// `"periodic"`.
    #[serde(default)]
    pub boundary: Faces,
    /// Hold the fluid's total mass against the Zou-He faces' defect (default true; see
    /// [`crate::FaceMass`]); `false`: the faces' own mass balance.
    #[serde(default = "default_face_mass_correction")]
    pub face_mass_correction: bool,
}

#[typetag::serde(name = "lbm_uniform")]
impl FluidSpec for UniformLbmSpec {
    fn build(
        &self,
        ctx: &BuildContext,
        grid: &GridSetup,
        flow: Box<dyn FlowField>,
    ) -> Result<Box<dyn FluidSolver>, CoreError> {
        let c = self.choices(grid)?;
        // the blocks count steps; the flow is asked at the scenario's T
        let flow: Box<dyn FlowField> = Box::new(capflow_core::InSteps::new(flow, ctx));
        // in place (the AA pattern: the same populations, faster; with the vector
        // kernel only, the portable one being slower than the row passes)
        let (collision, boundary) = (c.collision, c.boundary);
        let hold = self.face_mass_correction;
        Ok(if c.in_place() && c.single {
            Box::new(
                UniformSolver::<f32, InPlaceBlock<f32>>::new_in_place(
                    grid, collision, boundary, flow,
                )
                .with_face_mass_correction(hold),
            )
        } else if c.in_place() {
            Box::new(
                UniformSolver::<f64, InPlaceBlock<f64>>::new_in_place(
                    grid, collision, boundary, flow,
                )
                .with_face_mass_correction(hold),
            )
        } else if c.single {
            Box::new(
                UniformSolver::<f32>::new(grid, collision, boundary, flow)
                    .with_face_mass_correction(hold),
            )
        } else {
            Box::new(
                UniformSolver::<f64>::new(grid, collision, boundary, flow)
                    .with_face_mass_correction(hold),
            )
        })
    }

    fn layout(&self, grid: &GridSetup) -> Result<FluidLayout, CoreError> {
        let c = self.choices(grid)?;
        Ok(FluidLayout::uniform(grid.dims, c.uniform_bytes_per_site()))
    }
}

impl UniformLbmSpec {
    fn choices(&self, grid: &GridSetup) -> Result<Choices, CoreError> {
        Choices::parse(
            self.collision,
            self.magic,
            self.precision,
            self.boundary,
            grid,
        )
    }
}

capflow_core::inventory::submit! {
    PluginDescriptor {
        family: Family::Fluid,
        tag: "lbm_uniform",
        summary: "D3Q19 lattice Boltzmann, one uniform block: BGK/TRT, Guo forcing, Zou-He or periodic faces",
        docs: "D3Q19 lattice Boltzmann on one uniform block (seed Eq. 16-20, Guo forcing Eq. 26-27).\n\
               Parameters:\n\
               \x20 collision  \"trt\" (default) or \"bgk\"\n\
               \x20 magic      TRT Lambda = (tau - 1/2)(tau_odd - 1/2), > 0, default 3/16\n\
               \x20 precision  \"f64\" (default) or \"f32\" (stores f_i - w_i)\n\
               \x20 boundary   \"zou_he\" (default: the imposed flow on all faces, edges and corners\n\
               \x20            by the imposed state) or \"periodic\"\n\
               \x20 face_mass_correction  true (default): hold the total mass against the Zou-He\n\
               \x20            faces' truncation defect, given back on the face sites every step\n\
               \x20            (without it the mean density drifts and the fluid dilates)\n\
               The lattice size and tau come from the scenario's resolution and Reynolds number.\n\
               The step is a fused stream-collide kernel, vectorised with AVX2 where the CPU has it,\n\
               on one array updated in place (the AA pattern; two arrays without AVX2).",
        example: "{ type = \"lbm_uniform\", collision = \"trt\", magic = 0.1875, precision = \"f64\", boundary = \"zou_he\", face_mass_correction = true }",
    }
}

/// What the solver needs of a block: the two-array [`UniformBlock`], or the in-place
/// [`InPlaceBlock`] for periodic boxes and Zou-He faces (the same populations bit for
/// bit, in one array, faster: docs/lbm.md).
pub trait Lattice: Send + Sync + std::fmt::Debug {
    /// Sites along each axis.
    fn dims(&self) -> [usize; 3];
    /// The axis boundaries.
    fn boundaries(&self) -> [AxisBoundary; 3];
    /// Time steps taken.
    fn steps(&self) -> u64;
    /// One time step.
    fn step(&mut self);
    /// The body force and the velocity field.
    fn fields(&self) -> &SiteFields;
    /// The body force and the velocity field, to set.
    fn fields_mut(&mut self) -> &mut SiteFields;
    /// Density and velocity of a site.
    fn moments(&self, x: usize, y: usize, z: usize) -> (f64, [f64; 3]);
    /// Total mass.
    fn mass(&self) -> f64;
    /// Add `drho` to the rest populations at `slots` (storage indices of population 0,
    /// `facemass::rest_slots`): mass, no momentum.
    fn add_rest_density(&mut self, slots: &[usize], drho: f64);
    /// The post-collision populations `i` of the sites `x0 .. x0 + out.len()` of row
    /// (y, z), x ascending.
    fn population_row(&self, i: usize, y: usize, z: usize, x0: usize, out: &mut [f64]);
    /// The post-collision populations `i` of every second site of row (y, z), `x0`,
    /// `x0 + 2`, .. (`out.len()` sites): [`Lattice::population_row`]'s values at
    /// those sites.
    fn population_nodes(&self, i: usize, y: usize, z: usize, x0: usize, out: &mut [f64]);
    /// Fetch what [`Lattice::population_row`] of these sites reads into the caches (a
    /// hint for a read that comes soon; no value changes).
    fn prefetch_row(&self, i: usize, y: usize, z: usize, x0: usize, len: usize);
    /// Total mass summed in one order for either block: plane by plane (in parallel,
    /// then in order), in each population by population, row by row: the same bits
    /// for the two-array and the in-place block and any thread count.
    fn ordered_mass(&self) -> f64 {
        let [nx, ny, nz] = self.dims();
        let planes: Vec<f64> = (0..nz)
            .into_par_iter()
            .map(|z| {
                let mut row = vec![0.0; nx];
                let mut m = 0.0;
                for i in 0..Q {
                    for y in 0..ny {
                        self.population_row(i, y, z, 0, &mut row);
                        for v in &row {
                            m += v;
                        }
                    }
                }
                m
            })
            .collect();
        planes.iter().sum()
    }
    /// The complete state, bit for bit.
    fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()>;
    /// Restore [`Lattice::checkpoint`]'s state.
    fn restore(&mut self, input: &mut dyn std::io::Read) -> std::io::Result<()>;
}

macro_rules! lattice {
    ($t:ident) => {
        impl<S: Storage> Lattice for $t<S> {
            fn dims(&self) -> [usize; 3] {
                $t::dims(self)
            }
            fn boundaries(&self) -> [AxisBoundary; 3] {
                $t::boundaries(self)
            }
            fn steps(&self) -> u64 {
                $t::steps(self)
            }
            fn step(&mut self) {
                $t::step(self)
            }
            fn fields(&self) -> &SiteFields {
                $t::fields(self)
            }
            fn fields_mut(&mut self) -> &mut SiteFields {
                $t::fields_mut(self)
            }
            fn moments(&self, x: usize, y: usize, z: usize) -> (f64, [f64; 3]) {
                $t::moments(self, x, y, z)
            }
            fn mass(&self) -> f64 {
                $t::mass(self)
            }
            fn population_row(&self, i: usize, y: usize, z: usize, x0: usize, out: &mut [f64]) {
                $t::population_row(self, i, y, z, x0, out)
            }
            fn population_nodes(&self, i: usize, y: usize, z: usize, x0: usize, out: &mut [f64]) {
                $t::population_nodes(self, i, y, z, x0, out)
            }
            fn prefetch_row(&self, i: usize, y: usize, z: usize, x0: usize, len: usize) {
                $t::prefetch_row(self, i, y, z, x0, len)
            }
            fn add_rest_density(&mut self, slots: &[usize], drho: f64) {
                $t::add_rest_density(self, slots, drho)
            }
            fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
                $t::checkpoint(self, out)
            }
            fn restore(&mut self, input: &mut dyn std::io::Read) -> std::io::Result<()> {
                $t::restore(self, input)
            }
        }
    };
}
lattice!(UniformBlock);
lattice!(InPlaceBlock);

/// Every post-collision population of a block as bits, plane by plane, row by row,
/// population by population (for tests comparing blocks by position).
#[cfg(test)]
pub(crate) fn population_bits(b: &dyn Lattice) -> Vec<u64> {
    let n = b.dims();
    let mut out = Vec::with_capacity(Q * n[0] * n[1] * n[2]);
    let mut r = vec![0.0; n[0]];
    for z in 0..n[2] {
        for y in 0..n[1] {
            for i in 0..Q {
                b.population_row(i, y, z, 0, &mut r);
                out.extend(r.iter().map(|v| v.to_bits()));
            }
        }
    }
    out
}

/// The compute object: a block and its coupling geometry.
#[derive(Debug)]
pub struct UniformSolver<S: Storage, B: Lattice = UniformBlock<S>> {
    block: B,
    storage: std::marker::PhantomData<S>,
    origin: DVec3,
    /// Rows (z range, y range) that may hold a nonzero force since the last clear;
    /// `None`: possibly any row.
    touched: Option<(std::ops::Range<usize>, std::ops::Range<usize>)>,
    /// The total mass held against the velocity faces' defect ([`FaceMass`]), with the
    /// face sites' rest-population slots; `None` without velocity faces or with the
    /// correction off.
    hold: Option<(FaceMass, Vec<usize>)>,
    /// Where the steps store the velocity ([`FluidSolver::set_velocity_demand`]).
    demand: VelocityDemand,
    /// The rows whose stored velocities are those of the current state: the rows the
    /// last step stored (None: every row). A read outside them recomputes the
    /// velocities from the populations.
    stored: Option<crate::rows::RowRanges>,
    /// The coupling points' kernel stencils ([`FluidSolver::couple`]).
    coupled: Stencils,
}

impl<S: Storage> UniformSolver<S> {
    /// A block of `grid.dims` sites with its centre at the flow's origin, initialised to
    /// the imposed flow (velocity, gradient and steady pressure). The block asks `flow`
    /// at its step count: a flow in the scenario's time goes in through
    /// [`capflow_core::InSteps`] (as the `lbm_uniform` spec's build does).
    pub fn new(
        grid: &GridSetup,
        collision: Collision,
        boundary: AxisBoundary,
        flow: Box<dyn FlowField>,
    ) -> Self {
        let centre = grid.dims.map(|n| (n - 1) as f64 / 2.0);
        let mut block = UniformBlock::<S>::new(grid.dims, grid.tau, collision)
            .with_boundaries([boundary; 3])
            .with_imposed_flow(flow, centre);
        block.initialise_to_imposed_flow();
        Self::from_block(block)
    }

    /// A solver on a prepared block, its coupling grid centred on the block's centre.
    pub fn from_block(block: UniformBlock<S>) -> Self {
        Self::on(block)
    }
}

impl<S: Storage> UniformSolver<S, InPlaceBlock<S>> {
    /// The in-place block with `boundary` on every axis (periodic or Zou-He velocity
    /// faces), initialised as [`UniformSolver::new`] does.
    pub fn new_in_place(
        grid: &GridSetup,
        collision: Collision,
        boundary: AxisBoundary,
        flow: Box<dyn FlowField>,
    ) -> Self {
        let centre = grid.dims.map(|n| (n - 1) as f64 / 2.0);
        let mut block = InPlaceBlock::<S>::new(grid.dims, grid.tau, collision)
            .with_boundaries([boundary; 3])
            .with_imposed_flow(flow, centre);
        block.initialise_to_imposed_flow();
        Self::on(block)
    }
}

impl<S: Storage, B: Lattice> UniformSolver<S, B> {
    /// A solver on a block, its coupling grid centred on the block's centre.
    pub(crate) fn on(block: B) -> Self {
        let centre = block.dims().map(|n| (n - 1) as f64 / 2.0);
        Self {
            block,
            storage: std::marker::PhantomData,
            origin: -DVec3::from_array(centre),
            touched: Some((0..0, 0..0)),
            hold: None,
            demand: VelocityDemand::Everywhere,
            stored: None,
            coupled: Stencils::default(),
        }
        .with_face_mass_correction(true)
    }

    /// Hold the total mass against the velocity faces' defect (the default; see
    /// [`FaceMass`]) or not (the faces' own mass balance, Zou-He as published). The
    /// mass held is the block's current one.
    pub fn with_face_mass_correction(mut self, on: bool) -> Self {
        let velocity = self.block.boundaries().map(|b| b == AxisBoundary::Velocity);
        self.hold = (on && velocity.contains(&true)).then(|| {
            let slots = rest_slots(self.block.dims(), velocity);
            (FaceMass::new(self.block.ordered_mass()), slots)
        });
        self
    }

    /// Whether the total mass is held against the velocity faces' defect.
    pub fn face_mass_correction(&self) -> bool {
        self.hold.is_some()
    }

    /// The underlying block, mutable (for a multi-block solver's interface values).
    pub fn block_mut(&mut self) -> &mut B {
        &mut self.block
    }

    /// The underlying block.
    pub fn block(&self) -> &B {
        &self.block
    }

    /// The coupling grid as the immersed-boundary transfers see it.
    fn grid(&self) -> UniformGrid {
        UniformGrid {
            origin: self.origin,
            spacing: 1.0,
            dims: self.block.dims(),
            periodic: self.block.boundaries().map(|b| b == AxisBoundary::Periodic),
        }
    }
}

impl<S: Storage, B: Lattice> UniformSolver<S, B> {
    /// Spread `forces` at the points of `stencils`, tracking the rows touched.
    fn spread_stencils(&mut self, stencils: &Stencils, forces: &[DVec3]) {
        // The rows touched: a stencil's sites run z-major, so (without periodic
        // wrapping, where this tracking is off) its first and last sites bound them.
        let periodic = self.block.boundaries().contains(&AxisBoundary::Periodic);
        self.touched = match self.touched.take() {
            Some((mut zr, mut yr)) if !periodic => {
                for k in 0..stencils.len() {
                    let Some(((za, ya), (zb, yb))) = first_and_last_rows(stencils, k) else {
                        continue;
                    };
                    if zr.is_empty() {
                        (zr, yr) = (za..zb + 1, ya..yb + 1);
                    } else {
                        zr = zr.start.min(za)..zr.end.max(zb + 1);
                        yr = yr.start.min(ya)..yr.end.max(yb + 1);
                    }
                }
                Some((zr, yr))
            }
            _ => None,
        };
        let field = match &self.touched {
            Some((z, y)) => self
                .block
                .fields_mut()
                .force_in_rows_mut(z.clone(), y.clone()),
            None => self.block.fields_mut().force_mut(),
        };
        capflow_core::stencil::spread(stencils, forces, field);
    }
}

impl<S: Storage, B: Lattice> FluidSolver for UniformSolver<S, B> {
    fn geometry(&self) -> GridGeometry {
        GridGeometry {
            origin: self.origin,
            spacing: 1.0,
            dims: self.block.dims(),
        }
    }

    fn time(&self) -> f64 {
        self.block.steps() as f64
    }

    fn dt(&self) -> f64 {
        1.0
    }

    fn clear_forces(&mut self) {
        // Zero only the rows the last spreading touched.
        let [nx, ny, _] = self.block.dims();
        match self.touched.take() {
            Some((zr, yr)) => {
                let field = self.block.fields_mut().force_in_rows_mut(0..0, 0..0);
                // the planes in parallel (zeros: no order to keep)
                field[zr.start * nx * ny..zr.end * nx * ny]
                    .par_chunks_mut(nx * ny)
                    .for_each(|plane| plane[yr.start * nx..yr.end * nx].fill([0.0; 3]));
            }
            None => {
                self.block
                    .fields_mut()
                    .force_in_rows_mut(0..0, 0..0)
                    .fill([0.0; 3]);
            }
        }
        self.touched = Some((0..0, 0..0));
    }

    fn couple(&mut self, kernel: &dyn DeltaKernel, points: &[DVec3]) {
        let mut st = std::mem::take(&mut self.coupled);
        self.grid().stencils(kernel, points, &mut st);
        self.coupled = st;
    }

    fn spread_coupled(&mut self, forces: &[DVec3]) {
        let stencils = std::mem::take(&mut self.coupled);
        self.spread_stencils(&stencils, forces);
        self.coupled = stencils;
    }

    fn step(&mut self) -> Result<(), CoreError> {
        // with the stencils' demand, the velocities of the rows spread on (the rows the
        // stencils' sites lie in; all rows where that is not tracked) and of
        // `STENCIL_MARGIN` rows around them (a predictor's stencils, at the nodes moved
        // by a fraction of a spacing)
        let rows = match self.demand {
            VelocityDemand::Everywhere => None,
            VelocityDemand::Stencils => self.touched.clone().map(|(z, y)| {
                let [_, ny, nz] = self.block.dims();
                let grow = |r: std::ops::Range<usize>, n: usize| {
                    if r.is_empty() {
                        r
                    } else {
                        r.start.saturating_sub(STENCIL_MARGIN)..(r.end + STENCIL_MARGIN).min(n)
                    }
                };
                (grow(z, nz), grow(y, ny))
            }),
        };
        self.stored = rows.clone();
        self.block.fields_mut().set_velocity_rows(rows);
        self.block.step();
        if let Some((hold, sites)) = &mut self.hold {
            let block = &self.block;
            let drho = hold.after_step(block.steps(), sites.len() as f64, || block.ordered_mass());
            if drho != 0.0 {
                self.block.add_rest_density(sites, drho);
            }
        }
        Ok(())
    }

    fn interpolate_coupled(&self, out: &mut [DVec3]) {
        let stencils = &self.coupled;
        if self.stored_covers(stencils) {
            capflow_core::stencil::interpolate(stencils, self.block.fields().velocity(), out);
        } else {
            capflow_core::stencil::interpolate(stencils, &self.recomputed_velocity(), out);
        }
    }

    fn interpolate(&self, kernel: &dyn DeltaKernel, points: &[DVec3], out: &mut [DVec3]) {
        if self.stored_covers_points(kernel.half_width(), points) {
            self.grid()
                .interpolate_at(kernel, points, self.block.fields().velocity(), out);
        } else {
            self.grid()
                .interpolate_at(kernel, points, &self.recomputed_velocity(), out);
        }
    }

    fn interpolate_heun(
        &self,
        kernel: &dyn DeltaKernel,
        points: &[DVec3],
        dt: f64,
        out: HeunReads<'_>,
    ) {
        let stencils = &self.coupled;
        if self.stored_covers(stencils) {
            // one pass over the stored velocities
            self.grid().interpolate_heun(
                kernel,
                stencils,
                points,
                dt,
                self.block.fields().velocity(),
                HeunReads {
                    velocities: &mut *out.velocities,
                    predicted: &mut *out.predicted,
                    predicted_velocities: &mut *out.predicted_velocities,
                },
            );
            if !self.stored_covers_points(kernel.half_width(), out.predicted) {
                // a predicted stencil reaches beyond the stored rows: its reads again,
                // as `interpolate` takes them
                self.interpolate(kernel, out.predicted, out.predicted_velocities);
            }
        } else {
            // the stencils reach beyond the stored rows: the three calls
            capflow_core::fluid::heun_reads_in_turn(self, kernel, points, dt, out);
        }
    }

    fn set_velocity_demand(&mut self, demand: VelocityDemand) {
        self.demand = demand;
    }

    fn diagnostics(&self) -> FluidDiagnostics {
        let n = self.block.dims();
        let mut momentum = [0.0; 3];
        for z in 0..n[2] {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let (rho, u) = self.block.moments(x, y, z);
                    for a in 0..3 {
                        momentum[a] += rho * u[a];
                    }
                }
            }
        }
        FluidDiagnostics {
            mass: self.block.mass(),
            momentum,
            max_mach: self.max_mach(),
        }
    }

    /// From the stored velocity field alone (the velocities of Eq. 27 that the last
    /// collision computed): what the diagnostics give, without their sums over every
    /// site's populations (one thread's pass over the lattice per sample: a fifth of
    /// the demo run's wall time when the run sampled the whole diagnostics).
    fn max_mach(&self) -> f64 {
        let fold = |v: &[[f64; 3]]| {
            v.iter().fold(0.0f64, |m, u| {
                m.max(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
            })
        };
        let max_u2 = if self.stored.is_none() {
            fold(self.block.fields().velocity())
        } else {
            fold(&self.recomputed_velocity())
        };
        (max_u2 / CS2).sqrt()
    }

    fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        if let Some((hold, _)) = &self.hold {
            hold.checkpoint(out)?;
        }
        self.block.checkpoint(out)
    }

    fn restore(&mut self, input: &mut dyn std::io::Read) -> std::io::Result<()> {
        // the controller is read first and kept only if the block restores too (a
        // failed block restore leaves the block as it was)
        let hold = match &self.hold {
            Some(_) => Some(FaceMass::restore(input)?),
            None => None,
        };
        self.block.restore(input)?;
        if let (Some(h), Some((held, _))) = (hold, &mut self.hold) {
            *held = h;
        }
        self.touched = None;
        // the stored field is as it was saved, which may have been after a step that
        // stored some rows only (not recorded: whole-field reads before the next step
        // recompute it)
        self.stored = (self.block.steps() > 0).then_some((0..0, 0..0));
        Ok(())
    }
}

/// The (z, y) rows of point `k`'s first and last stencil sites (z-major: on axes that
/// do not wrap, the rows it spans); `None` for a stencil without sites.
fn first_and_last_rows(stencils: &Stencils, k: usize) -> Option<((usize, usize), (usize, usize))> {
    let (x, y, z) = (
        stencils.axis(k, 0).0,
        stencils.axis(k, 1).0,
        stencils.axis(k, 2).0,
    );
    if x.is_empty() {
        return None;
    }
    let ends = |a: &[u32]| Some((*a.first()? as usize, *a.last()? as usize));
    let ((z0, z1), (y0, y1)) = (ends(z)?, ends(y)?);
    Some(((z0, y0), (z1, y1)))
}

/// Rows stored around the stencils' rows under [`VelocityDemand::Stencils`]: a node
/// moves by a small fraction of a spacing per step (the Mach limit), so that the
/// stencils of a predictor's positions lie within one row of the step's own.
const STENCIL_MARGIN: usize = 1;

impl<S: Storage, B: Lattice> UniformSolver<S, B> {
    /// Whether every site of `stencils` lies in the rows whose stored velocities are
    /// current.
    fn stored_covers(&self, stencils: &Stencils) -> bool {
        let Some((zr, yr)) = &self.stored else {
            return true;
        };
        (0..stencils.len()).all(|k| match first_and_last_rows(stencils, k) {
            Some(((za, ya), (zb, yb))) => {
                zr.contains(&za) && zr.contains(&zb) && yr.contains(&ya) && yr.contains(&yb)
            }
            None => true,
        })
    }

    /// Whether the stencils of a kernel of half-width `h` at `points` lie in the rows
    /// whose stored velocities are current (the nodes floor(q) - h + 1 ..= floor(q) + h
    /// of `UniformGrid::for_stencil` along y and z, clipped to the block).
    fn stored_covers_points(&self, h: usize, points: &[DVec3]) -> bool {
        let Some((zr, yr)) = &self.stored else {
            return true;
        };
        let [_, ny, nz] = self.block.dims();
        let h = h as i64;
        let inside = |q: f64, r: &std::ops::Range<usize>, n: usize| {
            let base = q.floor() as i64;
            let (lo, hi) = ((base - h + 1).max(0), (base + h).min(n as i64 - 1));
            lo > hi || (lo >= r.start as i64 && hi < r.end as i64)
        };
        points.iter().all(|p| {
            let q = *p - self.origin;
            inside(q.z, zr, nz) && inside(q.y, yr, ny)
        })
    }

    /// The velocity of every site from the populations (the fallback of a whole-field
    /// read after a step that stored the stencils' rows only).
    fn recomputed_velocity(&self) -> Vec<[f64; 3]> {
        let [nx, ny, nz] = self.block.dims();
        (0..nz)
            .into_par_iter()
            .flat_map_iter(|z| {
                (0..ny).flat_map(move |y| (0..nx).map(move |x| self.block.moments(x, y, z).1))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use capflow_core::{FlowSpec, KernelSpec};

    const RATE: f64 = 0.001;
    const XI: f64 = 2.0;

    fn solver<S: Storage>() -> UniformSolver<S> {
        let ctx = BuildContext {
            strain_rate: RATE,
            modulus: 1.0,
        };
        let flow = capflow_flows::PlanarFlowSpec { xi: XI }
            .build(&ctx)
            .unwrap();
        UniformSolver::<S>::new(
            &GridSetup {
                dims: [14, 12, 10],
                tau: 0.8,
                r0_cells: 4.0,
            },
            Collision::Trt { magic: 0.1875 },
            AxisBoundary::Velocity,
            flow,
        )
    }

    fn kernels() -> Vec<(&'static str, Box<dyn DeltaKernel>)> {
        let ctx = BuildContext::default();
        vec![
            (
                "cosine",
                capflow_kernels::CosineSpec {}.build(&ctx).unwrap(),
            ),
            (
                "peskin4",
                capflow_kernels::Peskin4Spec {}.build(&ctx).unwrap(),
            ),
            ("roma3", capflow_kernels::Roma3Spec {}.build(&ctx).unwrap()),
            (
                "linear2",
                capflow_kernels::Linear2Spec {}.build(&ctx).unwrap(),
            ),
        ]
    }

    const POINTS: [DVec3; 3] = [
        DVec3::new(0.3, -1.7, 0.45),
        DVec3::new(-2.25, 1.0, -0.6),
        DVec3::new(1.5, 0.5, 0.5),
    ];

    /// Spreading (Eq. 22) conserves the total force for every kernel (partition of
    /// unity), and the spread field is the same whatever the order of later calls.
    #[test]
    fn spreading_conserves_force() {
        let forces = [
            DVec3::new(1e-4, -2e-4, 3e-5),
            DVec3::new(-5e-5, 1e-5, 2e-4),
            DVec3::new(7e-5, 7e-5, -1e-4),
        ];
        let total: DVec3 = forces.iter().sum();
        for (name, k) in kernels() {
            let mut s = solver::<f64>();
            s.clear_forces();
            s.spread(&*k, &POINTS, &forces);
            let field = s.block.fields().force().unwrap();
            let sum = field
                .iter()
                .fold(DVec3::ZERO, |acc, f| acc + DVec3::from_array(*f));
            assert!(
                (sum - total).length() < 1e-18,
                "{name}: spread {sum} vs {total}"
            );
        }
    }

    /// Interpolation (Eq. 25) of the imposed linear flow: exact (1e-15) for kernels with
    /// an exact first moment; within the cosine kernel's first-moment error,
    /// |G| 0.021 sqrt(3), for the seed's kernel.
    #[test]
    fn interpolation_of_a_linear_flow() {
        let exact = capflow_flows::GeneralPlanarFlow::new(RATE, XI * RATE);
        for (name, k) in kernels() {
            let s = solver::<f64>();
            let mut out = [DVec3::ZERO; 3];
            s.interpolate(&*k, &POINTS, &mut out);
            for (p, u) in POINTS.iter().zip(out) {
                let want = exact.velocity(*p, 0.0);
                let err = (u - want).length();
                if k.properties().first_moment {
                    assert!(err < 1e-15, "{name} at {p}: {u} vs {want}");
                } else {
                    let bound = (1.0 + XI) * RATE * 0.0215 * 3f64.sqrt();
                    assert!(err < bound, "{name} at {p}: error {err} above {bound}");
                }
            }
        }
    }

    /// A kernel wider than the built-in ones (6 points, phi(r) = (1 + cos(pi r / 3)) / 6,
    /// a partition of unity: six cosines a sixth of a turn apart sum to zero) goes
    /// through the stencils: spreading conserves the force to round-off, and the
    /// interpolated linear flow is G (p - m(p)) to round-off (1e-12 of the speed), m the
    /// kernel's own first moment per axis, as Eq. (25) says it must be.
    #[test]
    fn a_six_point_kernel_goes_through_the_stencils() {
        #[derive(Debug)]
        struct Cos6;
        impl DeltaKernel for Cos6 {
            fn half_width(&self) -> usize {
                3
            }
            fn weight(&self, r: f64) -> f64 {
                if r.abs() < 3.0 {
                    (1.0 + (std::f64::consts::PI * r / 3.0).cos()) / 6.0
                } else {
                    0.0
                }
            }
            fn properties(&self) -> capflow_core::KernelProperties {
                capflow_core::KernelProperties {
                    even_odd: true,
                    first_moment: false,
                    sum_of_squares: None,
                    membrane_number_limit: 0.1,
                }
            }
        }
        let k = Cos6;
        let mut s = solver::<f64>();
        let f = DVec3::new(1e-4, -2e-4, 3e-5);
        s.spread(&k, &POINTS, &[f; 3]);
        let total = s
            .block()
            .fields()
            .force()
            .unwrap()
            .iter()
            .fold(DVec3::ZERO, |t, v| t + DVec3::from_array(*v));
        assert!((total - 3.0 * f).length() < 1e-18, "{total} vs {}", 3.0 * f);
        let s = solver::<f64>();
        let mut out = [DVec3::ZERO; 3];
        s.interpolate(&k, &POINTS, &mut out);
        let exact = capflow_flows::GeneralPlanarFlow::new(RATE, XI * RATE);
        for (p, u) in POINTS.iter().zip(out) {
            // the first moment along each axis, sum_j (x - j) phi(x - j) (node offsets)
            let m = DVec3::from_array([0, 1, 2].map(|a| {
                let rel = p[a] - s.origin[a];
                (-4..=4)
                    .map(|j| {
                        let d = rel - (rel.floor() + j as f64);
                        d * k.weight(d)
                    })
                    .sum::<f64>()
            }));
            let want = exact.velocity(*p - m, 0.0);
            assert!(
                (u - want).length() < 1e-12 * want.length(),
                "at {p}: {u} vs {want}"
            );
        }
    }

    /// The plugin runs the in-place block, periodic or with Zou-He faces: the same
    /// velocities as the two-array solver, bit for bit (f32 storage: to f32 round-off,
    /// 1e-6 of the largest velocity: 16 f32 ulps), and the same total mass as the face
    /// mass correction measures it, through spreading, 140 steps (two of the
    /// correction's measurements) and a checkpoint taken after an odd step between them;
    /// the layout counts one array.
    #[test]
    fn in_place_same_as_two_arrays() {
        fn run<S: Storage>(boundary: AxisBoundary) {
            let k = capflow_kernels::CosineSpec {}
                .build(&BuildContext::default())
                .unwrap();
            let ctx = BuildContext {
                strain_rate: RATE,
                modulus: 1.0,
            };
            let flow = || {
                capflow_flows::PlanarFlowSpec { xi: XI }
                    .build(&ctx)
                    .unwrap()
            };
            let grid = GridSetup {
                dims: [14, 12, 10],
                tau: 0.8,
                r0_cells: 4.0,
            };
            let collision = Collision::Trt { magic: 0.1875 };
            let mut ab = UniformSolver::<S>::new(&grid, collision, boundary, flow());
            type InPlace<S> = UniformSolver<S, InPlaceBlock<S>>;
            let mut aa = InPlace::<S>::new_in_place(&grid, collision, boundary, flow());
            let forcing = |s: &mut dyn FluidSolver, step: usize| {
                s.clear_forces();
                let f = DVec3::new(1e-4, 0.0, -1e-4) * (1.0 + step as f64);
                s.spread(&*k, &POINTS, &[f; 3]);
                s.step().unwrap();
            };
            let bits = |s: &dyn FluidSolver| {
                let mut out = [DVec3::ZERO; 3];
                s.interpolate(&*k, &POINTS, &mut out);
                out.map(|u| u.to_array().map(f64::to_bits))
            };
            let mut saved = Vec::new();
            // past two of the face mass correction's measurements (every 64 steps)
            for step in 0..140 {
                forcing(&mut ab, step);
                forcing(&mut aa, step);
                if S::NAME == "f32" && crate::isa::has_avx2() {
                    // f32 arithmetic in eight-site groups, placed differently at the
                    // row ends by the two blocks: the same to f32 round-off
                    let (p, q) = (bits(&ab), bits(&aa));
                    let vals = |b: &[[u64; 3]; 3]| {
                        b.iter()
                            .flatten()
                            .map(|v| f64::from_bits(*v))
                            .collect::<Vec<_>>()
                    };
                    let (p, q) = (vals(&p), vals(&q));
                    // relative to the largest velocity component (f32 round-off is
                    // relative to the flow's scale, not to each small component)
                    let scale = p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    for (a, b) in p.iter().zip(&q) {
                        assert!((a - b).abs() <= 1e-6 * scale, "step {step}: {a} vs {b}");
                    }
                } else {
                    assert_eq!(bits(&ab), bits(&aa), "step {step} {boundary:?}");
                }
                assert_eq!(
                    ab.block().fields().velocity().len(),
                    aa.block().fields().velocity().len()
                );
                // the mass the correction measures, in one order for both blocks
                let (ma, mb) = (ab.block().ordered_mass(), aa.block().ordered_mass());
                if S::NAME == "f64" {
                    assert_eq!(ma.to_bits(), mb.to_bits(), "step {step}: mass");
                } else {
                    assert!((ma - mb).abs() < 1e-9 * ma, "step {step}: {ma} vs {mb}");
                }
                if step == 100 {
                    aa.checkpoint(&mut saved).unwrap();
                }
            }
            let mut again = InPlace::<S>::new_in_place(&grid, collision, boundary, flow());
            again.restore(&mut saved.as_slice()).unwrap();
            for step in 101..140 {
                forcing(&mut again, step);
            }
            assert_eq!(bits(&again), bits(&aa), "after restore");
            // the two-array block's checkpoint restores too, the layout converted (a
            // run continues on either block)
            let mut other = Vec::new();
            ab.checkpoint(&mut other).unwrap();
            again.restore(&mut other.as_slice()).unwrap();
            assert!(
                population_bits(again.block()) == population_bits(ab.block()),
                "from the two-array block's checkpoint"
            );
            // a cut checkpoint is refused
            assert!(again.restore(&mut &other[..other.len() / 2]).is_err());
        }
        for boundary in [AxisBoundary::Periodic, AxisBoundary::Velocity] {
            run::<f64>(boundary);
            run::<f32>(boundary);
        }
        let spec = UniformLbmSpec {
            collision: CollisionChoice::Trt,
            magic: default_magic(),
            precision: Precision::F64,
            boundary: Faces::Periodic,
            face_mass_correction: true,
        };
        let grid = GridSetup {
            dims: [10, 10, 10],
            tau: 0.8,
            r0_cells: 4.0,
        };
        for boundary in [Faces::Periodic, Faces::ZouHe] {
            let spec = UniformLbmSpec {
                boundary,
                face_mass_correction: true,
                ..spec.clone()
            };
            let one = spec.layout(&grid).unwrap().bytes;
            let two = 1000 * spec.choices(&grid).unwrap().bytes_per_site();
            if crate::isa::has_avx2() {
                assert_eq!(two - one, 1000 * 19 * 8, "one array fewer: {one} vs {two}");
            }
        }
    }

    /// A checkpoint restores every bit: interrupted and uninterrupted runs agree, for
    /// f64 and f32 storage; a checkpoint of another storage is refused.
    #[test]
    fn checkpoint_restores_every_bit() {
        fn run<S: Storage>() {
            let k = capflow_kernels::CosineSpec {}
                .build(&BuildContext::default())
                .unwrap();
            let forcing = |s: &mut UniformSolver<S>| {
                s.clear_forces();
                s.spread(&*k, &POINTS, &[DVec3::new(1e-4, 0.0, -1e-4); 3]);
                s.step().unwrap();
            };
            // the checkpoint between two measurements of the face mass correction
            let mut a = solver::<S>();
            (0..100).for_each(|_| forcing(&mut a));
            let mut saved = Vec::new();
            a.checkpoint(&mut saved).unwrap();
            (0..40).for_each(|_| forcing(&mut a));
            let mut b = solver::<S>();
            b.restore(&mut saved.as_slice()).unwrap();
            assert_eq!(b.time(), 100.0);
            (0..40).for_each(|_| forcing(&mut b));
            let (mut ea, mut eb) = (Vec::new(), Vec::new());
            a.checkpoint(&mut ea).unwrap();
            b.checkpoint(&mut eb).unwrap();
            assert!(ea == eb, "{}: restored run differs", S::NAME);
        }
        run::<f64>();
        run::<f32>();
        let mut saved = Vec::new();
        solver::<f64>().checkpoint(&mut saved).unwrap();
        assert!(solver::<f32>().restore(&mut saved.as_slice()).is_err());
        assert!(
            solver::<f64>().restore(&mut &saved[..100]).is_err(),
            "a truncated checkpoint is refused"
        );
    }

    /// The face mass correction ([`FaceMass`]): with Zou-He faces in a rotation-dominated
    /// flow (Xi = 5, s = 0.002 per step, 16^3) the empty box's mass falls at a steady
    /// rate without it (the faces' truncation defect, 2.2e-5 of the mass per step), and
    /// with it settles at a constant offset (-2.7e-3: an interval's defect over the
    /// share of the mass given back that stays, 0.53) with no trend: over the last 320 of
    /// 1280 steps it moves by 6e-6 of what it loses uncorrected (asserted below 1 %), on
    /// either block.
    #[test]
    fn face_mass_correction_holds_the_mass() {
        fn run<B: Lattice>(make: impl Fn() -> UniformSolver<f64, B>, hold: bool) -> Vec<f64> {
            let mut s = make().with_face_mass_correction(hold);
            assert_eq!(s.face_mass_correction(), hold);
            let m0 = s.block().ordered_mass();
            (0..20)
                .map(|_| {
                    (0..64).for_each(|_| s.step().unwrap());
                    (s.block().ordered_mass() - m0) / m0
                })
                .collect()
        }
        let grid = GridSetup {
            dims: [16; 3],
            tau: 0.8,
            r0_cells: 4.0,
        };
        let flow = || {
            let ctx = BuildContext {
                strain_rate: 0.002,
                modulus: 1.0,
            };
            capflow_flows::PlanarFlowSpec { xi: 5.0 }
                .build(&ctx)
                .unwrap()
        };
        let trt = Collision::Trt { magic: 0.1875 };
        let two = || UniformSolver::<f64>::new(&grid, trt, AxisBoundary::Velocity, flow());
        let one = || {
            UniformSolver::<f64, InPlaceBlock<f64>>::new_in_place(
                &grid,
                trt,
                AxisBoundary::Velocity,
                flow(),
            )
        };
        let free = run(two, false);
        let d = -free[19] / 1280.0;
        assert!(d > 5e-6, "the uncorrected defect per step: {d:e}");
        assert!(
            free.windows(2).all(|w| w[1] < w[0]),
            "a steady loss: {free:?}"
        );
        for held in [run(two, true), run(one, true)] {
            // the offset that holds: an interval's defect over the share of the mass
            // given back that stays (measured 0.53: the rest leaves through the faces
            // again), 2.7e-3 here
            let bound = 3.0 * FaceMass::EVERY as f64 * d;
            assert!(
                held.iter().all(|v| v.abs() < bound),
                "{held:?} against {bound:e}"
            );
            let trend = (held[19] - held[14]).abs();
            assert!(trend < 0.01 * (free[14] - free[19]), "trend {trend:e}");
        }
    }

    /// Diagnostics: the imposed flow's largest speed at the box corners, as a Mach number.
    #[test]
    fn diagnostics_report_the_corner_mach_number() {
        let s = solver::<f64>();
        let d = s.diagnostics();
        let corner = DVec3::new(6.5, 5.5, 4.5);
        let want = capflow_flows::GeneralPlanarFlow::new(RATE, XI * RATE)
            .velocity(corner, 0.0)
            .length()
            / CS2.sqrt();
        assert!(
            (d.max_mach - want).abs() < 1e-12 * want,
            "{} vs {want}",
            d.max_mach
        );
    }
}
