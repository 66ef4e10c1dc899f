//! A uniform D3Q19 block: BGK (Eq. 16) or TRT collision with Guo forcing (Eq. 26-27,
//! in the standard form of docs/references.md section 3), fused pull-stream and collide on
//! two arrays; each axis periodic or bounded by half-way bounce-back walls that may
//! move (Ladd 1994).
//!
//! Walls sit half a spacing outside the first and last sites. A population that would
//! be pulled from beyond a wall is the opposite population leaving the same site in
//! the previous step, plus the moving-wall term 2 w_i rho_w (e_i . u_w) / c_s^2 with
//! rho_w = 1: f_i(x, t + 1) = f*_opp(i)(x, t) + 6 w_i e_i . u_w. The rule is local, so
//! edges and corners need no special case (a population that leaves through an edge
//! takes the velocity of the wall normal to the first axis it crosses, y before z
//! before x).
//!
//! Layout: populations are stored plane by plane, structure of arrays within a plane:
//! index ((z Q + i) ny + y) nx + x. Each z-plane of the destination is one contiguous
//! slice, so planes are updated in parallel (rayon) without locks; every site's update
//! depends only on the source array, so the result is independent of the thread count.
//!
//! Two paths through a plane ([`Sweep`]): rows without a y or z boundary go through the
//! fused kernel ([`crate::fused`]: each site's 19 populations loaded once, collided in
//! registers and stored once, four sites per instruction with AVX2 where the CPU has it;
//! their end sites on x walls or faces then by the general rules); rows on y or z walls
//! and faces are pulled into a row buffer by the general rules (shifted copies of the
//! source rows, bounce-back, Zou-He) and collided from it by the same vector code. The
//! reference `Sweep::Passes` collides every row in passes over the buffer; all paths
//! give the same bits (tested). Measurements, and the one-array in-place scheme against
//! these two arrays: docs/lbm.md and [`crate::inplace`].

use crate::aligned::Aligned;
use crate::boundary::{face_site, outside, site_density, velocity_faces, AxisBoundary, Imposed};
use crate::collision::{collide, collide_row, Collision};
use crate::d3q19::{density_momentum, CS2, E, OPP, Q, W};
use crate::fused::{self, wrap, Sweep};
use crate::init::{imposed_state, smooth_state};
use crate::rows::{keeps, row_force, SiteFields, VEL_SCRATCH};
use crate::state_io::{read_state, write_state};
use crate::storage::Storage;
use crate::vector;
use capflow_core::FlowField;
use rayon::prelude::*;
use std::cell::RefCell;

/// An N_x x N_y x N_z block of D3Q19 populations (lattice units: dx = dt = 1), stored
/// as `S` (f64 by default).
#[derive(Clone, Debug)]
pub struct UniformBlock<S: Storage = f64> {
    n: [usize; 3],
    boundaries: [AxisBoundary; 3],
    tau: f64,
    collision: Collision,
    f: Aligned<S>,
    g: Aligned<S>,
    /// The body force and the velocity field.
    fields: SiteFields,
    imposed: Option<std::sync::Arc<Imposed>>,
    sweep: Sweep,
    steps: u64,
}

thread_local! {
    static ROW: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

impl<S: Storage> UniformBlock<S> {
    /// A block of `n` sites at rest with unit density, relaxation time `tau` > 1/2.
    pub fn new(n: [usize; 3], tau: f64, collision: Collision) -> Self {
        assert!(tau > 0.5, "tau must exceed 1/2");
        assert!(n.iter().all(|&k| k >= 1));
        let sites = n[0] * n[1] * n[2];
        let mut s = Self {
            n,
            boundaries: [AxisBoundary::Periodic; 3],
            tau,
            collision,
            f: Aligned::new(S::store(0.0, 0.0), Q * sites),
            g: Aligned::new(S::store(0.0, 0.0), Q * sites),
            fields: SiteFields::new(sites),
            imposed: None,
            sweep: Sweep::default(),
            steps: 0,
        };
        s.initialise(|_| (1.0, [0.0; 3], [[0.0; 3]; 3]));
        s
    }

    /// The same block with these boundaries (x, y, z). Panics on a wall velocity with a
    /// component normal to its wall (mass would not be conserved).
    pub fn with_boundaries(mut self, boundaries: [AxisBoundary; 3]) -> Self {
        for (axis, b) in boundaries.iter().enumerate() {
            assert!(
                self.n[axis] >= 3 || !matches!(b, AxisBoundary::Velocity),
                "velocity faces need at least 3 sites"
            );
        }
        for (axis, b) in boundaries.iter().enumerate() {
            if let AxisBoundary::Walls { lo, hi } = b {
                assert!(
                    lo[axis] == 0.0 && hi[axis] == 0.0,
                    "a wall moves only in its own plane"
                );
            }
        }
        self.boundaries = boundaries;
        self
    }

    /// The same block swept by `sweep` (the default is the fastest here).
    pub fn with_sweep(mut self, sweep: Sweep) -> Self {
        self.sweep = sweep;
        self
    }

    /// How the step sweeps the block.
    pub fn sweep(&self) -> Sweep {
        self.sweep
    }

    /// The imposed flow, in lattice units, that drives the `Velocity` faces; `origin` is
    /// the lattice position (site coordinates) of the flow's origin, usually the block's
    /// centre.
    pub fn with_imposed_flow(mut self, flow: Box<dyn FlowField>, origin: [f64; 3]) -> Self {
        self.imposed = Some(std::sync::Arc::new(Imposed { flow, origin }));
        self
    }

    /// Initialise every site to the imposed flow: its velocity and gradient, with the
    /// density that carries the flow's steady pressure, rho = 1 + p / c_s^2, where for a
    /// linear flow u = G x the steady Navier-Stokes equations need grad p = -rho G^2 x,
    /// i.e. p = -x . (G^2 x) / 2 (for the planar flow of Eq. 3, G^2 = (s^2 - w^2) diag(1, 1, 0)).
    pub fn initialise_to_imposed_flow(&mut self) {
        let im = self.imposed.clone().expect("with_imposed_flow first");
        self.initialise(imposed_state(&*im.flow, im.origin));
    }

    /// Sites along each axis.
    pub fn dims(&self) -> [usize; 3] {
        self.n
    }

    /// Kinematic viscosity nu = c_s^2 (tau - 1/2) (Eq. 19).
    pub fn viscosity(&self) -> f64 {
        CS2 * (self.tau - 0.5)
    }

    /// Time steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    #[inline]
    fn index(&self, i: usize, x: usize, y: usize, z: usize) -> usize {
        ((z * Q + i) * self.n[1] + y) * self.n[0] + x
    }

    /// Set every site from `state(x) = (rho, u, grad u)` with `grad[a][b] = d u_b / d x_a`:
    /// the equilibrium plus the first-order non-equilibrium part, so that a smooth flow
    /// starts at its own viscous stress. Before collision (Chapman-Enskog)
    /// f_neq = -tau w_i rho (e_ia e_ib - c_s^2 delta_ab) d_a u_b / c_s^2; the arrays hold
    /// *post-collision* populations (they are pulled at the next step), whose
    /// non-equilibrium part is (1 - 1/tau) times that, i.e. the factor (tau - 1).
    /// (With the pre-collision factor tau the Taylor-Green decay rate is 2 % off at 32^2
    /// over its first e-folding; with (tau - 1) it is 0.1 %.)
    pub fn initialise(&mut self, state: impl Fn([usize; 3]) -> (f64, [f64; 3], [[f64; 3]; 3])) {
        let [nx, ny, nz] = self.n;
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let (rho, u, grad) = state([x, y, z]);
                    let f = smooth_state(rho, u, &grad, [self.tau - 1.0, self.tau_odd() - 1.0]);
                    for (i, fi) in f.iter().enumerate() {
                        let k = self.index(i, x, y, z);
                        self.f[k] = S::store(*fi, W[i]);
                    }
                }
            }
        }
        self.steps = 0;
        self.refresh_velocity();
    }

    /// Relaxation time tau (of the even moments).
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// Relaxation time of the odd moments: tau for BGK, 1/2 + Lambda / (tau - 1/2) for TRT.
    pub fn tau_odd(&self) -> f64 {
        match self.collision {
            Collision::Bgk => self.tau,
            Collision::Trt { magic } => 0.5 + magic / (self.tau - 0.5),
        }
    }

    /// Population `i` (post-collision) of site (x, y, z).
    #[inline]
    pub fn population(&self, i: usize, x: usize, y: usize, z: usize) -> f64 {
        self.f[self.index(i, x, y, z)].load(W[i])
    }

    /// Where population `i` of site (x, y, z) is stored: the slot for
    /// [`UniformBlock::population_in_slot`] (fixed by the block's size).
    ///
    /// # Panics
    /// If `i` or the site is out of range.
    pub fn slot(&self, i: usize, x: usize, y: usize, z: usize) -> usize {
        assert!(
            i < Q && x < self.n[0] && y < self.n[1] && z < self.n[2],
            "slot of a site outside the block"
        );
        self.index(i, x, y, z)
    }

    /// [`UniformBlock::slot`] of population `i` of site `p`, the same after any step
    /// count (the in-place block's [`crate::InPlaceBlock::slot_after`] depends on it).
    pub fn slot_after(&self, i: usize, p: [usize; 3], _steps: u64) -> usize {
        self.slot(i, p[0], p[1], p[2])
    }

    /// [`UniformBlock::population`] `i` from its [`UniformBlock::slot`].
    #[inline]
    pub fn population_in_slot(&self, slot: usize, i: usize) -> f64 {
        self.f[slot].load(W[i])
    }

    /// Ask for the cache line of `slot` (a hint, for a later
    /// [`UniformBlock::population_in_slot`]; never reads or faults).
    #[inline]
    pub fn prefetch_slot(&self, slot: usize) {
        crate::rows::prefetch_line(self.f.as_ptr().wrapping_add(slot));
    }

    /// The post-collision populations `i` of the sites `x0 .. x0 + out.len()` of row
    /// (y, z), x ascending.
    ///
    /// # Panics
    /// If the sites run past the row's end.
    pub fn population_row(&self, i: usize, y: usize, z: usize, x0: usize, out: &mut [f64]) {
        let len = out.len();
        assert!(
            x0 + len <= self.n[0],
            "sites {x0}..{} past the row of {}",
            x0 + len,
            self.n[0]
        );
        let k = self.index(i, x0, y, z);
        for (o, v) in out.iter_mut().zip(&self.f[k..k + len]) {
            *o = v.load(W[i]);
        }
    }

    /// The post-collision populations `i` of every second site of row (y, z), `x0`,
    /// `x0 + 2`, .. (`out.len()` sites).
    ///
    /// # Panics
    /// If the sites run past the row's end.
    pub fn population_nodes(&self, i: usize, y: usize, z: usize, x0: usize, out: &mut [f64]) {
        let len = out.len();
        if len == 0 {
            return;
        }
        assert!(
            x0 + 2 * (len - 1) < self.n[0],
            "every second site from {x0}, {len} of them, past the row of {}",
            self.n[0]
        );
        let k = self.index(i, x0, y, z);
        for (o, v) in out.iter_mut().zip(self.f[k..].iter().step_by(2)) {
            *o = v.load(W[i]);
        }
    }

    /// Ask the processor to fetch the values of [`UniformBlock::population_row`] for
    /// the sites `x0 .. x0 + len` of row (y, z) into its caches (a hint: no value
    /// changes).
    pub fn prefetch_row(&self, i: usize, y: usize, z: usize, x0: usize, len: usize) {
        let k = self.index(i, x0, y, z);
        crate::rows::prefetch(&self.f[k..k + len.min(self.n[0] - x0)]);
    }

    /// The 19 (post-collision) populations of site (x, y, z).
    pub fn site(&self, x: usize, y: usize, z: usize) -> [f64; Q] {
        column(&self.f, self.index(0, x, y, z), self.n[0] * self.n[1])
    }

    /// The 19 pre-collision populations of site (x, y, z) at the current time: what the
    /// last step pulled from its neighbours (from the previous state, with periodic
    /// wrap; meaningful for sites whose neighbours are all inside the block, and until
    /// the next step). Zero before the first step.
    pub fn pre_collision_site(&self, x: usize, y: usize, z: usize) -> [f64; Q] {
        let n = self.n;
        let p = [x, y, z];
        if (0..3).all(|a| p[a] > 0 && p[a] + 1 < n[a]) {
            return self.pulled_from(&self.g, p);
        }
        std::array::from_fn(|i| {
            let s = [0, 1, 2].map(|a| match E[i][a] {
                1 if p[a] == 0 => n[a] - 1,
                1 => p[a] - 1,
                -1 if p[a] + 1 == n[a] => 0,
                -1 => p[a] + 1,
                _ => p[a],
            });
            self.g[self.index(i, s[0], s[1], s[2])].load(W[i])
        })
    }

    /// The 19 populations that site `c` will pull in the next step (the post-collision
    /// population i of c - e_i, by fixed offsets), for a site whose neighbours all lie
    /// in the block.
    ///
    /// # Panics
    /// If a neighbour of `c` lies outside the block.
    pub fn pulled_site(&self, c: [usize; 3]) -> [f64; Q] {
        let n = self.n;
        assert!(
            (0..3).all(|a| c[a] > 0 && c[a] + 1 < n[a]),
            "pulled_site of a site on the block's faces"
        );
        self.pulled_from(&self.f, c)
    }

    /// Population i of site c - e_i in `arr` (either population array), for a site `c`
    /// whose neighbours all lie in the block: a fixed offset per population, no wrap.
    fn pulled_from(&self, arr: &[S], c: [usize; 3]) -> [f64; Q] {
        let n = self.n;
        let base = self.index(0, c[0], c[1], c[2]);
        let plane = n[0] * n[1];
        std::array::from_fn(|i| {
            let back = (E[i][2] as isize * Q as isize * n[1] as isize + E[i][1] as isize)
                * n[0] as isize
                + E[i][0] as isize;
            arr[(base + i * plane).wrapping_add_signed(-back)].load(W[i])
        })
    }

    /// Overwrite the populations of site (x, y, z), as a post-collision state without
    /// body force there (its stored velocity becomes momentum / density): how a
    /// multi-block solver imposes the interface values of a block.
    pub fn set_site(&mut self, x: usize, y: usize, z: usize, f: &[f64; Q]) {
        let [nx, ny, _] = self.n;
        let (plane, velocity) = (Q * nx * ny, nx * ny);
        set_in_plane(
            &mut self.f[z * plane..(z + 1) * plane],
            Some(&mut self.fields.velocity[z * velocity..(z + 1) * velocity]),
            [nx, ny],
            [x, y],
            f,
        );
    }

    /// [`UniformBlock::set_site`] for each site of `sites` (ordered by z) with the
    /// populations of `values`, the z planes in parallel: the same result as one call
    /// per site in any order, except that the velocities are stored only on the rows
    /// the steps keep ([`SiteFields::set_velocity_rows`]).
    ///
    /// # Panics
    /// If `values` is not one per site, a site lies outside the block, or the sites are
    /// not ordered by z.
    pub fn set_sites(&mut self, sites: &[[usize; 3]], values: &[[f64; Q]]) {
        let runs: Vec<([usize; 3], usize)> = sites.iter().map(|&p| (p, 1)).collect();
        self.set_runs(&runs, values);
    }

    /// [`UniformBlock::set_sites`] for runs of sites along x: run `(start, len)` the
    /// sites `start` .. `start + len - 1` along x, `values` one per site in run order,
    /// the runs ordered by z. Each population's run is written in one sweep (one stream
    /// at a time, rather than 19 for each site): the same result as `set_sites`.
    ///
    /// # Panics
    /// If `values` is not one per site, a run leaves the block, or the runs are not
    /// ordered by z.
    pub fn set_runs(&mut self, runs: &[([usize; 3], usize)], values: &[[f64; Q]]) {
        let [nx, ny, _] = self.n;
        // where each run's values start
        let offset = crate::rows::run_offsets(runs, values.len(), self.n);
        let (plane, velocity) = (Q * nx * ny, nx * ny);
        let rows = self.fields.velocity_rows.as_ref();
        self.f
            .par_chunks_mut(plane)
            .zip(self.fields.velocity.par_chunks_mut(velocity))
            .enumerate()
            .for_each(|(z, (f, v))| {
                let (lo, hi) = (
                    runs.partition_point(|r| r.0[2] < z),
                    runs.partition_point(|r| r.0[2] <= z),
                );
                for (&([x, y, _], len), &from) in runs[lo..hi].iter().zip(&offset[lo..hi]) {
                    if len == 1 {
                        // one site: its 19 slots directly
                        let v = keeps(rows, y, z).then_some(&mut *v);
                        set_in_plane(f, v, [nx, ny], [x, y], &values[from]);
                        continue;
                    }
                    let vals = &values[from..from + len];
                    for (i, w) in W.iter().enumerate() {
                        let row = (i * ny + y) * nx + x;
                        for (slot, pop) in f[row..row + len].iter_mut().zip(vals) {
                            *slot = S::store(pop[i], *w);
                        }
                    }
                    if keeps(rows, y, z) {
                        for (u, pop) in v[y * nx + x..y * nx + x + len].iter_mut().zip(vals) {
                            let (rho, m) = density_momentum(pop);
                            *u = m.map(|c| c / rho);
                        }
                    }
                }
            });
    }

    /// Recompute the stored velocity field from the populations.
    fn refresh_velocity(&mut self) {
        let [nx, ny, nz] = self.n;
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    self.fields.velocity[(z * ny + y) * nx + x] = self.moments(x, y, z).1;
                }
            }
        }
    }

    /// The body force and the velocity field ([`SiteFields`]).
    pub fn fields(&self) -> &SiteFields {
        &self.fields
    }

    /// The body force and the velocity field, to set.
    pub fn fields_mut(&mut self) -> &mut SiteFields {
        &mut self.fields
    }

    /// The axis boundaries (x, y, z).
    pub fn boundaries(&self) -> [AxisBoundary; 3] {
        self.boundaries
    }

    /// Write the complete state (steps, populations, force and velocity fields) as
    /// little-endian bytes; [`UniformBlock::restore`] reads it back bit for bit.
    pub fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        let force = self.fields.force.as_deref();
        write_state(
            out,
            b"CFL2",
            self.steps,
            &self.f,
            force,
            &self.fields.velocity,
        )
    }

    /// Restore a state written by [`UniformBlock::checkpoint`], or by
    /// [`crate::InPlaceBlock::checkpoint`] (the same populations in the in-place
    /// layout, converted), for a block of the same size and storage; a failed restore
    /// leaves the block as it was.
    pub fn restore(&mut self, input: &mut dyn std::io::Read) -> std::io::Result<()> {
        let what = "not a checkpoint of this lattice block and storage";
        let (tag, st) = read_state::<S>(
            input,
            &[b"CFL2", crate::inplace::CHECKPOINT_TAG],
            what,
            self.f.len(),
            self.fields.velocity.len(),
        )?;
        // the velocity field as the last collision computed it (with f32 storage it
        // differs in the last bits from the stored populations' moments)
        let f;
        (self.steps, f, self.fields.force, self.fields.velocity) = st;
        if tag == 0 {
            self.f.copy_from_slice(&f);
        } else {
            // each population from the in-place slot it was held in
            let out = &mut self.f;
            crate::inplace::layout_pairs(self.n, self.steps, |two, one| out[two] = f[one]);
        }
        self.fields.force_rows = None;
        Ok(())
    }

    /// Density and velocity at a site, with the half-force correction of Eq. (27).
    ///
    /// The arrays hold post-collision populations, whose momentum exceeds the
    /// pre-collision one by exactly the force F (relaxation towards u = (m + F/2)/rho
    /// adds omega F/2, the source term (1 - omega/2) F). The physical velocity
    /// (m_pre + F/2)/rho is therefore (m_post - F/2)/rho.
    pub fn moments(&self, x: usize, y: usize, z: usize) -> (f64, [f64; 3]) {
        self.moments_of(&self.site(x, y, z), x, y, z)
    }

    /// [`UniformBlock::moments`] of site (x, y, z) from its populations `f`, as
    /// [`UniformBlock::site`] gave them (for a caller that holds them already).
    pub fn moments_of(&self, f: &[f64; Q], x: usize, y: usize, z: usize) -> (f64, [f64; 3]) {
        let (rho, m) = density_momentum(f);
        let s = (z * self.n[1] + y) * self.n[0] + x;
        let half = self
            .fields
            .force
            .as_ref()
            .map_or([0.0; 3], |f| f[s].map(|v| 0.5 * v));
        (rho, [0, 1, 2].map(|a| (m[a] - half[a]) / rho))
    }

    /// Add `drho` to the rest populations at `slots` (storage indices of population 0,
    /// `facemass::rest_slots`): mass, no momentum.
    pub fn add_rest_density(&mut self, slots: &[usize], drho: f64) {
        // the slots lie a cache line or more apart (on the x faces, a line each): each
        // slot's line asked for 16 slots before it is reached
        for (j, &k) in slots.iter().enumerate() {
            if let Some(&ahead) = slots.get(j + 16) {
                crate::rows::prefetch_line(self.f.as_ptr().wrapping_add(ahead));
            }
            self.f[k] = S::store(self.f[k].load(W[0]) + drho, W[0]);
        }
    }

    /// Total mass, summed in a fixed order.
    pub fn mass(&self) -> f64 {
        let row = self.n[0] * self.n[1];
        self.f
            .iter()
            .enumerate()
            .map(|(k, v)| v.load(W[(k / row) % Q]))
            .sum()
    }

    /// One time step: pull-stream and collide (with forcing), all planes in parallel.
    pub fn step(&mut self) {
        let [nx, ny, nz] = self.n;
        let plane = Q * nx * ny;
        let omega = 1.0 / self.tau;
        let omega_odd = 1.0 / self.tau_odd();
        let src = &self.f;
        let force = self.fields.force.as_deref();
        let force_rows = self.fields.force_rows.clone();
        let velocity_rows = self.fields.velocity_rows.clone();
        let bounds = self.boundaries;
        let imposed = self.imposed.as_deref();
        let time = (self.steps + 1) as f64;
        let tau = self.tau;
        let sweep = self.sweep;
        assert!(
            imposed.is_some() || !bounds.contains(&AxisBoundary::Velocity),
            "velocity faces need an imposed flow (with_imposed_flow)"
        );
        self.g
            .par_chunks_mut(plane)
            .zip(self.fields.velocity.par_chunks_mut(nx * ny))
            .enumerate()
            .for_each(|(z, (out, vel))| {
                // Interface faces are overwritten after the step: their rows are skipped
                // (left stale), the end sites of the other rows are computed anyway.
                let skip = |axis: usize, c: usize, n: usize| {
                    bounds[axis] == AxisBoundary::Interface && (c == 0 || c + 1 == n)
                };
                if skip(2, z, nz) {
                    return;
                }
                // rows whose pull crosses no wall and whose sites lie on no face
                let interior = |axis: usize, c: usize, n: usize| match bounds[axis] {
                    AxisBoundary::Periodic => true,
                    _ => c != 0 && c + 1 != n,
                };
                // without AVX2 the default takes the row passes, which vectorise
                // portably (the portable fused kernel is 3 x slower than they are)
                let simd = sweep == Sweep::FusedSimd && crate::isa::has_avx2();
                let fused = sweep == Sweep::Fused || simd;
                ROW.with(|row| {
                    VEL_SCRATCH.with(|scratch| {
                        let mut row = row.borrow_mut();
                        row.resize((Q + 9) * nx, 0.0);
                        let mut scratch = scratch.borrow_mut();
                        scratch.resize(nx, [0.0; 3]);
                        for y in (0..ny).filter(|&y| !skip(1, y, ny)) {
                            let frow = row_force(force, force_rows.as_ref(), [nx, ny], y, z);
                            // the vector kernels store a row's velocities only where they
                            // are kept; the portable ones write the others to the scratch row
                            let kept = keeps(velocity_rows.as_ref(), y, z);
                            let vrow = if kept {
                                &mut vel[y * nx..(y + 1) * nx]
                            } else {
                                &mut scratch[..nx]
                            };
                            if fused && nx >= 3 && interior(1, y, ny) && interior(2, z, nz) {
                                // the fused path: no wall or face in y and z
                                let ctx = SiteCtx {
                                    src,
                                    bounds,
                                    dims: [nx, ny, nz],
                                    imposed,
                                    time,
                                    tau,
                                };
                                fast_row(
                                    &ctx,
                                    out,
                                    vrow,
                                    kept,
                                    frow,
                                    [y, z],
                                    [omega, omega_odd],
                                    simd,
                                );
                                continue;
                            }
                            // pull the 19 rows
                            for i in 0..Q {
                                let [ex, ey, ez] = E[i];
                                let dst = &mut row[i * nx..(i + 1) * nx];
                                let (ys, zs) = (y as isize - ey as isize, z as isize - ez as isize);
                                let wall_y = outside(bounds[1], ys, ny);
                                let wall_z = outside(bounds[2], zs, nz);
                                if let Some(uw) = wall_y.or(wall_z) {
                                    // the whole row comes back from a y or z wall, unshifted
                                    let base = ((z * Q + OPP[i]) * ny + y) * nx;
                                    let c = 6.0
                                        * W[i]
                                        * (ex as f64 * uw[0]
                                            + ey as f64 * uw[1]
                                            + ez as f64 * uw[2]);
                                    for (d, s) in dst.iter_mut().zip(&src[base..base + nx]) {
                                        *d = s.load(W[i]) + c;
                                    }
                                    continue;
                                }
                                let ys = wrap(ys, ny);
                                let zs = wrap(zs, nz);
                                let base = ((zs * Q + i) * ny + ys) * nx;
                                let srow = &src[base..base + nx];
                                let w = W[i];
                                let load = |d: &mut [f64], s: &[S]| {
                                    for (d, s) in d.iter_mut().zip(s) {
                                        *d = s.load(w);
                                    }
                                };
                                match ex {
                                    0 => load(dst, srow),
                                    1 => {
                                        load(&mut dst[1..], &srow[..nx - 1]);
                                        dst[0] = srow[nx - 1].load(w);
                                    }
                                    _ => {
                                        load(&mut dst[..nx - 1], &srow[1..]);
                                        dst[nx - 1] = srow[0].load(w);
                                    }
                                }
                                if let (AxisBoundary::Walls { lo, hi }, true) = (bounds[0], ex != 0)
                                {
                                    // the end site whose source lies beyond an x wall
                                    let (xe, uw) = if ex == 1 { (0, lo) } else { (nx - 1, hi) };
                                    let c = 6.0
                                        * W[i]
                                        * (ex as f64 * uw[0]
                                            + ey as f64 * uw[1]
                                            + ez as f64 * uw[2]);
                                    dst[xe] =
                                        src[((z * Q + OPP[i]) * ny + y) * nx + xe].load(w) + c;
                                }
                            }
                            if let Some(im) = imposed {
                                velocity_faces(
                                    &mut row,
                                    src,
                                    bounds,
                                    [nx, ny, nz],
                                    y,
                                    z,
                                    im,
                                    time,
                                    tau,
                                );
                            }
                            let (pulled, work) = row.split_at_mut(Q * nx);
                            if simd && nx >= 4 {
                                // the vector kernel, from the pulled rows (the same arithmetic)
                                let mut r = fused::Row {
                                    src: &*pulled,
                                    // site x reads pulled[from[i] + x - e_ix] = pulled[i nx + x]
                                    from: std::array::from_fn(|i| {
                                        ((i * nx) as isize + E[i][0] as isize) as usize
                                    }),
                                    out: &mut *out,
                                    to: std::array::from_fn(|i| (i * ny + y) * nx),
                                    vel: if kept { &mut *vrow } else { &mut [] },
                                    nx,
                                    wrap: false,
                                    force: frow,
                                    ends: None,
                                };
                                if vector::pulled_row(&mut r, omega, omega_odd) {
                                    continue;
                                }
                            }
                            collide_row(
                                pulled,
                                work,
                                frow,
                                nx,
                                omega,
                                omega_odd,
                                |i| {
                                    let o = (i * ny + y) * nx;
                                    // row i of this plane's own output slice
                                    o..o + nx
                                },
                                out,
                                vrow,
                            );
                        }
                    })
                });
            });
        std::mem::swap(&mut self.f, &mut self.g);
        self.steps += 1;
    }
}

/// [`UniformBlock::set_site`] on the site (x, y) of one z plane: `f` the plane's
/// populations, `velocity` its velocities (`None`: the velocity is not stored).
/// The 19 populations of one site from a population array: `base` the slot of its
/// population 0, `plane` the stride between populations (one plane of rows).
#[inline]
fn column<S: Storage>(f: &[S], base: usize, plane: usize) -> [f64; Q] {
    let f = &f[base..=base + (Q - 1) * plane];
    std::array::from_fn(|i| f[i * plane].load(W[i]))
}

fn set_in_plane<S: Storage>(
    f: &mut [S],
    velocity: Option<&mut [[f64; 3]]>,
    [nx, ny]: [usize; 2],
    [x, y]: [usize; 2],
    pop: &[f64; Q],
) {
    let plane = nx * ny;
    let base = y * nx + x;
    let f = &mut f[base..=base + (Q - 1) * plane];
    for (i, fi) in pop.iter().enumerate() {
        f[i * plane] = S::store(*fi, W[i]);
    }
    if let Some(velocity) = velocity {
        let (rho, m) = density_momentum(pop);
        velocity[y * nx + x] = m.map(|v| v / rho);
    }
}

/// What the step of one plane needs to update a site by the general rules.
struct SiteCtx<'a, S: Storage> {
    src: &'a [S],
    bounds: [AxisBoundary; 3],
    dims: [usize; 3],
    imposed: Option<&'a Imposed>,
    time: f64,
    tau: f64,
}

/// The populations that site (x, y, z) pulls, by the rules of the row-wise pull: from
/// beyond a y or z wall (checked first) or an x wall, the opposite population leaving
/// the site itself plus the moving-wall term; otherwise from x - e_i with periodic wrap.
fn pull_site<S: Storage>(c: &SiteCtx<'_, S>, [x, y, z]: [usize; 3]) -> [f64; Q] {
    let [nx, ny, nz] = c.dims;
    let at = |i: usize, x: usize, y: usize, z: usize| ((z * Q + i) * ny + y) * nx + x;
    std::array::from_fn(|i| {
        let [ex, ey, ez] = E[i];
        let (xs, ys, zs) = (
            x as isize - ex as isize,
            y as isize - ey as isize,
            z as isize - ez as isize,
        );
        let wall = outside(c.bounds[1], ys, ny)
            .or(outside(c.bounds[2], zs, nz))
            .or(outside(c.bounds[0], xs, nx));
        if let Some(uw) = wall {
            let m = 6.0 * W[i] * (ex as f64 * uw[0] + ey as f64 * uw[1] + ez as f64 * uw[2]);
            return c.src[at(OPP[i], x, y, z)].load(W[i]) + m;
        }
        let xs = wrap(xs, nx);
        let ys = wrap(ys, ny);
        let zs = wrap(zs, nz);
        c.src[at(i, xs, ys, zs)].load(W[i])
    })
}

/// One row (y, z) whose pull crosses no y or z wall and whose sites lie on no y or z
/// face, by the fused kernel ([`crate::fused`]; the vector build where `simd`), its two end
/// sites by the same kernel with the periodic wrap, or by the general rules (x walls,
/// Zou-He faces). `out` is the plane's output slice, `vel` the row's velocities,
/// `force` the row's body force where it carries one; the vector kernel stores the
/// velocities only where `kept` (the portable one always: `vel` may be scratch).
#[allow(clippy::too_many_arguments)]
fn fast_row<S: Storage>(
    c: &SiteCtx<'_, S>,
    out: &mut [S],
    vel: &mut [[f64; 3]],
    kept: bool,
    force: Option<&[[f64; 3]]>,
    [y, z]: [usize; 2],
    [omega, omega_odd]: [f64; 2],
    simd: bool,
) {
    let [nx, ny, nz] = c.dims;
    let periodic_x = matches!(
        c.bounds[0],
        AxisBoundary::Periodic | AxisBoundary::Interface
    );
    // the start of each population's source row
    let from: [usize; Q] = std::array::from_fn(|i| {
        let ys = wrap(y as isize - E[i][1] as isize, ny);
        let zs = wrap(z as isize - E[i][2] as isize, nz);
        ((zs * Q + i) * ny + ys) * nx
    });
    let to: [usize; Q] = std::array::from_fn(|i| (i * ny + y) * nx);
    // the end sites' populations by the general rules (x walls, Zou-He faces)
    let end_site = |x: usize| -> [f64; Q] {
        let mut f = if c.bounds[0] == AxisBoundary::Velocity {
            // no wall anywhere: the pull of the interior, wrapped (the populations
            // from beyond the face are unknowns, rebuilt by Zou-He)
            std::array::from_fn(|i| {
                c.src[from[i] + wrap(x as isize - E[i][0] as isize, nx)].load(W[i])
            })
        } else {
            pull_site(c, [x, y, z])
        };
        if let (AxisBoundary::Velocity, Some(im)) = (c.bounds[0], c.imposed) {
            let normal = if x == 0 { 1 } else { -1 };
            face_site(&mut f, [x, y, z], [normal, 0, 0], im, c.time, c.tau, |nb| {
                site_density(c.src, [nx, ny], nb)
            });
        }
        f
    };
    // f64 storage: the vector kernel collides the end sites too, from their rebuilt
    // populations (the same bits as one by one); f32 keeps them in f64 one by one
    let f64_storage = std::any::TypeId::of::<S>() == std::any::TypeId::of::<f64>();
    let ends = (!periodic_x && simd && f64_storage).then(|| [end_site(0), end_site(nx - 1)]);
    let vector = simd && nx >= 4 && {
        let mut row = fused::Row {
            src: c.src,
            from,
            out: &mut *out,
            to,
            vel: if kept { &mut *vel } else { &mut [] },
            nx,
            wrap: periodic_x,
            force,
            ends,
        };
        vector::row(&mut row, omega, omega_odd)
    };
    if !vector {
        let mut row = fused::Row {
            src: c.src,
            from,
            out: &mut *out,
            to,
            vel: &mut *vel,
            nx,
            wrap: periodic_x,
            force,
            ends: None,
        };
        fused::row_portable(&mut row, omega, omega_odd);
    }
    // the end sites one by one where the vector kernel did not take them
    let ends_done = vector && ends.is_some();
    if !periodic_x && !ends_done {
        for (k, x) in [0, nx - 1].into_iter().enumerate() {
            let f = match ends {
                Some(e) => e[k],
                None => end_site(x),
            };
            // the fused kernel's collision of one site (the bits of `collide_row`'s)
            let (post, v) = collide(&f, force.map(|g| g[x]), omega, omega_odd);
            for (i, p) in post.iter().enumerate() {
                out[(i * ny + y) * nx + x] = S::store(*p, W[i]);
            }
            vel[x] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::d3q19::equilibrium;
    use capflow_core::glam::DVec3;
    use std::f64::consts::PI;

    /// Taylor-Green vortex u = U (-cos kx sin ky, sin kx cos ky, 0), whose amplitude
    /// decays as exp(-2 nu k^2 t). The amplitude is the projection of the velocity on
    /// the vortex mode, which filters out the acoustic modes that the initial state
    /// excites. Returns the measured rate over the analytic one.
    fn taylor_green(n: usize, collision: Collision, steps: u64) -> f64 {
        taylor_green_in::<f64>(n, collision, steps)
    }

    fn taylor_green_in<S: Storage>(n: usize, collision: Collision, steps: u64) -> f64 {
        let tau = 0.8;
        let mut lat = UniformBlock::<S>::new([n, n, 1], tau, collision);
        let k = 2.0 * PI / n as f64;
        // diffusive scaling: U ~ 1/N, so the Mach-number error (U^2) falls like the
        // truncation error (dx^2)
        let u0 = 0.32 / n as f64;
        lat.initialise(|[x, y, _]| {
            let (x, y) = (x as f64 * k, y as f64 * k);
            let u = [-u0 * x.cos() * y.sin(), u0 * x.sin() * y.cos(), 0.0];
            let p = -0.25 * u0 * u0 * ((2.0 * x).cos() + (2.0 * y).cos());
            let g = [
                [u0 * k * x.sin() * y.sin(), u0 * k * x.cos() * y.cos(), 0.0],
                [
                    -u0 * k * x.cos() * y.cos(),
                    -u0 * k * x.sin() * y.sin(),
                    0.0,
                ],
                [0.0; 3],
            ];
            (1.0 + p / CS2, u, g)
        });
        let amplitude = |l: &UniformBlock<S>| {
            let mut a = 0.0;
            for y in 0..n {
                for x in 0..n {
                    let (_, u) = l.moments(x, y, 0);
                    let (xs, ys) = (x as f64 * k, y as f64 * k);
                    a += -u[0] * xs.cos() * ys.sin() + u[1] * xs.sin() * ys.cos();
                }
            }
            a
        };
        let a0 = amplitude(&lat);
        for _ in 0..steps {
            lat.step();
        }
        let rate = -(amplitude(&lat) / a0).ln() / steps as f64;
        rate / (2.0 * lat.viscosity() * k * k)
    }

    /// Decay rate within 0.5 % at 32^2 (BGK and TRT). BGK converges at second order
    /// (16, 32, 64: observed order >= 1.8; measured 0.47 %, 0.11 %, 0.028 %). TRT with
    /// the magic 3/16 is about ten times more accurate (3e-4, 1.2e-4, 3e-5), below the
    /// uninitialised higher-order moments' transient, so its order is not asserted, only
    /// the bound 5e-4 at every size.
    #[test]
    fn taylor_green_decay_rate_and_order() {
        let sizes = [16usize, 32, 64];
        let run = |c: Collision| -> Vec<f64> {
            sizes
                .iter()
                .map(|&n| (taylor_green(n, c, (n * n / 8) as u64) - 1.0).abs())
                .collect()
        };
        let bgk = run(Collision::Bgk);
        assert!(bgk[1] < 5e-3, "BGK: 32^2 rate error {}", bgk[1]);
        for w in bgk.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(order >= 1.8, "BGK: errors {bgk:?}, order {order}");
        }
        let trt = run(Collision::Trt { magic: 3.0 / 16.0 });
        eprintln!("Taylor-Green rate errors at 16, 32, 64: BGK {bgk:?}, TRT {trt:?}");
        assert!(trt.iter().all(|&e| e < 5e-4), "TRT: errors {trt:?}");
    }

    /// f32 storage (of f_i - w_i) and f64 storage give the same Taylor-Green decay rate
    /// to 1e-5 relative: the f32 round-off on deviations of order U = 0.01 is ~1e-9.
    #[test]
    fn f32_and_f64_agree() {
        for c in [Collision::Bgk, Collision::Trt { magic: 3.0 / 16.0 }] {
            let a = taylor_green_in::<f64>(32, c, 128);
            let b = taylor_green_in::<f32>(32, c, 128);
            assert!((a - b).abs() < 1e-5 * a, "{c:?}: f64 {a} vs f32 {b}");
        }
    }

    /// Mass is conserved to round-off with periodic faces, also with a body force; and
    /// a uniform force accelerates the fluid at exactly F/rho per step (Eq. 27).
    #[test]
    fn mass_and_momentum() {
        let n = [8, 6, 5];
        let sites = n[0] * n[1] * n[2];
        let mut lat = UniformBlock::<f64>::new(n, 0.7, Collision::Trt { magic: 0.25 });
        lat.initialise(|[x, y, z]| {
            (
                1.0 + 0.01 * ((x * 7 + y * 3 + z) % 5) as f64,
                [0.01 * (y as f64).sin(), 0.0, 0.002],
                [[0.0; 3]; 3],
            )
        });
        let m0 = lat.mass();
        let g = 1e-5;
        lat.fields_mut().set_force(Some(vec![[g, 0.0, 0.0]; sites]));
        let momentum = |l: &UniformBlock| {
            let mut p = 0.0;
            for z in 0..n[2] {
                for y in 0..n[1] {
                    for x in 0..n[0] {
                        let (rho, u) = l.moments(x, y, z);
                        p += rho * u[0];
                    }
                }
            }
            p
        };
        let p0 = momentum(&lat);
        for _ in 0..100 {
            lat.step();
        }
        assert!(
            (lat.mass() - m0).abs() < 1e-12 * m0,
            "mass drift {}",
            lat.mass() - m0
        );
        let p1 = momentum(&lat);
        // the velocity field kept by the collision is the moments' velocity
        for z in 0..n[2] {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let v = lat.fields().velocity()[(z * n[1] + y) * n[0] + x];
                    let (_, u) = lat.moments(x, y, z);
                    for a in 0..3 {
                        assert!(
                            (v[a] - u[a]).abs() < 1e-15,
                            "velocity field at ({x}, {y}, {z})"
                        );
                    }
                }
            }
        }
        assert!(
            (p1 - p0 - 100.0 * g * sites as f64).abs() < 1e-12,
            "momentum gain {} vs {}",
            p1 - p0,
            100.0 * g * sites as f64
        );
    }

    fn walls_on(axis: usize, lo: [f64; 3], hi: [f64; 3]) -> [AxisBoundary; 3] {
        let mut b = [AxisBoundary::Periodic; 3];
        b[axis] = AxisBoundary::Walls { lo, hi };
        b
    }

    /// Force-driven Poiseuille flow between half-way bounce-back walls, for walls on
    /// each axis in turn (the x walls take another code path than the y and z walls).
    /// The steady profile is u(s) = g/(2 nu) (s + 1/2)(H - 1/2 - s) + u_s with the
    /// uniform slip u_s = g (16 Lambda - 3) / (24 nu), Lambda = (tau - 1/2)(tau_odd - 1/2)
    /// (Lambda = (tau - 1/2)^2 for BGK; Ginzburg & d'Humieres 2003): TRT with the magic
    /// 3/16 is exact, to 1e-10 of the peak velocity (after 20000 steps the transient,
    /// exp(-pi^2 nu t / H^2), is below 1e-12); BGK's slip matches its formula to 1e-9.
    #[test]
    fn poiseuille_between_bounce_back_walls() {
        let h = 8;
        let g = 1e-6;
        for axis in 0..3 {
            let flow = (axis + 1) % 3;
            for (tau, c) in [
                (0.6, Collision::Trt { magic: 3.0 / 16.0 }),
                (1.3, Collision::Trt { magic: 3.0 / 16.0 }),
                (0.6, Collision::Bgk),
                (0.9, Collision::Bgk),
                (0.8, Collision::Trt { magic: 0.25 }),
            ] {
                let mut n = [1; 3];
                n[axis] = h;
                let mut lat = UniformBlock::<f64>::new(n, tau, c)
                    .with_boundaries(walls_on(axis, [0.0; 3], [0.0; 3]));
                let mut force = [0.0; 3];
                force[flow] = g;
                lat.fields_mut().set_force(Some(vec![force; h]));
                let m0 = lat.mass();
                for _ in 0..20000 {
                    lat.step();
                }
                let nu = lat.viscosity();
                let magic = match c {
                    Collision::Bgk => (tau - 0.5) * (tau - 0.5),
                    Collision::Trt { magic } => magic,
                };
                let slip = g * (16.0 * magic - 3.0) / (24.0 * nu);
                let peak = g * (h * h) as f64 / (8.0 * nu);
                let tol = if magic == 3.0 / 16.0 { 1e-10 } else { 1e-9 };
                for s in 0..h {
                    let mut at = [0; 3];
                    at[axis] = s;
                    let (_, u) = lat.moments(at[0], at[1], at[2]);
                    let sf = s as f64;
                    let want = g / (2.0 * nu) * (sf + 0.5) * (h as f64 - 0.5 - sf) + slip;
                    assert!(
                        (u[flow] - want).abs() < tol * peak,
                        "walls on {axis}, {c:?}, tau {tau}, site {s}: {} vs {want}",
                        u[flow]
                    );
                    assert!(u[axis].abs() < 1e-14, "no flow through the walls");
                }
                // round-off only: at most two units of the last place per step
                assert!(
                    (lat.mass() - m0).abs() < 20000.0 * 2.2e-16 * m0,
                    "mass conserved with walls: drift {:e}",
                    lat.mass() / m0 - 1.0
                );
            }
        }
    }

    /// Couette flow between walls moving at -U and +U: the linear profile is exact for
    /// any tau (to round-off once converged), for walls on each axis.
    #[test]
    fn couette_is_exact() {
        let h = 10;
        let u = 0.01;
        for axis in 0..3 {
            let flow = (axis + 2) % 3;
            for tau in [0.55, 0.8, 1.7] {
                let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
                lo[flow] = -u;
                hi[flow] = u;
                let mut n = [1; 3];
                n[axis] = h;
                let mut lat = UniformBlock::<f64>::new(n, tau, Collision::Bgk)
                    .with_boundaries(walls_on(axis, lo, hi));
                let steps = (40.0 * (h * h) as f64
                    / (std::f64::consts::PI.powi(2) * lat.viscosity()))
                    as usize;
                for _ in 0..steps {
                    lat.step();
                }
                for s in 0..h {
                    let mut at = [0; 3];
                    at[axis] = s;
                    let (_, v) = lat.moments(at[0], at[1], at[2]);
                    let want = -u + 2.0 * u * (s as f64 + 0.5) / h as f64;
                    assert!(
                        (v[flow] - want).abs() < 1e-13,
                        "walls on {axis}, tau {tau}, site {s}: {} vs {want}",
                        v[flow]
                    );
                }
            }
        }
    }

    /// The seed's set-up: the planar flow of Eq. (3) imposed by Zou-He on all six faces
    /// (edges and corners by the imposed state), started at that flow, 400 steps on
    /// 16^3. The face, edge and corner sites carry the prescribed velocity to round-off
    /// (1e-14). Inside, the flow deviates from the linear field by an amount quadratic
    /// in the speed (halving every velocity divides the deviation by 4, asserted within
    /// 3.5 to 4.5): the O(u^2) compressibility and lattice-equilibrium error of LBM, not a
    /// boundary error. Measured: 1.7e-4 (Xi = 1) and 1.6e-3 (Xi = 4) of the largest speed
    /// 0.03-0.035; asserted below 3e-4 and 2.5e-3.
    #[test]
    fn imposed_planar_flow_stays() {
        use capflow_core::{BuildContext, FlowSpec};
        let run = |xi: f64, s: f64| -> (f64, f64, f64) {
            let flow = capflow_flows::PlanarFlowSpec { xi }
                .build(&BuildContext {
                    strain_rate: s,
                    modulus: 1.0,
                })
                .unwrap();
            let n = 16;
            let c = (n - 1) as f64 / 2.0;
            let mut lat = UniformBlock::<f64>::new([n; 3], 0.8, Collision::Bgk)
                .with_boundaries([AxisBoundary::Velocity; 3])
                .with_imposed_flow(flow, [c; 3]);
            lat.initialise_to_imposed_flow();
            let exact = capflow_flows::GeneralPlanarFlow::new(s, xi * s);
            for _ in 0..400 {
                lat.step();
            }
            let (mut inner, mut boundary, mut peak) = (0.0f64, 0.0f64, 0.0f64);
            for z in 0..n {
                for y in 0..n {
                    for x in 0..n {
                        let (_, u) = lat.moments(x, y, z);
                        let r = DVec3::new(x as f64 - c, y as f64 - c, z as f64 - c);
                        let want = capflow_core::FlowField::velocity(&exact, r, 0.0);
                        let dev = (DVec3::from_array(u) - want).length();
                        if [x, y, z].iter().any(|&k| k == 0 || k == n - 1) {
                            boundary = boundary.max(dev);
                        } else {
                            inner = inner.max(dev);
                        }
                        peak = peak.max(want.length());
                    }
                }
            }
            (inner, boundary, peak)
        };
        for (xi, s, bound) in [(1.0, 0.002, 3e-4), (4.0, 0.0008, 2.5e-3)] {
            let (inner, boundary, peak) = run(xi, s);
            assert!(
                boundary < 1e-14,
                "Xi = {xi}: boundary sites off by {boundary}"
            );
            assert!(
                inner < bound * peak,
                "Xi = {xi}: deviation {inner} against peak speed {peak}"
            );
            let (half, _, _) = run(xi, s / 2.0);
            let ratio = inner / half;
            assert!(
                (3.5..4.5).contains(&ratio),
                "Xi = {xi}: deviation ratio {ratio} on halving the speed"
            );
        }
    }

    /// The smooth state's moments: density rho, momentum rho u (the odd part carries
    /// none for a divergence-free gradient), and the non-equilibrium stress
    /// -even rho (G + G^T) / 3 of Chapman-Enskog; and it equals the term-by-term sums
    /// of its formula.
    #[test]
    fn smooth_state_moments() {
        let (rho, u) = (1.013, [0.031, -0.017, 0.022]);
        let g = [
            [0.004, -0.002, 0.001],
            [0.003, -0.0015, 0.0007],
            [-0.0009, 0.0011, -0.0025],
        ];
        let (even, odd) = (0.35, -0.6);
        let f = smooth_state(rho, u, &g, [even, odd]);
        let mut m0 = 0.0;
        let mut m1 = [0.0; 3];
        let mut m2 = [[0.0; 3]; 3];
        for i in 0..Q {
            let e = E[i].map(|v| v as f64);
            m0 += f[i];
            for a in 0..3 {
                m1[a] += f[i] * e[a];
                for b in 0..3 {
                    m2[a][b] += f[i] * e[a] * e[b];
                }
            }
            // the formula, term by term
            let (mut ege, mut mixed) = (0.0, 0.0);
            for a in 0..3 {
                for b in 0..3 {
                    ege += e[a] * e[b] * g[a][b];
                    mixed += (u[a] * e[b] + e[a] * u[b]) * g[a][b];
                }
            }
            let eu = e[0] * u[0] + e[1] * u[1] + e[2] * u[2];
            let direct = equilibrium(i, rho, u)
                - W[i] * rho * (even * (3.0 * ege) + odd * (9.0 * eu * ege - 3.0 * mixed));
            assert!((f[i] - direct).abs() < 1e-16, "population {i}");
        }
        assert!((m0 - rho).abs() < 1e-15);
        for a in 0..3 {
            assert!((m1[a] - rho * u[a]).abs() < 1e-16, "momentum {a}");
            for b in 0..3 {
                let eq = rho * u[a] * u[b] + if a == b { rho * CS2 } else { 0.0 };
                let neq = -even * rho * (g[a][b] + g[b][a]) / 3.0;
                assert!((m2[a][b] - eq - neq).abs() < 1e-15, "stress {a}{b}");
            }
        }
    }

    /// The update does not depend on the thread count.
    /// The three kernels give the same populations and velocities, bit for bit (for f32
    /// storage the vector kernel computes in f32: there within 1e-8), on every kind of
    /// face and row: periodic, Zou-He faces, moving walls on x or on y
    /// and z, body force on some rows, row lengths that are and are not multiples of
    /// the vector width, f64 and f32 storage.
    #[test]
    fn kernels_agree_bit_for_bit() {
        use capflow_core::{BuildContext, FlowSpec};
        fn run<S: Storage>(
            n: [usize; 3],
            bounds: [AxisBoundary; 3],
            collision: Collision,
            forced: bool,
            sweep: Sweep,
        ) -> (Vec<S>, Vec<[f64; 3]>) {
            let flow = capflow_flows::PlanarFlowSpec { xi: 2.0 }
                .build(&BuildContext {
                    strain_rate: 0.002,
                    modulus: 1.0,
                })
                .unwrap();
            let c = n.map(|k| (k - 1) as f64 / 2.0);
            let mut lat = UniformBlock::<S>::new(n, 0.7, collision)
                .with_boundaries(bounds)
                .with_imposed_flow(flow, c)
                .with_sweep(sweep);
            // a state with structure at every site (not a smooth field)
            lat.initialise(|[x, y, z]| {
                let h = |k: usize| ((x * 7 + y * 13 + z * 29 + k * 3) % 17) as f64 / 17.0 - 0.5;
                (
                    1.0 + 0.01 * h(0),
                    [0.02 * h(1), 0.02 * h(2), 0.02 * h(3)],
                    [
                        [0.001 * h(4), 0.0, 0.0],
                        [0.0, -0.001 * h(5), 0.0],
                        [0.0, 0.0, 0.0],
                    ],
                )
            });
            if forced {
                let [nx, ny, _] = n;
                let zr = 1..3;
                let yr = 2..4;
                let f = lat.fields_mut().force_in_rows_mut(zr.clone(), yr.clone());
                for z in zr {
                    for y in yr.clone() {
                        for x in 0..nx {
                            f[(z * ny + y) * nx + x] = [1e-4 * x as f64, -2e-4, 3e-5];
                        }
                    }
                }
            }
            for _ in 0..3 {
                lat.step();
            }
            (lat.f.to_vec(), lat.fields.velocity.clone())
        }
        let walls = AxisBoundary::Walls {
            lo: [0.0, 0.0, 0.01],
            hi: [0.0, -0.02, 0.0],
        };
        let wall_y = AxisBoundary::Walls {
            lo: [0.01, 0.0, 0.0],
            hi: [0.0, 0.0, -0.01],
        };
        let wall_z = AxisBoundary::Walls {
            lo: [0.01, 0.02, 0.0],
            hi: [-0.01, 0.0, 0.0],
        };
        let p = AxisBoundary::Periodic;
        let mut worst = 0.0f64;
        let cases = [
            ([8, 5, 4], [p; 3]),
            ([13, 6, 5], [p; 3]),
            ([4, 4, 4], [p; 3]),
            ([3, 4, 5], [p; 3]),
            ([11, 7, 6], [AxisBoundary::Velocity; 3]),
            ([16, 5, 5], [walls, p, p]),
            ([9, 6, 7], [p, wall_y, wall_z]),
            (
                [10, 6, 6],
                [AxisBoundary::Interface, p, AxisBoundary::Interface],
            ),
        ];
        for (n, bounds) in cases {
            for collision in [Collision::Bgk, Collision::Trt { magic: 3.0 / 16.0 }] {
                for forced in [false, true] {
                    let reference = run::<f64>(n, bounds, collision, forced, Sweep::Passes);
                    let reference32 = run::<f32>(n, bounds, collision, forced, Sweep::Passes);
                    for kernel in [Sweep::Fused, Sweep::FusedSimd] {
                        let what =
                            format!("{n:?} {bounds:?} {collision:?} forced {forced} {kernel:?}");
                        let got = run::<f64>(n, bounds, collision, forced, kernel);
                        assert!(got.0 == reference.0, "f64 populations differ: {what}");
                        let v = |v: &[[f64; 3]]| {
                            v.iter().flatten().map(|c| c.to_bits()).collect::<Vec<_>>()
                        };
                        assert!(
                            v(&got.1) == v(&reference.1),
                            "f64 velocities differ: {what}"
                        );
                        let got = run::<f32>(n, bounds, collision, forced, kernel);
                        if kernel == Sweep::FusedSimd && crate::isa::has_avx2() {
                            // f32 arithmetic on the deviations (eight lanes): not the
                            // reference's bits, within a few f32 ulps of the largest
                            // deviation (about 0.03 here: 2e-9 per ulp); measured 1.3e-9, bound 1e-8
                            let dev = |a: &[f32], b: &[f32]| {
                                a.iter()
                                    .zip(b)
                                    .map(|(x, y)| (x - y).abs())
                                    .fold(0.0f32, f32::max)
                            };
                            let dv = got.1.iter().flatten().zip(reference32.1.iter().flatten());
                            let dv = dv.map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
                            let dp = dev(&got.0, &reference32.0);
                            worst = worst.max(dp as f64).max(dv);
                            assert!(dp < 1e-8 && dv < 1e-8, "f32: {dp:e} {dv:e}: {what}");
                        } else {
                            assert!(got.0 == reference32.0, "f32 populations differ: {what}");
                            assert!(
                                v(&got.1) == v(&reference32.1),
                                "f32 velocities differ: {what}"
                            );
                        }
                    }
                }
            }
        }
        println!("f32 arithmetic against the f64 reference: largest difference {worst:.2e}");
    }

    /// `set_runs` leaves the block as `set_sites` of the same sites does (each site its
    /// own run, set slot by slot): populations and stored velocities bit for bit, both
    /// storages, runs of one site and of many, velocities kept on some rows only.
    #[test]
    fn set_runs_is_set_sites() {
        fn check<S: Storage>() {
            let n = [9, 6, 5];
            let mut runs = Vec::new();
            for z in 0..n[2] {
                for y in 0..n[1] {
                    match (y + z) % 3 {
                        0 => runs.push(([0, y, z], n[0])),
                        1 => runs.extend([([0, y, z], 1), ([8, y, z], 1)]),
                        _ => runs.push(([2, y, z], 4)),
                    }
                }
            }
            let sites: Vec<[usize; 3]> = runs
                .iter()
                .flat_map(|&([x, y, z], len)| (x..x + len).map(move |x| [x, y, z]))
                .collect();
            let values: Vec<[f64; Q]> = (0..sites.len())
                .map(|k| std::array::from_fn(|i| W[i] * (1.0 + 0.01 * ((k * 7 + i) % 13) as f64)))
                .collect();
            let mut a = UniformBlock::<S>::new(n, 0.8, Collision::Bgk);
            a.initialise(|_| (1.0, [0.01, 0.0, 0.0], [[0.0; 3]; 3]));
            a.fields_mut().set_velocity_rows(Some((1..4, 2..5)));
            let mut b = a.clone();
            a.set_sites(&sites, &values);
            b.set_runs(&runs, &values);
            for (p, q) in a.f.iter().zip(&b.f) {
                assert_eq!(p.load(0.0).to_bits(), q.load(0.0).to_bits());
            }
            for (u, v) in a.fields().velocity().iter().zip(b.fields().velocity()) {
                assert_eq!(u.map(f64::to_bits), v.map(f64::to_bits));
            }
        }
        check::<f64>();
        check::<f32>();
    }

    #[test]
    fn thread_independent() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut lat = UniformBlock::<f64>::new([12, 10, 8], 0.6, Collision::Bgk);
            lat.initialise(|[x, y, z]| {
                (
                    1.0,
                    [
                        0.01 * (x as f64 * 0.5).sin(),
                        0.01 * (z as f64).cos(),
                        0.003 * y as f64,
                    ],
                    [[0.0; 3]; 3],
                )
            });
            pool.install(|| (0..20).for_each(|_| lat.step()));
            lat.f
        };
        assert_eq!(run(1), run(3));
    }
}
