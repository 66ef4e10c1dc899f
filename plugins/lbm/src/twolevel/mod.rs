//! The seed's two-level lattice (section 2.2.2): a fine block around the capsule inside
//! a coarse block that fills the box, lattice ratio 2 (dx_c = 2 dx_f), registered as the
//! fluid-solver plugin `type = "lbm_two_level"`.
//!
//! # Scaling
//! Acoustic scaling: dt_c = 2 dt_f, so lattice velocities are the same on both grids,
//! and the same physical viscosity needs tau_f = 1/2 + 2 (tau_c - 1/2) (seed, after Eq.
//! 20). The coarse block advances once per two fine steps; the engine sees fine steps
//! only, and body forces live on the fine block (the coupling grid).
//!
//! # Interface (vertex-based, after Dupuis & Chopard 2003 and Yu, Mei & Shyy 2002)
//! The grids overlap: the fine block's surface nodes coincide with coarse nodes at
//! every second fine node (the block spans coarse nodes `c0 ..= c0 + k` along each axis,
//! `2 k + 1` fine nodes). Per coarse step, t -> t + 1:
//!
//! 1. the coarse block steps (its nodes inside the fine block hold values restricted from
//!    the fine block at t, so the coarse nodes on the interface pull fine-resolved data);
//! 2. the fine block steps to t + 1/2 from its surface nodes set from the coarse
//!    interface nodes at t;
//! 3. the fine surface nodes are set from the mean of the coarse interface states at t
//!    and t + 1 (linear in time, second order), and the fine block steps to t + 1;
//! 4. restriction: every coarse node strictly inside the fine block is set from its
//!    coincident fine node, and the fine surface from the coarse interface at t + 1.
//!
//! Coarse to fine (Dupuis & Chopard): the coarse interface node's state crosses as its
//! density, velocity and *pre-collision* non-equilibrium populations f_i - f_eq_i (what
//! its last step pulled), interpolated along the surface with the cubic four-point rule
//! (-1, 9, 9, -1)/16 (a tensor product on the faces), and the fine surface node receives
//! f_eq(rho, u) plus that non-equilibrium part rescaled by the relaxation times: the
//! first-order part is tau times the gradient in lattice units (half on the fine grid),
//! and the fine node stores it after its own collision, (1 - 1/tau_f) of it, so the even
//! part is multiplied by (tau_f - 1) / (2 tau_c) and the odd part by
//! (tau_f- - 1) / (2 tau_c-) with the odd relaxation times (TRT; the same for BGK).
//! Taking the pre-collision part keeps the factor finite at tau_c = 1 (tau_f = 3/2, the
//! validation runs' choice), where the post-collision part that the arrays hold
//! vanishes. Edges and corners of the block need no special case.
//!
//! Fine to coarse, the coarse node takes the equilibrium of the fine node's density and
//! velocity and keeps its own non-equilibrium part: the fine solution sets the conserved
//! moments, the coarse lattice the non-equilibrium part that belongs to its spacing
//! (`Interface::restrict`, twolevel/interface.rs).
//!
//! Measured against the alternatives (docs/lbm.md): linear interpolation along the
//! surface left a Taylor-Green vortex of 24 coarse nodes per wavelength 7 times less
//! accurate than the uniform coarse lattice; rebuilding the coarse non-equilibrium part
//! at restriction from the fine velocity gradient fed back a linearly growing error; and
//! a regularised surface state built from the finite-difference velocity gradient
//! instead of the coarse populations (first order only) missed the lattice's
//! higher-order non-equilibrium terms (a capsule's D_xy 0.26 % off the uniform lattice's
//! against 0.004 %, and twice the uniform error for BGK at tau_f = 3/2).
//!
//! Memory: both blocks run in place (the AA pattern, [`crate::InPlaceBlock`]) where the
//! vector kernel runs, on two arrays otherwise ([`FineLattice`], [`CoarseLattice`]: the
//! interface sets and reads populations by position, so either gives the same bits in
//! f64, tested; with f32 storage the in-place block rounds its rebuilt Zou-He
//! populations to f32 before colliding them, a round-off difference). The coarse
//! interface state is captured before the coarse step from what the step will pull (the
//! in-place layout keeps no pre-collision state after it), the same values that step 1
//! below names.
//!
//! Mass: the vertex exchange moves values, not fluxes, so by itself it conserves mass
//! only to the order of the interpolation (measured: 2.5e-7 of the mass per 1000 fine
//! steps in the Taylor-Green test). The solver books every transfer that changes the
//! total (the fine inner nodes' exchange with the surface, and the coarse streaming
//! between nodes of different volume, see [`TwoLevelSolver::mass`]) and at the end of
//! each coarse step gives the sum back over the block's coarse surface nodes, as the
//! same density change on each (rest populations only). Mass then holds to round-off;
//! the correction is a global one at the interface, not a conservative flux exchange
//! (a local, per-node give-back was tried and is wrong: the booked terms cancel only in
//! total, and their local sums are O(rho u) — it put a 1.6e-2 error into the imposed
//! flow). Momentum is conserved to the order of the interpolation.
//!

mod fine;
mod interface;
mod mass;
mod nest;
mod restrict;

pub use fine::{CoarseLattice, FineLattice};

use crate::block::UniformBlock;
use crate::boundary::AxisBoundary;
use crate::collision::Collision;
use crate::d3q19::{CS2, Q};
use crate::options::{default_magic, Choices, CollisionChoice, Faces, Precision};
use crate::storage::Storage;
use crate::twolevel::interface::{Interface, Level};
use crate::twolevel::mass::MassBook;
use crate::twolevel::nest::Nest;
use crate::uniform::{Lattice, UniformSolver};
use capflow_core::glam::{DMat3, DVec3};
use capflow_core::{
    BlockLayout, BuildContext, CoreError, DeltaKernel, Family, FlowField, FluidDiagnostics,
    FluidLayout, FluidSolver, FluidSpec, GridGeometry, GridSetup, HeunReads, PluginDescriptor,
    VelocityDemand,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The imposed flow seen from a grid whose lattice units are `scale` coupling-grid units
/// in length and in time (the wrapped flow counts coupling-grid steps: [`capflow_core::
/// InSteps`]).
#[derive(Debug)]
struct Scaled {
    flow: Arc<dyn FlowField>,
    scale: f64,
}

impl FlowField for Scaled {
    fn velocity(&self, x: DVec3, t: f64) -> DVec3 {
        self.flow.velocity(x * self.scale, t * self.scale)
    }
    fn gradient(&self, x: DVec3, t: f64) -> DMat3 {
        self.flow.gradient(x * self.scale, t * self.scale) * self.scale
    }
    fn steady(&self) -> bool {
        self.flow.steady()
    }
    fn planar(&self) -> bool {
        self.flow.planar()
    }
}

/// Wall time the two-level steps spent in each part since [`TwoLevelSolver::take_times`]
/// last read them (seconds), for `capflow bench two-level`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TwoLevelTimes {
    /// Fine steps timed.
    pub steps: u64,
    /// The coarse block's steps (every other fine step).
    pub coarse: f64,
    /// The fine block's steps.
    pub fine: f64,
    /// The interface: the coarse state on the block's faces at the next level, and the
    /// fine surface nodes set from it (time and space interpolation).
    pub interface: f64,
    /// The coarse nodes inside the block set from the fine ones (restriction).
    pub restrict: f64,
    /// Mass bookkeeping: the coarse and fine link defects, their reflux and the face
    /// correction.
    pub mass: f64,
}

impl TwoLevelTimes {
    /// The sum of the parts.
    pub fn total(&self) -> f64 {
        self.coarse + self.fine + self.interface + self.restrict + self.mass
    }
}

/// The coarse and fine block of the two-level lattice, in the coupling grid's (fine)
/// lattice units.
#[derive(Debug)]
pub struct TwoLevelSolver<
    S: Storage,
    B: FineLattice = UniformBlock<S>,
    C: CoarseLattice = UniformBlock<S>,
> {
    fine: UniformSolver<S, B>,
    coarse: C,
    /// Where the fine block sits in the coarse one.
    nest: Nest,
    /// The exchange between the blocks.
    iface: Interface,
    /// The mass bookkeeping of the exchange and of the outer faces.
    book: MassBook,
    /// Fine steps since the last coarse step (0 or 1).
    phase: u8,
    /// Wall time by part ([`TwoLevelTimes`]); not state.
    times: TwoLevelTimes,
}

impl<S: Storage, B: FineLattice, C: CoarseLattice> TwoLevelSolver<S, B, C> {
    /// A coarse block of `coarse_dims` nodes with a fine block of `k` coarse spacings
    /// (`2 k + 1` fine nodes) per axis at its centre, fine relaxation time `tau_fine`,
    /// the outer faces `boundary` (Zou-He driven by `flow`, or periodic), initialised to
    /// `flow`. `flow` is in fine lattice units with its origin at the box centre, which
    /// must then be a coarse node: `coarse_dims - 1 - k` even on every axis.
    pub fn new(
        coarse_dims: [usize; 3],
        k: [usize; 3],
        tau_fine: f64,
        collision: Collision,
        boundary: AxisBoundary,
        flow: Box<dyn FlowField>,
    ) -> Result<Self, CoreError> {
        if !(tau_fine > 0.5 && tau_fine.is_finite()) {
            return Err(CoreError::bad(
                "tau",
                format!("must exceed 1/2 (got {tau_fine})"),
            ));
        }
        let mut c0 = [0; 3];
        for a in 0..3 {
            let (nc, ka) = (coarse_dims[a], k[a]);
            if ka < 2 || ka + 5 > nc || (nc - 1 - ka) % 2 != 0 {
                return Err(CoreError::bad(
                    "fine_block",
                    format!("a fine block of {ka} coarse spacings does not sit centred in {nc} coarse nodes with 2 to spare on each side"),
                ));
            }
            c0[a] = (nc - 1 - ka) / 2;
        }
        let flow: Arc<dyn FlowField> = Arc::from(flow);
        let tau_c = 0.5 + 0.5 * (tau_fine - 0.5);
        let centre_c = coarse_dims.map(|n| (n - 1) as f64 / 2.0);
        let mut coarse = C::driven_block(
            coarse_dims,
            tau_c,
            collision,
            boundary,
            Box::new(Scaled {
                flow: flow.clone(),
                scale: 2.0,
            }),
            centre_c,
        );
        // the coarse velocities are read from the populations (the interface, the
        // diagnostics), the stored field only before the first step: the steps store none
        coarse.fields_mut().set_velocity_rows(Some((0..0, 0..0)));
        let m = k.map(|v| 2 * v + 1);
        let centre_f = k.map(|v| v as f64);
        let fine = B::driven_block(
            m,
            tau_fine,
            collision,
            AxisBoundary::Interface,
            Box::new(Scaled { flow, scale: 1.0 }),
            centre_f,
        );
        let nest = Nest { c0, k };
        let iface = Interface::new(nest);
        let book = MassBook::new(nest, &coarse, &fine, iface.surface());
        let mut s = Self {
            fine: UniformSolver::on(fine),
            coarse,
            nest,
            iface,
            book,
            phase: 0,
            times: TwoLevelTimes::default(),
        };
        s.iface.capture(&s.coarse, false);
        s.iface.set_surface(&s.coarse, s.fine.block_mut());
        s.set_face_mass_correction(true);
        Ok(s)
    }

    /// Set both blocks from `state(x) = (rho, u, grad u)` at position `x` relative to
    /// the box centre, all in fine lattice units (as [`UniformBlock::initialise`]).
    pub fn initialise(&mut self, state: impl Fn(DVec3) -> (f64, [f64; 3], [[f64; 3]; 3])) {
        let k = self.nest.k;
        let nc = self.coarse.dims();
        self.coarse.initialise_with(&|c| {
            let x = DVec3::from_array([0, 1, 2].map(|a| 2.0 * c[a] as f64 - (nc[a] - 1) as f64));
            let (rho, u, g) = state(x);
            (rho, u, g.map(|r| r.map(|v| 2.0 * v)))
        });
        self.fine.block_mut().initialise_with(&|p| {
            state(DVec3::from_array(
                [0, 1, 2].map(|a| p[a] as f64 - k[a] as f64),
            ))
        });
        self.phase = 0;
        self.iface.capture(&self.coarse, false);
        self.iface.set_surface(&self.coarse, self.fine.block_mut());
    }

    /// Switch the mass correction at the interface on (the default) or off: at the end
    /// of each coarse step the mass that the exchange made or lost (every transfer
    /// between the blocks and between coarse nodes of different volume, booked as it
    /// happens) is given back over the block's coarse surface nodes.
    pub fn set_mass_correction(&mut self, on: bool) {
        self.book.set_on(on);
    }

    /// Hold the total mass against the outer velocity faces' defect (the default; see
    /// [`crate::FaceMass`]) or not. The mass held is the current one.
    pub fn set_face_mass_correction(&mut self, on: bool) {
        let (nest, coarse, fine) = (self.nest, &self.coarse, self.fine.block());
        self.book
            .set_face_hold(on, coarse, || mass_of(nest, coarse, fine));
    }

    /// Whether the total mass is held against the outer velocity faces' defect.
    pub fn face_mass_correction(&self) -> bool {
        self.book.face_hold()
    }

    /// The fine surface for after the next fine step, from the interface state at
    /// `level`: handed to the fine block, which sets each plane's surface nodes while it
    /// sweeps that plane; whether it took them. It does not where it cannot (the
    /// two-array block) or should not (a fine block holding its mass against face
    /// defects, whose correction reads the whole block after the step):
    /// [`Interface::finish_surface`] then sets them after the step.
    fn pend_surface(&mut self, level: Level) -> bool {
        self.iface
            .prepare_surface(&self.coarse, self.fine.block(), level);
        !self.fine.face_mass_correction()
            && self
                .fine
                .block_mut()
                .set_surface_after_step(self.iface.surface_values_mut())
    }

    /// The wall time by part since the last call, and the count restarted.
    pub fn take_times(&mut self) -> TwoLevelTimes {
        std::mem::take(&mut self.times)
    }

    /// The fine block (the coupling grid).
    pub fn fine(&self) -> &B {
        self.fine.block()
    }

    /// The coarse block (its nodes inside the fine block hold restricted values; its
    /// stored velocity field is the initial one: the steps store none, see
    /// [`Lattice::moments`] for the current velocities).
    pub fn coarse(&self) -> &C {
        &self.coarse
    }

    /// Coarse index of the fine block's node 0 along each axis.
    pub fn fine_offset(&self) -> [usize; 3] {
        self.nest.c0
    }

    /// The largest deviation |u - u_ref| of the velocity from `reference` (positions and
    /// time in fine lattice units, origin at the box centre), over the fine block's
    /// inner nodes and over the coarse nodes outside the block (the outer faces left
    /// out), at the current time.
    pub fn deviation_from(&self, reference: &dyn FlowField) -> (f64, f64) {
        let t = self.time();
        let fine = self.fine();
        let m = fine.dims();
        let k = self.nest.k;
        let mut inside: f64 = 0.0;
        for z in 1..m[2] - 1 {
            for y in 1..m[1] - 1 {
                for x in 1..m[0] - 1 {
                    let r = DVec3::from_array([x, y, z].map(|v| v as f64))
                        - DVec3::from_array(k.map(|v| v as f64));
                    let u = DVec3::from_array(fine.moments(x, y, z).1);
                    inside = inside.max((u - reference.velocity(r, t)).length());
                }
            }
        }
        let nc = self.coarse.dims();
        let mut outside: f64 = 0.0;
        for z in 1..nc[2] - 1 {
            for y in 1..nc[1] - 1 {
                for x in 1..nc[0] - 1 {
                    if self.nest.coarse_weight([x, y, z]) < 8.0 {
                        continue;
                    }
                    let r = DVec3::from_array(
                        [0, 1, 2].map(|a| 2.0 * [x, y, z][a] as f64 - (nc[a] - 1) as f64),
                    );
                    let u = DVec3::from_array(self.coarse.moments(x, y, z).1);
                    outside = outside.max((u - reference.velocity(r, t)).length());
                }
            }
        }
        (inside, outside)
    }

    /// Total mass in fine-cell volumes: coarse nodes weighted by
    /// `TwoLevelSolver::coarse_weight`, plus the fine nodes strictly inside the block
    /// (a partition of the box; summed in a fixed order).
    pub fn mass(&self) -> f64 {
        mass_of(self.nest, &self.coarse, self.fine.block())
    }
}

impl<S: Storage, B: FineLattice, C: CoarseLattice> FluidSolver for TwoLevelSolver<S, B, C> {
    fn geometry(&self) -> GridGeometry {
        self.fine.geometry()
    }

    fn time(&self) -> f64 {
        self.fine.time()
    }

    fn dt(&self) -> f64 {
        1.0
    }

    fn clear_forces(&mut self) {
        self.fine.clear_forces();
    }

    fn couple(&mut self, kernel: &dyn DeltaKernel, points: &[DVec3]) {
        self.fine.couple(kernel, points);
    }

    fn spread_coupled(&mut self, forces: &[DVec3]) {
        self.fine.spread_coupled(forces);
    }

    fn interpolate_coupled(&self, out: &mut [DVec3]) {
        self.fine.interpolate_coupled(out);
    }

    fn interpolate(&self, kernel: &dyn DeltaKernel, points: &[DVec3], out: &mut [DVec3]) {
        self.fine.interpolate(kernel, points, out);
    }

    fn interpolate_heun(
        &self,
        kernel: &dyn DeltaKernel,
        points: &[DVec3],
        dt: f64,
        out: HeunReads<'_>,
    ) {
        self.fine.interpolate_heun(kernel, points, dt, out);
    }

    fn set_velocity_demand(&mut self, demand: VelocityDemand) {
        self.fine.set_velocity_demand(demand);
    }

    fn step(&mut self) -> Result<(), CoreError> {
        // Body force on a surface node would be lost (the surface is overwritten from
        // the coarse block): the capsule has grown or drifted out of the fine block.
        let fields = self.fine.block().fields();
        if let Some(force) = fields.force() {
            let m = self.fine.block().dims();
            // the force read only on the surface sites of the rows it may touch
            let rows = fields.force_rows();
            if let Some(p) = self
                .iface
                .surface()
                .iter()
                .filter(|p| crate::rows::keeps(rows, p[1], p[2]))
                .find(|p| force[(p[2] * m[1] + p[1]) * m[0] + p[0]] != [0.0; 3])
            {
                return Err(CoreError::Unsupported(format!(
                    "the capsule's forces reach the fine block's surface (node {p:?} of {m:?}) at fine step {}: the block is too small for the capsule now; enlarge the fluid's `fine_block`",
                    self.fine.block().steps()
                )));
            }
        }
        // The fine surface is set right after each fine step, for the next one, so that
        // between steps the fine block (its velocity field included) is complete.
        let mut clock = std::time::Instant::now();
        // the time since the last lap, added to one part
        let mut lap = |part: &mut f64| {
            let now = std::time::Instant::now();
            *part += (now - clock).as_secs_f64();
            clock = now;
        };
        let mut t = self.times;
        let on = self.book.on();
        if self.phase == 0 {
            if on {
                self.book.coarse_defect(&self.coarse);
            }
            lap(&mut t.mass);
            // the next level from what the coarse step pulls onto the interface nodes
            // (read before it: the in-place layout keeps no pre-collision state)
            self.iface.capture(&self.coarse, true);
            lap(&mut t.interface);
            self.coarse.step();
            lap(&mut t.coarse);
            if on {
                self.book.fine_defect(self.fine.block());
            }
            lap(&mut t.mass);
            let pending = self.pend_surface(Level::Blend(0.5));
            lap(&mut t.interface);
            self.fine.step()?;
            lap(&mut t.fine);
            self.iface.finish_surface(self.fine.block_mut(), pending);
            lap(&mut t.interface);
            self.phase = 1;
        } else {
            if on {
                self.book.fine_defect(self.fine.block());
            }
            lap(&mut t.mass);
            // the surface after this step is the next level's (t + 1, which becomes the
            // current one below)
            let pending = self.pend_surface(Level::Next);
            lap(&mut t.interface);
            self.fine.step()?;
            lap(&mut t.fine);
            if on {
                self.book.give_back(&mut self.coarse);
            }
            lap(&mut t.mass);
            self.iface.restrict(self.fine.block(), &mut self.coarse);
            lap(&mut t.restrict);
            // the interface state at t + 1 starts the next coarse step
            self.iface.advance();
            self.iface.finish_surface(self.fine.block_mut(), pending);
            lap(&mut t.interface);
            self.phase = 0;
            let (nest, fine) = (self.nest, &self.fine);
            self.book
                .hold(&mut self.coarse, |c| mass_of(nest, c, fine.block()));
            lap(&mut t.mass);
        }
        t.steps += 1;
        self.times = t;
        Ok(())
    }

    fn diagnostics(&self) -> FluidDiagnostics {
        diagnostics_of(self.nest, &self.coarse, self.fine.block())
    }

    /// The diagnostics' Mach number alone: the same velocities (coarse nodes outside
    /// the fine block's inner region, the fine block's inner nodes), their planes in
    /// parallel (a maximum is exact in any order).
    fn max_mach(&self) -> f64 {
        let u2 = |u: [f64; 3]| u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
        let nc = self.coarse.dims();
        let coarse = (0..nc[2])
            .into_par_iter()
            .map(|z| {
                let mut m: f64 = 0.0;
                for y in 0..nc[1] {
                    for x in 0..nc[0] {
                        if self.nest.coarse_weight([x, y, z]) != 0.0 {
                            m = m.max(u2(self.coarse.moments(x, y, z).1));
                        }
                    }
                }
                m
            })
            .reduce(|| 0.0, f64::max);
        let fine = self.fine.block();
        let m = fine.dims();
        let inner = (1..m[2] - 1)
            .into_par_iter()
            .map(|z| {
                let mut v: f64 = 0.0;
                for y in 1..m[1] - 1 {
                    for x in 1..m[0] - 1 {
                        v = v.max(u2(fine.moments(x, y, z).1));
                    }
                }
                v
            })
            .reduce(|| 0.0, f64::max);
        (coarse.max(inner) / CS2).sqrt()
    }

    fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        out.write_all(b"CF2L")?;
        out.write_all(S::NAME.as_bytes())?;
        out.write_all(&[self.phase])?;
        self.iface.checkpoint(out)?;
        self.book.checkpoint(out)?;
        self.coarse.checkpoint(out)?;
        self.fine.checkpoint(out)
    }

    fn restore(&mut self, input: &mut dyn std::io::Read) -> std::io::Result<()> {
        let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, m.to_string());
        let mut tag = [0u8; 8];
        input.read_exact(&mut tag)?;
        if &tag[..4] != b"CF2L" || &tag[4..7] != S::NAME.as_bytes() || tag[7] > 1 {
            return Err(bad(
                "not a checkpoint of this two-level lattice and storage",
            ));
        }
        let levels = self.iface.read_levels(input)?;
        let book = self.book.read(input)?;
        // restore into a copy first, so that a failure leaves the solver as it was
        let mut coarse = self.coarse.clone();
        coarse.restore(input)?;
        self.fine.restore(input)?;
        self.coarse = coarse;
        self.book.restore_from(book);
        self.phase = tag[7];
        // the surface states follow from the cube's, as the steps computed them
        self.iface.restore_levels(levels, self.phase);
        Ok(())
    }
}

/// The densities of a block's sites, plane by plane (planes in parallel), each site's
/// populations summed in their order from +0, as [`crate::d3q19::density_momentum`]
/// sums them: the same bits as the density of [`Lattice::moments`]. A plane is read
/// population by population, each population's rows one after the other (where they
/// lie one after the other in memory: one long stream a population, not 19 short ones
/// a row: the whole mass of the seed's two blocks in 9 - 14 ms instead of 15 - 21 on one
/// Zen 5 core, docs/lbm.md).
fn densities<L: Lattice>(b: &L) -> Vec<f64> {
    let [nx, ny, nz] = b.dims();
    let mut rho = vec![0.0; nx * ny * nz];
    rho.par_chunks_mut(nx * ny)
        .enumerate()
        .for_each(|(z, plane)| {
            let mut row = vec![0.0; nx];
            for i in 0..Q {
                for (y, acc) in plane.chunks_exact_mut(nx).enumerate() {
                    b.population_row(i, y, z, 0, &mut row);
                    for (a, v) in acc.iter_mut().zip(&row) {
                        *a += v;
                    }
                }
            }
        });
    rho
}

/// The mass of [`diagnostics_of`], to the bit: the same terms added in the same order,
/// the densities found in parallel by rows ([`densities`]) instead of site by site
/// with their velocities. The outer faces' mass hold asks for it every 64 coarse steps;
/// site by site (serial) it was about a fifth of the mass book's time in the seed's
/// step.
fn mass_of<C: Lattice, B: Lattice>(nest: Nest, coarse: &C, fine: &B) -> f64 {
    let mut mass = 0.0;
    let (nc, m) = (coarse.dims(), fine.dims());
    let rho = densities(coarse);
    weighted_coarse_nodes(nest, nc, |x, y, z, w| {
        mass += w * rho[(z * nc[1] + y) * nc[0] + x];
    });
    let rho = densities(fine);
    inner_fine_nodes(m, |x, y, z| mass += rho[(z * m[1] + y) * m[0] + x]);
    mass
}

/// The first part of the box's partition that the two-level lattice's totals sum over:
/// `visit(x, y, z, w)` for every node of the coarse block (`nc` sites) with a nonzero
/// weight w ([`Nest::coarse_weight`], in fine-cell volumes), in storage order.
fn weighted_coarse_nodes(
    nest: Nest,
    nc: [usize; 3],
    mut visit: impl FnMut(usize, usize, usize, f64),
) {
    for z in 0..nc[2] {
        for y in 0..nc[1] {
            for x in 0..nc[0] {
                let w = nest.coarse_weight([x, y, z]);
                if w != 0.0 {
                    visit(x, y, z, w);
                }
            }
        }
    }
}

/// The partition's second part: `visit(x, y, z)` for the fine block's (`m` sites)
/// nodes strictly inside it, in storage order.
fn inner_fine_nodes(m: [usize; 3], mut visit: impl FnMut(usize, usize, usize)) {
    for z in 1..m[2] - 1 {
        for y in 1..m[1] - 1 {
            for x in 1..m[0] - 1 {
                visit(x, y, z);
            }
        }
    }
}

/// The mass and momentum of the two blocks in fine-cell volumes (coarse nodes weighted
/// by [`Nest::coarse_weight`], plus the fine nodes strictly inside the block: a
/// partition of the box, summed in a fixed order) and the largest Mach number.
fn diagnostics_of<C: Lattice, B: Lattice>(nest: Nest, coarse: &C, fine: &B) -> FluidDiagnostics {
    let mut mass = 0.0;
    let mut momentum = [0.0; 3];
    let mut max_u2: f64 = 0.0;
    // a node's terms, weighed by w (a fine node's by 1, which changes no bit)
    let mut add = |rho: f64, u: [f64; 3], w: f64| {
        let m = w * rho;
        mass += m;
        for a in 0..3 {
            momentum[a] += m * u[a];
        }
        max_u2 = max_u2.max(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    };
    weighted_coarse_nodes(nest, coarse.dims(), |x, y, z, w| {
        let (rho, u) = coarse.moments(x, y, z);
        add(rho, u, w);
    });
    inner_fine_nodes(fine.dims(), |x, y, z| {
        let (rho, u) = fine.moments(x, y, z);
        add(rho, u, 1.0);
    });
    FluidDiagnostics {
        mass,
        momentum,
        max_mach: (max_u2 / CS2).sqrt(),
    }
}

/// Scenario spec of the two-level lattice.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoLevelLbmSpec {
    /// `"trt"` (default) or `"bgk"`, on both blocks.
    #[serde(default)]
    pub collision: CollisionChoice,
    /// TRT magic parameter Lambda, > 0; default 3/16 (the same on both blocks).
    #[serde(default = "default_magic")]
    pub magic: f64,
    /// Population storage `"f64"` (default) or `"f32"`.
    #[serde(default)]
    pub precision: Precision,
    /// Outer faces of the coarse block: `"zou_he"` (default) or `"periodic"`.
    #[serde(default)]
    pub boundary: Faces,
    /// Side of the fine block in R0 (default 4, the seed's), centred on the capsule.
    #[serde(default = "default_fine_block")]
    pub fine_block: f64,
    /// Give the interface's mass defect back each coarse step (default true): total
    /// mass then holds to round-off with periodic faces.
    #[serde(default = "default_mass_correction")]
    pub mass_correction: bool,
    /// Hold the fluid's total mass against the outer Zou-He faces' defect (default
    /// true; see [`crate::FaceMass`]).
    #[serde(default = "crate::options::default_face_mass_correction")]
    pub face_mass_correction: bool,
}

fn default_fine_block() -> f64 {
    4.0
}
fn default_mass_correction() -> bool {
    true
}

impl TwoLevelLbmSpec {
    /// The coarse nodes and the fine block's coarse spacings per axis that
    /// [`FluidSpec::build`] uses on `grid`.
    pub fn lattice(&self, grid: &GridSetup) -> Result<([usize; 3], [usize; 3]), CoreError> {
        self.plan(grid).map(|(_, nc, k)| (nc, k))
    }

    /// The checked choices and the sizes: coarse nodes and fine-block spacings (coarse)
    /// per axis.
    fn plan(&self, grid: &GridSetup) -> Result<(Choices, [usize; 3], [usize; 3]), CoreError> {
        let c = Choices::parse(
            self.collision,
            self.magic,
            self.precision,
            self.boundary,
            grid,
        )?;
        if !(self.fine_block.is_finite() && self.fine_block > 0.0) {
            return Err(CoreError::bad(
                "fine_block",
                format!("must be > 0 (in R0; got {})", self.fine_block),
            ));
        }
        // the box's n fine sites span n - 1 fine spacings: cover them with coarse ones
        let nc = grid.dims.map(|n| (n.max(2) - 1).div_ceil(2) + 1);
        let half = self.fine_block * grid.r0_cells / 2.0;
        let mut k = [0; 3];
        for a in 0..3 {
            let mut ka = (half.round() as usize).max(2);
            if !(nc[a] - 1 - ka.min(nc[a] - 1)).is_multiple_of(2) {
                ka += 1; // keep the block centred on a coarse node
            }
            if ka + 5 > nc[a] {
                return Err(CoreError::bad(
                    "fine_block",
                    format!(
                        "{} R0 ({} fine spacings) leaves no room in the box of {} coarse nodes (the block needs 2 coarse nodes to spare on each side); shrink fine_block or enlarge the box",
                        self.fine_block,
                        2 * ka,
                        nc[a]
                    ),
                ));
            }
            k[a] = ka;
        }
        Ok((c, nc, k))
    }
}

impl TwoLevelLbmSpec {
    /// The solver with storage `S`, fine block `B` and coarse block `C`, the spec's
    /// corrections set.
    fn solver<S: Storage, B: FineLattice + 'static, C: CoarseLattice + 'static>(
        &self,
        nc: [usize; 3],
        k: [usize; 3],
        grid: &GridSetup,
        c: Choices,
        flow: Box<dyn FlowField>,
    ) -> Result<Box<dyn FluidSolver>, CoreError> {
        let mut s = TwoLevelSolver::<S, B, C>::new(nc, k, grid.tau, c.collision, c.boundary, flow)?;
        s.set_mass_correction(self.mass_correction);
        s.set_face_mass_correction(self.face_mass_correction);
        Ok(Box::new(s))
    }
}

#[typetag::serde(name = "lbm_two_level")]
impl FluidSpec for TwoLevelLbmSpec {
    fn build(
        &self,
        ctx: &BuildContext,
        grid: &GridSetup,
        flow: Box<dyn FlowField>,
    ) -> Result<Box<dyn FluidSolver>, CoreError> {
        let (c, nc, k) = self.plan(grid)?;
        // the blocks count (fine) steps; the flow is asked at the scenario's T
        let flow: Box<dyn FlowField> = Box::new(capflow_core::InSteps::new(flow, ctx));
        // both blocks in place where the vector kernel runs (the same populations,
        // less memory traffic: docs/lbm.md), two arrays otherwise
        use crate::InPlaceBlock as Aa;
        Ok(match (c.single, c.in_place()) {
            (true, true) => self.solver::<f32, Aa<f32>, Aa<f32>>(nc, k, grid, c, flow)?,
            (false, true) => self.solver::<f64, Aa<f64>, Aa<f64>>(nc, k, grid, c, flow)?,
            (true, false) => {
                self.solver::<f32, UniformBlock<f32>, UniformBlock<f32>>(nc, k, grid, c, flow)?
            }
            (false, false) => {
                self.solver::<f64, UniformBlock<f64>, UniformBlock<f64>>(nc, k, grid, c, flow)?
            }
        })
    }

    fn layout(&self, grid: &GridSetup) -> Result<FluidLayout, CoreError> {
        let (c, nc, k) = self.plan(grid)?;
        let m = k.map(|v| 2 * v + 1);
        let sites = |d: [usize; 3]| d.iter().product::<usize>();
        Ok(FluidLayout {
            blocks: vec![
                BlockLayout {
                    name: "fine",
                    dims: m,
                    spacing: 1.0,
                    rate: 1.0,
                },
                BlockLayout {
                    name: "coarse",
                    dims: nc,
                    spacing: 2.0,
                    rate: 0.5,
                },
            ],
            coupling_dims: m,
            coupling_key: "simulation.fluid.fine_block",
            bytes: (sites(m) + sites(nc)) * c.uniform_bytes_per_site(),
        })
    }
}

capflow_core::inventory::submit! {
    PluginDescriptor {
        family: Family::Fluid,
        tag: "lbm_two_level",
        summary: "D3Q19 lattice Boltzmann, the seed's two-level grid: a fine block around the capsule in a coarse block (ratio 2)",
        docs: "D3Q19 lattice Boltzmann on two blocks (seed section 2.2.2): a fine block centred on the\n\
               capsule inside a coarse block (dx_c = 2 dx_f, dt_c = 2 dt_f, tau_f = 1/2 + 2 (tau_c - 1/2))\n\
               that fills the box; vertex-based interface (Dupuis-Chopard): density, velocity and the\n\
               non-equilibrium populations cross, rescaled by the relaxation times, cubic along the\n\
               interface and linear in time; the exchange's mass defect is given back.\n\
               Parameters:\n\
               \x20 fine_block side of the fine block in R0, default 4 (the seed's); the box is the\n\
               \x20            scenario's `box`; the resolution r0_cells is the fine block's\n\
               \x20 collision  \"trt\" (default) or \"bgk\"\n\
               \x20 magic      TRT Lambda, > 0, default 3/16\n\
               \x20 precision  \"f64\" (default) or \"f32\"\n\
               \x20 boundary   outer faces: \"zou_he\" (default) or \"periodic\"\n\
               \x20 mass_correction  give the interface's mass defect back each coarse step\n\
               \x20            (default true: mass to round-off with periodic faces)\n\
               \x20 face_mass_correction  true (default): hold the total mass against the outer\n\
               \x20            Zou-He faces' truncation defect, given back on their sites every step\n\
               Both blocks are updated in place (one array, the AA pattern) where the CPU has\n\
               AVX2, on two arrays otherwise.",
        example: "{ type = \"lbm_two_level\", fine_block = 4.0, collision = \"trt\", precision = \"f64\" }",
    }
}

#[cfg(test)]
mod tests {
    pub(super) use super::*;
    use capflow_core::{FlowSpec, KernelSpec};
    use std::f64::consts::PI;

    fn planar(xi: f64, s: f64) -> Box<dyn FlowField> {
        capflow_flows::PlanarFlowSpec { xi }
            .build(&BuildContext {
                strain_rate: s,
                modulus: 1.0,
            })
            .unwrap()
    }

    /// [`TwoLevelSolver::deviation_from`] relative to the peak imposed speed at the
    /// coarse block's nodes.
    pub(super) fn deviation(s: &TwoLevelSolver<f64>, exact: &dyn FlowField) -> (f64, f64) {
        let nc = s.coarse().dims();
        let mut peak: f64 = 0.0;
        for z in 1..nc[2] - 1 {
            for y in 1..nc[1] - 1 {
                for x in 1..nc[0] - 1 {
                    let r = DVec3::from_array(
                        [0, 1, 2].map(|a| 2.0 * [x, y, z][a] as f64 - (nc[a] - 1) as f64),
                    );
                    peak = peak.max(exact.velocity(r, 0.0).length());
                }
            }
        }
        let (inside, outside) = s.deviation_from(exact);
        (inside / peak, outside / peak)
    }

    /// The same on a uniform block of the same box whose spacing is `h` fine spacings:
    /// the largest deviation over its inner nodes in the region of the fine block (within
    /// `k` fine spacings of the centre) and outside it (beyond `k + 2`), relative to the
    /// same peak.
    fn uniform_deviation(
        b: &UniformBlock<f64>,
        h: f64,
        k: usize,
        exact: &dyn FlowField,
    ) -> (f64, f64) {
        let n = b.dims()[0];
        let c = (n - 1) as f64 / 2.0;
        let (mut inside, mut outside, mut peak): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for z in 1..n - 1 {
            for y in 1..n - 1 {
                for x in 1..n - 1 {
                    let r = DVec3::from_array([x, y, z].map(|p| h * (p as f64 - c)));
                    let want = exact.velocity(r, 0.0);
                    peak = peak.max(want.length());
                    let dev = (DVec3::from_array(b.moments(x, y, z).1) - want).length();
                    let d = r.abs().max_element();
                    if d < k as f64 {
                        inside = inside.max(dev);
                    } else if d > k as f64 + 2.0 {
                        outside = outside.max(dev);
                    }
                }
            }
        }
        (inside / peak, outside / peak)
    }

    /// An imposed planar flow (Eq. 3) with Zou-He faces on the coarse block passes the
    /// interface: after 400 fine steps its largest deviation from the analytic field, in
    /// the fine block and in the coarse block, is no larger than the largest deviation of
    /// the uniform solver on the same box at the coarse spacing (17^3 nodes; the
    /// two-level lattice adds a 17^3 fine block in the middle), for Xi = 1, 4 and 8.
    ///
    /// Both are O(u^2) errors (they fall 4-fold when the rate halves): the uniform
    /// solver's come from the Zou-He edges and corners, the interface's from the
    /// lattice's cubic (non-Galilean-invariant) error term, which scales with tau
    /// rather than tau - 1/2 and so differs between the grids. They are of the same size
    /// (about 1e-3 of the peak speed at peak Mach 0.11, the largest at the box corners in
    /// both, where the interface changes it by less than 1 %); the uniform *fine* lattice (33^3)
    /// is printed for reference.
    #[test]
    fn imposed_flow_passes_the_interface() {
        let trt = Collision::Trt { magic: 0.1875 };
        for (xi, s) in [(1.0, 0.002), (4.0, 0.0008), (8.0, 0.0004)] {
            let mut two = TwoLevelSolver::<f64>::new(
                [17; 3],
                [8; 3],
                0.8,
                trt,
                AxisBoundary::Velocity,
                planar(xi, s),
            )
            .unwrap();
            let uniform = |n: usize, tau: f64, h: f64| {
                let c = (n - 1) as f64 / 2.0;
                let flow = Box::new(Scaled {
                    flow: Arc::from(planar(xi, s)),
                    scale: h,
                });
                let mut b = UniformBlock::<f64>::new([n; 3], tau, trt)
                    .with_boundaries([AxisBoundary::Velocity; 3])
                    .with_imposed_flow(flow, [c; 3]);
                b.initialise_to_imposed_flow();
                b
            };
            let mut coarse = uniform(17, two.coarse().tau(), 2.0);
            let mut fine = uniform(33, 0.8, 1.0);
            for step in 0..400 {
                two.step().unwrap();
                fine.step();
                if step % 2 == 0 {
                    coarse.step();
                }
            }
            let exact = planar(xi, s);
            let (f, c) = deviation(&two, &*exact);
            let (ci, co) = uniform_deviation(&coarse, 2.0, 8, &*exact);
            let (fi, fo) = uniform_deviation(&fine, 1.0, 8, &*exact);
            eprintln!("Xi = {xi}: two-level {f:.3e} (fine block) {c:.3e} (coarse); uniform coarse {ci:.3e} / {co:.3e}; uniform fine {fi:.3e} / {fo:.3e}");
            // the largest deviation is at the same Zou-He corner in both: allow the
            // interface to move it by 1 %
            let bound = 1.01 * ci.max(co);
            assert!(
                f.max(c) <= bound,
                "Xi = {xi}: two-level {f:.3e} / {c:.3e} vs uniform {bound:.3e}"
            );
        }
    }

    /// The Taylor-Green vortex u = U (-cos kx sin ky, sin kx cos ky, 0) with its pressure,
    /// at position `r` (fine lattice units) and fine time `t`, decaying at 2 nu k^2.
    pub(super) struct TaylorGreen {
        pub(super) u0: f64,
        pub(super) k: f64,
        pub(super) nu: f64,
    }

    impl TaylorGreen {
        pub(super) fn amplitude(&self, t: f64) -> f64 {
            self.u0 * (-2.0 * self.nu * self.k * self.k * t).exp()
        }
        pub(super) fn state(&self, r: DVec3) -> (f64, [f64; 3], [[f64; 3]; 3]) {
            let (u0, k) = (self.u0, self.k);
            let (sx, cx, sy, cy) = (
                (k * r.x).sin(),
                (k * r.x).cos(),
                (k * r.y).sin(),
                (k * r.y).cos(),
            );
            let p = -0.25 * u0 * u0 * ((2.0 * k * r.x).cos() + (2.0 * k * r.y).cos());
            let g = u0 * k;
            (
                1.0 + p / CS2,
                [-u0 * cx * sy, u0 * sx * cy, 0.0],
                [
                    [g * sx * sy, g * cx * cy, 0.0],
                    [-g * cx * cy, -g * sx * sy, 0.0],
                    [0.0; 3],
                ],
            )
        }
        pub(super) fn velocity(&self, r: DVec3, t: f64) -> DVec3 {
            let a = self.amplitude(t) / self.u0;
            DVec3::from_array(self.state(r).1) * a
        }
    }

    /// RMS deviation from `tg` at time `t` over `points` (position, velocity), relative
    /// to the amplitude then.
    pub(super) fn rms(
        points: impl Iterator<Item = (DVec3, [f64; 3])>,
        tg: &TaylorGreen,
        t: f64,
    ) -> f64 {
        let (mut sum, mut count) = (0.0, 0.0);
        for (r, u) in points {
            sum += (DVec3::from_array(u) - tg.velocity(r, t)).length_squared();
            count += 1.0;
        }
        (sum / count).sqrt() / tg.amplitude(t)
    }

    pub(super) fn periodic_two_level<S: Storage>(
        tau_f: f64,
        collision: Collision,
        tg: &TaylorGreen,
    ) -> TwoLevelSolver<S> {
        let mut two = TwoLevelSolver::<S>::new(
            [24; 3],
            [11; 3],
            tau_f,
            collision,
            AxisBoundary::Periodic,
            planar(1.0, 1e-9), // replaced by the vortex; periodic faces ignore it
        )
        .unwrap();
        two.initialise(|r| tg.state(r));
        two
    }

    /// A Taylor-Green vortex (period 48 fine spacings, U = 0.02) in a periodic box of
    /// 24^3 coarse nodes with a 23^3 fine block in the middle, against the uniform
    /// coarse (24^3) and fine (48^3) lattices after 300 fine steps (a third of an
    /// e-folding). TRT 3/16: in the fine block's region the two-level error lies
    /// between the two and closer to the fine one (measured: 2.39e-3, 1.21e-3, 1.73e-4
    /// of the amplitude); with f32 storage it is that of f64 to 1 %. BGK: both uniform
    /// lattices have the same error (3.03e-4, 2.93e-4), the two-level one is within
    /// 25 % of it (3.67e-4). Over 1000 fine steps the total mass drifts by less than
    /// 1e-13 of itself (round-off; measured 3e-15) with the interface's mass correction,
    /// and by more than 1e-8 without it (measured 2.5e-7: the vertex exchange moves
    /// values, not fluxes; see the module docs).
    #[test]
    fn taylor_green_across_the_interface() {
        let tau_f = 0.8;
        let tg = TaylorGreen {
            u0: 0.02,
            k: 2.0 * PI / 48.0,
            nu: (tau_f - 0.5) / 3.0,
        };
        let steps = 300;
        let t = steps as f64;
        let inside = |r: DVec3| r.abs().max_element() < 11.0;
        let sites = |n: usize, h: f64| {
            (0..n * n * n)
                .map(move |s| [s % n, (s / n) % n, s / (n * n)])
                .map(move |p| (p, DVec3::from_array(p.map(|c| h * c as f64 - 23.0))))
        };
        fn block_error<S: Storage>(two: &TwoLevelSolver<S>, tg: &TaylorGreen, t: f64) -> f64 {
            let n = 23;
            rms(
                (0..n * n * n)
                    .map(|s| [s % n, (s / n) % n, s / (n * n)])
                    .filter(|p| p.iter().all(|&c| c > 0 && c < n - 1))
                    .map(|p| {
                        let r = DVec3::from_array(p.map(|c| c as f64 - 11.0));
                        (r, two.fine().moments(p[0], p[1], p[2]).1)
                    }),
                tg,
                t,
            )
        }
        for collision in [Collision::Trt { magic: 0.1875 }, Collision::Bgk] {
            let mut two = periodic_two_level::<f64>(tau_f, collision, &tg);
            let uniform = |n: usize, tau: f64, h: f64| {
                let mut b = UniformBlock::<f64>::new([n; 3], tau, collision);
                b.initialise(|p| {
                    let r = DVec3::from_array(p.map(|c| h * c as f64 - 23.0));
                    let (rho, u, g) = tg.state(r);
                    (rho, u, g.map(|row| row.map(|v| h * v)))
                });
                b
            };
            let mut coarse = uniform(24, two.coarse().tau(), 2.0);
            let mut fine = uniform(48, tau_f, 1.0);
            let mass0 = two.mass();
            for step in 0..steps {
                two.step().unwrap();
                fine.step();
                if step % 2 == 0 {
                    coarse.step();
                }
            }
            let e_coarse = rms(
                sites(24, 2.0)
                    .filter(|(_, r)| inside(*r))
                    .map(|(p, r)| (r, coarse.moments(p[0], p[1], p[2]).1)),
                &tg,
                t,
            );
            let e_fine = rms(
                sites(48, 1.0)
                    .filter(|(_, r)| inside(*r))
                    .map(|(p, r)| (r, fine.moments(p[0], p[1], p[2]).1)),
                &tg,
                t,
            );
            let e_two = block_error(&two, &tg, t);
            eprintln!("{collision:?}: Taylor-Green rms error in the block: coarse {e_coarse:.3e}, two-level {e_two:.3e}, fine {e_fine:.3e}");
            if matches!(collision, Collision::Bgk) {
                // BGK's error here does not depend on the spacing (coarse and fine
                // within 4 %: not a truncation error), so there is no "between": the
                // interface may add a quarter of it
                assert!(
                    (e_coarse - e_fine).abs() < 0.05 * e_coarse,
                    "BGK: coarse {e_coarse:.3e} and fine {e_fine:.3e} differ"
                );
                assert!(
                    e_two < 1.25 * e_coarse,
                    "BGK: two-level {e_two:.3e} against {e_coarse:.3e}"
                );
                continue;
            }
            assert!(
                e_fine < e_two && e_two < e_coarse,
                "{collision:?}: two-level {e_two:.3e} not between fine {e_fine:.3e} and coarse {e_coarse:.3e}"
            );
            assert!(
                e_two - e_fine < e_coarse - e_two,
                "{collision:?}: two-level {e_two:.3e} closer to coarse {e_coarse:.3e} than to fine {e_fine:.3e}"
            );
            {
                let mut single = periodic_two_level::<f32>(tau_f, collision, &tg);
                for _ in 0..steps {
                    single.step().unwrap();
                }
                let e32 = block_error(&single, &tg, t);
                eprintln!("f32: {e32:.4e} against f64 {e_two:.4e}");
                assert!(
                    (e32 - e_two).abs() < 0.01 * e_two,
                    "f32 {e32:.4e} vs f64 {e_two:.4e}"
                );
                for _ in steps..1000 {
                    two.step().unwrap();
                }
                let drift = (two.mass() - mass0) / mass0;
                // the same without the correction: the exchange's own defect
                let mut raw = periodic_two_level::<f64>(tau_f, collision, &tg);
                raw.set_mass_correction(false);
                let raw0 = raw.mass();
                for _ in 0..1000 {
                    raw.step().unwrap();
                }
                let raw_drift = (raw.mass() - raw0) / raw0;
                eprintln!(
                    "mass drift over 1000 fine steps: {drift:.3e} ({raw_drift:.3e} uncorrected)"
                );
                assert!(drift.abs() < 1e-13, "mass drift {drift:.3e}");
                assert!(raw_drift.abs() > 1e-8, "uncorrected drift {raw_drift:.3e}");
            }
        }
    }

    /// 10^4 fine steps of an imposed shear (Xi = 4) in 13^3 coarse nodes with a 9^3 fine
    /// block, at tau_c = 0.55 (tau_f = 0.6, the lowest the issue asks for) and at the
    /// default tau_f = 1: the deviation from the analytic field settles (its value at
    /// 10^4 steps is within 2 % of that at 2000) and stays of the uniform solver's size
    /// (below 1e-2 of the peak speed), so no interface mode grows.
    #[test]
    fn long_run_is_steady_and_stable() {
        for tau_f in [0.6, 1.0] {
            let s = 0.0008;
            let mut two = TwoLevelSolver::<f64>::new(
                [13; 3],
                [4; 3],
                tau_f,
                Collision::Trt { magic: 0.1875 },
                AxisBoundary::Velocity,
                planar(4.0, s),
            )
            .unwrap();
            let exact = planar(4.0, s);
            let mut at = Vec::new();
            for step in 1..=10_000 {
                two.step().unwrap();
                if step == 2000 || step == 10_000 {
                    let (f, c) = deviation(&two, &*exact);
                    assert!(f.is_finite() && c.is_finite(), "tau_f = {tau_f}: blew up");
                    at.push(f.max(c));
                }
            }
            eprintln!(
                "tau_f = {tau_f}: deviation {:.4e} at 2000, {:.4e} at 10^4 steps",
                at[0], at[1]
            );
            assert!(at[1] < 1e-2, "tau_f = {tau_f}: deviation {:.3e}", at[1]);
            assert!(
                (at[1] / at[0] - 1.0).abs() < 0.02,
                "tau_f = {tau_f}: deviation went from {:.4e} to {:.4e}",
                at[0],
                at[1]
            );
        }
    }

    /// A 13^3 coarse block with a fine block of 4 coarse spacings, BGK, Zou-He faces,
    /// in the planar flow of `xi` (s = 0.001).
    fn small<S: Storage>(xi: f64) -> TwoLevelSolver<S> {
        TwoLevelSolver::<S>::new(
            [13; 3],
            [4; 3],
            0.9,
            Collision::Bgk,
            AxisBoundary::Velocity,
            planar(xi, 0.001),
        )
        .unwrap()
    }

    /// `mass_of` (densities by rows, in parallel) gives `diagnostics_of`'s mass (site by
    /// site) to the bit, on both kinds of block and after odd and even step counts (the
    /// in-place layout alternates); it fails when a density's terms are added in another
    /// order or a node's weight is left out.
    #[test]
    fn the_mass_by_rows_is_the_mass_by_sites() {
        fn check<B: FineLattice, C: CoarseLattice>() {
            let mut two = TwoLevelSolver::<f64, B, C>::new(
                [13; 3],
                [4; 3],
                0.9,
                Collision::Trt { magic: 0.1875 },
                AxisBoundary::Velocity,
                planar(2.0, 0.003),
            )
            .unwrap();
            for steps in 0..5 {
                let (nest, c, f) = (two.nest, &two.coarse, two.fine.block());
                let by_sites = diagnostics_of(nest, c, f).mass;
                let by_rows = mass_of(nest, c, f);
                assert_eq!(by_rows.to_bits(), by_sites.to_bits(), "after {steps} steps");
                two.step().unwrap();
            }
        }
        check::<UniformBlock<f64>, UniformBlock<f64>>();
        check::<crate::InPlaceBlock<f64>, crate::InPlaceBlock<f64>>();
    }

    /// The step's timing by part counts every step, and every part runs in a coarse
    /// step's two fine steps.
    #[test]
    fn step_times_count_every_step_and_part() {
        let mut two = small::<f64>(2.0);
        let start = std::time::Instant::now();
        for _ in 0..6 {
            two.step().unwrap();
        }
        let wall = start.elapsed().as_secs_f64();
        let t = two.take_times();
        assert_eq!(t.steps, 6);
        // every part ran (three coarse steps); the parts are laps of the steps' clock
        for part in [t.coarse, t.fine, t.interface, t.restrict, t.mass] {
            assert!(part > 0.0, "{t:?}");
        }
        assert!(t.total() <= wall, "{t:?} in {wall} s");
        assert_eq!(two.take_times(), TwoLevelTimes::default());
    }

    /// A checkpoint taken between the two fine steps of a coarse step restores every
    /// bit: the continued runs agree exactly; and the result does not depend on the
    /// thread count.
    #[test]
    fn checkpoint_mid_step_and_threads() {
        let make = || small::<f32>(2.0);
        // past the face mass correction's first measurement (coarse step 64)
        let mut a = make();
        for _ in 0..135 {
            a.step().unwrap();
        }
        let mut saved = Vec::new();
        a.checkpoint(&mut saved).unwrap();
        let mut b = make();
        b.restore(&mut saved.as_slice()).unwrap();
        assert!(b.restore(&mut &saved[..saved.len() / 2]).is_err());
        for _ in 0..70 {
            a.step().unwrap();
            b.step().unwrap();
        }
        let (mut x, mut y) = (Vec::new(), Vec::new());
        a.checkpoint(&mut x).unwrap();
        b.checkpoint(&mut y).unwrap();
        assert!(x == y, "restored run differs");
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut s = make();
            pool.install(|| (0..140).for_each(|_| s.step().unwrap()));
            let mut out = Vec::new();
            s.checkpoint(&mut out).unwrap();
            out
        };
        assert!(run(1) == run(3), "thread count changes the result");
        // the Mach number sampled alone (planes in parallel) is the diagnostics' own
        // (a serial pass over the same sites), bit for bit, and not zero
        let d = a.diagnostics().max_mach;
        assert!(d > 0.0 && a.max_mach().to_bits() == d.to_bits(), "{d}");
    }

    /// The face mass correction on the outer faces ([`FaceMass`]): in a
    /// rotation-dominated flow (Xi = 5, s = 0.002 per fine step) the two-level box loses
    /// mass steadily without it (the coarse Zou-He faces' defect: 13 % over 2048 fine
    /// steps) and with it settles at a constant offset (-1.6e-2, asserted within a fifth
    /// of the uncorrected loss) that halves its distance to the final one every measuring
    /// interval (128 fine steps): over the last 640 steps it moves by 1e-4 of the
    /// uncorrected loss (asserted below 1 %).
    #[test]
    fn face_mass_correction_holds_the_mass() {
        let run = |hold: bool| -> Vec<f64> {
            let mut two = TwoLevelSolver::<f64>::new(
                [13; 3],
                [4; 3],
                0.8,
                Collision::Trt { magic: 0.1875 },
                AxisBoundary::Velocity,
                planar(5.0, 0.002),
            )
            .unwrap();
            two.set_face_mass_correction(hold);
            assert_eq!(two.face_mass_correction(), hold);
            let m0 = two.mass();
            (0..16)
                .map(|_| {
                    (0..128).for_each(|_| two.step().unwrap());
                    (two.mass() - m0) / m0
                })
                .collect()
        };
        let (free, held) = (run(false), run(true));
        assert!(
            free.windows(2).all(|w| w[1] < w[0]),
            "a steady loss: {free:?}"
        );
        assert!(free[15] < -5e-3, "uncorrected loss {:.3e}", free[15]);
        let trend = (held[15] - held[10]).abs();
        assert!(trend < 0.01 * (free[10] - free[15]), "trend {trend:.3e}");
        assert!(
            held[15].abs() < 0.2 * free[15].abs(),
            "offset {:.3e}",
            held[15]
        );
    }

    /// The fine block in place (the AA pattern), and both blocks in place, give the
    /// two-array blocks' run bit for bit: every population of both blocks
    /// (post-collision, by position), the fine velocity field and the mass, after odd
    /// and even numbers of fine and coarse steps (past the face mass correction's first
    /// measurement), with a body force spread inside the fine block, TRT, Zou-He faces
    /// and the mass corrections on; f64 and f32 storage.
    #[test]
    fn in_place_fine_block_same_bits() {
        fn state<B: FineLattice, C: CoarseLattice>(two: &TwoLevelSolver<f64, B, C>) -> Vec<u64> {
            let (f, c) = (two.fine(), two.coarse());
            let mut out = crate::uniform::population_bits(f);
            out.extend(crate::uniform::population_bits(c));
            let m = f.dims();
            for z in 1..m[2] - 1 {
                for y in 1..m[1] - 1 {
                    for x in 1..m[0] - 1 {
                        let u = f.fields().velocity()[(z * m[1] + y) * m[0] + x];
                        out.extend(u.map(f64::to_bits));
                    }
                }
            }
            out.push(two.mass().to_bits());
            out
        }
        fn run<B: FineLattice, C: CoarseLattice>(steps: usize) -> Vec<u64> {
            let mut two = TwoLevelSolver::<f64, B, C>::new(
                [19; 3],
                [6; 3],
                1.2,
                Collision::Trt { magic: 0.1875 },
                AxisBoundary::Velocity,
                planar(3.0, 0.002),
            )
            .unwrap();
            let kernel = capflow_kernels::CosineSpec {}
                .build(&BuildContext::default())
                .unwrap();
            let points = [DVec3::new(0.3, -0.6, 0.2), DVec3::new(-1.4, 0.9, 0.5)];
            let f = [DVec3::new(2e-4, -1e-4, 5e-5), DVec3::new(-1e-4, 3e-4, 0.0)];
            for _ in 0..steps {
                two.clear_forces();
                two.spread(&*kernel, &points, &f);
                two.step().unwrap();
            }
            state(&two)
        }
        type Ab = UniformBlock<f64>;
        type Aa = crate::InPlaceBlock<f64>;
        // past the face mass correction's first measurement (coarse step 64) too
        for steps in [7, 12, 131] {
            let ab = run::<Ab, Ab>(steps);
            assert!(
                ab == run::<Aa, Ab>(steps),
                "fine block in place differs after {steps} fine steps"
            );
            assert!(
                ab == run::<Aa, Aa>(steps),
                "both blocks in place differ after {steps} fine steps"
            );
        }
        fn run32<B: FineLattice, C: CoarseLattice>(steps: usize) -> Vec<u64> {
            let mut two = TwoLevelSolver::<f32, B, C>::new(
                [15; 3],
                [4; 3],
                0.9,
                Collision::Bgk,
                AxisBoundary::Velocity,
                planar(1.0, 0.002),
            )
            .unwrap();
            (0..steps).for_each(|_| two.step().unwrap());
            let mut out = crate::uniform::population_bits(two.fine());
            out.push(two.mass().to_bits());
            out
        }
        type Ab32 = UniformBlock<f32>;
        type Aa32 = crate::InPlaceBlock<f32>;
        let ab = run32::<Ab32, Ab32>(9);
        assert!(
            ab == run32::<Aa32, Ab32>(9),
            "f32 fine block in place differs"
        );
        // the in-place coarse block rounds its rebuilt Zou-He populations to f32 before
        // colliding them (the two-array block collides them in f64): f32 round-off
        let both = run32::<Aa32, Aa32>(9);
        let v = |b: &u64| f64::from_bits(*b);
        let n = ab.len() - 1;
        let worst = ab[..n]
            .iter()
            .zip(&both[..n])
            .map(|(a, b)| (v(a) - v(b)).abs())
            .fold(0.0, f64::max);
        assert!(
            worst > 0.0 && worst < 1e-7,
            "f32, both blocks in place: {worst:.3e}"
        );
        let mass = (v(&ab[n]) - v(&both[n])).abs() / v(&ab[n]);
        assert!(mass < 1e-8, "f32, both blocks in place: mass {mass:.3e}");
    }

    /// The next interface level, captured before the coarse step from what it will
    /// pull, is the state of the pre-collision populations the two-array block pulled in
    /// that step, read after it (`UniformBlock::pre_collision_site`), bit for bit, on
    /// every face node of the cube, with the coarse block in place and on two arrays.
    #[test]
    fn capture_before_the_step_is_what_the_step_pulled() {
        fn check<C: CoarseLattice>(fine_steps: usize) {
            let mut two = TwoLevelSolver::<f64, UniformBlock<f64>, C>::new(
                [17; 3],
                [6; 3],
                1.1,
                Collision::Trt { magic: 0.1875 },
                AxisBoundary::Velocity,
                planar(2.0, 0.003),
            )
            .unwrap();
            // a few coarse steps in (an odd or an even count), at a coarse step's start
            (0..fine_steps).for_each(|_| two.step().unwrap());
            // the same coarse state on two arrays, stepped once
            let mut saved = Vec::new();
            two.coarse.checkpoint(&mut saved).unwrap();
            let mut ab = UniformBlock::<f64>::new(
                two.coarse.dims(),
                two.coarse.tau(),
                Collision::Trt { magic: 0.1875 },
            );
            let nc = two.coarse.dims();
            ab = ab
                .with_boundaries([AxisBoundary::Velocity; 3])
                .with_imposed_flow(
                    Box::new(Scaled {
                        flow: Arc::from(planar(2.0, 0.003)),
                        scale: 2.0,
                    }),
                    nc.map(|n| (n - 1) as f64 / 2.0),
                );
            ab.restore(&mut saved.as_slice()).unwrap();
            ab.step();
            two.iface.capture(&two.coarse, true);
            let faces = two.iface.next_on_faces();
            assert!(faces.len() > 100, "{} face nodes", faces.len());
            for (c, v) in faces {
                let pulled = ab.pre_collision_site(c[0], c[1], c[2]);
                assert!(
                    Interface::state_of(&pulled).map(f64::to_bits) == v.map(f64::to_bits),
                    "node {c:?}"
                );
            }
        }
        for fine_steps in [6, 8] {
            check::<UniformBlock<f64>>(fine_steps);
            check::<crate::InPlaceBlock<f64>>(fine_steps);
        }
    }

    /// A force spread onto the fine block's surface (a capsule grown out of the block)
    /// stops the run with a clear error instead of being lost.
    #[test]
    fn force_on_the_surface_is_refused() {
        let mut two = small::<f64>(1.0);
        let kernel = capflow_kernels::CosineSpec {}
            .build(&BuildContext::default())
            .unwrap();
        let f = [DVec3::new(1e-4, 0.0, 0.0)];
        // the fine block spans -4 ..= 4: a point at the centre is fine, one at 3 is not
        two.clear_forces();
        two.spread(&*kernel, &[DVec3::ZERO], &f);
        two.step().unwrap();
        two.clear_forces();
        two.spread(&*kernel, &[DVec3::new(3.0, 0.0, 0.0)], &f);
        let e = two.step().unwrap_err().to_string();
        assert!(e.contains("fine_block"), "{e}");
    }

    /// The spec plans the seed's lattice: box 10 R0 and fine block 4 R0 at R0 = 8 fine
    /// cells is 41^3 coarse nodes and a 33^3 fine block; a block that leaves no room is
    /// refused with the key named.
    #[test]
    fn spec_layout() {
        let spec = TwoLevelLbmSpec {
            collision: CollisionChoice::Trt,
            magic: default_magic(),
            precision: Precision::F64,
            boundary: Faces::ZouHe,
            fine_block: default_fine_block(),
            mass_correction: true,
            face_mass_correction: true,
        };
        let grid = GridSetup {
            dims: [80; 3],
            tau: 1.0,
            r0_cells: 8.0,
        };
        let l = spec.layout(&grid).unwrap();
        assert_eq!(l.coupling_dims, [33; 3]);
        assert_eq!(l.blocks[1].dims, [41; 3]);
        assert!((l.updates_per_step() - (33f64.powi(3) + 0.5 * 41f64.powi(3))).abs() < 1e-9);
        let big = TwoLevelLbmSpec {
            fine_block: 9.5,
            ..spec
        };
        let e = big.layout(&grid).unwrap_err().to_string();
        assert!(e.contains("fine_block"), "{e}");
    }
}
