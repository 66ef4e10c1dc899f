//! A D3Q19 block in one array, updated in place by the AA pattern (Bailey, Myre, Walsh,
//! Lilja & Perrin 2009), the one-array scheme that issue #3 asked to be measured against
//! the two arrays of [`UniformBlock`](crate::UniformBlock); periodic axes and Zou-He
//! velocity faces (the seed's boundary).
//!
//! Each population has one slot per site; the two kinds of step alternate:
//!
//! * even step: site x reads its pre-collision populations from its own slots,
//!   `f_i(x) = A[i][x]`, collides, and writes `f*_i(x)` to `A[opp(i)][x]` (no streaming);
//! * odd step: site x reads `f_i(x) = A[opp(i)][x - e_i]` (what the neighbour's even
//!   step left), collides, and writes `f*_i(x)` to `A[i][x + e_i]` (streamed on).
//!
//! Between steps the post-collision population i of site x is `A[i][x + e_i]` after an
//! odd step (and initially) and `A[opp(i)][x]` after an even one. Each site reads and
//! writes the same 19 slots, different from every other site's, so the sites of a
//! step may be updated in any order and in parallel; every update moves one read and
//! one write per population, with no second array and no read for ownership of the
//! written lines (304 bytes per update in f64 against 456 with two arrays).
//!
//! Velocity faces: the populations from beyond a face are read and written with
//! periodic wrap, so they land only on the unknowns of the opposite face's sites. As the
//! slots a site reads in a step are the ones it writes, a face site's populations are
//! gathered before the sweep, rebuilt by the two-array block's face rules (Zou-He on a
//! face, the imposed state on edges and corners, seed Eq. 3 as the prescribed velocity)
//! and the rebuilt ones written back where the collision reads them. The edge and
//! corner rule needs the density of the inward neighbour before the step, which the
//! step overwrites: a pass before the sweep keeps these densities per plane.
//!
//! The collision is the fused kernel's ([`crate::fused`], the vector build where the
//! CPU has AVX2), so a step gives the same populations, bit for bit, as the two-array
//! block (tested; with f32 storage the rebuilt face populations are rounded to f32
//! before the collision reads them, where the two-array block collides them in f64:
//! within 1e-8). Interface faces (the two-level lattice's fine block) are skipped by the
//! step and set by [`InPlaceBlock::set_runs`] after it, in whichever of the two layouts
//! the step count gives, or by the step itself, each plane's surface sites right after
//! its rows ([`InPlaceBlock::set_surface_after_step`], the same bits); the end sites of
//! an interface face's rows are not computed. What it does not do: bounce-back walls,
//! and the pre-collision state after a step (the two-level interface reads what a step
//! will pull before it).
//! `lbm_uniform` runs on it where the CPU has AVX2, and so do both blocks of
//! `lbm_two_level`; `capflow bench lbm --pattern aa` measures it.

use crate::aligned::Aligned;
use crate::boundary::{face_site, incoming, zou_he, zou_he_row, AxisBoundary, Imposed};
use crate::collision::{collide, Collision};
use crate::d3q19::{density_momentum, E, OPP, Q, W};
use crate::fused::{wrap, Sweep};
use crate::init::{imposed_state, smooth_state};
use crate::rows::{keeps, row_force, SiteFields, VEL_SCRATCH};
use crate::state_io::{read_state, write_state};
use crate::storage::Storage;
use crate::vector;
use capflow_core::FlowField;
use rayon::prelude::*;
use std::sync::Arc;

/// A periodic N_x x N_y x N_z block of D3Q19 populations in one array, updated in place
/// (the AA pattern), stored as `S`.
#[derive(Clone, Debug)]
pub struct InPlaceBlock<S: Storage = f64> {
    n: [usize; 3],
    tau: f64,
    collision: Collision,
    /// The populations, plane by plane: population i of z-plane z from
    /// `(z Q + i) plane`, row y from there at `y nx` (see [`plane_stride`]).
    a: Aligned<S>,
    /// Slots per population plane: nx ny and a padding ([`plane_stride`]).
    plane: usize,
    /// The body force and the velocity field.
    fields: SiteFields,
    sweep: Sweep,
    steps: u64,
    bounds: [AxisBoundary; 3],
    imposed: Option<Arc<Imposed>>,
    /// Per plane, `plane_work()` f64 values: the pulled rows of a face row, the
    /// densities the plane's edge and corner sites take (filled before each step), the
    /// face rule's row sums; scratch, not state.
    work: Vec<f64>,
    /// Per plane, the prescribed velocities of a face row's sites; scratch.
    face_u: Vec<[f64; 3]>,
    /// Values the next step sets the block's surface sites to, each plane's right after
    /// its rows ([`InPlaceBlock::set_surface_after_step`]), and whether it is to (the
    /// buffer is kept after the step, to be handed back for reuse).
    surface: Vec<[f64; Q]>,
    surface_pending: bool,
}

/// The array shared by the odd step's plane tasks: every site reads and writes only its
/// own 19 slots (see the module docs), so the tasks never touch the same element.
#[derive(Clone, Copy)]
struct Shared<S>(*mut S);
impl<S> Shared<S> {
    /// The array's first element (a method, so that closures capture the whole
    /// wrapper, which is `Sync`, not its raw field).
    fn ptr(self) -> *mut S {
        self.0
    }
}
// SAFETY: the pointer is only used for the disjoint per-site accesses described above
#[allow(unsafe_code)]
unsafe impl<S: Send> Send for Shared<S> {}
// SAFETY: as above
#[allow(unsafe_code)]
unsafe impl<S: Send> Sync for Shared<S> {}

impl<S: Storage> InPlaceBlock<S> {
    /// A periodic block of `n` sites at rest with unit density, relaxation time
    /// `tau` > 1/2.
    pub fn new(n: [usize; 3], tau: f64, collision: Collision) -> Self {
        assert!(tau > 0.5, "tau must exceed 1/2");
        assert!(n.iter().all(|&k| k >= 1));
        let sites = n[0] * n[1] * n[2];
        let plane = plane_stride::<S>(n[0] * n[1]);
        let mut s = Self {
            n,
            tau,
            collision,
            a: Aligned::new(S::store(0.0, 0.0), Q * n[2] * plane),
            plane,
            fields: SiteFields::new(sites),
            sweep: Sweep::default(),
            steps: 0,
            bounds: [AxisBoundary::Periodic; 3],
            imposed: None,
            work: Vec::new(),
            face_u: Vec::new(),
            surface: Vec::new(),
            surface_pending: false,
        };
        s.initialise(|_| (1.0, [0.0; 3], [[0.0; 3]; 3]));
        s.allocate_scratch();
        s
    }

    /// Size the per-plane scratch for the boundaries.
    fn allocate_scratch(&mut self) {
        self.work = vec![0.0; self.plane_work() * self.n[2]];
        self.face_u = vec![[0.0; 3]; self.n[0].max(1) * self.n[2]];
    }

    /// The same block with these boundaries (x, y, z): periodic axes, Zou-He velocity
    /// faces (`AxisBoundary::Velocity`, at least 3 sites), driven by the imposed flow
    /// ([`InPlaceBlock::with_imposed_flow`]) by the same rules as the two-array block's,
    /// and interface faces (`AxisBoundary::Interface`: a multi-block solver sets the
    /// face sites after every step, [`InPlaceBlock::set_runs`]). Walls are the
    /// two-array block's only: asking for them here panics.
    pub fn with_boundaries(mut self, bounds: [AxisBoundary; 3]) -> Self {
        for (axis, b) in bounds.iter().enumerate() {
            match b {
                AxisBoundary::Periodic => {}
                AxisBoundary::Velocity => {
                    assert!(self.n[axis] >= 3, "velocity faces need at least 3 sites")
                }
                AxisBoundary::Interface => {
                    assert!(self.n[axis] >= 3, "interface faces need at least 3 sites")
                }
                other => panic!(
                    "the in-place block takes periodic axes, velocity and interface faces, not {other:?}"
                ),
            }
        }
        self.bounds = bounds;
        self.allocate_scratch();
        self
    }

    /// The imposed flow, in lattice units, that drives the velocity faces; `origin` is
    /// the lattice position of the flow's origin (as [`crate::UniformBlock::with_imposed_flow`]).
    pub fn with_imposed_flow(mut self, flow: Box<dyn FlowField>, origin: [f64; 3]) -> Self {
        self.imposed = Some(Arc::new(Imposed { flow, origin }));
        self
    }

    /// Initialise every site to the imposed flow, as
    /// [`crate::UniformBlock::initialise_to_imposed_flow`] does.
    pub fn initialise_to_imposed_flow(&mut self) {
        let im = self.imposed.clone().expect("with_imposed_flow first");
        self.initialise(imposed_state(&*im.flow, im.origin));
    }

    /// Length per plane of the scratch (a face row's pulled rows, the edge densities);
    /// at least 1, so that it splits into planes.
    fn plane_work(&self) -> usize {
        let [nx, ny, _] = self.n;
        if self.bounds.contains(&AxisBoundary::Velocity) {
            Q * nx + 2 * (nx + ny)
        } else {
            1
        }
    }

    /// The same block with this collision kernel: `Fused` (portable) or `FusedSimd`
    /// (AVX2 where the CPU has it; the default). `Passes` is taken as `Fused`.
    pub fn with_sweep(mut self, sweep: Sweep) -> Self {
        self.sweep = sweep;
        self
    }

    /// Sites along each axis.
    pub fn dims(&self) -> [usize; 3] {
        self.n
    }

    /// Time steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Relaxation time of the odd moments (as for [`crate::UniformBlock::tau_odd`]).
    pub fn tau_odd(&self) -> f64 {
        match self.collision {
            Collision::Bgk => self.tau,
            Collision::Trt { magic } => 0.5 + magic / (self.tau - 0.5),
        }
    }

    /// Where the post-collision population `i` of site `p` is held now.
    #[inline]
    fn slot(&self, i: usize, p: [usize; 3]) -> usize {
        post_slot(self.n, self.plane, self.steps, i, p)
    }

    /// Where the post-collision population `i` of site `p` is held after a step count
    /// of the parity of `steps` (the layout alternates with the steps): the slot for
    /// [`InPlaceBlock::population_in_slot`].
    ///
    /// # Panics
    /// If `i` or the site is out of range.
    pub fn slot_after(&self, i: usize, p: [usize; 3], steps: u64) -> usize {
        assert!(
            i < Q && (0..3).all(|a| p[a] < self.n[a]),
            "slot of a site outside the block"
        );
        post_slot(self.n, self.plane, steps, i, p)
    }

    /// The value in `slot` ([`InPlaceBlock::slot_after`]) as population `i`.
    #[inline]
    pub fn population_in_slot(&self, slot: usize, i: usize) -> f64 {
        self.a[slot].load(W[i])
    }

    /// Ask for the cache line of `slot` (a hint, for a later
    /// [`InPlaceBlock::population_in_slot`]; never reads or faults).
    #[inline]
    pub fn prefetch_slot(&self, slot: usize) {
        crate::rows::prefetch_line(self.a.as_ptr().wrapping_add(slot));
    }

    /// Relaxation time (of the even moments).
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// Overwrite the post-collision populations of the sites of `runs` (run
    /// `(start, len)`: the sites `start` .. `start + len - 1` along x) with `values`,
    /// one per site in run order, the runs ordered by z, as
    /// [`crate::UniformBlock::set_runs`] does: in the layout of the current step count
    /// (after an even count each population in its neighbour's slot along e_i, after
    /// an odd one in the site's opposite slot), the stored velocity of a set site
    /// momentum / density on the rows the steps keep. How a multi-block solver sets
    /// the interface values of a block; the destination planes in parallel.
    ///
    /// # Panics
    /// If `values` is not one per site, a run leaves the block, or the runs are not
    /// ordered by z.
    pub fn set_runs(&mut self, runs: &[([usize; 3], usize)], values: &[[f64; Q]]) {
        let [nx, ny, nz] = self.n;
        // where each run's values start
        let offset = crate::rows::run_offsets(runs, values.len(), self.n);
        let in_plane = |z: usize| {
            (
                runs.partition_point(|r| r.0[2] < z),
                runs.partition_point(|r| r.0[2] <= z),
            )
        };
        let (plane, even) = (self.plane, self.steps.is_multiple_of(2));
        let len_a = self.a.len();
        let base = Shared(self.a.as_mut_ptr());
        let fixed = site_offsets(nx, plane, even);
        // the offsets of the x faces' sites (the surface's single-site runs)
        let at_x = x_face_offsets(nx, plane, even);
        (0..nz).into_par_iter().for_each(|z| {
            let (lo, hi) = in_plane(z);
            for (&([x, y, _], len), &from) in runs[lo..hi].iter().zip(&offset[lo..hi]) {
                let vals = &values[from..from + len];
                if len == 1 && y > 0 && y + 1 < ny && z > 0 && z + 1 < nz {
                    // one site off the y and z faces (the x faces' columns): its 19
                    // slots by the fixed offsets
                    let start = z * Q * plane + y * nx;
                    let at: [isize; Q] = match x {
                        0 => at_x[0],
                        _ if x + 1 == nx => at_x[1],
                        _ => std::array::from_fn(|i| fixed[i] + shifted(even, i, x, nx) as isize),
                    };
                    for (i, w) in W.iter().enumerate() {
                        let slot = start.wrapping_add_signed(at[i]);
                        assert!(slot < len_a);
                        // SAFETY: in bounds (above); the slots of distinct (site,
                        // population) pairs are distinct and a site lies in one plane,
                        // as below
                        #[allow(unsafe_code)]
                        unsafe {
                            *base.ptr().add(slot) = S::store(vals[0][i], *w);
                        }
                    }
                    continue;
                }
                // SAFETY: `base` is the array of `len_a` slots; distinct (site,
                // population) pairs have distinct slots in either layout (each slot
                // holds one population of one site), and a site lies in one plane, so no
                // two tasks write one slot
                #[allow(unsafe_code)]
                unsafe {
                    put_run(base, len_a, self.n, plane, even, [x, y, z], vals)
                };
            }
        });
        let rows = self.fields.velocity_rows.as_ref();
        self.fields
            .velocity
            .par_chunks_mut(nx * ny)
            .enumerate()
            .for_each(|(z, v)| {
                let (lo, hi) = in_plane(z);
                for (&([x, y, _], len), &from) in runs[lo..hi].iter().zip(&offset[lo..hi]) {
                    if keeps(rows, y, z) {
                        let vals = &values[from..from + len];
                        for (u, pop) in v[y * nx + x..y * nx + x + len].iter_mut().zip(vals) {
                            let (rho, m) = density_momentum(pop);
                            *u = m.map(|c| c / rho);
                        }
                    }
                }
            });
    }

    /// Change the post-collision populations of runs of sites in place, `group`
    /// consecutive runs at a time, the groups in parallel: a group's populations read
    /// population by population, run by run, into a buffer (`buf[(i * rows + r) * len +
    /// j]`: population i of site j of run r, `rows` the group's runs, as
    /// [`InPlaceBlock::population_row`] reads them), `update(state, g, buf, force)`
    /// called on it (g the group's index, `state` the task's own, made by `init`,
    /// `force` the block's body force), and the buffer written back into the same
    /// slots, with the velocities (momentum / density) of the sites on the rows the
    /// steps keep. What reading the runs, updating them and [`InPlaceBlock::set_runs`]
    /// do, bit for bit, but each group's slots written right after they were read,
    /// while their lines are in cache.
    ///
    /// # Panics
    /// If the runs differ in length, leave the block, or are not in (z, y, x) order
    /// without overlap, or `group` is 0.
    #[allow(unsafe_code)]
    pub fn update_runs<T, I, F>(
        &mut self,
        runs: &[([usize; 3], usize)],
        group: usize,
        init: I,
        update: F,
    ) where
        I: Fn() -> T + Sync + Send,
        F: Fn(&mut T, usize, &mut [f64], Option<&[[f64; 3]]>) + Sync + Send,
    {
        let len = crate::rows::update_run_len(runs, self.n);
        assert!(group > 0, "update_runs: a group of no runs");
        if len == 0 {
            return;
        }
        let [nx, ny, _] = self.n;
        let starts: Vec<(usize, isize)> = (0..Q)
            .flat_map(|i| runs.iter().map(move |r| (i, r.0)))
            .map(|(i, [_, y, z])| self.row_start(i, y, z))
            .collect();
        let n_runs = runs.len();
        let len_a = self.a.len();
        let base = Shared(self.a.as_mut_ptr());
        let velocity = Shared(self.fields.velocity.as_mut_ptr());
        let n_sites = self.fields.velocity.len();
        let (force, rows) = (
            self.fields.force.as_deref(),
            self.fields.velocity_rows.as_ref(),
        );
        // where population i of run k lies: its row's start, the first site's place
        // in it, and whether the run's slots are contiguous there (else each site's
        // own slot wraps where the run meets the row's end)
        let slots = |i: usize, k: usize| {
            let (start, shift) = starts[i * n_runs + k];
            let x0 = runs[k].0[0] as isize + shift;
            let inside = x0 >= 0 && x0 as usize + len <= nx;
            assert!(start + nx <= len_a);
            (start, x0, inside)
        };
        let slot =
            move |(start, x0, _): (usize, isize, bool), j: usize| start + wrap(x0 + j as isize, nx);
        runs.par_chunks(group).enumerate().for_each_init(
            || (init(), Vec::new()),
            |(state, buf), (g, chunk)| {
                let k0 = g * group;
                let rows_here = chunk.len();
                buf.resize(Q * rows_here * len, 0.0);
                // the rows asked for AHEAD rows before they are read (as far ahead as the
                // restriction's fine rows, twolevel/interface.rs)
                const AHEAD: usize = 8;
                let prefetch = |m: usize| {
                    if m < Q * rows_here {
                        let (start, x0, _) = slots(m / rows_here, k0 + m % rows_here);
                        let a = (x0 - 1).max(0) as usize;
                        let b = (x0 + len as isize + 1).min(nx as isize) as usize;
                        crate::rows::prefetch_span(base.ptr().wrapping_add(start + a), b - a);
                    }
                };
                (0..AHEAD).for_each(prefetch);
                for i in 0..Q {
                    let w = W[i];
                    for r in 0..rows_here {
                        prefetch(i * rows_here + r + AHEAD);
                        let at = slots(i, k0 + r);
                        let out = &mut buf[(i * rows_here + r) * len..][..len];
                        // SAFETY: in the array (the row checked by `slots`); the slots of
                        // this group's sites, which no other task touches (the runs do
                        // not overlap)
                        unsafe {
                            if at.2 {
                                let p = base.ptr().add(at.0 + at.1 as usize);
                                let row = std::slice::from_raw_parts(p, len);
                                out.iter_mut().zip(row).for_each(|(o, v)| *o = v.load(w));
                            } else {
                                for (j, o) in out.iter_mut().enumerate() {
                                    *o = (*base.ptr().add(slot(at, j))).load(w);
                                }
                            }
                        }
                    }
                }
                update(state, g, buf, force);
                for i in 0..Q {
                    let w = W[i];
                    for r in 0..rows_here {
                        let at = slots(i, k0 + r);
                        let vals = &buf[(i * rows_here + r) * len..][..len];
                        // SAFETY: as for the reads
                        unsafe {
                            if at.2 {
                                let p = base.ptr().add(at.0 + at.1 as usize);
                                let row = std::slice::from_raw_parts_mut(p, len);
                                row.iter_mut()
                                    .zip(vals)
                                    .for_each(|(s, v)| *s = S::store(*v, w));
                            } else {
                                for (j, v) in vals.iter().enumerate() {
                                    *base.ptr().add(slot(at, j)) = S::store(*v, w);
                                }
                            }
                        }
                    }
                }
                for (r, &([x0, y, z], _)) in chunk.iter().enumerate() {
                    if !keeps(rows, y, z) {
                        continue;
                    }
                    for j in 0..len {
                        let pop: [f64; Q] =
                            std::array::from_fn(|i| buf[(i * rows_here + r) * len + j]);
                        let (rho, m) = density_momentum(&pop);
                        let at = (z * ny + y) * nx + x0 + j;
                        assert!(at < n_sites);
                        // SAFETY: in the field (above); this group's sites' own entries
                        unsafe { *velocity.ptr().add(at) = m.map(|c| c / rho) };
                    }
                }
            },
        );
    }

    /// Have the next step end with the post-collision populations of the block's
    /// surface sites (every site on a face, in the order z, y, x) set to `values`, with
    /// their velocities on the rows the step keeps: what [`InPlaceBlock::set_runs`] of
    /// those sites after the step does, bit for bit, but written by the step's own
    /// plane tasks, each plane's surface sites right after its rows (the x faces' sites
    /// of a row right after that row), while their lines are still in cache (after the
    /// whole sweep they are not: each of a site's slots is on its own line). For
    /// interface faces, whose planes and rows the step skips (and whose x faces' sites
    /// it computes with the periodic wrap): these values replace them. One step only:
    /// the one after takes its own values. The values are swapped in: `values` comes
    /// back holding the block's previous buffer (the values of an earlier step, or
    /// empty), so that the caller can fill it again without allocating.
    ///
    /// # Panics
    /// If the faces are not interface faces, the block is thinner than 2 sites along
    /// an axis, or `values` is not one per surface site.
    pub fn set_surface_after_step(&mut self, values: &mut Vec<[f64; Q]>) {
        let n = self.n;
        assert!(
            self.bounds.iter().all(|&b| b == AxisBoundary::Interface)
                && n.iter().all(|&k| k >= 2)
                && values.len() == surface_offset(n, n[2]),
            "set_surface_after_step: interface faces on every axis and one value per surface site"
        );
        std::mem::swap(&mut self.surface, values);
        self.surface_pending = true;
    }

    /// Set every site from `state(x) = (rho, u, grad u)`, as
    /// [`crate::UniformBlock::initialise`] does (post-collision populations with the
    /// first-order non-equilibrium part); the step count restarts at 0.
    pub fn initialise(&mut self, state: impl Fn([usize; 3]) -> (f64, [f64; 3], [[f64; 3]; 3])) {
        let [nx, ny, nz] = self.n;
        self.steps = 0;
        let factors = [self.tau - 1.0, self.tau_odd() - 1.0];
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let (rho, u, grad) = state([x, y, z]);
                    let f = smooth_state(rho, u, &grad, factors);
                    for (i, fi) in f.iter().enumerate() {
                        let k = self.slot(i, [x, y, z]);
                        self.a[k] = S::store(*fi, W[i]);
                    }
                }
            }
        }
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    self.fields.velocity[(z * ny + y) * nx + x] = self.moments(x, y, z).1;
                }
            }
        }
    }

    /// The post-collision populations `i` of the sites `x0 .. x0 + out.len()` of row
    /// (y, z), x ascending (as [`InPlaceBlock::site`] places them: after an even step
    /// count each in its neighbour's slot along e_i, after an odd one in the site's
    /// opposite slot).
    ///
    /// # Panics
    /// If the sites run past the row's end.
    pub fn population_row(&self, i: usize, y: usize, z: usize, x0: usize, out: &mut [f64]) {
        let n = self.n;
        let nx = n[0];
        let len = out.len();
        assert!(
            x0 + len <= nx,
            "sites {x0}..{} past the row of {nx}",
            x0 + len
        );
        if len == 0 {
            return;
        }
        let (start, shift) = self.row_start(i, y, z);
        let row = &self.a[start..start + nx];
        let w = W[i];
        let load = |o: &mut [f64], r: &[S]| o.iter_mut().zip(r).for_each(|(o, v)| *o = v.load(w));
        // out[k] = row[wrap(x0 + k + shift)]: one contiguous part and, at the row's
        // ends, the wrapped site
        match shift {
            0 => load(out, &row[x0..x0 + len]),
            1 => {
                let inside = len.min(nx - 1 - x0);
                load(&mut out[..inside], &row[x0 + 1..x0 + 1 + inside]);
                if inside < len {
                    out[len - 1] = row[0].load(w);
                }
            }
            _ if x0 == 0 => {
                out[0] = row[nx - 1].load(w);
                load(&mut out[1..], &row[..len - 1]);
            }
            _ => load(out, &row[x0 - 1..x0 - 1 + len]),
        }
    }

    /// The post-collision populations `i` of every second site of row (y, z), `x0`,
    /// `x0 + 2`, .. (`out.len()` sites), as [`InPlaceBlock::population_row`] gives
    /// them: the coincident nodes of a coarser lattice, read without the sites
    /// between.
    ///
    /// # Panics
    /// If the sites run past the row's end.
    pub fn population_nodes(&self, i: usize, y: usize, z: usize, x0: usize, out: &mut [f64]) {
        let nx = self.n[0];
        let len = out.len();
        if len == 0 {
            return;
        }
        assert!(
            x0 + 2 * (len - 1) < nx,
            "every second site from {x0}, {len} of them, past the row of {nx}"
        );
        let (start, shift) = self.row_start(i, y, z);
        let row = &self.a[start..start + nx];
        let w = W[i];
        // site x at wrap(x + shift): only the first site (x0 = 0, shift -1) or the
        // last (at nx - 1, shift 1) wraps
        let first = x0 as isize + shift;
        let (mut k0, mut k1) = (0, len);
        if first < 0 {
            out[0] = row[nx - 1].load(w);
            k0 = 1;
        }
        if first + 2 * (len as isize - 1) >= nx as isize {
            out[len - 1] = row[0].load(w);
            k1 = len - 1;
        }
        for (k, o) in out.iter_mut().enumerate().take(k1).skip(k0) {
            *o = row[(first + 2 * k as isize) as usize].load(w);
        }
    }

    /// Where the post-collision populations `i` of row (y, z) are held: the index of
    /// the stored row's first value, and the shift along x of site x's value in it
    /// (site x at `wrap(x + shift)`).
    fn row_start(&self, i: usize, y: usize, z: usize) -> (usize, isize) {
        let n = self.n;
        let (j, q, shift) = if self.steps.is_multiple_of(2) {
            let yq = wrap(y as isize + E[i][1] as isize, n[1]);
            let zq = wrap(z as isize + E[i][2] as isize, n[2]);
            (i, [yq, zq], E[i][0] as isize)
        } else {
            (OPP[i], [y, z], 0)
        };
        ((q[1] * Q + j) * self.plane + q[0] * n[0], shift)
    }

    /// Ask the processor to fetch the stored row of [`InPlaceBlock::population_row`]
    /// for the sites `x0 .. x0 + len` of row (y, z) into its caches (a hint: no value
    /// changes).
    pub fn prefetch_row(&self, i: usize, y: usize, z: usize, x0: usize, len: usize) {
        let (start, _) = self.row_start(i, y, z);
        let nx = self.n[0];
        let (a, b) = (x0.saturating_sub(1), (x0 + len + 1).min(nx));
        crate::rows::prefetch(&self.a[start + a..start + b]);
    }

    /// The 19 post-collision populations of site (x, y, z).
    pub fn site(&self, x: usize, y: usize, z: usize) -> [f64; Q] {
        let n = self.n;
        let even = self.steps.is_multiple_of(2);
        // after an odd count in the site's own (opposite) slots; after an even one in
        // the neighbours' slots along e_i, a fixed offset off the faces
        if !even || (0..3).all(|a| [x, y, z][a] > 0 && [x, y, z][a] + 1 < n[a]) {
            let base = z * Q * self.plane + y * n[0] + x;
            let off = post_offsets(n[0], self.plane, even);
            return std::array::from_fn(|i| self.a[base.wrapping_add_signed(off[i])].load(W[i]));
        }
        std::array::from_fn(|i| self.a[self.slot(i, [x, y, z])].load(W[i]))
    }

    /// The 19 populations that site `c` will pull in the next step (the post-collision
    /// population i of c - e_i): after an even count the site's own slots (what the
    /// even step reads), after an odd one the neighbours' opposite slots, by fixed
    /// offsets; for a site whose neighbours all lie in the block.
    ///
    /// # Panics
    /// If a neighbour of `c` lies outside the block.
    pub fn pulled_site(&self, c: [usize; 3]) -> [f64; Q] {
        let slots = self.pulled_slots(c);
        std::array::from_fn(|i| self.a[slots[i]].load(W[i]))
    }

    /// Ask the processor for the cache lines of the populations that
    /// [`InPlaceBlock::pulled_site`] of `c` reads (a hint: nothing is read or changed).
    ///
    /// # Panics
    /// If a neighbour of `c` lies outside the block.
    pub fn prefetch_pulled(&self, c: [usize; 3]) {
        for slot in self.pulled_slots(c) {
            crate::rows::prefetch_line(self.a.as_ptr().wrapping_add(slot));
        }
    }

    /// The slots of the populations that site `c` will pull in the next step
    /// ([`InPlaceBlock::pulled_site`]).
    fn pulled_slots(&self, c: [usize; 3]) -> [usize; Q] {
        let n = self.n;
        assert!(
            (0..3).all(|a| c[a] > 0 && c[a] + 1 < n[a]),
            "pulled_site of a site on the block's faces"
        );
        let plane = self.plane;
        let base = c[2] * Q * plane + c[1] * n[0] + c[0];
        let off = post_offsets(n[0], plane, self.steps.is_multiple_of(2));
        // the post-collision population i of c - e_i (after an even count that is c's
        // own slot i)
        std::array::from_fn(|i| {
            let [ex, ey, ez] = E[i].map(|e| e as isize);
            let back = (ez * Q as isize * plane as isize) + ey * n[0] as isize + ex;
            base.wrapping_add_signed(off[i] - back)
        })
    }

    /// Density and velocity at a site, half-force corrected (Eq. 27), as
    /// [`crate::UniformBlock::moments`].
    pub fn moments(&self, x: usize, y: usize, z: usize) -> (f64, [f64; 3]) {
        self.moments_of(&self.site(x, y, z), x, y, z)
    }

    /// [`InPlaceBlock::moments`] of site (x, y, z) from its post-collision populations
    /// `f` (for a caller that holds them already).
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
        self.bounds
    }

    /// Write the complete state (steps, the array, force and velocity fields) as
    /// little-endian bytes; [`InPlaceBlock::restore`] reads it back bit for bit.
    pub fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        let force = self.fields.force.as_deref();
        write_state(
            out,
            CHECKPOINT_TAG,
            self.steps,
            &self.unpadded(),
            force,
            &self.fields.velocity,
        )
    }

    /// The populations without the planes' padding (the layout of the checkpoints,
    /// whatever the padding).
    fn unpadded(&self) -> Vec<S> {
        let row = self.n[0] * self.n[1];
        self.a
            .chunks(self.plane)
            .flat_map(|p| &p[..row])
            .copied()
            .collect()
    }

    /// Restore a state written by [`InPlaceBlock::checkpoint`], or by
    /// [`crate::UniformBlock::checkpoint`] (the same populations in the two-array
    /// layout, converted: a run checkpointed on either block continues on the other),
    /// for a block of the same size and storage; a failed restore leaves the block as
    /// it was.
    pub fn restore(&mut self, input: &mut dyn std::io::Read) -> std::io::Result<()> {
        let what = "not a checkpoint of this lattice block and storage";
        let row = self.n[0] * self.n[1];
        let unpadded = Q * self.n[2] * row;
        let (tag, st) = read_state::<S>(
            input,
            &[CHECKPOINT_TAG, b"CFL2"],
            what,
            unpadded,
            self.fields.velocity.len(),
        )?;
        let mut a;
        (self.steps, a, self.fields.force, self.fields.velocity) = st;
        if tag == 1 {
            // from the two-array layout: each population to the in-place slot the step
            // count gives
            let from = a.clone();
            layout_pairs(self.n, self.steps, |two, one| a[one] = from[two]);
        }
        for (plane, from) in self.a.chunks_mut(self.plane).zip(a.chunks(row)) {
            plane[..row].copy_from_slice(from);
        }
        self.fields.force_rows = None;
        Ok(())
    }

    /// Add `drho` to the rest populations at `slots` (storage indices of population 0,
    /// `facemass::rest_slots`; the rest population stays in its site's slot on
    /// either kind of step): mass, no momentum.
    pub fn add_rest_density(&mut self, slots: &[usize], drho: f64) {
        // the slots of the face and surface sites lie a cache line or more apart (on
        // the x faces, a line each): each slot's line asked for `AHEAD` slots before it
        // is reached; each slot's storage index from its plane, tracked as the slots (in
        // storage order from the callers) ascend, with a division only where a slot
        // leaves the plane tracked
        const AHEAD: usize = 16;
        let (row, plane) = (self.n[0] * self.n[1], self.plane);
        let (mut now, mut next) = (PlaneTrack::new(row, plane), PlaneTrack::new(row, plane));
        for (j, &k) in slots.iter().enumerate() {
            if let Some(&ahead) = slots.get(j + AHEAD) {
                crate::rows::prefetch_line(self.a.as_ptr().wrapping_add(next.padded(ahead)));
            }
            let k = now.padded(k);
            self.a[k] = S::store(self.a[k].load(W[0]) + drho, W[0]);
        }
    }

    /// Total mass, summed in a fixed order.
    pub fn mass(&self) -> f64 {
        let row = self.n[0] * self.n[1];
        self.a
            .chunks(self.plane)
            .enumerate()
            .flat_map(|(p, plane)| plane[..row].iter().map(move |v| v.load(W[p % Q])))
            .sum()
    }

    /// The inward normal (+1, -1) of the velocity face that coordinate `c` of `axis`
    /// lies on, 0 for none.
    #[inline]
    fn normal(bounds: [AxisBoundary; 3], n: [usize; 3], axis: usize, c: usize) -> i32 {
        if bounds[axis] != AxisBoundary::Velocity {
            0
        } else if c == 0 {
            1
        } else if c + 1 == n[axis] {
            -1
        } else {
            0
        }
    }

    /// Where the density for the edge or corner site (x, y) is kept in the edge part of
    /// its plane's scratch (after the `Q nx` of a face row's pulled rows): the sites of
    /// the rows on the y faces, then those of the x faces' columns (every edge or corner
    /// site lies on a y face or on an x face with a z face).
    #[inline]
    fn edge_slot(bounds: [AxisBoundary; 3], n: [usize; 3], x: usize, y: usize) -> usize {
        let [nx, ny, _] = n;
        match Self::normal(bounds, n, 1, y) {
            1 => x,
            -1 => nx + x,
            _ if x == 0 => 2 * nx + y,
            _ => 2 * nx + ny + y,
        }
    }

    /// Before a step with velocity faces: for every edge and corner site, the density of
    /// its neighbour one site inward along every face normal, from the current state (the
    /// two-array block reads it from its source array during the step; here the step
    /// overwrites it), summed in the order of the populations.
    fn edge_densities(&mut self) {
        let (n, bounds, steps, plane) = (self.n, self.bounds, self.steps, self.plane);
        let [nx, ny, _] = n;
        let (a, work) = (&self.a, &mut self.work);
        let per = work.len() / n[2];
        work.par_chunks_mut(per).enumerate().for_each(|(z, w)| {
            let fz = Self::normal(bounds, n, 2, z);
            for y in 0..ny {
                let fy = Self::normal(bounds, n, 1, y);
                // off the y and z faces only the x faces' sites can be edges
                let step = if fy != 0 || fz != 0 { 1 } else { nx - 1 };
                if step == 0 || (fy == 0 && fz == 0 && bounds[0] != AxisBoundary::Velocity) {
                    continue;
                }
                for x in (0..nx).step_by(step) {
                    let normals = [Self::normal(bounds, n, 0, x), fy, fz];
                    if normals.iter().filter(|&&s| s != 0).count() < 2 {
                        continue;
                    }
                    let nb = [0, 1, 2].map(|k| ([x, y, z][k] as i64 + normals[k] as i64) as usize);
                    let mut rho = 0.0;
                    for i in 0..Q {
                        rho += a[post_slot(n, plane, steps, i, nb)].load(W[i]);
                    }
                    w[Q * nx + Self::edge_slot(bounds, n, x, y)] = rho;
                }
            }
        });
    }

    /// One time step in place: the even or the odd kind (see the module docs), all
    /// planes in parallel, row by row. Before the in-place kernel sweeps a row, its
    /// face sites are rebuilt where the sweep will read them: a row on a y or z
    /// velocity face is gathered into a buffer (its lines asked for while the row before
    /// it is done), its single-face sites rebuilt by Zou-He along the row
    /// (`zou_he_row`), its edge and corner sites one by one (`face_site`); the x faces'
    /// sites of the other rows by Zou-He one by one; the rebuilt populations written
    /// back into the sites' own slots. The populations from beyond a face are read and
    /// written with periodic wrap: the unknowns of the opposite face's sites, which the
    /// face rules replace.
    #[allow(unsafe_code)]
    pub fn step(&mut self) {
        let n = self.n;
        let [nx, ny, nz] = n;
        let omega = 1.0 / self.tau;
        let omega_odd = 1.0 / self.tau_odd();
        let simd = self.sweep == Sweep::FusedSimd && crate::isa::has_avx2() && nx >= 4;
        let odd = self.steps % 2 == 1;
        let bounds = self.bounds;
        let imposed = self.imposed.clone();
        let imposed = imposed.as_deref();
        assert!(
            imposed.is_some() || !bounds.contains(&AxisBoundary::Velocity),
            "velocity faces need an imposed flow (with_imposed_flow)"
        );
        if bounds.contains(&AxisBoundary::Velocity) {
            self.edge_densities();
        }
        let (time, tau) = ((self.steps + 1) as f64, self.tau);
        let x_faces = bounds[0] == AxisBoundary::Velocity;
        let per_work = self.plane_work();
        let force = self.fields.force.as_deref();
        let force_rows = self.fields.force_rows.clone();
        let velocity_rows = self.fields.velocity_rows.clone();
        let len = self.a.len();
        let base = Shared(self.a.as_mut_ptr());
        let plane = self.plane;
        // every row inside the array, and on the odd step the one site before or after a
        // row that a vector load takes (its value replaced by the end fix-ups), checked
        // once for the step: the start of population p's row (y', z') is (z' Q + p) plane
        // + y' nx with y' < ny and z' < nz (wrapped coordinates), so every row's start lies
        // between those of rows (0, 0) and (ny - 1, nz - 1); a row reads population i
        // from its own rows (even step) or its opposite's (odd), and writes the other
        let far = (nz - 1) * Q * plane + (ny - 1) * nx;
        assert!((0..Q).all(|i| {
            let ex = if odd { E[i][0] } else { 0 };
            let (from, to) = if odd { (OPP[i], i) } else { (i, OPP[i]) };
            (ex <= 0 || from * plane >= 1)
                && far + from * plane + nx + usize::from(ex < 0) <= len
                && far + to * plane + nx <= len
        }));
        // the surface's values for after this step (set_surface_after_step): in the
        // layout of the step count after it (even after an odd step)
        let surface =
            std::mem::take(&mut self.surface_pending).then(|| std::mem::take(&mut self.surface));
        let surface_values = surface.as_deref();
        let at_x = x_face_offsets(nx, plane, odd);
        // a whole row (y, z) of the surface set from `vals`, with its velocities where
        // the row's are kept (`vel`: the plane's)
        let put_row = |y: usize, z: usize, vals: &[[f64; Q]], vel: &mut [[f64; 3]]| {
            // SAFETY: the array of `len` slots; the row's sites' own slots, which no
            // other task touches (a site lies in one plane)
            unsafe { put_run(base, len, n, plane, odd, [0, y, z], vals) };
            if keeps(velocity_rows.as_ref(), y, z) {
                for (u, pop) in vel[y * nx..(y + 1) * nx].iter_mut().zip(vals) {
                    let (rho, m) = density_momentum(pop);
                    *u = m.map(|c| c / rho);
                }
            }
        };
        self.fields
            .velocity
            .par_chunks_mut(nx * ny)
            .zip(self.work.par_chunks_mut(per_work))
            .zip(self.face_u.par_chunks_mut(nx.max(1)))
            .enumerate()
            .for_each(|(z, ((vel, work), face_u))| {
                // interface faces are set after the step: their planes and rows are
                // skipped, the end sites of the other rows computed with the periodic
                // wrap; what either leaves in the face sites' slots is overwritten then
                // (every slot a face site's update touches holds one of its own
                // post-collision populations between steps)
                let skip = |axis: usize, c: usize| {
                    bounds[axis] == AxisBoundary::Interface && (c == 0 || c + 1 == n[axis])
                };
                // this plane's surface values (a whole plane on the z faces; rows 0 and
                // ny - 1 and the x faces' sites of the others elsewhere)
                let surface_here = surface_values.map(|v| {
                    let from = surface_offset(n, z);
                    &v[from..surface_offset(n, z + 1)]
                });
                if skip(2, z) {
                    if let Some(v) = surface_here {
                        for (y, vals) in v.chunks_exact(nx).enumerate() {
                            put_row(y, z, vals, vel);
                        }
                    }
                    return;
                }
                VEL_SCRATCH.with(|scratch| {
                    let mut scratch = scratch.borrow_mut();
                    scratch.resize(nx, [0.0; 3]);
                    let fz = Self::normal(bounds, n, 2, z);
                    // the start of population i's row (y', z'), (z' Q + i) plane + y' nx,
                    // as zq + i plane + yq: the plane's and the row's parts for z' and y'
                    // one below, at and one above (wrapped) found once, not per population
                    let zq: [usize; 3] =
                        std::array::from_fn(|k| wrap(z as isize + k as isize - 1, nz) * Q * plane);
                    let yq = |y: usize| -> [usize; 3] {
                        std::array::from_fn(|k| wrap(y as isize + k as isize - 1, ny) * nx)
                    };
                    let at = |i: usize, dy: i32, dz: i32, yq: &[usize; 3]| {
                        zq[(1 + dz) as usize] + i * plane + yq[(1 + dy) as usize]
                    };
                    // the row starts of each population's source slots in the row of `yq`:
                    // population i from (y - e_iy, z - e_iz) on the odd step (in its
                    // opposite's rows)
                    let sources = |yq: &[usize; 3]| -> [usize; Q] {
                        if odd {
                            std::array::from_fn(|i| at(OPP[i], -E[i][1], -E[i][2], yq))
                        } else {
                            std::array::from_fn(|i| at(i, 0, 0, yq))
                        }
                    };
                    // a row on a y or z velocity face
                    let face_row = |y: usize| {
                        imposed.is_some() && (fz != 0 || Self::normal(bounds, n, 1, y) != 0)
                    };
                    for y in 0..ny {
                        if skip(1, y) {
                            if let Some(v) = surface_here {
                                let from = if y == 0 { 0 } else { v.len() - nx };
                                put_row(y, z, &v[from..from + nx], vel);
                            }
                            continue;
                        }
                        // a face row's populations are copied out before its sweep, in a
                        // pass that the sweep's own prefetching does not cover: the next
                        // row's lines (with the site before and after each population's
                        // row, which the odd step's shifted copy reads) asked for now, when
                        // it is one (a hint; an address past the block is never read)
                        if y + 1 < ny && face_row(y + 1) {
                            for start in sources(&yq(y + 1)) {
                                let at = base.ptr().wrapping_add(start).wrapping_sub(1);
                                crate::rows::prefetch_span(at as *const S, nx + 2);
                            }
                        }
                        let frow = row_force(force, force_rows.as_ref(), [nx, ny], y, z);
                        // the row starts of each population's source and destination slots
                        let yq = yq(y);
                        let from = sources(&yq);
                        let to: [usize; Q] = if odd {
                            std::array::from_fn(|i| at(i, E[i][1], E[i][2], &yq))
                        } else {
                            std::array::from_fn(|i| at(OPP[i], 0, 0, &yq))
                        };
                        // every row inside the array (checked for the step above; here in
                        // debug builds)
                        debug_assert!((0..Q).fold(true, |ok, i| {
                            let ex = if odd { E[i][0] } else { 0 };
                            ok & (ex <= 0 || from[i] >= 1)
                                & (from[i] + nx + usize::from(ex < 0) <= len)
                                & (to[i] + nx <= len)
                        }));
                        // site x's source and destination slot of population i (in bounds
                        // by the step's assertion: x and its wrapped neighbours lie in the row)
                        let src = |i: usize, x: usize| {
                            from[i]
                                + if odd {
                                    wrap(x as isize - E[i][0] as isize, nx)
                                } else {
                                    x
                                }
                        };
                        let dst = |i: usize, x: usize| {
                            to[i]
                                + if odd {
                                    wrap(x as isize + E[i][0] as isize, nx)
                                } else {
                                    x
                                }
                        };
                        // SAFETY (all three): in bounds (above); each site's own slots only
                        let gather = |x: usize| -> [f64; Q] {
                            std::array::from_fn(|i| {
                                unsafe { *base.ptr().add(src(i, x)) }.load(W[i])
                            })
                        };
                        let scatter = |x: usize, post: &[f64; Q]| {
                            for i in 0..Q {
                                unsafe { *base.ptr().add(dst(i, x)) = S::store(post[i], W[i]) };
                            }
                        };
                        // the face rules' populations put back where the collision reads them:
                        // the unknowns of a face site, all of an edge or corner site
                        let rebuilt = |x: usize, normals: [i32; 3], f: &[f64; Q]| {
                            let mask = rebuilt_mask(normals);
                            for i in (0..Q).filter(|i| mask >> i & 1 == 1) {
                                unsafe { *base.ptr().add(src(i, x)) = S::store(f[i], W[i]) };
                            }
                        };
                        // the vector kernels store a row's velocities only where they are
                        // kept; the portable sites write the others to the scratch row
                        let kept = keeps(velocity_rows.as_ref(), y, z);
                        let vrow = if kept {
                            &mut vel[y * nx..(y + 1) * nx]
                        } else {
                            &mut scratch[..nx]
                        };
                        let fy = Self::normal(bounds, n, 1, y);
                        if let (true, Some(im)) = (fy != 0 || fz != 0, imposed) {
                            // a row on a y or z face: every site by the face rules
                            let (pulled, rest) = work.split_at_mut(Q * nx);
                            let edges = &rest[..2 * (nx + ny)];
                            for i in 0..Q {
                                let shift = if odd { -E[i][0] as isize } else { 0 };
                                let row = &mut pulled[i * nx..(i + 1) * nx];
                                // SAFETY: the row's slots, as for `gather`
                                unsafe { load_shifted(base.ptr().add(from[i]), shift, row, W[i]) };
                            }
                            // the sites on one face (y or z), Zou-He row by row; the edge
                            // and corner sites (all of them on a y and a z face), one by one
                            let (x0, x1) = if x_faces { (1, nx - 1) } else { (0, nx) };
                            let single = fy == 0 || fz == 0;
                            if single {
                                let (axis, sign) = if fy != 0 { (1, fy) } else { (2, fz) };
                                let u = &mut face_u[..x1 - x0];
                                for (k, u) in u.iter_mut().enumerate() {
                                    let r = im.position([x0 + k, y, z]);
                                    *u = im.flow.velocity(r, time).to_array();
                                }
                                zou_he_row(pulled, nx, x0, axis, sign, u);
                                for i in incoming(axis, sign) {
                                    // the sites whose source slot does not wrap, as one
                                    // run of slots, then the others
                                    let shift = if odd { -E[i][0] as isize } else { 0 };
                                    let lo = x0.max(usize::from(shift < 0));
                                    let hi = x1.min(nx - usize::from(shift > 0)).max(lo);
                                    let start = (from[i] + lo).wrapping_add_signed(shift);
                                    // SAFETY: as for `rebuilt` (src(i, x) = start + x - lo
                                    // for x in lo..hi, slots of the row's own sites)
                                    let run = unsafe {
                                        std::slice::from_raw_parts_mut(
                                            base.ptr().add(start),
                                            hi - lo,
                                        )
                                    };
                                    let vals = &pulled[i * nx + lo..i * nx + hi];
                                    for (slot, v) in run.iter_mut().zip(vals) {
                                        *slot = S::store(*v, W[i]);
                                    }
                                    for x in (x0..lo).chain(hi..x1) {
                                        let v = S::store(pulled[i * nx + x], W[i]);
                                        // SAFETY: as for `rebuilt`
                                        unsafe { *base.ptr().add(src(i, x)) = v };
                                    }
                                }
                            }
                            let one_by_one = (0..nx).filter(|&x| !single || x < x0 || x >= x1);
                            for x in one_by_one {
                                let mut f: [f64; Q] = std::array::from_fn(|i| pulled[i * nx + x]);
                                let normals = [Self::normal(bounds, n, 0, x), fy, fz];
                                let rho = |_| edges[Self::edge_slot(bounds, n, x, y)];
                                face_site(&mut f, [x, y, z], normals, im, time, tau, rho);
                                rebuilt(x, normals, &f);
                            }
                        } else if let (true, Some(im)) = (x_faces, imposed) {
                            // the next row's x-face sites, whose populations the face rule
                            // gathers before that row's sweep reaches them: their lines (the
                            // row's two ends, a population's rows being contiguous) asked for
                            // now (a hint; an address past the block is never read)
                            for i in 0..Q {
                                for x in [0, nx - 1] {
                                    let at = base.ptr().wrapping_add(src(i, x) + nx);
                                    crate::rows::prefetch_line(at);
                                }
                            }
                            // the sites on the x faces: Zou-He ([`face_site`]'s rule for a
                            // site on one face), its unknowns put back
                            for (x, normal) in [(0, 1), (nx - 1, -1)] {
                                let mut f = gather(x);
                                let u = im.flow.velocity(im.position([x, y, z]), time);
                                zou_he(&mut f, 0, normal, u.to_array());
                                for i in incoming(0, normal) {
                                    // SAFETY: as for `rebuilt`
                                    unsafe { *base.ptr().add(src(i, x)) = S::store(f[i], W[i]) };
                                }
                            }
                        }
                        let done = if simd {
                            // SAFETY: the rows are rows of the array (indices in bounds, the
                            // shifted lanes at the row ends fixed up by the kernel), and each
                            // site reads and writes only its own slots
                            unsafe {
                                let pattern = if odd {
                                    vector::in_place::<S, 2>
                                } else {
                                    vector::in_place::<S, 1>
                                };
                                let v: &mut [[f64; 3]] = if kept { &mut *vrow } else { &mut [] };
                                let last = !skip(0, nx - 1);
                                pattern(base.ptr(), &from, &to, v, frow, nx, last, omega, omega_odd)
                            }
                        } else {
                            0
                        };
                        let mut site = |x: usize, f: &[f64; Q]| {
                            let (post, v) = collide(f, frow.map(|r| r[x]), omega, omega_odd);
                            vrow[x] = v;
                            scatter(x, &post);
                        };
                        // the sites past the vector groups (none where the f64 kernel
                        // runs: it ends a row one lane at a time), one by one, but not an
                        // interface face's end sites, which are set after the step (or by
                        // it, below) and whose slots no other site's update touches
                        for x in (done..nx).filter(|&x| !skip(0, x)) {
                            site(x, &gather(x));
                        }
                        if let Some(v) = surface_here {
                            // a row off the faces (the faces are interface faces): its
                            // two sites, after row 0's nx
                            let k = nx + 2 * (y - 1);
                            let start = z * Q * plane + y * nx;
                            for (side, x) in [0, nx - 1].into_iter().enumerate() {
                                let vals = &v[k + side];
                                for (i, w) in W.iter().enumerate() {
                                    let slot = start.wrapping_add_signed(at_x[side][i]);
                                    assert!(slot < len);
                                    // SAFETY: in bounds (above); the site's own slot, which
                                    // no other site's update touches
                                    unsafe { *base.ptr().add(slot) = S::store(vals[i], *w) };
                                }
                                if kept {
                                    let (rho, m) = density_momentum(vals);
                                    vrow[x] = m.map(|c| c / rho);
                                }
                            }
                        }
                    }
                })
            });
        if let Some(v) = surface {
            self.surface = v; // the buffer, for the next caller to reuse
        }
        self.steps += 1;
    }
}

/// The storage index of unpadded indices (plane by plane, `row` slots each) in planes
/// `plane` slots apart, for indices that mostly follow each other: the plane of the
/// last one kept, so that a division is taken only where an index leaves it.
struct PlaneTrack {
    row: usize,
    plane: usize,
    /// The plane kept and its first unpadded index.
    at: usize,
    start: usize,
}

impl PlaneTrack {
    fn new(row: usize, plane: usize) -> Self {
        Self {
            row,
            plane,
            at: 0,
            start: 0,
        }
    }

    /// The storage index of unpadded index `k`: `k / row * plane + k % row`.
    #[inline]
    fn padded(&mut self, k: usize) -> usize {
        // (an index below the plane's start wraps to a large offset)
        if k.wrapping_sub(self.start) >= self.row {
            self.at = k / self.row;
            self.start = self.at * self.row;
        }
        self.at * self.plane + (k - self.start)
    }
}

/// `out[x] = p[wrap(x + shift)]` loaded with weight `w`, for a row of `out.len()`
/// slots from `p` and `shift` in -1..=1.
///
/// # Safety
/// `p` points to `out.len()` readable slots that no other thread writes meanwhile.
#[allow(unsafe_code)]
#[inline]
unsafe fn load_shifted<S: Storage>(p: *const S, shift: isize, out: &mut [f64], w: f64) {
    let nx = out.len();
    // SAFETY: the caller's
    let row = unsafe { std::slice::from_raw_parts(p, nx) };
    match shift {
        0 => out.iter_mut().zip(row).for_each(|(o, v)| *o = v.load(w)),
        -1 => {
            out[0] = row[nx - 1].load(w);
            out[1..]
                .iter_mut()
                .zip(row)
                .for_each(|(o, v)| *o = v.load(w));
        }
        _ => {
            out[nx - 1] = row[0].load(w);
            out[..nx - 1]
                .iter_mut()
                .zip(&row[1..])
                .for_each(|(o, v)| *o = v.load(w));
        }
    }
}

/// The populations (bit i for population i) that the face rules set at a site with
/// inward face normals `normals` (at least one nonzero): the incoming ones of a face
/// site, all of an edge or corner site.
#[inline]
fn rebuilt_mask(normals: [i32; 3]) -> u32 {
    if normals.iter().filter(|&&s| s != 0).count() > 1 {
        return (1 << Q) - 1;
    }
    match normals.iter().position(|&s| s != 0) {
        Some(axis) => incoming(axis, normals[axis])
            .iter()
            .fold(0, |m, &i| m | 1 << i),
        None => 0,
    }
}

/// The slots per population plane for planes of `sites` sites: `sites` and a padding
/// that makes the planes' stride an odd number of 64-byte lines, so that the 19
/// populations' rows of a site fall in 19 different sets of the caches (L1: 64 sets of
/// 64-byte lines, a 4 KiB period; L2 a longer power of two). Without it a plane of 2^k
/// lines (128^2 or 64^2 sites in f64) puts all 19 rows in one set, beyond its ways, and
/// loads and stores 4 KiB apart alias: measured (Intel Xeon with AVX-512, 2 threads,
/// f64, in place) 101-119 MLUPS at 128^3 against 147-159 at 120^3 before the padding.
pub(crate) fn plane_stride<S>(sites: usize) -> usize {
    let size = std::mem::size_of::<S>();
    (0..=128 / size)
        .map(|pad| sites + pad)
        .find(|p| (p * size) % 128 == 64)
        // a plane stride in bytes that no padding makes an odd number of lines (rows
        // not a multiple of the element's lines): as it is
        .unwrap_or(sites)
}

/// Every population of every site of a block of `n` sites after `steps` steps as
/// `pair(two, one)`: its index in the two-array layout, `((z Q + i) ny + y) nx + x`, and
/// its slot in the in-place layout without the planes' padding (the checkpoints'
/// layouts).
pub(crate) fn layout_pairs(n: [usize; 3], steps: u64, mut pair: impl FnMut(usize, usize)) {
    let row = n[0] * n[1];
    for z in 0..n[2] {
        for i in 0..Q {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let two = ((z * Q + i) * n[1] + y) * n[0] + x;
                    pair(two, post_slot(n, row, steps, i, [x, y, z]));
                }
            }
        }
    }
}

/// For a site off every face, the offset from its index in its own plane,
/// `z Q plane + y nx + x`, of the slot that holds its post-collision population i after
/// an even (`even`) or an odd step count (see the module docs): no wrap.
fn post_offsets(nx: usize, plane: usize, even: bool) -> [isize; Q] {
    std::array::from_fn(|i| {
        let [ex, ey, ez] = E[i].map(|e| e as isize);
        if even {
            (ez * Q as isize + i as isize) * plane as isize + ey * nx as isize + ex
        } else {
            (OPP[i] * plane) as isize
        }
    })
}

/// x + e_ix after an even step count (wrapped), x after an odd one: where along its
/// row a site off the y and z faces holds its post-collision population i.
#[inline]
fn shifted(even: bool, i: usize, x: usize, nx: usize) -> usize {
    if even {
        wrap(x as isize + E[i][0] as isize, nx)
    } else {
        x
    }
}

/// For a site off the y and z faces, the offset of its post-collision population i
/// from the start of its row in its own plane (`z Q plane + y nx`), less its
/// [`shifted`] x: [`post_offsets`] without the x part.
fn site_offsets(nx: usize, plane: usize, even: bool) -> [isize; Q] {
    let post = post_offsets(nx, plane, even);
    std::array::from_fn(|i| post[i] - if even { E[i][0] as isize } else { 0 })
}

/// The offsets from the start of its row of the 19 post-collision populations of the
/// sites x = 0 and x = nx - 1 of a row off the y and z faces.
fn x_face_offsets(nx: usize, plane: usize, even: bool) -> [[isize; Q]; 2] {
    let fixed = site_offsets(nx, plane, even);
    [0, nx - 1].map(|x| std::array::from_fn(|i| fixed[i] + shifted(even, i, x, nx) as isize))
}

/// Where the sites of plane `z` start among the surface sites of a block of `n` sites
/// (every site on a face, in the order z, y, x; at `z = n[2]` their count): a whole
/// plane on each z face, and on each plane between them rows 0 and ny - 1 whole and
/// the two x faces' sites of every other row. For blocks of at least 2 sites per axis.
fn surface_offset(n: [usize; 3], z: usize) -> usize {
    let [nx, ny, nz] = n;
    let ring = 2 * nx + 2 * (ny - 2);
    match z {
        0 => 0,
        _ if z < nz => nx * ny + (z - 1) * ring,
        _ => 2 * nx * ny + (nz - 2) * ring,
    }
}

/// Store `vals`, the post-collision populations of the sites (x + k, y, z), k = 0 ..
/// vals.len(), in their slots of the layout after an `even` step count (or an odd one):
/// population by population, run by run (measured faster than population by
/// population over the destination planes), the slots of population i of the run's
/// sites lying along one row of the array: the row y + e_iy of plane z + e_iz shifted by
/// e_ix and wrapped after an even count (each population in its neighbour's slot along
/// e_i), the site's own row after an odd one (its opposite slot).
///
/// # Panics
/// If a row of slots lies past `len` (the run does not fit the block).
///
/// # Safety
/// `base` points to the `len` slots of a block of `n` sites with planes of `plane`
/// slots, and no other thread reads or writes these sites' slots meanwhile.
#[allow(unsafe_code)]
#[inline]
unsafe fn put_run<S: Storage>(
    base: Shared<S>,
    len: usize,
    n: [usize; 3],
    plane: usize,
    even: bool,
    [x, y, z]: [usize; 3],
    vals: &[[f64; Q]],
) {
    let [nx, ny, nz] = n;
    let run = vals.len();
    for (i, w) in W.iter().enumerate() {
        let [ex, ey, ez] = E[i].map(|e| e as isize);
        let (row, start) = if even {
            let (yd, zd) = (wrap(y as isize + ey, ny), wrap(z as isize + ez, nz));
            ((zd * Q + i) * plane + yd * nx, x as isize + ex)
        } else {
            ((z * Q + OPP[i]) * plane + y * nx, x as isize)
        };
        assert!(row + nx <= len);
        // SAFETY (both writes): the slot lies in the row checked above, and it is one
        // of the run's sites' own (the caller's contract)
        let put = |slot: usize, v: f64| unsafe {
            *base.ptr().add(slot) = S::store(v, *w);
        };
        // x + k + e_ix lies in -1 ..= nx: the sites k0 .. k1 land inside the row in
        // order, the one site beyond an end wraps
        let k0 = (-start).max(0) as usize;
        let k1 = (nx as isize - start).min(run as isize) as usize;
        let first = (start + k0 as isize) as usize;
        for (k, v) in vals[k0..k1].iter().enumerate() {
            put(row + first + k, v[i]);
        }
        for k in (0..k0).chain(k1..run) {
            put(row + wrap(start + k as isize, nx), vals[k][i]);
        }
    }
}

/// The tag of the in-place block's checkpoints.
pub(crate) const CHECKPOINT_TAG: &[u8; 4] = b"CFA1";

/// Where the post-collision population `i` of site `p` of a block of `n` sites (planes
/// of `plane` slots) is held after `steps` steps (see the module docs).
#[inline]
pub(crate) fn post_slot(n: [usize; 3], plane: usize, steps: u64, i: usize, p: [usize; 3]) -> usize {
    let index = |i: usize, q: [usize; 3]| (q[2] * Q + i) * plane + q[1] * n[0] + q[0];
    if steps.is_multiple_of(2) {
        index(
            i,
            [0, 1, 2].map(|a| wrap(p[a] as isize + E[i][a] as isize, n[a])),
        )
    } else {
        index(OPP[i], p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::block::UniformBlock;

    /// `PlaneTrack` gives `k / row * plane + k % row` for indices in any order: rising
    /// within a plane, across planes, falling back and jumping (it fails when a plane's
    /// last index is taken for the next plane's first, or a fall is not noticed).
    #[test]
    fn the_plane_track_is_the_division() {
        let (row, plane) = (7 * 5, 7 * 5 + 3);
        let mut t = PlaneTrack::new(row, plane);
        let ks = [0, 1, 34, 35, 36, 69, 70, 3, 140, 139, 105, 104, 0, 700, 34];
        for k in ks {
            assert_eq!(t.padded(k), k / row * plane + k % row, "index {k}");
        }
    }

    /// The planes' stride is an odd number of 64-byte lines (19 rows of a site in 19
    /// cache sets), at most one line more than the plane, for f64 and f32 and planes
    /// of 2^k sites (the worst case without padding) as well as others.
    #[test]
    fn plane_stride_is_an_odd_number_of_lines() {
        for sites in [1, 7, 64, 100, 4096, 16384, 128 * 127, 14400] {
            for (size, stride) in [
                (8, plane_stride::<f64>(sites)),
                (4, plane_stride::<f32>(sites)),
            ] {
                assert_eq!((stride * size) % 128, 64, "{sites} sites, {size} bytes");
                assert!(stride >= sites && (stride - sites) * size <= 128);
            }
        }
        // and the block's populations read back through the padding, the checkpoint
        // without it (populations and velocities, a header of a few words)
        let mut b = InPlaceBlock::<f64>::new([16, 8, 3], 0.8, Collision::Bgk);
        b.initialise(|[x, y, z]| {
            (
                1.0,
                [1e-3 * x as f64, 1e-3 * y as f64, 1e-3 * z as f64],
                [[0.0; 3]; 3],
            )
        });
        b.step();
        let mut saved = Vec::new();
        b.checkpoint(&mut saved).unwrap();
        assert!(b.a.len() > Q * 16 * 8 * 3);
        // populations and velocities, a header of a few words
        let unpadded = 8 * Q * 16 * 8 * 3 + 24 * 16 * 8 * 3;
        assert!(saved.len() < unpadded + 64, "{} bytes", saved.len());
        let mut again = InPlaceBlock::<f64>::new([16, 8, 3], 0.8, Collision::Bgk);
        again.restore(&mut saved.as_slice()).unwrap();
        assert_eq!(again.site(5, 3, 1), b.site(5, 3, 1));
        assert_eq!(again.mass().to_bits(), b.mass().to_bits());
    }

    /// The in-place block gives the two-array block's populations and velocities bit
    /// for bit (f32 storage with the vector kernel: to 1e-8), after even and odd step
    /// counts, with and without force, for row lengths that are and are not multiples of
    /// the vector width, periodic axes and Zou-He faces (faces, edges, corners) in every
    /// combination, f64 and f32, both kernels.
    #[test]
    fn same_as_two_arrays() {
        use capflow_core::{BuildContext, FlowSpec};
        fn check<S: Storage>(
            n: [usize; 3],
            bounds: [AxisBoundary; 3],
            collision: Collision,
            forced: bool,
            sweep: Sweep,
        ) {
            let state = |[x, y, z]: [usize; 3]| {
                let h = |k: usize| ((x * 7 + y * 13 + z * 29 + k * 3) % 17) as f64 / 17.0 - 0.5;
                (
                    1.0 + 0.01 * h(0),
                    [0.02 * h(1), 0.02 * h(2), 0.02 * h(3)],
                    [
                        [0.001 * h(4), 0.0, 0.0],
                        [0.0, -0.001 * h(5), 0.0],
                        [0.0; 3],
                    ],
                )
            };
            let flow = || {
                capflow_flows::PlanarFlowSpec { xi: 2.0 }
                    .build(&BuildContext {
                        strain_rate: 0.002,
                        modulus: 1.0,
                    })
                    .unwrap()
            };
            let c = n.map(|k| (k - 1) as f64 / 2.0);
            let mut ab = UniformBlock::<S>::new(n, 0.7, collision)
                .with_sweep(sweep)
                .with_boundaries(bounds)
                .with_imposed_flow(flow(), c);
            let mut aa = InPlaceBlock::<S>::new(n, 0.7, collision)
                .with_sweep(sweep)
                .with_boundaries(bounds)
                .with_imposed_flow(flow(), c);
            ab.initialise(state);
            aa.initialise(state);
            if forced {
                let [nx, ny, nz] = n;
                let g = |x: usize, y: usize, z: usize| {
                    if (y + z).is_multiple_of(3) {
                        [1e-4 * x as f64, -2e-4, 3e-5 * z as f64]
                    } else {
                        [0.0; 3]
                    }
                };
                let (fa, fb) = (ab.fields_mut().force_mut(), aa.fields_mut().force_mut());
                for z in 0..nz {
                    for y in 0..ny {
                        for x in 0..nx {
                            fa[(z * ny + y) * nx + x] = g(x, y, z);
                            fb[(z * ny + y) * nx + x] = g(x, y, z);
                        }
                    }
                }
            }
            let [nx, ny, nz] = n;
            // the same blocks storing no velocities: the same populations bit for bit
            let (mut ab_bare, mut aa_bare) = (ab.clone(), aa.clone());
            ab_bare.fields_mut().set_velocity_rows(Some((0..0, 0..0)));
            aa_bare.fields_mut().set_velocity_rows(Some((0..0, 0..0)));
            // f32 storage with the vector kernel computes in f32 on eight-site groups,
            // which the two blocks place differently at the row ends (two arrays: the
            // last group overlaps; in place: the rest one by one in f64): there the two
            // agree to f32 round-off, not bit for bit; so they do with velocity faces,
            // whose rebuilt populations the in-place block stores (rounded to f32)
            // where the collision reads them, while the two-array block collides them
            // in f64 as they are
            let f32_simd = sweep == Sweep::FusedSimd && crate::isa::has_avx2();
            let faces = bounds.contains(&AxisBoundary::Velocity);
            let exact = !(S::NAME == "f32" && (f32_simd || faces));
            let same = |a: f64, b: f64| {
                if exact {
                    a.to_bits() == b.to_bits()
                } else {
                    (a - b).abs() < 1e-8
                }
            };
            for step in 1..=5 {
                ab.step();
                aa.step();
                ab_bare.step();
                aa_bare.step();
                let what = format!(
                    "{} {n:?} {bounds:?} {collision:?} forced {forced} {sweep:?} step {step}",
                    S::NAME
                );
                let bits = |f: [f64; Q]| f.map(f64::to_bits);
                for z in 0..nz {
                    for y in 0..ny {
                        for x in 0..nx {
                            let (p, q) = (ab.site(x, y, z), aa.site(x, y, z));
                            assert!(
                                p.iter().zip(&q).all(|(a, b)| same(*a, *b)),
                                "populations differ at {:?}: {what}",
                                [x, y, z]
                            );
                            assert!(
                                bits(p) == bits(ab_bare.site(x, y, z))
                                    && bits(q) == bits(aa_bare.site(x, y, z)),
                                "storing no velocities changes the populations at {:?}: {what}",
                                [x, y, z]
                            );
                        }
                    }
                }
                let (u, v) = (ab.fields().velocity(), aa.fields().velocity());
                assert!(
                    u.iter()
                        .flatten()
                        .zip(v.iter().flatten())
                        .all(|(a, b)| same(*a, *b)),
                    "velocities differ: {what}"
                );
                // the same values summed in another order (f32 arithmetic: each
                // stored deviation to its round-off, 1e-9 of a unit site mass)
                let tol = if exact { 1e-12 } else { 1e-8 };
                assert!(
                    (ab.mass() - aa.mass()).abs() < tol * ab.mass(),
                    "mass: {what}"
                );
            }
        }
        let (p, v) = (AxisBoundary::Periodic, AxisBoundary::Velocity);
        for n in [
            [8, 5, 4],
            [13, 6, 5],
            [4, 3, 3],
            [3, 4, 2],
            [16, 4, 4],
            [5, 1, 1],
        ] {
            for bounds in [
                [p, p, p],
                [v, v, v],
                [v, p, p],
                [p, v, p],
                [p, p, v],
                [v, v, p],
                [p, v, v],
                [v, p, v],
            ] {
                if (0..3).any(|a| bounds[a] == v && n[a] < 3) {
                    continue;
                }
                for collision in [Collision::Bgk, Collision::Trt { magic: 3.0 / 16.0 }] {
                    for forced in [false, true] {
                        for kernel in [Sweep::Fused, Sweep::FusedSimd] {
                            check::<f64>(n, bounds, collision, forced, kernel);
                            check::<f32>(n, bounds, collision, forced, kernel);
                        }
                    }
                }
            }
        }
    }

    /// A smooth state varying along every axis: (rho, u, grad u) at site p.
    fn sheared(p: [usize; 3]) -> (f64, [f64; 3], [[f64; 3]; 3]) {
        let r = p.map(|v| v as f64);
        (
            1.0 + 0.01 * r[2],
            [0.01 * r[1], -0.02 * r[0], 0.005],
            [[0.001; 3]; 3],
        )
    }

    /// `set_runs` sets what the two-array block's `set_runs` sets, in either layout:
    /// after an even and an odd number of steps, runs of one site and of several
    /// (whole rows among them, on every face, where the shifted slots wrap), f64 and f32
    /// storage: every site's post-collision populations and velocities the same bits,
    /// and the step after it too.
    #[test]
    fn set_runs_as_two_arrays() {
        fn check<S: Storage>(steps: usize) {
            let n = [7, 6, 5];
            let mut ab = UniformBlock::<S>::new(n, 0.8, Collision::Trt { magic: 0.1875 });
            let mut aa = InPlaceBlock::<S>::new(n, 0.8, Collision::Trt { magic: 0.1875 });
            ab.initialise(sheared);
            aa.initialise(sheared);
            for _ in 0..steps {
                ab.step();
                aa.step();
            }
            // runs in every plane, touching all six faces
            let runs = vec![
                ([0, 0, 0], 7),
                ([3, 2, 0], 1),
                ([0, 5, 1], 7),
                ([0, 2, 2], 1),
                ([6, 3, 2], 1),
                ([2, 1, 3], 4),
                ([1, 4, 4], 6),
                ([6, 0, 4], 1),
            ];
            let sites: usize = runs.iter().map(|r| r.1).sum();
            let values: Vec<[f64; Q]> = (0..sites)
                .map(|k| std::array::from_fn(|i| W[i] * (1.0 + 0.01 * k as f64 - 0.003 * i as f64)))
                .collect();
            ab.set_runs(&runs, &values);
            aa.set_runs(&runs, &values);
            let same = |ab: &UniformBlock<S>, aa: &InPlaceBlock<S>| {
                for z in 0..n[2] {
                    for y in 0..n[1] {
                        for x in 0..n[0] {
                            let (a, b) = (ab.site(x, y, z), aa.site(x, y, z));
                            assert!(
                                a.map(f64::to_bits) == b.map(f64::to_bits),
                                "site {x} {y} {z} after {steps} steps"
                            );
                            let k = (z * n[1] + y) * n[0] + x;
                            let (u, v) = (ab.fields().velocity()[k], aa.fields().velocity()[k]);
                            assert!(u.map(f64::to_bits) == v.map(f64::to_bits));
                        }
                    }
                }
            };
            same(&ab, &aa);
            ab.step();
            aa.step();
            same(&ab, &aa);
        }
        for steps in [0, 1, 2, 3] {
            check::<f64>(steps);
            check::<f32>(steps);
        }
    }

    /// `update_runs` (the in-place block's, and the two-array block's by the trait's
    /// reading and `set_runs`) leaves the block as reading the runs' sites, updating
    /// them and `set_runs` do, bit for bit: every site and the kept velocities, after
    /// even and odd step counts, f64 and f32, runs at the row ends (the wrapped slots)
    /// and on every face, groups of two runs and a last one of one; and the next step
    /// from there too.
    #[test]
    fn update_runs_as_read_update_set() {
        use crate::twolevel::CoarseLattice;
        fn check<S: Storage>(steps: usize) {
            let n = [7, 6, 5];
            let trt = Collision::Trt { magic: 0.1875 };
            let sites = n[0] * n[1] * n[2];
            let force: Vec<[f64; 3]> = (0..sites).map(|k| [1e-5 * k as f64, 0.0, -2e-6]).collect();
            let made = || {
                let mut ab = UniformBlock::<S>::new(n, 0.8, trt);
                let mut aa = InPlaceBlock::<S>::new(n, 0.8, trt);
                ab.initialise(sheared);
                aa.initialise(sheared);
                for b in [ab.fields_mut(), aa.fields_mut()] {
                    b.set_velocity_rows(Some((1..4, 0..3)));
                    b.set_force(Some(force.clone()));
                }
                for _ in 0..steps {
                    ab.step();
                    aa.step();
                }
                (ab, aa)
            };
            let runs = vec![
                ([0, 0, 0], 3),
                ([4, 0, 0], 3),
                ([2, 3, 0], 3),
                ([4, 5, 1], 3),
                ([1, 2, 2], 3),
                ([0, 1, 4], 3),
                ([4, 4, 4], 3),
            ];
            let len = 3;
            let group = 2;
            let new_value = |g: usize, i: usize, q: usize, v: f64| {
                v * (1.0 + 1e-3 * g as f64) + 1e-4 * W[i] * q as f64
            };
            // the reference: the sites read one by one, updated, set
            let (mut want, _) = made();
            let mut values = Vec::new();
            for (k, &([x0, y, z], _)) in runs.iter().enumerate() {
                let (g, r) = (k / group, k % group);
                for j in 0..len {
                    let f = want.site(x0 + j, y, z);
                    values.push(std::array::from_fn(|i| new_value(g, i, r * len + j, f[i])));
                }
            }
            want.set_runs(&runs, &values);
            let (mut ab, mut aa) = made();
            let update = |_: &mut (), g: usize, buf: &mut [f64], f: Option<&[[f64; 3]]>| {
                assert_eq!(f.map(|f| f[9]), Some(force[9]));
                let rows = buf.len() / (Q * len);
                for (m, v) in buf.iter_mut().enumerate() {
                    let (i, q) = (m / (rows * len), m % (rows * len));
                    *v = new_value(g, i, q, *v);
                }
            };
            CoarseLattice::update_runs(&mut ab, &runs, group, || (), update);
            aa.update_runs(&runs, group, || (), update);
            for round in 0..2 {
                for z in 0..n[2] {
                    for y in 0..n[1] {
                        for x in 0..n[0] {
                            let w = want.site(x, y, z).map(f64::to_bits);
                            let what = format!("site {x} {y} {z}, {steps} steps, round {round}");
                            assert!(
                                ab.site(x, y, z).map(f64::to_bits) == w,
                                "two arrays, {what}"
                            );
                            assert!(aa.site(x, y, z).map(f64::to_bits) == w, "in place, {what}");
                            let k = (z * n[1] + y) * n[0] + x;
                            let u = want.fields().velocity()[k].map(f64::to_bits);
                            assert!(ab.fields().velocity()[k].map(f64::to_bits) == u, "{what}");
                            assert!(aa.fields().velocity()[k].map(f64::to_bits) == u, "{what}");
                        }
                    }
                }
                want.step();
                ab.step();
                aa.step();
            }
        }
        for steps in [0, 1, 2, 3] {
            check::<f64>(steps);
            check::<f32>(steps);
        }
    }

    /// `set_surface_after_step` leaves the block as a step followed by `set_runs` of the
    /// same values on the surface sites does, bit for bit (every site, the velocities
    /// of the kept rows included, on rows of every kind: z faces, y faces, the x faces'
    /// sites), after an even and an odd step, in f64 and f32, with the vector kernel and
    /// the portable one.
    #[test]
    fn surface_set_in_the_step_as_after_it() {
        fn check<S: Storage>(steps: usize, sweep: Sweep) {
            let n = [9, 6, 5];
            let make = || {
                let mut b = InPlaceBlock::<S>::new(n, 0.8, Collision::Trt { magic: 0.1875 })
                    .with_boundaries([AxisBoundary::Interface; 3])
                    .with_sweep(sweep);
                b.initialise(sheared);
                // the velocities kept on some rows only: a z face's and a y face's
                // among them, the other faces' not
                b.fields_mut().set_velocity_rows(Some((0..4, 2..6)));
                b
            };
            let (mut after, mut within) = (make(), make());
            for _ in 0..steps {
                after.step();
                within.step();
            }
            // the surface, z, y, x: whole rows on the y and z faces, the two x faces'
            // sites of the other rows
            let runs: Vec<([usize; 3], usize)> = (0..n[2])
                .flat_map(|z| {
                    (0..n[1]).flat_map(move |y| {
                        if z == 0 || z + 1 == n[2] || y == 0 || y + 1 == n[1] {
                            vec![([0, y, z], n[0])]
                        } else {
                            vec![([0, y, z], 1), ([n[0] - 1, y, z], 1)]
                        }
                    })
                })
                .collect();
            let sites: usize = runs.iter().map(|r| r.1).sum();
            assert_eq!(
                sites,
                n[0] * n[1] * n[2] - (n[0] - 2) * (n[1] - 2) * (n[2] - 2)
            );
            let values: Vec<[f64; Q]> = (0..sites)
                .map(|k| std::array::from_fn(|i| W[i] * (1.0 + 0.01 * k as f64 - 0.003 * i as f64)))
                .collect();
            after.step();
            after.set_runs(&runs, &values);
            let mut handed = values;
            within.set_surface_after_step(&mut handed);
            assert!(handed.is_empty()); // the block held no buffer yet
            within.step();
            assert!(
                bits_of(&after) == bits_of(&within),
                "{steps} steps before, {sweep:?}"
            );
            // one step only: the next one sets nothing
            after.step();
            within.step();
            assert!(bits_of(&after) == bits_of(&within), "the step after");
        }
        for steps in [0, 1, 2] {
            for sweep in [Sweep::FusedSimd, Sweep::Fused] {
                check::<f64>(steps, sweep);
                check::<f32>(steps, sweep);
            }
        }
    }

    /// Every site's post-collision populations and stored velocity, as bits, in the
    /// order z, y, x.
    fn bits_of<S: Storage>(b: &InPlaceBlock<S>) -> Vec<u64> {
        let n = b.n;
        let mut v = Vec::new();
        for z in 0..n[2] {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    v.extend(b.site(x, y, z).map(f64::to_bits));
                    let k = (z * n[1] + y) * n[0] + x;
                    v.extend(b.fields().velocity()[k].map(f64::to_bits));
                }
            }
        }
        v
    }

    /// With interface faces, the vector kernel (which ends a row one lane at a time and
    /// may compute a row's last site, set after the step) gives the portable kernel's
    /// bits in f64, every site and kept velocity, after even and odd steps, for rows
    /// whose sites past the groups of eight are one (9: the last site alone, left to the
    /// caller), three (11) and seven (15: a group of four, then three).
    #[test]
    fn interface_rows_end_as_the_portable_kernel() {
        for nx in [9, 11, 15] {
            let n = [nx, 6, 5];
            let make = |sweep: Sweep| {
                let mut b = InPlaceBlock::<f64>::new(n, 0.8, Collision::Trt { magic: 0.1875 })
                    .with_boundaries([AxisBoundary::Interface; 3])
                    .with_sweep(sweep);
                b.initialise(sheared);
                b.fields_mut().set_velocity_rows(Some((0..4, 2..6)));
                b
            };
            let (mut vector, mut portable) = (make(Sweep::FusedSimd), make(Sweep::Fused));
            let sites = surface_offset(n, n[2]);
            for step in 0..3 {
                let values: Vec<[f64; Q]> = (0..sites)
                    .map(|k| {
                        std::array::from_fn(|i| {
                            W[i] * (1.0 + 1e-3 * (k + step) as f64 - 2e-4 * i as f64)
                        })
                    })
                    .collect();
                vector.set_surface_after_step(&mut values.clone());
                portable.set_surface_after_step(&mut values.clone());
                vector.step();
                portable.step();
                assert!(
                    bits_of(&vector) == bits_of(&portable),
                    "nx {nx}, step {step}"
                );
            }
        }
    }

    /// A part of a row, `population_row` from any `x0`, is the populations that `site`
    /// gives at those sites, bit for bit, for both blocks after an even and an odd step
    /// count: every population (each shift along x, the wrapped ends included), every
    /// start and length on rows off and on the faces; and so is every second site of
    /// it, `population_nodes`.
    #[test]
    fn population_row_parts_are_the_sites() {
        use crate::uniform::Lattice;
        fn check<B: Lattice>(mut b: B, site: impl Fn(&B, usize, usize, usize) -> [f64; Q]) {
            let n = b.dims();
            for steps in 0..3 {
                for z in [0, 2, n[2] - 1] {
                    for y in [0, 1, n[1] - 1] {
                        for i in 0..Q {
                            for x0 in 0..n[0] {
                                for len in 0..=n[0] - x0 {
                                    let mut out = vec![f64::NAN; len];
                                    b.population_row(i, y, z, x0, &mut out);
                                    for (k, v) in out.iter().enumerate() {
                                        let want = site(&b, x0 + k, y, z)[i];
                                        assert_eq!(
                                            v.to_bits(),
                                            want.to_bits(),
                                            "i {i} at ({}, {y}, {z}) from x0 {x0} after {steps} steps",
                                            x0 + k
                                        );
                                    }
                                    // every second site
                                    let mut nodes = vec![f64::NAN; len.div_ceil(2)];
                                    b.population_nodes(i, y, z, x0, &mut nodes);
                                    for (k, v) in nodes.iter().enumerate() {
                                        let want = site(&b, x0 + 2 * k, y, z)[i];
                                        assert_eq!(
                                            v.to_bits(),
                                            want.to_bits(),
                                            "i {i} node at ({}, {y}, {z}) from x0 {x0} after {steps} steps",
                                            x0 + 2 * k
                                        );
                                    }
                                }
                            }
                        }
                    }
                }
                b.step();
            }
        }
        let n = [6, 5, 4];
        let state = |p: [usize; 3]| {
            let r = p.map(|v| v as f64);
            (
                1.0 + 0.01 * r[0] - 0.02 * r[2],
                [0.01 * r[1], -0.015 * r[0], 0.004 * r[2]],
                [[0.001; 3]; 3],
            )
        };
        let mut aa = InPlaceBlock::<f64>::new(n, 0.8, Collision::Bgk);
        aa.initialise(state);
        check(aa, |b, x, y, z| b.site(x, y, z));
        let mut ab = UniformBlock::<f64>::new(n, 0.8, Collision::Bgk);
        ab.initialise(state);
        check(ab, |b, x, y, z| b.site(x, y, z));
    }

    /// A checkpoint of either block restores into the other (the layout converted) and
    /// the run continues with the same bits, after an even and an odd number of steps,
    /// f64 and f32.
    #[test]
    fn checkpoints_cross_the_layouts() {
        fn check<S: Storage>(steps: usize) {
            let n = [6, 5, 7];
            let make_ab = || UniformBlock::<S>::new(n, 0.7, Collision::Bgk);
            let make_aa = || InPlaceBlock::<S>::new(n, 0.7, Collision::Bgk);
            let state = |p: [usize; 3]| {
                let r = p.map(|v| v as f64);
                (
                    1.0 - 0.01 * r[0],
                    [0.02 * r[2], 0.01, -0.01 * r[1]],
                    [[0.0; 3]; 3],
                )
            };
            let (mut ab, mut aa) = (make_ab(), make_aa());
            ab.initialise(state);
            aa.initialise(state);
            for _ in 0..steps {
                ab.step();
                aa.step();
            }
            let (mut from_ab, mut from_aa) = (Vec::new(), Vec::new());
            ab.checkpoint(&mut from_ab).unwrap();
            aa.checkpoint(&mut from_aa).unwrap();
            let (mut ab2, mut aa2) = (make_ab(), make_aa());
            ab2.restore(&mut from_aa.as_slice()).unwrap();
            aa2.restore(&mut from_ab.as_slice()).unwrap();
            for _ in 0..3 {
                ab.step();
                ab2.step();
                aa2.step();
            }
            for z in 0..n[2] {
                for y in 0..n[1] {
                    for x in 0..n[0] {
                        let a = ab.site(x, y, z).map(f64::to_bits);
                        assert!(
                            a == ab2.site(x, y, z).map(f64::to_bits),
                            "in place -> two arrays"
                        );
                        assert!(
                            a == aa2.site(x, y, z).map(f64::to_bits),
                            "two arrays -> in place"
                        );
                    }
                }
            }
        }
        for steps in [2, 3] {
            check::<f64>(steps);
            check::<f32>(steps);
        }
    }
}
