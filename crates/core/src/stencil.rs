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
        let h = kernel.half_width();
        assert!(
            (1..=MAX_HALF_WIDTH).contains(&h),
            "kernel half-width {h} outside the contract's 1..={MAX_HALF_WIDTH}"
        );
        let mut w = [[0.0; 2 * MAX_HALF_WIDTH]; 3];
        let rel = (p - self.origin) / self.spacing;
        let n = self.dims;
        // each axis's nodes inside the grid with a nonzero weight, once (a product of
        // nonzero weights of this size is nonzero), then the tensor product
        let mut node = [[0usize; 2 * MAX_HALF_WIDTH]; 3];
        let mut weight = [[0.0; 2 * MAX_HALF_WIDTH]; 3];
        let mut len = [0usize; 3];
        for a in 0..3 {
            let base = rel[a].floor();
            kernel.weights(rel[a] - base, &mut w[a][..2 * h]);
            let lo = base as i64 - (h as i64 - 1);
            let m = n[a] as i64;
            for (k, &wk) in w[a][..2 * h].iter().enumerate() {
                let c = lo + k as i64;
                let at = if self.periodic[a] {
                    Some(c.rem_euclid(m) as usize)
                } else {
                    (0..m).contains(&c).then_some(c as usize)
                };
                if let (Some(c), true) = (at, wk != 0.0) {
                    node[a][len[a]] = c;
                    weight[a][len[a]] = wk;
                    len[a] += 1;
                }
            }
        }
        let (xs, wxs) = (&node[0][..len[0]], &weight[0][..len[0]]);
        for (&z, &wz) in node[2][..len[2]].iter().zip(&weight[2][..len[2]]) {
            for (&y, &wy) in node[1][..len[1]].iter().zip(&weight[1][..len[1]]) {
                let row = (z * n[1] + y) * n[0];
                for (&x, &wx) in xs.iter().zip(wxs) {
                    visit(row + x, wx * wy * wz);
                }
            }
        }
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
                    let mut m = 0;
                    self.for_stencil(kernel, *p, |s, w| {
                        site[base + m] = s as u32;
                        weight[base + m] = w;
                        m += 1;
                    });
                    count[j] = m as u32;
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
                let mut u = [0.0; 3];
                self.for_stencil(kernel, *p, |s, w| {
                    let v = field[s];
                    u[0] += w * v[0];
                    u[1] += w * v[1];
                    u[2] += w * v[2];
                });
                *o = DVec3::from_array(u);
            });
    }
}

/// Add the point forces `forces[k]` at the points of `stencils` to the force density
/// `field` (Eq. 22), point by point in order (deterministic).
pub fn spread(stencils: &Stencils, forces: &[DVec3], field: &mut [[f64; 3]]) {
    for (k, f) in forces.iter().enumerate().take(stencils.len()) {
        let (sites, weights) = stencils.point(k);
        for (&s, &w) in sites.iter().zip(weights) {
            let cell = &mut field[s as usize];
            cell[0] += w * f.x;
            cell[1] += w * f.y;
            cell[2] += w * f.z;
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
}
