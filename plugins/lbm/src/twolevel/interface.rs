//! The two-level lattice's interface (vertex-based; the scheme is in
//! [`crate::twolevel`]'s docs): the coarse state captured on the block's face planes
//! once per coarse step, interpolated onto the fine surface nodes along precomputed
//! taps, blended in time and set as populations; and the restriction of the fine
//! solution onto the coarse nodes inside the block.

use crate::d3q19::{density_momentum, equilibria, E, OPP, Q};
use crate::init::smooth_state;
use crate::twolevel::fine::{CoarseLattice, FineLattice};
use crate::twolevel::nest::Nest;
use crate::twolevel::restrict::{restrict_nodes, Nodes, Work};
use rayon::prelude::*;

/// The state exchanged at the interface: density, velocity and the pre-collision
/// non-equilibrium populations f_i - f_eq_i(rho, u) of a coarse node, as one array
/// (`rho, u_x, u_y, u_z, neq_0 .. neq_18`) so that the weighted sums run over it in one
/// loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct InterfaceState {
    v: [f64; Self::VALUES],
}

impl InterfaceState {
    const VALUES: usize = 4 + Q;

    /// Add `w` times `o`, value by value.
    #[inline]
    fn add(&mut self, o: &InterfaceState, w: f64) {
        for (a, b) in self.v.iter_mut().zip(&o.v) {
            *a += w * b;
        }
    }

    fn rho(&self) -> f64 {
        self.v[0]
    }

    fn u(&self) -> [f64; 3] {
        [self.v[1], self.v[2], self.v[3]]
    }

    fn neq(&self, i: usize) -> f64 {
        self.v[4 + i]
    }

    /// From pre-collision populations.
    fn from_populations(f: &[f64; Q]) -> Self {
        let (rho, m) = density_momentum(f);
        let u = m.map(|v| v / rho);
        let eq = equilibria(rho, u);
        let mut v = [0.0; Self::VALUES];
        v[0] = rho;
        v[1..4].copy_from_slice(&u);
        for ((n, fi), e) in v[4..].iter_mut().zip(f).zip(&eq) {
            *n = fi - e;
        }
        Self { v }
    }
}

/// Sites ordered by z, y, x as runs of consecutive x (start, length).
fn runs(sites: &[[usize; 3]]) -> Vec<([usize; 3], usize)> {
    let mut out: Vec<([usize; 3], usize)> = Vec::new();
    for p in sites {
        match out.last_mut() {
            Some((s, len)) if s[1] == p[1] && s[2] == p[2] && s[0] + *len == p[0] => *len += 1,
            _ => out.push((*p, 1)),
        }
    }
    out
}

/// The interface state a fine surface node is set from: the current coarse level, the
/// next one, or a blend at a time fraction of the coarse step (0: t, 1/2: t + 1/2).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Level {
    Now,
    Next,
    Blend(f64),
}

/// The populations of a fine surface node from its interface state: the equilibrium
/// plus the non-equilibrium part rescaled to the fine lattice. The pre-collision
/// non-equilibrium part scales as tau times the gradient in lattice units (half on the
/// fine grid); after the fine collision it is (1 - 1/tau_f) of that: even part
/// (tau_f - 1) / (2 tau_c), odd part the same with the odd relaxation times.
fn surface_populations<C: CoarseLattice, B: FineLattice>(
    coarse: &C,
    fine: &B,
) -> impl Fn(&mut [f64; Q], &InterfaceState) + Sync {
    let scale = [
        (fine.tau() - 1.0) / (2.0 * coarse.tau()),
        (fine.tau_odd() - 1.0) / (2.0 * coarse.tau_odd()),
    ];
    move |out: &mut [f64; Q], m: &InterfaceState| {
        let eq = equilibria(m.rho(), m.u());
        *out = std::array::from_fn(|i| {
            let (a, b) = (m.neq(i), m.neq(OPP[i]));
            let (even, odd) = (0.5 * (a + b), 0.5 * (a - b));
            eq[i] + scale[0] * even + scale[1] * odd
        });
    }
}

/// 1/16: the cubic (four-point) interpolation at a midpoint has weights
/// (-1, 9, 9, -1) / 16.
const MID: f64 = 1.0 / 16.0;

/// The exchange between the blocks: the coarse state on the cube around the block at
/// the current and the next coarse time level, the fine surface nodes and how each is
/// interpolated, and the coarse nodes that restriction sets.
#[derive(Clone, Debug)]
pub(crate) struct Interface {
    nest: Nest,
    /// Interface state at the coarse nodes of the cube around the block (dense over
    /// it, set on the face planes only) at the current coarse time level t ...
    now: Vec<InterfaceState>,
    /// ... and at t + 1, once the coarse block has stepped.
    next: Vec<InterfaceState>,
    /// The fine block's surface nodes.
    surface: Vec<[usize; 3]>,
    /// The coarse nodes strictly inside the block, as runs along x (one per row, z then
    /// y ascending; [`UniformBlock::set_runs`]).
    inner_runs: Vec<([usize; 3], usize)>,
    /// The surface nodes as runs along x (where the fine block sets them after its step,
    /// [`FineLattice::set_runs`]).
    surface_runs: Vec<([usize; 3], usize)>,
    /// The surface nodes' populations, once prepared ([`Interface::prepare_surface`]),
    /// in `surface`'s order (z, y, x), which a fine step can set itself
    /// ([`FineLattice::set_surface_after_step`]).
    surface_buf: Vec<[f64; Q]>,
    /// The interpolation onto each surface node, fixed by the geometry: the taps
    /// (index into the interface cube, weight) of surface node `s` are
    /// `taps[tap_start[s]..tap_start[s + 1]]`, in the order they are summed.
    taps: Vec<(u32, f64)>,
    tap_start: Vec<usize>,
    /// The interface cube's entries on the block's face planes (the only ones set and
    /// read).
    is_face: Vec<bool>,
    /// The interface state interpolated onto the surface nodes (the taps applied to
    /// `now` and to `next`): once per coarse step, blended in time between them.
    surf_now: Vec<InterfaceState>,
    surf_next: Vec<InterfaceState>,
}

impl Interface {
    /// The interface of a fine block placed as `nest` (`2 k + 1` fine nodes per axis),
    /// its taps planned; no state captured yet ([`Interface::capture`]).
    pub(crate) fn new(nest: Nest) -> Self {
        let (c0, k) = (nest.c0, nest.k);
        let m = k.map(|v| 2 * v + 1);
        let mut surface = Vec::new();
        for z in 0..m[2] {
            for y in 0..m[1] {
                for x in 0..m[0] {
                    let p = [x, y, z];
                    if (0..3).any(|a| p[a] == 0 || p[a] == m[a] - 1) {
                        surface.push(p);
                    }
                }
            }
        }
        let cube = nest.side().iter().product();
        let surface_runs = runs(&surface);
        let mut s = Self {
            nest,
            now: vec![InterfaceState::default(); cube],
            next: vec![InterfaceState::default(); cube],
            inner_runs: (1..k[2])
                .flat_map(|dz| (1..k[1]).map(move |dy| [c0[0] + 1, c0[1] + dy, c0[2] + dz]))
                .filter(|_| k[0] > 1)
                .map(|start| (start, k[0] - 1))
                .collect(),
            surface_runs,
            surface_buf: Vec::new(),
            surface,
            taps: Vec::new(),
            tap_start: Vec::new(),
            is_face: Vec::new(),
            surf_now: Vec::new(),
            surf_next: Vec::new(),
        };
        s.plan_interface();
        s
    }

    /// The fine block's surface nodes (the nodes this interface sets).
    pub(crate) fn surface(&self) -> &[[usize; 3]] {
        &self.surface
    }

    /// The interface state at the coarse nodes on the planes of the block's faces
    /// (extended by one node beyond the block's edges, for the cubic interpolation):
    /// the pre-collision populations that the coarse block's next step will pull there
    /// (`initial` false: called right before that step; its neighbours' post-collision
    /// populations, which the step does not change before it pulls them), or, for the
    /// initial level (`initial`), the pre-collision state of the smooth initial field
    /// (equilibrium plus the first-order part with the coarse tau's, the gradient by
    /// central differences). Written into `out` (dense over the cube around the block;
    /// the nodes off the face planes are left as they are).
    fn interface_into<C: CoarseLattice>(
        &self,
        coarse: &C,
        initial: bool,
        out: &mut [InterfaceState],
    ) {
        let nc = coarse.dims();
        let vel = coarse.fields().velocity();
        let at = |c: [usize; 3]| vel[(c[2] * nc[1] + c[1]) * nc[0] + c[0]];
        let factors = [coarse.tau(), coarse.tau_odd()];
        let nest = self.nest;
        let one = |c: [usize; 3]| {
            let pre = if initial {
                let (rho, u) = coarse.moments(c[0], c[1], c[2]);
                let mut grad = [[0.0; 3]; 3];
                for (a, g) in grad.iter_mut().enumerate() {
                    let (mut lo, mut hi) = (c, c);
                    lo[a] -= 1;
                    hi[a] += 1;
                    let (ul, uh) = (at(lo), at(hi));
                    for b in 0..3 {
                        g[b] = 0.5 * (uh[b] - ul[b]);
                    }
                }
                smooth_state(rho, u, &grad, factors)
            } else {
                // population i from c - e_i (the cube lies inside the box)
                coarse.pulled_site(c)
            };
            InterfaceState::from_populations(&pre)
        };
        let is_face = &self.is_face;
        let side = nest.side()[0];
        // a cube row all on the faces (on a z face plane or a y face row): its pulls
        // read population by population, each one run of the row, as
        // [`Lattice::population_row`] gives them (population i of c - e_i: `source`
        // below; the same values as `pulled_site`, one stream a population instead of 19
        // lines a node: the capture a fifth to a quarter faster on the Zen 5, docs/lbm.md)
        let whole = |r: usize| is_face[r * side..(r + 1) * side].iter().all(|&f| f);
        // where population i of cube row r's pulls starts: site x0 - e_ix of row
        // (y - e_iy, z - e_iz), (x0, y, z) the row's first node
        let source = |r: usize, e: &[i32; 3]| -> [usize; 3] {
            let c = nest.cube_node(r * side);
            [0, 1, 2].map(|a| (c[a] as i64 - e[a] as i64) as usize)
        };
        // the pulls come from a block swept long before: the next cube row's asked for
        // while this one is read (a whole row's runs, or each face node's 19 lines)
        let ask_row = |r: usize| {
            for (i, e) in E.iter().enumerate() {
                let [x, y, z] = source(r, e);
                coarse.prefetch_row(i, y, z, x, side);
            }
        };
        out.par_chunks_mut(side)
            .enumerate()
            .with_min_len(8)
            .for_each_init(
                || vec![0.0; Q * side],
                |pulls, (r, row)| {
                    let next = r + 1;
                    if !initial && next * side < is_face.len() {
                        if whole(next) {
                            ask_row(next);
                        } else {
                            for j in next * side..(next + 1) * side {
                                if is_face[j] {
                                    coarse.prefetch_pulled(nest.cube_node(j));
                                }
                            }
                        }
                    }
                    if !initial && whole(r) {
                        for (i, (e, to)) in E.iter().zip(pulls.chunks_exact_mut(side)).enumerate() {
                            let [x, y, z] = source(r, e);
                            coarse.population_row(i, y, z, x, to);
                        }
                        for (q, m) in row.iter_mut().enumerate() {
                            let pre: [f64; Q] = std::array::from_fn(|i| pulls[i * side + q]);
                            *m = InterfaceState::from_populations(&pre);
                        }
                    } else {
                        for (q, m) in row.iter_mut().enumerate() {
                            let j = r * side + q;
                            if is_face[j] {
                                *m = one(nest.cube_node(j));
                            }
                        }
                    }
                },
            );
    }

    /// The fixed parts of the interface work, found once: each surface node's taps and
    /// the cube's face entries.
    fn plan_interface(&mut self) {
        let nest = self.nest;
        let (c0, k) = (nest.c0, nest.k);
        let cube = nest.side().iter().product();
        self.is_face = (0..cube)
            .map(|j| {
                let c = nest.cube_node(j);
                (0..3).any(|a| c[a] == c0[a] || c[a] == c0[a] + k[a])
            })
            .collect();
        self.taps.clear();
        self.tap_start.clear();
        for p in &self.surface {
            self.tap_start.push(self.taps.len());
            // coarse nodes along each axis: the coincident one (even fine index), or
            // the four around the midpoint with cubic weights (odd)
            let nb = [0, 1, 2].map(|a| {
                let h = c0[a] + p[a] / 2;
                if p[a] % 2 == 0 {
                    (1, [(h, 1.0); 4])
                } else {
                    (
                        4,
                        [
                            (h - 1, -MID),
                            (h, 0.5 + MID),
                            (h + 1, 0.5 + MID),
                            (h + 2, -MID),
                        ],
                    )
                }
            });
            for &(cz, wz) in &nb[2].1[..nb[2].0] {
                for &(cy, wy) in &nb[1].1[..nb[1].0] {
                    for &(cx, wx) in &nb[0].1[..nb[0].0] {
                        let j = nest.cube_index([cx, cy, cz]);
                        debug_assert!(self.is_face[j]);
                        self.taps.push((j as u32, wx * wy * wz));
                    }
                }
            }
        }
        self.tap_start.push(self.taps.len());
    }

    /// Capture the coarse block's interface state as the current level from its initial
    /// state (`next` false), or as the next level from what its next step will pull
    /// (`next`: called right before that step), and interpolate it onto the surface
    /// nodes.
    pub(crate) fn capture<C: CoarseLattice>(&mut self, coarse: &C, next: bool) {
        let mut buf = std::mem::take(if next { &mut self.next } else { &mut self.now });
        self.interface_into(coarse, !next, &mut buf);
        *(if next { &mut self.next } else { &mut self.now }) = buf;
        self.refresh_surface(next);
    }

    /// The interface state on the surface nodes (`surf_now` or `surf_next`) from the
    /// cube's (`now` or `next`): each node's taps summed in their order.
    pub(crate) fn refresh_surface(&mut self, next: bool) {
        let mut out = std::mem::take(if next {
            &mut self.surf_next
        } else {
            &mut self.surf_now
        });
        let src = if next { &self.next } else { &self.now };
        let (taps, start) = (&self.taps, &self.tap_start);
        out.resize(self.surface.len(), InterfaceState::default());
        out.par_iter_mut()
            .enumerate()
            .with_min_len(64)
            .for_each(|(s, m)| {
                let mut acc = InterfaceState::default();
                for &(j, w) in &taps[start[s]..start[s + 1]] {
                    acc.add(&src[j as usize], w);
                }
                *m = acc;
            });
        *(if next {
            &mut self.surf_next
        } else {
            &mut self.surf_now
        }) = out;
    }

    /// The populations of the fine surface nodes from the interface state at `level`,
    /// into `surface_buf`: what [`Interface::set_surface`] sets, computed before the fine
    /// step that they are set after ([`Interface::finish_surface`]), so that the fine
    /// step can set them itself, plane by plane while it sweeps.
    pub(crate) fn prepare_surface<C: CoarseLattice, B: FineLattice>(
        &mut self,
        coarse: &C,
        fine: &B,
        level: Level,
    ) {
        let set = surface_populations(coarse, fine);
        let (now, next) = (&self.surf_now, &self.surf_next);
        let state = |j: usize| -> InterfaceState {
            match level {
                Level::Now => now[j],
                Level::Next => next[j],
                Level::Blend(theta) => {
                    let mut m = InterfaceState::default();
                    m.add(&now[j], 1.0 - theta);
                    m.add(&next[j], theta);
                    m
                }
            }
        };
        self.surface_buf.resize(self.surface.len(), [0.0; Q]);
        self.surface_buf
            .par_iter_mut()
            .enumerate()
            .with_min_len(64)
            .for_each(|(j, out)| set(out, &state(j)));
    }

    /// The surface nodes' populations of [`Interface::prepare_surface`], for the fine
    /// step to set ([`FineLattice::set_surface_after_step`] swaps them in).
    pub(crate) fn surface_values_mut(&mut self) -> &mut Vec<[f64; Q]> {
        &mut self.surface_buf
    }

    /// After the fine step: set the surface nodes prepared by
    /// [`Interface::prepare_surface`], unless the step set them (`set`).
    pub(crate) fn finish_surface<B: FineLattice>(&mut self, fine: &mut B, set: bool) {
        if !set {
            fine.set_runs(&self.surface_runs, &self.surface_buf);
        }
    }

    /// Set the fine surface nodes from the current interface state (`Level::Now`): the
    /// start, and after the blocks are set anew.
    pub(crate) fn set_surface<C: CoarseLattice, B: FineLattice>(
        &mut self,
        coarse: &C,
        fine: &mut B,
    ) {
        self.prepare_surface(coarse, &*fine, Level::Now);
        self.finish_surface(fine, false);
    }

    /// Set every coarse node strictly inside the fine block from its coincident fine
    /// node: the equilibrium of the fine node's density and velocity, plus the coarse
    /// node's own non-equilibrium part (what its collision just left, relative to its
    /// own equilibrium). The fine solution sets the conserved moments; the coarse
    /// lattice keeps the non-equilibrium part that belongs to its own spacing, to every
    /// order. (Rebuilding it instead from the fine velocity gradient, first order only,
    /// loses the coarse lattice's O(Kn^2) part: in the Taylor-Green test the two blocks
    /// then feed each other an error that grows linearly: measured with the
    /// gradient-based surface state of docs/lbm.md, 0.44 % of the amplitude after 300
    /// fine steps against 0.005 % this way.)
    pub(crate) fn restrict<C: CoarseLattice, B: FineLattice>(&mut self, fine: &B, coarse: &mut C) {
        let c0 = self.nest.c0;
        // plane by plane (a plane holds k_y - 1 runs, all of one length): the coarse
        // block reads the plane's coarse nodes into a buffer and writes the restricted
        // values back while their lines are in cache (`update_runs`); each population's
        // coincident fine nodes (every second site of a fine row) are read row after
        // row (long regular streams) straight into the plane's node buffer
        let len = self.inner_runs.first().map_or(0, |r| r.1);
        if len == 0 {
            return;
        }
        let rows = self.nest.k[1] - 1;
        debug_assert_eq!(self.inner_runs.len() % rows, 0);
        // the run's coarse nodes and the coincident fine nodes' span (every second)
        let nf = 2 * len - 1;
        // the plane's nodes q = r len + j (run r, node j along it)
        let n = rows * len;
        let (mf, mc) = (fine.dims(), coarse.dims());
        let force_f = fine.fields().force();
        let runs = &self.inner_runs;
        let fine_row = |&([cx0, cy, cz], _): &([usize; 3], usize)| {
            (2 * (cx0 - c0[0]), 2 * (cy - c0[1]), 2 * (cz - c0[2]))
        };
        let init = || (vec![0.0; Q * n], vec![0.0; 6 * n], Work::default());
        coarse.update_runs(
            runs,
            rows,
            init,
            |(fnodes, halves, work), g, cplane, force_c| {
                let runs = &runs[g * rows..(g + 1) * rows];
                // the rows come from memory (the fine sweep has moved on): each one asked
                // for AHEAD rows before it is read (8 rows, about 60 lines in flight: 4
                // left the restriction about 15 % slower on the Zen 5, docs/lbm.md)
                const AHEAD: usize = 8;
                let prefetch = |k: usize| {
                    if k < Q * rows {
                        let (fx0, fy, fz) = fine_row(&runs[k % rows]);
                        fine.prefetch_row(k / rows, fy, fz, fx0, nf);
                    }
                };
                (0..AHEAD).for_each(prefetch);
                // the coincident fine nodes by population over the plane's nodes
                for (i, to) in fnodes.chunks_exact_mut(n).enumerate() {
                    for (r, (run, to)) in runs.iter().zip(to.chunks_exact_mut(len)).enumerate() {
                        prefetch(i * rows + r + AHEAD);
                        let (fx0, fy, fz) = fine_row(run);
                        fine.population_nodes(i, fy, fz, fx0, to);
                    }
                }
                // the half forces of both nodes (zero without a force field), by
                // component over the plane's nodes
                let (hf, hc) = halves.split_at_mut(3 * n);
                for (r, run) in runs.iter().enumerate() {
                    let [cx0, cy, cz] = run.0;
                    let (fx0, fy, fz) = fine_row(run);
                    for j in 0..len {
                        let q = r * len + j;
                        let sf = (fz * mf[1] + fy) * mf[0] + fx0 + 2 * j;
                        let sc = (cz * mc[1] + cy) * mc[0] + cx0 + j;
                        for a in 0..3 {
                            hf[a * n + q] = force_f.map_or(0.0, |f| 0.5 * f[sf][a]);
                            hc[a * n + q] = force_c.map_or(0.0, |f| 0.5 * f[sc][a]);
                        }
                    }
                }
                let nodes = Nodes { f: fnodes, hf, hc };
                restrict_nodes(nodes, cplane, work);
            },
        );
    }

    /// The next level's states on the cube's face nodes (the only ones set), with the
    /// nodes, for tests.
    #[cfg(test)]
    pub(crate) fn next_on_faces(&self) -> Vec<([usize; 3], [f64; InterfaceState::VALUES])> {
        (0..self.next.len())
            .filter(|&j| self.is_face[j])
            .map(|j| (self.nest.cube_node(j), self.next[j].v))
            .collect()
    }

    /// The state of pre-collision populations `f`, for tests.
    #[cfg(test)]
    pub(crate) fn state_of(f: &[f64; Q]) -> [f64; InterfaceState::VALUES] {
        InterfaceState::from_populations(f).v
    }

    /// The next level becomes the current one (the end of a coarse step).
    pub(crate) fn advance(&mut self) {
        std::mem::swap(&mut self.now, &mut self.next);
        std::mem::swap(&mut self.surf_now, &mut self.surf_next);
    }

    /// The captured state (both levels), in the checkpoint's layout: the number of cube
    /// nodes, then every value of the current and the next level.
    pub(crate) fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        out.write_all(&(self.now.len() as u64).to_le_bytes())?;
        for m in self.now.iter().chain(&self.next) {
            for v in m.v {
                out.write_all(&v.to_bits().to_le_bytes())?;
            }
        }
        Ok(())
    }

    /// Read what [`Interface::checkpoint`] wrote, without changing the interface: the
    /// two levels, for [`Interface::restore_levels`].
    pub(crate) fn read_levels(
        &self,
        input: &mut dyn std::io::Read,
    ) -> std::io::Result<[Vec<InterfaceState>; 2]> {
        let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, m.to_string());
        let mut b8 = [0u8; 8];
        input.read_exact(&mut b8)?;
        if u64::from_le_bytes(b8) as usize != self.now.len() {
            return Err(bad("the checkpoint is of a fine block of another size"));
        }
        let mut levels = Vec::with_capacity(2 * self.now.len());
        for _ in 0..2 * self.now.len() {
            let mut v = [0.0; InterfaceState::VALUES];
            for x in &mut v {
                input.read_exact(&mut b8)?;
                *x = f64::from_bits(u64::from_le_bytes(b8));
            }
            levels.push(InterfaceState { v });
        }
        let next = levels.split_off(self.now.len());
        Ok([levels, next])
    }

    /// Take the levels [`Interface::read_levels`] read, and the surface states that
    /// follow from them as the steps computed them (`phase` 1: mid coarse step, the next
    /// level's too).
    pub(crate) fn restore_levels(&mut self, [now, next]: [Vec<InterfaceState>; 2], phase: u8) {
        self.now = now;
        self.next = next;
        self.refresh_surface(false);
        if phase == 1 {
            self.refresh_surface(true);
        }
    }
}
