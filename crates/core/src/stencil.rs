//! The immersed-boundary transfers on any uniform grid: the delta-kernel stencils of a
//! set of points (seed Eq. 23), spreading of point forces onto a force density (Eq. 22)
//! and interpolation of a velocity field at the points (Eq. 25).
//!
//! A fluid solver whose coupling grid is one uniform block (the lattice Boltzmann
//! plugins, or any other solver on a Cartesian grid) calls these with its grid and its
//! fields; nothing here knows the solver. Every result has a fixed summation order, so
//! it does not depend on the thread count.

use crate::{DeltaKernel, Stencils, MAX_HALF_WIDTH};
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
        self.axes(kernel, p).visit(self.dims, &mut visit);
    }

    /// The stencil of `p` axis by axis: each axis's nodes inside the grid (wrapped on a
    /// periodic axis) with a nonzero weight, ascending offsets (a product of nonzero
    /// weights of this size is nonzero).
    ///
    /// # Panics
    /// If the kernel's half-width is outside the contract's 1..=[`MAX_HALF_WIDTH`].
    fn axes(&self, kernel: &dyn DeltaKernel, p: DVec3) -> Axes {
        let h = kernel.half_width();
        assert!(
            (1..=MAX_HALF_WIDTH).contains(&h),
            "kernel half-width {h} outside the contract's 1..={MAX_HALF_WIDTH}"
        );
        let mut w = [0.0; 2 * MAX_HALF_WIDTH];
        let rel = (p - self.origin) / self.spacing;
        let mut a = Axes {
            node: [[0; 2 * MAX_HALF_WIDTH]; 3],
            weight: [[0.0; 2 * MAX_HALF_WIDTH]; 3],
            len: [0; 3],
        };
        for ax in 0..3 {
            let base = floor(rel[ax]);
            kernel.weights(rel[ax] - base, &mut w[..2 * h]);
            let lo = base as i64 - (h as i64 - 1);
            let m = self.dims[ax] as i64;
            for (k, &wk) in w[..2 * h].iter().enumerate() {
                let c = lo + k as i64;
                let at = if self.periodic[ax] {
                    Some(c.rem_euclid(m) as usize)
                } else {
                    (0..m).contains(&c).then_some(c as usize)
                };
                if let (Some(c), true) = (at, wk != 0.0) {
                    a.node[ax][a.len[ax]] = c;
                    a.weight[ax][a.len[ax]] = wk;
                    a.len[ax] += 1;
                }
            }
        }
        a
    }

    /// The stencils of `points`, written to `out` (its allocations reused). Each point
    /// fills a slot of the full tensor product, in parallel chunks; the slots are then
    /// closed up in point order (zero weights and nodes outside leave gaps): the same
    /// stencils as a serial pass, for any thread count.
    pub fn stencils(&self, kernel: &dyn DeltaKernel, points: &[DVec3], out: &mut Stencils) {
        const CHUNK: usize = 256;
        let per = (2 * kernel.half_width()).pow(3);
        let n = points.len();
        out.site.resize(n * per, 0);
        out.weight.resize(n * per, 0.0);
        out.start.resize(n + 1, 0);
        out.start[0] = 0;
        out.site
            .par_chunks_mut(CHUNK * per)
            .zip(out.weight.par_chunks_mut(CHUNK * per))
            .zip(out.start[1..].par_chunks_mut(CHUNK))
            .zip(points.par_chunks(CHUNK))
            .for_each(|(((site, weight), count), chunk)| {
                for (j, p) in chunk.iter().enumerate() {
                    let base = j * per;
                    let a = self.axes(kernel, *p);
                    let (site, weight) =
                        (&mut site[base..base + per], &mut weight[base..base + per]);
                    let d = self.dims;
                    count[j] = match a.x_run() {
                        Some((x0, n)) => with_run_len!(n, a.fill::<N>(x0, d, site, weight)),
                        None => {
                            let mut m = 0;
                            a.visit(self.dims, |s, w| {
                                site[m] = s as u32;
                                weight[m] = w;
                                m += 1;
                            });
                            m
                        }
                    } as u32;
                }
            });
        let mut end = 0;
        for k in 0..n {
            let (from, len) = (k * per, out.start[k + 1] as usize);
            if from != end {
                out.site.copy_within(from..from + len, end);
                out.weight.copy_within(from..from + len, end);
            }
            end += len;
            out.start[k + 1] = end as u32;
        }
        out.site.truncate(end);
        out.weight.truncate(end);
    }
}

impl UniformGrid {
    /// The velocity `field` interpolated at `points` (Eq. 25) with the stencils of
    /// [`UniformGrid::stencils`] computed on the fly and not kept: the same sums in the
    /// same order as [`interpolate`] over stored stencils, bit for bit, without writing
    /// the stencils out. Points in parallel.
    pub fn interpolate_at(
        &self,
        kernel: &dyn DeltaKernel,
        points: &[DVec3],
        field: &[[f64; 3]],
        out: &mut [DVec3],
    ) {
        out[..points.len()]
            .par_iter_mut()
            .zip(points)
            .with_min_len(256)
            .for_each(|(o, p)| {
                let a = self.axes(kernel, *p);
                let d = self.dims;
                let u = match a.x_run() {
                    Some((x0, n)) => with_run_len!(n, a.gather::<N>(x0, d, field)),
                    None => {
                        let mut u = [0.0; 3];
                        a.visit(self.dims, |s, w| {
                            let v = field[s];
                            u[0] += w * v[0];
                            u[1] += w * v[1];
                            u[2] += w * v[2];
                        });
                        u
                    }
                };
                *o = DVec3::from_array(u);
            });
    }
}

/// One point's stencil axis by axis ([`UniformGrid::axes`]): `len[a]` nodes along axis
/// `a` with their weights.
struct Axes {
    node: [[usize; 2 * MAX_HALF_WIDTH]; 3],
    weight: [[f64; 2 * MAX_HALF_WIDTH]; 3],
    len: [usize; 3],
}

impl Axes {
    /// Visit the tensor product z-major with the weights `wx * wy * wz`: the order and
    /// the products of [`UniformGrid::for_stencil`].
    #[inline]
    fn visit(&self, dims: [usize; 3], mut visit: impl FnMut(usize, f64)) {
        let (xs, wxs) = (&self.node[0][..self.len[0]], &self.weight[0][..self.len[0]]);
        for (&z, &wz) in self.node[2][..self.len[2]]
            .iter()
            .zip(&self.weight[2][..self.len[2]])
        {
            for (&y, &wy) in self.node[1][..self.len[1]]
                .iter()
                .zip(&self.weight[1][..self.len[1]])
            {
                let row = (z * dims[1] + y) * dims[0];
                for (&x, &wx) in xs.iter().zip(wxs) {
                    visit(row + x, wx * wy * wz);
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
        let (x0, len) = (self.node[0][0], self.len[0]);
        let run = self.node[0][..len]
            .iter()
            .enumerate()
            .all(|(k, &x)| x == x0 + k);
        (len > 0 && run).then_some((x0, len))
    }

    /// [`Axes::visit`] for a stencil of `N` consecutive x nodes from `x0`, writing sites
    /// and weights in its order; returns the number written. The same products
    /// (`(wx * wy) * wz`), a row of `N` at a time.
    #[inline]
    fn fill<const N: usize>(
        &self,
        x0: usize,
        dims: [usize; 3],
        site: &mut [u32],
        weight: &mut [f64],
    ) -> usize {
        let wx: [f64; N] = std::array::from_fn(|k| self.weight[0][k]);
        let mut m = 0;
        for iz in 0..self.len[2] {
            let (z, wz) = (self.node[2][iz], self.weight[2][iz]);
            for iy in 0..self.len[1] {
                let (y, wy) = (self.node[1][iy], self.weight[1][iy]);
                let row = (z * dims[1] + y) * dims[0] + x0;
                let s: &mut [u32; N] = (&mut site[m..m + N]).try_into().unwrap();
                let w: &mut [f64; N] = (&mut weight[m..m + N]).try_into().unwrap();
                for k in 0..N {
                    s[k] = (row + k) as u32;
                    w[k] = wx[k] * wy * wz;
                }
                m += N;
            }
        }
        m
    }

    /// The sums `sum w v` of [`Axes::visit`]'s order over `field`, for a stencil of `N`
    /// consecutive x nodes from `x0`: the same products and the same additions, each
    /// row's `N` cells read as one slice.
    #[inline]
    fn gather<const N: usize>(&self, x0: usize, dims: [usize; 3], field: &[[f64; 3]]) -> [f64; 3] {
        let wx: [f64; N] = std::array::from_fn(|k| self.weight[0][k]);
        let mut u = [0.0; 3];
        for iz in 0..self.len[2] {
            let (z, wz) = (self.node[2][iz], self.weight[2][iz]);
            for iy in 0..self.len[1] {
                let (y, wy) = (self.node[1][iy], self.weight[1][iy]);
                let row = (z * dims[1] + y) * dims[0] + x0;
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
/// `field` (Eq. 22), point by point in order (deterministic). A point's entries are
/// taken in runs as long as its first run of consecutive sites (a row of its stencil),
/// each run's cells as one slice, with the same products and additions as entry by
/// entry.
pub fn spread(stencils: &Stencils, forces: &[DVec3], field: &mut [[f64; 3]]) {
    for (k, f) in forces.iter().enumerate().take(stencils.len()) {
        let (sites, weights) = stencils.point(k);
        let f = f.to_array();
        // the length of the first run (at most the widest stencil row)
        let widest = 2 * MAX_HALF_WIDTH;
        let mut first = 1;
        while first < sites.len().min(widest) && sites[first] == sites[0].wrapping_add(first as u32)
        {
            first += 1;
        }
        with_run_len!(first, spread_runs::<N>(sites, weights, f, field));
    }
}

/// One point's entries added to `field` in order, `N` at a time where they lie on `N`
/// consecutive sites, else one by one.
#[inline]
fn spread_runs<const N: usize>(
    sites: &[u32],
    weights: &[f64],
    f: [f64; 3],
    field: &mut [[f64; 3]],
) {
    let mut m = 0;
    while m < sites.len() {
        let s = sites[m] as usize;
        let run = m + N <= sites.len() && (1..N).all(|j| sites[m + j] as usize == s + j);
        if run {
            let cells: &mut [[f64; 3]; N] = (&mut field[s..s + N]).try_into().unwrap();
            let w: &[f64; N] = weights[m..m + N].try_into().unwrap();
            for j in 0..N {
                for c in 0..3 {
                    cells[j][c] += w[j] * f[c];
                }
            }
            m += N;
        } else {
            for c in 0..3 {
                field[s][c] += weights[m] * f[c];
            }
            m += 1;
        }
    }
}

/// The velocity `field` interpolated at the points of `stencils` (Eq. 25), written to
/// `out`: points in parallel, each one's sum in its stencil's order.
pub fn interpolate(stencils: &Stencils, field: &[[f64; 3]], out: &mut [DVec3]) {
    let one = |(k, o): (usize, &mut DVec3)| {
        let (sites, weights) = stencils.point(k);
        let mut u = [0.0; 3];
        for (&s, &w) in sites.iter().zip(weights) {
            let v = field[s as usize];
            u[0] += w * v[0];
            u[1] += w * v[1];
            u[2] += w * v[2];
        }
        *o = DVec3::from_array(u);
    };
    out[..stencils.len()]
        .par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(one);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KernelProperties;

    /// The 2-point hat phi(r) = 1 - |r|: partition of unity, exact first moment.
    #[derive(Debug)]
    struct Hat;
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
        let (sites, weights) = st.point(0);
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
        let (_, weights) = st.point(0);
        let sum: f64 = weights.iter().sum();
        assert!((sum - 0.75 * 0.25).abs() < 1e-15, "{sum}");
        assert_eq!(st.point(1).0.len(), 2, "zero weights left out");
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
                // spreading (runs of sites at once) against entry by entry
                let forces: Vec<DVec3> = (0..points.len())
                    .map(|j| DVec3::new(1.0 + 0.1 * j as f64, -0.3, (0.7 * j as f64).sin()))
                    .collect();
                let mut density = vec![[0.0; 3]; field.len()];
                spread(&st, &forces, &mut density);
                let mut want = vec![[0.0; 3]; field.len()];
                for (j, f) in forces.iter().enumerate() {
                    let (sites, weights) = st.point(j);
                    for (&s, &w) in sites.iter().zip(weights) {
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
                    let (s, w) = st.point(j);
                    assert_eq!(s, &sites[..], "h {h} point {j} {periodic:?}");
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
        let got: Vec<u32> = st.point(0).0.iter().map(|s| s % 4).collect();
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
