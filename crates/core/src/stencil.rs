//! The immersed-boundary transfers on any uniform grid: the delta-kernel stencils of a
//! set of points (seed Eq. 23), spreading of point forces onto a force density (Eq. 22)
//! and interpolation of a velocity field at the points (Eq. 25).
//!
//! A fluid solver whose coupling grid is one uniform block (the lattice Boltzmann
//! plugins, or any other solver on a Cartesian grid) calls these with its grid and its
//! fields; nothing here knows the solver. Every result has a fixed summation order, so
//! it does not depend on the thread count.
//!
//! A stencil is kept axis by axis (each axis's nodes and 1-D weights) and its tensor
//! product formed as the transfers go, site by site in one order: z, then y, then x
//! ascending, the weight of a site `(wx * wy) * wz`. Spreading, interpolation over kept
//! stencils and interpolation with stencils computed on the fly all take these products
//! in this order, so they agree bit for bit.

use crate::{DeltaKernel, HeunReads, MAX_HALF_WIDTH};
use glam::DVec3;
use rayon::prelude::*;

/// `$body` with the const `N` set to `$n`, a stencil row's length (1 to
/// 2 [`MAX_HALF_WIDTH`]), for the row kernels' const generic.
macro_rules! with_run_len {
    ($n:expr, $body:expr) => {
        match $n {
            1 => {
                const N: usize = 1;
                $body
            }
            2 => {
                const N: usize = 2;
                $body
            }
            3 => {
                const N: usize = 3;
                $body
            }
            4 => {
                const N: usize = 4;
                $body
            }
            5 => {
                const N: usize = 5;
                $body
            }
            6 => {
                const N: usize = 6;
                $body
            }
            7 => {
                const N: usize = 7;
                $body
            }
            n => {
                const N: usize = 8;
                debug_assert_eq!(n, N, "a row of more than 2 MAX_HALF_WIDTH nodes");
                $body
            }
        }
    };
}

/// The delta-kernel stencils of a set of points on a solver's coupling grid (Eq. 23),
/// axis by axis: for each point and axis, the grid nodes its kernel reaches along that
/// axis (inside the grid, or wrapped on a periodic axis; nonzero weights; ascending
/// offsets) with their 1-D weights. A point's stencil is their tensor product: the
/// sites `(z ny + y) nx + x` z-major with the weights `(wx * wy) * wz`
/// ([`Stencils::for_each_entry`]).
///
/// The engine computes them once per step, after the nodes moved, and uses them both
/// to spread the forces (Eq. 22) and to interpolate the velocity (Eq. 25): the nodes
/// do not move in between, so the two operations are exact adjoints of each other.
/// Kept this way a point of the seed's four-point kernel takes 12 nodes and 12 weights
/// (147 bytes) instead of 64 sites and 64 weights (768 bytes); the transfers form the
/// products as they go.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stencils {
    /// Node slots per point and axis (twice the kernel's half-width).
    width: usize,
    /// The grid's nodes per axis (the site index).
    dims: [usize; 3],
    /// Point k's nodes along axis a: `node[(3 k + a) width..][..len[k][a]]`.
    node: Vec<u32>,
    /// Their 1-D weights, in the same slots.
    weight: Vec<f64>,
    /// Each point's number of nodes per axis.
    len: Vec<[u8; 3]>,
}

impl Stencils {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.len.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.len.is_empty()
    }

    /// Point `k`'s nodes along `axis` (0, 1, 2 for x, y, z) and their 1-D weights.
    pub fn axis(&self, k: usize, axis: usize) -> (&[u32], &[f64]) {
        let from = (3 * k + axis) * self.width;
        let r = from..from + self.len[k][axis] as usize;
        (&self.node[r.clone()], &self.weight[r])
    }

    /// The number of sites of point `k`'s stencil (the product of its axes' nodes).
    pub fn entries(&self, k: usize) -> usize {
        self.len[k].iter().map(|&n| n as usize).product()
    }

    /// Visit point `k`'s sites with their weights in the transfers' order: z, then y,
    /// then x ascending, weights `(wx * wy) * wz`.
    pub fn for_each_entry(&self, k: usize, visit: impl FnMut(usize, f64)) {
        self.view(k).visit(self.dims, visit);
    }

    /// Point `k`'s axes.
    #[inline]
    fn view(&self, k: usize) -> View<'_> {
        let axis = |a: usize| self.axis(k, a);
        let (x, y, z) = (axis(0), axis(1), axis(2));
        View {
            node: [x.0, y.0, z.0],
            weight: [x.1, y.1, z.1],
        }
    }
}

/// A uniform grid as the transfers see it: node (0, 0, 0) at `origin`, `spacing`
/// between nodes, `dims` nodes per axis, site index `(z ny + y) nx + x`; on a
/// `periodic` axis the stencil wraps, on the others the nodes outside are left out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UniformGrid {
    /// Position of node (0, 0, 0).
    pub origin: DVec3,
    /// Node spacing (the kernel's unit).
    pub spacing: f64,
    /// Nodes along each axis.
    pub dims: [usize; 3],
    /// Which axes wrap around.
    pub periodic: [bool; 3],
}

impl UniformGrid {
    /// Visit the stencil nodes of `p` inside the grid (wrapping periodic axes) with
    /// their tensor-product weight, z-major (z, then y, then x ascending); nodes whose
    /// weight along an axis is zero are left out.
    ///
    /// # Panics
    /// If the kernel's half-width is outside the contract's 1..=[`MAX_HALF_WIDTH`].
    pub fn for_stencil(
        &self,
        kernel: &dyn DeltaKernel,
        p: DVec3,
        mut visit: impl FnMut(usize, f64),
    ) {
        self.axes(kernel, p).view().visit(self.dims, &mut visit);
    }

    /// The stencil of `p` axis by axis: each axis's nodes inside the grid (wrapped on a
    /// periodic axis) with a nonzero weight, ascending offsets (a product of nonzero
    /// weights of this size is nonzero).
    ///
    /// # Panics
    /// If the kernel's half-width is outside the contract's 1..=[`MAX_HALF_WIDTH`].
    #[inline]
    fn axes(&self, kernel: &dyn DeltaKernel, p: DVec3) -> Axes {
        let mut a = Axes::EMPTY;
        self.axes_into(kernel, p, &mut a);
        a
    }

    /// [`UniformGrid::axes`] written into `a` (every slot of its lengths).
    #[inline]
    fn axes_into(&self, kernel: &dyn DeltaKernel, p: DVec3, a: &mut Axes) {
        let h = checked_half_width(kernel);
        let (base, frac) = self.cell(p);
        let mut w = [0.0; 3 * 2 * MAX_HALF_WIDTH];
        kernel.weights_many(&frac, &mut w[..3 * 2 * h]);
        self.place(h, base, &w[..3 * 2 * h], a);
    }

    /// [`UniformGrid::axes_into`] for four points, their twelve axes' weights in one
    /// [`DeltaKernel::weights_many`] call (the same bits as one point at a time).
    #[inline]
    fn axes4_into(&self, kernel: &dyn DeltaKernel, p: &[DVec3; 4], a: &mut [Axes; 4]) {
        let h = checked_half_width(kernel);
        let cells = p.map(|p| self.cell(p));
        let mut frac = [0.0; 12];
        for (j, (_, f)) in cells.iter().enumerate() {
            frac[3 * j..3 * j + 3].copy_from_slice(f);
        }
        let mut w = [0.0; 12 * 2 * MAX_HALF_WIDTH];
        kernel.weights_many(&frac, &mut w[..12 * 2 * h]);
        for (j, (a, (base, _))) in a.iter_mut().zip(&cells).enumerate() {
            self.place(h, *base, &w[3 * j * 2 * h..][..3 * 2 * h], a);
        }
    }

    /// The grid coordinates of `p` split along each axis into the node at or below it
    /// (the floor, as a float) and the offset from that node, in [0, 1).
    #[inline]
    fn cell(&self, p: DVec3) -> ([f64; 3], [f64; 3]) {
        let rel = (p - self.origin) / self.spacing;
        let base = [floor(rel.x), floor(rel.y), floor(rel.z)];
        (base, [rel.x - base[0], rel.y - base[1], rel.z - base[2]])
    }

    /// A point's axes into `a` from the cell `base` it lies in and its kernel's
    /// weights `w` (`2 h` an axis): each axis's nodes inside the grid (wrapped on a
    /// periodic axis) with a nonzero weight.
    #[inline]
    fn place(&self, h: usize, base: [f64; 3], w: &[f64], a: &mut Axes) {
        a.len = [0; 3];
        for ax in 0..3 {
            let w = &w[ax * 2 * h..][..2 * h];
            // saturating: a point far outside (or not finite) gets no nodes on a
            // bounded axis instead of an overflow
            let lo = (base[ax] as i64).saturating_sub(h as i64 - 1);
            let m = self.dims[ax] as i64;
            let inside = lo >= 0 && lo.saturating_add(2 * h as i64) <= m;
            if inside && w.iter().all(|&wk| wk != 0.0) {
                // inside the grid with no zero weight: every node, no wrap (the common
                // case; the loop below gives the same)
                for k in 0..2 * h {
                    a.node[ax][k] = (lo + k as i64) as u32;
                }
                a.weight[ax][..2 * h].copy_from_slice(w);
                a.len[ax] = 2 * h;
                continue;
            }
            for (k, &wk) in w.iter().enumerate() {
                let c = lo.saturating_add(k as i64);
                let at = if self.periodic[ax] {
                    Some(c.rem_euclid(m) as u32)
                } else {
                    (0..m).contains(&c).then_some(c as u32)
                };
                if let (Some(c), true) = (at, wk != 0.0) {
                    a.node[ax][a.len[ax]] = c;
                    a.weight[ax][a.len[ax]] = wk;
                    a.len[ax] += 1;
                }
            }
        }
    }

    /// The stencils of `points`, written to `out` (its allocations reused): each
    /// point's axes into its own slots, points in parallel chunks (the same stencils
    /// for any thread count).
    ///
    /// # Panics
    /// If the kernel's half-width is outside the contract's 1..=[`MAX_HALF_WIDTH`], or
    /// the grid has as many sites as a `u32` counts.
    pub fn stencils(&self, kernel: &dyn DeltaKernel, points: &[DVec3], out: &mut Stencils) {
        const CHUNK: usize = 256;
        assert!(
            self.dims.iter().product::<usize>() < u32::MAX as usize,
            "a grid of {:?} sites is too large for u32 site indices",
            self.dims
        );
        let width = 2 * kernel.half_width();
        let n = points.len();
        out.width = width;
        out.dims = self.dims;
        out.node.resize(3 * width * n, 0);
        out.weight.resize(3 * width * n, 0.0);
        out.len.resize(n, [0; 3]);
        let per = 3 * width;
        out.node
            .par_chunks_mut(CHUNK * per)
            .zip(out.weight.par_chunks_mut(CHUNK * per))
            .zip(out.len.par_chunks_mut(CHUNK))
            .zip(points.par_chunks(CHUNK))
            .for_each(|(((node, weight), len), chunk)| {
                // each point's slots, a constant-length copy (no library call)
                fn put<const W: usize>(a: &Axes, node: &mut [u32], weight: &mut [f64]) {
                    for ax in 0..3 {
                        let n: &mut [u32; W] = (&mut node[ax * W..][..W]).try_into().unwrap();
                        let w: &mut [f64; W] = (&mut weight[ax * W..][..W]).try_into().unwrap();
                        *n = a.node[ax][..W].try_into().unwrap();
                        *w = a.weight[ax][..W].try_into().unwrap();
                    }
                }
                // four points' axes at a time
                let mut a4 = [Axes::EMPTY; 4];
                for (g, p) in chunk.chunks(4).enumerate() {
                    if let Ok(p4) = <&[DVec3; 4]>::try_from(p) {
                        self.axes4_into(kernel, p4, &mut a4);
                    } else {
                        for (a, p) in a4.iter_mut().zip(p) {
                            self.axes_into(kernel, *p, a);
                        }
                    }
                    for (i, a) in a4[..p.len()].iter().enumerate() {
                        let j = 4 * g + i;
                        let (node, weight) = (&mut node[j * per..], &mut weight[j * per..]);
                        match width {
                            2 => put::<2>(a, node, weight),
                            4 => put::<4>(a, node, weight),
                            6 => put::<6>(a, node, weight),
                            _ => put::<8>(a, node, weight),
                        }
                        len[j] = a.len.map(|l| l as u8);
                    }
                }
            });
    }

    /// The velocity `field` interpolated at `points` (Eq. 25) with the stencils of
    /// [`UniformGrid::stencils`] computed on the fly and not kept: the same sums in the
    /// same order as [`interpolate`] over kept stencils, bit for bit. Points in
    /// parallel.
    pub fn interpolate_at(
        &self,
        kernel: &dyn DeltaKernel,
        points: &[DVec3],
        field: &[[f64; 3]],
        out: &mut [DVec3],
    ) {
        self.interpolate_at_with(kernel, points, field, out, Vector::detected());
    }

    /// [`UniformGrid::interpolate_at`] on the paths `vector` picks.
    fn interpolate_at_with(
        &self,
        kernel: &dyn DeltaKernel,
        points: &[DVec3],
        field: &[[f64; 3]],
        out: &mut [DVec3],
        vector: Vector,
    ) {
        out[..points.len()]
            .par_chunks_mut(4)
            .zip(points.par_chunks(4))
            .with_min_len(64)
            // four stencils' slots a task, reused (every slot read is written first)
            .for_each_init(
                || [Axes::EMPTY; 4],
                |a, (o, p)| {
                    if let Ok(p4) = <&[DVec3; 4]>::try_from(p) {
                        self.axes4_into(kernel, p4, a);
                        let views = std::array::from_fn(|j| a[j].view());
                        let u = sum4(&views, self.dims, field, vector);
                        for (o, u) in o.iter_mut().zip(u) {
                            *o = DVec3::from_array(u);
                        }
                    } else {
                        for (o, p) in o.iter_mut().zip(p) {
                            let a = self.axes(kernel, *p);
                            *o = DVec3::from_array(a.view().sum(self.dims, field, vector));
                        }
                    }
                },
            );
    }
}

impl UniformGrid {
    /// Heun's reads of `field` in one pass ([`crate::FluidSolver::interpolate_heun`]):
    /// for each group of four points, the sums over their kept `stencils` (the points
    /// `points`) as [`interpolate`] takes them, the predicted points
    /// `points[k] + dt * velocities[k]`, and the sums over their stencils computed on
    /// the fly as [`UniformGrid::interpolate_at`] takes them. The same bits as the three
    /// steps; each group's predicted rows, nearly the same as its first ones, are read
    /// while those are in cache. Groups in parallel.
    ///
    /// # Panics
    /// If `out`'s slices or `points` are shorter than `stencils`, or the kernel's
    /// half-width is outside the contract's 1..=[`MAX_HALF_WIDTH`].
    pub fn interpolate_heun(
        &self,
        kernel: &dyn DeltaKernel,
        stencils: &Stencils,
        points: &[DVec3],
        dt: f64,
        field: &[[f64; 3]],
        out: HeunReads<'_>,
    ) {
        self.interpolate_heun_with(kernel, stencils, points, dt, field, out, Vector::detected());
    }

    /// [`UniformGrid::interpolate_heun`] on the paths `vector` picks.
    #[allow(clippy::too_many_arguments)]
    fn interpolate_heun_with(
        &self,
        kernel: &dyn DeltaKernel,
        stencils: &Stencils,
        points: &[DVec3],
        dt: f64,
        field: &[[f64; 3]],
        out: HeunReads<'_>,
        vector: Vector,
    ) {
        let n = stencils.len();
        let HeunReads {
            velocities,
            predicted,
            predicted_velocities,
        } = out;
        velocities[..n]
            .par_chunks_mut(4)
            .zip(predicted[..n].par_chunks_mut(4))
            .zip(predicted_velocities[..n].par_chunks_mut(4))
            .zip(points[..n].par_chunks(4))
            .enumerate()
            .with_min_len(64)
            // four stencils' slots a task, reused (every slot read is written first)
            .for_each_init(
                || [Axes::EMPTY; 4],
                |a, (g, (((u, p), v), x))| {
                    let k = 4 * g;
                    if u.len() == 4 {
                        let views = std::array::from_fn(|j| stencils.view(k + j));
                        let s = sum4(&views, stencils.dims, field, vector);
                        for j in 0..4 {
                            u[j] = DVec3::from_array(s[j]);
                            p[j] = x[j] + dt * u[j];
                        }
                        self.axes4_into(kernel, (&*p).try_into().unwrap(), a);
                        let views = std::array::from_fn(|j| a[j].view());
                        let s = sum4(&views, self.dims, field, vector);
                        for (v, s) in v.iter_mut().zip(s) {
                            *v = DVec3::from_array(s);
                        }
                    } else {
                        for j in 0..u.len() {
                            let s = stencils.view(k + j).sum(stencils.dims, field, vector);
                            u[j] = DVec3::from_array(s);
                            p[j] = x[j] + dt * u[j];
                            let s = self.axes(kernel, p[j]).view().sum(self.dims, field, vector);
                            v[j] = DVec3::from_array(s);
                        }
                    }
                },
            );
    }
}

/// The kernel's half-width, checked against the contract.
///
/// # Panics
/// If it is outside 1..=[`MAX_HALF_WIDTH`].
#[inline]
fn checked_half_width(kernel: &dyn DeltaKernel) -> usize {
    let h = kernel.half_width();
    assert!(
        (1..=MAX_HALF_WIDTH).contains(&h),
        "kernel half-width {h} outside the contract's 1..={MAX_HALF_WIDTH}"
    );
    h
}

/// One point's stencil axis by axis ([`UniformGrid::axes`]): `len[a]` nodes along axis
/// `a` with their weights.
struct Axes {
    node: [[u32; 2 * MAX_HALF_WIDTH]; 3],
    weight: [[f64; 2 * MAX_HALF_WIDTH]; 3],
    len: [usize; 3],
}

impl Axes {
    /// No nodes (the slots zero).
    const EMPTY: Axes = Axes {
        node: [[0; 2 * MAX_HALF_WIDTH]; 3],
        weight: [[0.0; 2 * MAX_HALF_WIDTH]; 3],
        len: [0; 3],
    };

    /// The nodes and weights of each axis up to its length.
    #[inline]
    fn view(&self) -> View<'_> {
        View {
            node: std::array::from_fn(|a| &self.node[a][..self.len[a]]),
            weight: std::array::from_fn(|a| &self.weight[a][..self.len[a]]),
        }
    }
}

/// A point's stencil axis by axis, as kept ([`Stencils`]) or just computed ([`Axes`]):
/// the nodes along each axis and their weights (the same lengths).
#[derive(Clone, Copy)]
struct View<'a> {
    node: [&'a [u32]; 3],
    weight: [&'a [f64]; 3],
}

impl View<'_> {
    /// Visit the tensor product z-major with the weights `wx * wy * wz`: the order and
    /// the products of [`UniformGrid::for_stencil`].
    #[inline]
    fn visit(&self, dims: [usize; 3], mut visit: impl FnMut(usize, f64)) {
        let (xs, wxs) = (self.node[0], self.weight[0]);
        for (&z, &wz) in self.node[2].iter().zip(self.weight[2]) {
            for (&y, &wy) in self.node[1].iter().zip(self.weight[1]) {
                let row = (z as usize * dims[1] + y as usize) * dims[0];
                for (&x, &wx) in xs.iter().zip(wxs) {
                    visit(row + x as usize, wx * wy * wz);
                }
            }
        }
    }

    /// The first x node and the number of x nodes when those are consecutive (not
    /// wrapped): the common case, whose rows are runs of sites. Each node is checked
    /// (on a periodic axis shorter than the support, a kernel with zero weights inside
    /// it could give a first and a last node that look like a run).
    #[inline]
    fn x_run(&self) -> Option<(usize, usize)> {
        let xs = self.node[0];
        let x0 = *xs.first()? as usize;
        let run = xs.iter().enumerate().all(|(k, &x)| x as usize == x0 + k);
        run.then_some((x0, xs.len()))
    }

    /// The sums `sum w v` over `field` in the transfers' order; with `vector`, rows
    /// of consecutive sites by [`avx2::gather`] (the same bits).
    #[inline]
    fn sum(&self, dims: [usize; 3], field: &[[f64; 3]], vector: Vector) -> [f64; 3] {
        match self.x_run() {
            #[cfg(target_arch = "x86_64")]
            Some((x0, n)) if vector.0 => {
                with_run_len!(n, avx2::sum::<N>(vector, self, x0, dims, field))
            }
            Some((x0, n)) => with_run_len!(n, self.gather::<N>(x0, dims, field)),
            None => {
                let mut u = [0.0; 3];
                self.visit(dims, |s, w| {
                    let v = field[s];
                    u[0] += w * v[0];
                    u[1] += w * v[1];
                    u[2] += w * v[2];
                });
                u
            }
        }
    }

    /// [`View::sum`] for a stencil of `N` consecutive x nodes from `x0`: the same
    /// products and the same additions, each row's `N` cells read as one slice.
    #[inline]
    fn gather<const N: usize>(&self, x0: usize, dims: [usize; 3], field: &[[f64; 3]]) -> [f64; 3] {
        let wx: &[f64; N] = self.weight[0].try_into().unwrap();
        let mut u = [0.0; 3];
        for (&z, &wz) in self.node[2].iter().zip(self.weight[2]) {
            for (&y, &wy) in self.node[1].iter().zip(self.weight[1]) {
                let row = (z as usize * dims[1] + y as usize) * dims[0] + x0;
                let cells: &[[f64; 3]; N] = (&field[row..row + N]).try_into().unwrap();
                let w: [f64; N] = std::array::from_fn(|k| wx[k] * wy * wz);
                for k in 0..N {
                    u[0] += w[k] * cells[k][0];
                    u[1] += w[k] * cells[k][1];
                    u[2] += w[k] * cells[k][2];
                }
            }
        }
        u
    }

    /// Add `w f` at every site to `field`, in the transfers' order; with `vector`,
    /// rows of four consecutive sites by [`avx2::add_rows4`] (the same bits).
    #[inline]
    fn add(&self, dims: [usize; 3], f: [f64; 3], field: &mut [[f64; 3]], vector: Vector) {
        match self.x_run() {
            #[cfg(target_arch = "x86_64")]
            Some((x0, 4)) if vector.0 => avx2::add(vector, self, x0, dims, f, field),
            Some((x0, n)) => with_run_len!(n, self.add_rows::<N>(x0, dims, f, field)),
            None => self.visit(dims, |s, w| {
                for c in 0..3 {
                    field[s][c] += w * f[c];
                }
            }),
        }
    }

    /// [`View::add`] for a stencil of `N` consecutive x nodes from `x0`, each row's `N`
    /// cells as one slice.
    #[inline]
    fn add_rows<const N: usize>(
        &self,
        x0: usize,
        dims: [usize; 3],
        f: [f64; 3],
        field: &mut [[f64; 3]],
    ) {
        let wx: &[f64; N] = self.weight[0].try_into().unwrap();
        for (&z, &wz) in self.node[2].iter().zip(self.weight[2]) {
            for (&y, &wy) in self.node[1].iter().zip(self.weight[1]) {
                let row = (z as usize * dims[1] + y as usize) * dims[0] + x0;
                let cells: &mut [[f64; 3]; N] = (&mut field[row..row + N]).try_into().unwrap();
                for k in 0..N {
                    let w = wx[k] * wy * wz;
                    for c in 0..3 {
                        cells[k][c] += w * f[c];
                    }
                }
            }
        }
    }
}

/// `x.floor()`, exactly, without a library call where the target has no rounding
/// instruction: truncation through an integer, one down for a negative non-integer.
#[inline]
fn floor(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        // |x| < 2^52: the integer part is exact in both types; floor keeps the sign
        // of x, -0.0 included
        let t = x as i64 as f64;
        let down = if t > x { t - 1.0 } else { t };
        down.copysign(x)
    } else {
        x.floor()
    }
}

/// Add the point forces `forces[k]` at the points of `stencils` to the force density
/// `field` (Eq. 22), point by point in order (deterministic), each point's sites in the
/// transfers' order.
///
/// In parallel over slabs of z planes, one a thread across the planes the points
/// reach: each slab takes every point's sites in it, the points in order, so every cell
/// gets its additions in point order whatever the slabs (the serial pass's bits for any
/// thread count).
pub fn spread(stencils: &Stencils, forces: &[DVec3], field: &mut [[f64; 3]]) {
    spread_with(stencils, forces, field, Vector::detected());
}

/// [`spread`] on the paths `vector` picks.
fn spread_with(stencils: &Stencils, forces: &[DVec3], field: &mut [[f64; 3]], vector: Vector) {
    let dims = stencils.dims;
    let plane = dims[0] * dims[1];
    let points = forces.len().min(stencils.len());
    // the planes the points reach
    let (mut lo, mut hi) = (u32::MAX, 0);
    for k in 0..points {
        for &z in stencils.axis(k, 2).0 {
            (lo, hi) = (lo.min(z), hi.max(z + 1));
        }
    }
    if plane == 0 || lo >= hi {
        return;
    }
    let span = (hi - lo) as usize;
    let per = span.div_ceil(rayon::current_num_threads().clamp(1, span));
    field[lo as usize * plane..hi as usize * plane]
        .par_chunks_mut(per * plane)
        .enumerate()
        .for_each(|(slab, cells)| {
            let z0 = lo + (slab * per) as u32;
            let z1 = z0 + (cells.len() / plane) as u32;
            let mut slab_dims = dims;
            slab_dims[2] = (z1 - z0) as usize;
            let (mut node, mut weight) = ([0; 2 * MAX_HALF_WIDTH], [0.0; 2 * MAX_HALF_WIDTH]);
            for (k, f) in forces[..points].iter().enumerate() {
                let v = stencils.view(k);
                // the point's z nodes in this slab, in order, as planes of the slab
                let mut m = 0;
                for (&z, &w) in v.node[2].iter().zip(v.weight[2]) {
                    if (z0..z1).contains(&z) {
                        (node[m], weight[m]) = (z - z0, w);
                        m += 1;
                    }
                }
                if m > 0 {
                    let v = View {
                        node: [v.node[0], v.node[1], &node[..m]],
                        weight: [v.weight[0], v.weight[1], &weight[..m]],
                    };
                    v.add(slab_dims, f.to_array(), cells, vector);
                }
            }
        });
}

/// The velocity `field` interpolated at the points of `stencils` (Eq. 25), written to
/// `out`: points in parallel, each one's sum in the transfers' order.
pub fn interpolate(stencils: &Stencils, field: &[[f64; 3]], out: &mut [DVec3]) {
    interpolate_with(stencils, field, out, Vector::detected());
}

/// [`interpolate`] on the paths `vector` picks.
fn interpolate_with(stencils: &Stencils, field: &[[f64; 3]], out: &mut [DVec3], vector: Vector) {
    out[..stencils.len()]
        .par_chunks_mut(4)
        .enumerate()
        .with_min_len(64)
        .for_each(|(g, o)| {
            let k = 4 * g;
            if o.len() == 4 {
                let views = std::array::from_fn(|j| stencils.view(k + j));
                let u = sum4(&views, stencils.dims, field, vector);
                for (o, u) in o.iter_mut().zip(u) {
                    *o = DVec3::from_array(u);
                }
            } else {
                for (j, o) in o.iter_mut().enumerate() {
                    *o = DVec3::from_array(stencils.view(k + j).sum(stencils.dims, field, vector));
                }
            }
        });
}

/// The sums of four points' stencils at once ([`View::sum`] each, the same bits): with
/// `vector`, four stencils whose rows are runs of four sites, with as many y and z
/// nodes, go through [`avx2::gather4`] (four independent chains of additions).
#[inline]
fn sum4(views: &[View; 4], dims: [usize; 3], field: &[[f64; 3]], vector: Vector) -> [[f64; 3]; 4] {
    #[cfg(target_arch = "x86_64")]
    if vector.0 {
        let runs = views.map(|v| v.x_run());
        let same = |v: &View, r: Option<(usize, usize)>| {
            r.is_some_and(|(_, m)| m == 4)
                && v.node[1].len() == views[0].node[1].len()
                && v.node[2].len() == views[0].node[2].len()
        };
        if views.iter().zip(runs).all(|(v, r)| same(v, r)) {
            let x0 = runs.map(|r| r.map_or(0, |r| r.0));
            return avx2::sum4(vector, views, x0, dims, field);
        }
    }
    views.map(|v| v.sum(dims, field, vector))
}

/// Whether the transfers take their AVX2 paths (detected at run time; the portable
/// paths give the same bits).
#[derive(Clone, Copy, Debug)]
struct Vector(bool);

impl Vector {
    /// AVX2 where this CPU has it.
    fn detected() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            Vector(std::is_x86_feature_detected!("avx2"))
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Vector(false)
        }
    }
}

/// The rows of consecutive sites with AVX2: a cell's three components in one register,
/// each lane the portable code's products and sums in its order (IEEE arithmetic is
/// lane by lane the same; no fused multiply-add), so the same bits.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2 {
    use super::{Vector, View};
    use std::arch::x86_64::*;

    /// [`gather`], for a caller that found `vector` to say AVX2 was detected.
    #[inline]
    pub(super) fn sum<const N: usize>(
        vector: Vector,
        v: &View,
        x0: usize,
        dims: [usize; 3],
        field: &[[f64; 3]],
    ) -> [f64; 3] {
        assert!(vector.0, "the AVX2 path without AVX2 detected");
        // SAFETY: `Vector(true)` comes from `Vector::detected` on an AVX2 CPU
        unsafe { gather::<N>(v, x0, dims, field) }
    }

    /// [`gather4`], for a caller that found `vector` to say AVX2 was detected.
    #[inline]
    pub(super) fn sum4(
        vector: Vector,
        v: &[View; 4],
        x0: [usize; 4],
        dims: [usize; 3],
        field: &[[f64; 3]],
    ) -> [[f64; 3]; 4] {
        assert!(vector.0, "the AVX2 path without AVX2 detected");
        // SAFETY: `Vector(true)` comes from `Vector::detected` on an AVX2 CPU
        unsafe { gather4(v, x0, dims, field) }
    }

    /// [`add_rows4`], for a caller that found `vector` to say AVX2 was detected.
    #[inline]
    pub(super) fn add(
        vector: Vector,
        v: &View,
        x0: usize,
        dims: [usize; 3],
        f: [f64; 3],
        field: &mut [[f64; 3]],
    ) {
        assert!(vector.0, "the AVX2 path without AVX2 detected");
        // SAFETY: `Vector(true)` comes from `Vector::detected` on an AVX2 CPU
        unsafe { add_rows4(v, x0, dims, f, field) }
    }

    /// [`View::gather`]: the x, y, z sums as the lanes 0 to 2 of one accumulator, each
    /// cell read with lane 3 masked off (never past the field).
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn gather<const N: usize>(
        v: &View,
        x0: usize,
        dims: [usize; 3],
        field: &[[f64; 3]],
    ) -> [f64; 3] {
        let wx: &[f64; N] = v.weight[0].try_into().unwrap();
        let mask = _mm256_set_epi64x(0, -1, -1, -1);
        let mut acc = _mm256_setzero_pd();
        for (&z, &wz) in v.node[2].iter().zip(v.weight[2]) {
            for (&y, &wy) in v.node[1].iter().zip(v.weight[1]) {
                let row = (z as usize * dims[1] + y as usize) * dims[0] + x0;
                let cells: &[[f64; 3]; N] = (&field[row..row + N]).try_into().unwrap();
                for (k, cell) in cells.iter().enumerate() {
                    let w = _mm256_set1_pd(wx[k] * wy * wz);
                    // SAFETY: lanes 0 to 2 are the cell's; lane 3 is masked (not read)
                    let c = unsafe { _mm256_maskload_pd(cell.as_ptr(), mask) };
                    acc = _mm256_add_pd(acc, _mm256_mul_pd(w, c));
                }
            }
        }
        let mut out = [0.0; 4];
        // SAFETY: four f64 written to an array of four
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), acc) };
        [out[0], out[1], out[2]]
    }

    /// [`gather`] for four stencils in step whose rows are four sites (`x0[j]`
    /// onwards) with the same numbers of y and z nodes: four accumulators, so four
    /// chains of additions in flight, and each row's weights `(wx * wy) * wz` formed
    /// four at a time; each stencil's own sums in its order.
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn gather4(
        v: &[View; 4],
        x0: [usize; 4],
        dims: [usize; 3],
        field: &[[f64; 3]],
    ) -> [[f64; 3]; 4] {
        let mask = _mm256_set_epi64x(0, -1, -1, -1);
        let mut acc = [_mm256_setzero_pd(); 4];
        let mut wx = [_mm256_setzero_pd(); 4];
        for j in 0..4 {
            let w: &[f64; 4] = v[j].weight[0].try_into().unwrap();
            // SAFETY: four f64 read from an array of four
            wx[j] = unsafe { _mm256_loadu_pd(w.as_ptr()) };
        }
        let (ly, lz) = (v[0].node[1].len(), v[0].node[2].len());
        for iz in 0..lz {
            for iy in 0..ly {
                for j in 0..4 {
                    let (z, y) = (v[j].node[2][iz] as usize, v[j].node[1][iy] as usize);
                    let row = (z * dims[1] + y) * dims[0] + x0[j];
                    let p = field[row..row + 4].as_ptr() as *const f64;
                    let (wy, wz) = (v[j].weight[1][iy], v[j].weight[2][iz]);
                    let w =
                        _mm256_mul_pd(_mm256_mul_pd(wx[j], _mm256_set1_pd(wy)), _mm256_set1_pd(wz));
                    // SAFETY: the row holds four cells (checked above); lanes 0 to 2 are
                    // a cell's, lane 3 is masked (not read)
                    let c = unsafe {
                        [
                            _mm256_maskload_pd(p, mask),
                            _mm256_maskload_pd(p.add(3), mask),
                            _mm256_maskload_pd(p.add(6), mask),
                            _mm256_maskload_pd(p.add(9), mask),
                        ]
                    };
                    let mut a = acc[j];
                    a = _mm256_add_pd(a, _mm256_mul_pd(_mm256_permute4x64_pd::<0x00>(w), c[0]));
                    a = _mm256_add_pd(a, _mm256_mul_pd(_mm256_permute4x64_pd::<0x55>(w), c[1]));
                    a = _mm256_add_pd(a, _mm256_mul_pd(_mm256_permute4x64_pd::<0xaa>(w), c[2]));
                    a = _mm256_add_pd(a, _mm256_mul_pd(_mm256_permute4x64_pd::<0xff>(w), c[3]));
                    acc[j] = a;
                }
            }
        }
        let mut out = [[0.0; 4]; 4];
        for j in 0..4 {
            // SAFETY: four f64 written to an array of four
            unsafe { _mm256_storeu_pd(out[j].as_mut_ptr(), acc[j]) };
        }
        [
            [out[0][0], out[0][1], out[0][2]],
            [out[1][0], out[1][1], out[1][2]],
            [out[2][0], out[2][1], out[2][2]],
            [out[3][0], out[3][1], out[3][2]],
        ]
    }

    /// [`View::add_rows`] for rows of four sites: a row's twelve values as three
    /// registers, the weights `(wx * wy) * wz` formed four at a time and spread over
    /// the lanes as the components are (w0 w0 w0 w1 | w1 w1 w2 w2 | w2 w3 w3 w3).
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn add_rows4(
        v: &View,
        x0: usize,
        dims: [usize; 3],
        f: [f64; 3],
        field: &mut [[f64; 3]],
    ) {
        let wx: &[f64; 4] = v.weight[0].try_into().unwrap();
        // SAFETY: four f64 read from an array of four
        let wx = unsafe { _mm256_loadu_pd(wx.as_ptr()) };
        let [fx, fy, fz] = f;
        let f0 = _mm256_setr_pd(fx, fy, fz, fx);
        let f1 = _mm256_setr_pd(fy, fz, fx, fy);
        let f2 = _mm256_setr_pd(fz, fx, fy, fz);
        for (&z, &wz) in v.node[2].iter().zip(v.weight[2]) {
            for (&y, &wy) in v.node[1].iter().zip(v.weight[1]) {
                let row = (z as usize * dims[1] + y as usize) * dims[0] + x0;
                let cells: &mut [[f64; 3]; 4] = (&mut field[row..row + 4]).try_into().unwrap();
                let p = cells.as_mut_ptr() as *mut f64;
                let w = _mm256_mul_pd(_mm256_mul_pd(wx, _mm256_set1_pd(wy)), _mm256_set1_pd(wz));
                let w0 = _mm256_permute4x64_pd::<0b01_00_00_00>(w);
                let w1 = _mm256_permute4x64_pd::<0b10_10_01_01>(w);
                let w2 = _mm256_permute4x64_pd::<0b11_11_11_10>(w);
                // SAFETY: the row's twelve f64 are three registers' worth
                unsafe {
                    let a = _mm256_add_pd(_mm256_loadu_pd(p), _mm256_mul_pd(w0, f0));
                    let b = _mm256_add_pd(_mm256_loadu_pd(p.add(4)), _mm256_mul_pd(w1, f1));
                    let c = _mm256_add_pd(_mm256_loadu_pd(p.add(8)), _mm256_mul_pd(w2, f2));
                    _mm256_storeu_pd(p, a);
                    _mm256_storeu_pd(p.add(4), b);
                    _mm256_storeu_pd(p.add(8), c);
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::KernelProperties;

    /// Point `k`'s sites and weights in the transfers' order.
    fn entries(st: &Stencils, k: usize) -> (Vec<u32>, Vec<f64>) {
        let (mut sites, mut weights) = (vec![], vec![]);
        st.for_each_entry(k, |s, w| {
            sites.push(s as u32);
            weights.push(w);
        });
        assert_eq!(sites.len(), st.entries(k));
        (sites, weights)
    }

    /// The 2-point hat phi(r) = 1 - |r|: partition of unity, exact first moment.
    #[derive(Debug)]
    pub(crate) struct Hat;
    impl DeltaKernel for Hat {
        fn half_width(&self) -> usize {
            1
        }
        fn weight(&self, r: f64) -> f64 {
            (1.0 - r.abs()).max(0.0)
        }
        fn properties(&self) -> KernelProperties {
            KernelProperties {
                even_odd: false,
                first_moment: true,
                sum_of_squares: None,
                membrane_number_limit: 1.0,
            }
        }
    }

    /// A point by a corner of a periodic grid: its stencil wraps, the weights sum to 1,
    /// spreading a force conserves it, and interpolating the linear field x recovers
    /// the point's wrapped x exactly (the hat's first moment is exact). On a grid that
    /// does not wrap the nodes outside are dropped and the weights sum to less.
    #[test]
    fn stencils_wrap_conserve_and_interpolate() {
        let mut grid = UniformGrid {
            origin: DVec3::ZERO,
            spacing: 1.0,
            dims: [5, 4, 3],
            periodic: [true; 3],
        };
        let points = [DVec3::new(4.25, 0.5, 2.75), DVec3::new(1.5, 2.0, 1.0)];
        let mut st = Stencils::default();
        grid.stencils(&Hat, &points, &mut st);
        assert_eq!(st.len(), 2);
        let (sites, weights) = entries(&st, 0);
        assert_eq!(sites.len(), 8);
        assert!((weights.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        // x nodes 4 and 0 (wrapped), y 0 and 1, z 2 and 0 (wrapped)
        assert!(sites.contains(&((2 * 4) * 5 + 4)) && sites.contains(&0));
        let mut field = vec![[0.0; 3]; 60];
        let f = DVec3::new(1.0, -2.0, 0.5);
        spread(&st, &[f, f], &mut field);
        let total = field
            .iter()
            .fold([0.0; 3], |t, c| [t[0] + c[0], t[1] + c[1], t[2] + c[2]]);
        assert!((DVec3::from_array(total) - 2.0 * f).length() < 1e-14);
        // the field u_x = x on the second point's (unwrapped) stencil
        let xs: Vec<[f64; 3]> = (0..60).map(|s| [(s % 5) as f64, 0.0, 0.0]).collect();
        let mut out = [DVec3::ZERO; 2];
        interpolate(&st, &xs, &mut out);
        assert!((out[1].x - 1.5).abs() < 1e-15, "{}", out[1].x);
        grid.periodic = [false; 3];
        grid.stencils(&Hat, &points, &mut st);
        let (_, weights) = entries(&st, 0);
        let sum: f64 = weights.iter().sum();
        assert!((sum - 0.75 * 0.25).abs() < 1e-15, "{sum}");
        assert_eq!(entries(&st, 1).0.len(), 2, "zero weights left out");
    }

    /// A smooth kernel of any half-width h: phi(r) = (1 + cos(pi r / h)) / (2 h).
    #[derive(Debug)]
    struct Wide(usize);
    impl DeltaKernel for Wide {
        fn half_width(&self) -> usize {
            self.0
        }
        fn weight(&self, r: f64) -> f64 {
            let h = self.0 as f64;
            if r.abs() < h {
                (1.0 + (std::f64::consts::PI * r / h).cos()) / (2.0 * h)
            } else {
                0.0
            }
        }
        fn properties(&self) -> KernelProperties {
            KernelProperties {
                even_odd: false,
                first_moment: false,
                sum_of_squares: None,
                membrane_number_limit: 1.0,
            }
        }
    }

    /// The row paths of `stencils` and `interpolate_at` (consecutive x nodes, products
    /// a row at a time) give the bits of the site-by-site visit of `for_stencil`, and
    /// `spread`'s runs of sites those of adding entry by entry, for
    /// every half-width, on periodic and bounded grids: points inside (whole stencils),
    /// by the faces (clipped: rows; x wrapped: the visit), on a node (a zero weight).
    #[test]
    fn whole_stencils_give_the_visits_bits() {
        let field: Vec<[f64; 3]> = (0..17 * 15 * 16)
            .map(|s| {
                let v = s as f64;
                [(0.37 * v).sin(), (0.11 * v).cos(), 1e-3 * v]
            })
            .collect();
        let mut points: Vec<DVec3> = (0..200)
            .map(|k| {
                let t = k as f64;
                DVec3::new(
                    8.5 + 8.3 * (0.71 * t).sin(),
                    7.0 + 7.3 * (1.37 * t).cos(),
                    7.5 + 7.9 * (0.23 * t + 1.0).sin(),
                )
            })
            .collect();
        points.extend([DVec3::new(6.0, 5.0, 4.0), DVec3::new(-0.25, 5.5, 15.75)]);
        for periodic in [[true; 3], [false; 3], [false, true, true]] {
            let grid = UniformGrid {
                origin: DVec3::new(0.125, -0.5, 0.25),
                spacing: 1.0,
                dims: [17, 15, 16],
                periodic,
            };
            for h in 1..=MAX_HALF_WIDTH {
                let k = Wide(h);
                let mut st = Stencils::default();
                grid.stencils(&k, &points, &mut st);
                let mut out = vec![DVec3::ZERO; points.len()];
                grid.interpolate_at(&k, &points, &field, &mut out);
                // over the kept stencils: the same sums
                let mut kept = vec![DVec3::ZERO; points.len()];
                interpolate(&st, &field, &mut kept);
                let as_bits = |v: &[DVec3]| -> Vec<[u64; 3]> {
                    v.iter().map(|u| u.to_array().map(f64::to_bits)).collect()
                };
                assert_eq!(as_bits(&kept), as_bits(&out), "h {h} {periodic:?}");
                // spreading (runs of sites at once) against entry by entry
                let forces: Vec<DVec3> = (0..points.len())
                    .map(|j| DVec3::new(1.0 + 0.1 * j as f64, -0.3, (0.7 * j as f64).sin()))
                    .collect();
                let mut density = vec![[0.0; 3]; field.len()];
                spread(&st, &forces, &mut density);
                let mut want = vec![[0.0; 3]; field.len()];
                for (j, f) in forces.iter().enumerate() {
                    let (sites, weights) = entries(&st, j);
                    for (&s, &w) in sites.iter().zip(&weights) {
                        for c in 0..3 {
                            want[s as usize][c] += w * f[c];
                        }
                    }
                }
                let bits = |v: &[[f64; 3]]| -> Vec<u64> {
                    v.iter().flatten().map(|x| x.to_bits()).collect()
                };
                assert_eq!(bits(&density), bits(&want), "h {h} {periodic:?}");
                let (mut whole, mut rows) = (0, 0);
                for (j, p) in points.iter().enumerate() {
                    let (mut sites, mut weights, mut u) = (vec![], vec![], [0.0; 3]);
                    grid.for_stencil(&k, *p, |s, w| {
                        sites.push(s as u32);
                        weights.push(w.to_bits());
                        for c in 0..3 {
                            u[c] += w * field[s][c];
                        }
                    });
                    whole += usize::from(sites.len() == (2 * h).pow(3));
                    let mut xs: Vec<u32> = sites.iter().map(|s| s % 17).collect();
                    xs.sort_unstable();
                    xs.dedup();
                    rows += usize::from(xs.windows(2).all(|p| p[1] == p[0] + 1));
                    let (s, w) = entries(&st, j);
                    assert_eq!(s, sites, "h {h} point {j} {periodic:?}");
                    let w: Vec<u64> = w.iter().map(|w| w.to_bits()).collect();
                    assert_eq!(w, weights, "h {h} point {j} {periodic:?}");
                    let o = out[j].to_array().map(f64::to_bits);
                    assert_eq!(o, u.map(f64::to_bits), "h {h} point {j} {periodic:?}");
                }
                // whole stencils; x wrapped (the visit) or stencils cut by a face (rows)
                assert!(whole > 5, "h {h}: {whole} whole");
                if periodic[0] {
                    assert!(rows < points.len(), "h {h}: {rows} of {}", points.len());
                } else {
                    assert!(rows > whole, "h {h}: {rows} by rows, {whole} whole");
                }
            }
        }
    }

    /// A velocity field on `dims` that varies from site to site in every component.
    fn wavy_field(dims: [usize; 3]) -> Vec<[f64; 3]> {
        (0..dims.iter().product::<usize>())
            .map(|s| {
                let v = s as f64;
                [(0.37 * v).sin(), (0.11 * v).cos(), 1e-3 * v - 0.5]
            })
            .collect()
    }

    /// 203 points (50 groups of four and three) about (8.5, 7, 7.5), point k at a
    /// distance of about `radius(k)` along a pseudo-random direction.
    fn blob(radius: impl Fn(usize) -> f64) -> Vec<DVec3> {
        (0..203)
            .map(|k| {
                let (t, r) = (k as f64, radius(k));
                DVec3::new(
                    8.5 + r * (0.71 * t).sin(),
                    7.0 + r * (1.37 * t).cos(),
                    7.5 + r * (0.23 * t + 1.0).sin(),
                )
            })
            .collect()
    }

    /// `check` for a grid of `dims` (bounded, then periodic), a `Wide` kernel of every
    /// half-width and the stencils of `points` on them.
    fn each_grid_and_width(
        dims: [usize; 3],
        points: &[DVec3],
        mut check: impl FnMut(UniformGrid, Wide, Stencils),
    ) {
        for periodic in [[false; 3], [true; 3]] {
            let grid = UniformGrid {
                origin: DVec3::new(0.125, -0.5, 0.25),
                spacing: 1.0,
                dims,
                periodic,
            };
            for h in 1..=MAX_HALF_WIDTH {
                let mut st = Stencils::default();
                grid.stencils(&Wide(h), points, &mut st);
                check(grid, Wide(h), st);
            }
        }
    }

    /// The AVX2 paths (a cell's components in one register, four stencils in step,
    /// rows of four spread as three registers) give the portable paths' bits, and
    /// spreading by slabs of planes gives the same bits on 1, 2 and 3 threads: the
    /// points of `whole_stencils_give_the_visits_bits`'s kind, the seed's four-point
    /// width among others, on bounded and periodic grids. Skipped, with a notice, on
    /// a CPU without AVX2.
    #[test]
    fn vector_paths_and_slabs_give_the_portable_bits() {
        let dims = [17, 15, 16];
        let field = wavy_field(dims);
        // a blob of points (whole stencils, in groups of four) and some by the faces
        let points = blob(|k| if k % 9 == 0 { 8.2 } else { 4.0 });
        let forces: Vec<DVec3> = (0..points.len())
            .map(|j| DVec3::new(1.0 + 0.1 * j as f64, -0.3, (0.7 * j as f64).sin()))
            .collect();
        let vector = Vector::detected();
        if !vector.0 {
            eprintln!("notice: no AVX2 on this CPU; its transfer paths not tested here");
        }
        let bits =
            |v: &[[f64; 3]]| -> Vec<u64> { v.iter().flatten().map(|x| x.to_bits()).collect() };
        let vbits = |v: &[DVec3]| -> Vec<[u64; 3]> {
            v.iter().map(|u| u.to_array().map(f64::to_bits)).collect()
        };
        let pool = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        };
        each_grid_and_width(dims, &points, |grid, k, st| {
            let (h, periodic) = (k.0, grid.periodic);
            let n = points.len();
            let (mut a, mut b) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
            interpolate_with(&st, &field, &mut a, Vector(false));
            interpolate_with(&st, &field, &mut b, vector);
            assert_eq!(vbits(&a), vbits(&b), "kept, h {h} {periodic:?}");
            grid.interpolate_at_with(&k, &points, &field, &mut b, vector);
            assert_eq!(vbits(&a), vbits(&b), "on the fly, h {h} {periodic:?}");
            grid.interpolate_at_with(&k, &points, &field, &mut b, Vector(false));
            assert_eq!(
                vbits(&a),
                vbits(&b),
                "portable on the fly, h {h} {periodic:?}"
            );
            let mut want = vec![[0.0; 3]; field.len()];
            pool(1).install(|| spread_with(&st, &forces, &mut want, Vector(false)));
            for threads in 1..=3 {
                let mut got = vec![[0.0; 3]; field.len()];
                pool(threads).install(|| spread_with(&st, &forces, &mut got, vector));
                assert_eq!(
                    bits(&got),
                    bits(&want),
                    "spread, h {h} {threads} threads {periodic:?}"
                );
            }
        });
    }

    /// Heun's reads in one pass give the three steps' bits (the kept stencils' sums,
    /// the predicted points, the sums over their stencils on the fly) on the portable
    /// and the AVX2 paths, for any thread count, in groups of four and in the tail
    /// group (203 points), with a step long enough to move the predicted stencils.
    #[test]
    fn heun_in_one_pass_gives_the_three_steps_bits() {
        let dims = [17, 15, 16];
        let field = wavy_field(dims);
        let points = blob(|_| 4.0);
        let vector = Vector::detected();
        if !vector.0 {
            eprintln!("notice: no AVX2 on this CPU; its transfer paths not tested here");
        }
        let vbits = |v: &[DVec3]| -> Vec<[u64; 3]> {
            v.iter().map(|u| u.to_array().map(f64::to_bits)).collect()
        };
        let (dt, n) = (0.7, points.len());
        each_grid_and_width(dims, &points, |grid, k, st| {
            let (h, periodic) = (k.0, grid.periodic);
            let mut u = vec![DVec3::ZERO; n];
            interpolate_with(&st, &field, &mut u, Vector(false));
            let p: Vec<DVec3> = points.iter().zip(&u).map(|(x, u)| *x + dt * *u).collect();
            let mut v = vec![DVec3::ZERO; n];
            grid.interpolate_at_with(&k, &p, &field, &mut v, Vector(false));
            for (threads, vector) in [(1, Vector(false)), (1, vector), (3, vector)] {
                let mut got = [
                    vec![DVec3::ZERO; n],
                    vec![DVec3::ZERO; n],
                    vec![DVec3::ZERO; n],
                ];
                let [gu, gp, gv] = &mut got;
                let out = HeunReads {
                    velocities: gu,
                    predicted: gp,
                    predicted_velocities: gv,
                };
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| {
                        grid.interpolate_heun_with(&k, &st, &points, dt, &field, out, vector)
                    });
                let what = format!("h {h} {periodic:?} {threads} threads {vector:?}");
                assert_eq!(vbits(&got[0]), vbits(&u), "U(X), {what}");
                assert_eq!(vbits(&got[1]), vbits(&p), "X*, {what}");
                assert_eq!(vbits(&got[2]), vbits(&v), "U(X*), {what}");
            }
        });
    }

    /// Points far outside the grid, or not finite, do not overflow the node
    /// arithmetic: on a bounded grid their stencils are empty, on a periodic one they
    /// wrap; spreading and interpolating them panics on neither.
    #[test]
    fn far_and_non_finite_points_neither_overflow_nor_panic() {
        let far = [
            DVec3::splat(1e30),
            DVec3::splat(-1e30),
            DVec3::new(f64::INFINITY, 2.0, 2.0),
            DVec3::new(2.0, f64::NEG_INFINITY, 2.0),
            DVec3::new(2.0, 2.0, f64::NAN),
        ];
        // no zero weight at a node, so a far point (no fraction left) would take the
        // whole-row path
        #[derive(Debug)]
        struct Flat;
        impl DeltaKernel for Flat {
            fn half_width(&self) -> usize {
                2
            }
            fn weight(&self, r: f64) -> f64 {
                if r.abs() < 2.0 {
                    0.25
                } else {
                    0.0
                }
            }
            fn properties(&self) -> KernelProperties {
                Wide(2).properties()
            }
            fn weights(&self, _: f64, out: &mut [f64]) {
                out.fill(0.25);
            }
        }
        let kernels: [&dyn DeltaKernel; 2] = [&Wide(2), &Flat];
        for (periodic, kernel) in [[false; 3], [true; 3]]
            .into_iter()
            .flat_map(|p| kernels.map(|k| (p, k)))
        {
            let grid = UniformGrid {
                origin: DVec3::ZERO,
                spacing: 1.0,
                dims: [6, 5, 4],
                periodic,
            };
            let mut st = Stencils::default();
            grid.stencils(kernel, &far, &mut st);
            if !periodic[0] {
                // the infinite and far ones (a NaN offset has no weight in `Wide`)
                for k in 0..4 {
                    assert_eq!(st.entries(k), 0, "point {k} {kernel:?}");
                }
            }
            let mut field = vec![[0.0; 3]; 120];
            spread(&st, &[DVec3::ONE; 5], &mut field);
            let mut out = [DVec3::ZERO; 5];
            interpolate(&st, &field, &mut out);
            grid.interpolate_at(kernel, &far, &field, &mut out);
        }
    }

    /// Eight nodes a side with zero weights inside the support: on a periodic axis of
    /// four nodes its x nodes 0, 3, 2 begin and end like a run of three; the stencil
    /// still takes the visit's sites and weights.
    #[test]
    fn a_wrapped_gappy_row_is_not_a_run() {
        #[derive(Debug)]
        struct Gappy;
        impl DeltaKernel for Gappy {
            fn half_width(&self) -> usize {
                4
            }
            fn weight(&self, _: f64) -> f64 {
                unreachable!("weights are given whole")
            }
            fn properties(&self) -> KernelProperties {
                Wide(4).properties()
            }
            fn weights(&self, _: f64, out: &mut [f64]) {
                out.copy_from_slice(&[0.5, 0.0, 0.0, 0.3, 0.0, 0.0, 0.2, 0.0]);
            }
        }
        let grid = UniformGrid {
            origin: DVec3::ZERO,
            spacing: 1.0,
            dims: [4, 9, 9],
            periodic: [true, false, false],
        };
        // x = 3.5: lowest node 0, so the x nodes are 0, 3 and 6 mod 4 = 2
        let p = [DVec3::new(3.5, 4.5, 4.5)];
        let mut st = Stencils::default();
        grid.stencils(&Gappy, &p, &mut st);
        let mut want = vec![];
        grid.for_stencil(&Gappy, p[0], |s, _| want.push(s as u32 % 4));
        assert_eq!(&want[..3], &[0, 3, 2]);
        let got: Vec<u32> = entries(&st, 0).0.iter().map(|s| s % 4).collect();
        assert_eq!(got, want);
    }

    /// The rounding-free floor is `f64::floor`, sign of zero included.
    #[test]
    fn floor_is_the_library_floor() {
        let xs = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999_999,
            -2.000_001,
            1e15 + 0.5,
            -1e15 - 0.5,
            4.6e15,
            -4.6e15,
            1e300,
            -1e300,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ];
        for x in xs {
            assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "{x}");
        }
        assert!(floor(f64::NAN).is_nan());
    }
}
