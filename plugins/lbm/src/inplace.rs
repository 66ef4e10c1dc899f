//! A periodic D3Q19 block in one array, updated in place by the AA pattern (Bailey,
//! Myre, Walsh, Lilja & Perrin 2009), the one-array scheme that issue #3 asked to be
//! measured against the two arrays of [`UniformBlock`](crate::UniformBlock).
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
//! The collision is the fused kernel's ([`crate::kernel`], the vector build where the
//! CPU has AVX2), so a step gives the same populations, bit for bit, as the two-array
//! block (tested). What it does not do: walls, Zou-He faces and the multi-block
//! interface (all axes are periodic: the boundary rules of the two-array block act on
//! pulled populations, which the odd step never holds in one place), and the
//! pre-collision access that the two-level interface needs. It serves periodic scenes
//! and the speed comparison (`capflow bench lbm --pattern aa`).

use crate::block::{
    read_state, row_force, smooth_state, wrap, write_state, AxisBoundary, Collision, Kernel,
    Storage,
};
use crate::d3q19::{E, OPP, Q, W};
use crate::kernel;
use rayon::prelude::*;

/// A periodic N_x x N_y x N_z block of D3Q19 populations in one array, updated in place
/// (the AA pattern), stored as `S`.
#[derive(Clone, Debug)]
pub struct InPlaceBlock<S: Storage = f64> {
    n: [usize; 3],
    tau: f64,
    collision: Collision,
    a: Vec<S>,
    force: Option<Vec<[f64; 3]>>,
    /// Rows (z range, y range) outside which the force is known to be zero.
    force_rows: Option<(std::ops::Range<usize>, std::ops::Range<usize>)>,
    velocity: Vec<[f64; 3]>,
    kernel: Kernel,
    steps: u64,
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
        let mut s = Self {
            n,
            tau,
            collision,
            a: vec![S::store(0.0, 0.0); Q * sites],
            force: None,
            force_rows: None,
            velocity: vec![[0.0; 3]; sites],
            kernel: Kernel::default(),
            steps: 0,
        };
        s.initialise(|_| (1.0, [0.0; 3], [[0.0; 3]; 3]));
        s
    }

    /// The same block with this collision kernel: `Fused` (portable) or `FusedSimd`
    /// (AVX2 where the CPU has it; the default). `Passes` is taken as `Fused`.
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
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

    #[inline]
    fn index(&self, i: usize, x: usize, y: usize, z: usize) -> usize {
        ((z * Q + i) * self.n[1] + y) * self.n[0] + x
    }

    /// Where the post-collision population `i` of site `p` is held now.
    #[inline]
    fn slot(&self, i: usize, p: [usize; 3]) -> usize {
        if self.steps % 2 == 0 {
            let q = [0, 1, 2].map(|a| wrap(p[a] as isize + E[i][a] as isize, self.n[a]));
            self.index(i, q[0], q[1], q[2])
        } else {
            self.index(OPP[i], p[0], p[1], p[2])
        }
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
                    self.velocity[(z * ny + y) * nx + x] = self.moments(x, y, z).1;
                }
            }
        }
    }

    /// The 19 post-collision populations of site (x, y, z).
    pub fn site(&self, x: usize, y: usize, z: usize) -> [f64; Q] {
        std::array::from_fn(|i| self.a[self.slot(i, [x, y, z])].load(W[i]))
    }

    /// Density and velocity at a site, half-force corrected (Eq. 27), as
    /// [`crate::UniformBlock::moments`].
    pub fn moments(&self, x: usize, y: usize, z: usize) -> (f64, [f64; 3]) {
        let f = self.site(x, y, z);
        let mut rho = 0.0;
        let mut m = [0.0; 3];
        for (i, e) in E.iter().enumerate() {
            rho += f[i];
            for a in 0..3 {
                m[a] += f[i] * e[a] as f64;
            }
        }
        let s = (z * self.n[1] + y) * self.n[0] + x;
        let half = self
            .force
            .as_ref()
            .map_or([0.0; 3], |f| f[s].map(|v| 0.5 * v));
        (rho, [0, 1, 2].map(|a| (m[a] - half[a]) / rho))
    }

    /// The velocity field (x fastest) as the last collision computed it.
    pub fn velocity_field(&self) -> &[[f64; 3]] {
        &self.velocity
    }

    /// The body-force field (x fastest), created at zero if there was none.
    pub fn force_field_mut(&mut self) -> &mut [[f64; 3]] {
        self.force_rows = None;
        let sites = self.n[0] * self.n[1] * self.n[2];
        self.force.get_or_insert_with(|| vec![[0.0; 3]; sites])
    }

    /// The body-force field, with the caller's promise that it stays zero outside the
    /// rows with z in `z` and y in `y` (as [`crate::UniformBlock::force_field_in_rows_mut`]).
    pub fn force_field_in_rows_mut(
        &mut self,
        z: std::ops::Range<usize>,
        y: std::ops::Range<usize>,
    ) -> &mut [[f64; 3]] {
        self.force_rows = Some((z, y));
        let sites = self.n[0] * self.n[1] * self.n[2];
        self.force.get_or_insert_with(|| vec![[0.0; 3]; sites])
    }

    /// The body-force field (x fastest), if one is set.
    pub fn force_field(&self) -> Option<&[[f64; 3]]> {
        self.force.as_deref()
    }

    /// The axis boundaries: periodic on all three.
    pub fn boundaries(&self) -> [AxisBoundary; 3] {
        [AxisBoundary::Periodic; 3]
    }

    /// Write the complete state (steps, the array, force and velocity fields) as
    /// little-endian bytes; [`InPlaceBlock::restore`] reads it back bit for bit.
    pub fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        let force = self.force.as_deref();
        write_state(out, b"CFA1", self.steps, &self.a, force, &self.velocity)
    }

    /// Restore a state written by [`InPlaceBlock::checkpoint`] for a block of the same
    /// size and storage; a failed restore leaves the block as it was.
    pub fn restore(&mut self, input: &mut dyn std::io::Read) -> std::io::Result<()> {
        let what = "not a checkpoint of this in-place lattice block and storage";
        let st = read_state::<S>(input, b"CFA1", what, self.a.len(), self.velocity.len())?;
        (self.steps, self.a, self.force, self.velocity) = st;
        self.force_rows = None;
        Ok(())
    }

    /// Total mass, summed in a fixed order.
    pub fn mass(&self) -> f64 {
        let row = self.n[0] * self.n[1];
        self.a
            .iter()
            .enumerate()
            .map(|(k, v)| v.load(W[(k / row) % Q]))
            .sum()
    }

    /// One time step in place: the even or the odd kind (see the module docs), all
    /// planes in parallel.
    #[allow(unsafe_code)]
    pub fn step(&mut self) {
        let [nx, ny, nz] = self.n;
        let omega = 1.0 / self.tau;
        let omega_odd = 1.0 / self.tau_odd();
        let simd = self.kernel == Kernel::FusedSimd && kernel::has_avx2() && nx >= 4;
        let odd = self.steps % 2 == 1;
        let force = self.force.as_deref();
        let force_rows = self.force_rows.clone();
        let len = self.a.len();
        let base = Shared(self.a.as_mut_ptr());
        let row_index = |i: usize, y: usize, z: usize| ((z * Q + i) * ny + y) * nx;
        self.velocity
            .par_chunks_mut(nx * ny)
            .enumerate()
            .for_each(|(z, vel)| {
                for y in 0..ny {
                    let frow = row_force(force, force_rows.as_ref(), [nx, ny], y, z);
                    // the row starts of each population's source and destination slots
                    let (from, to): ([usize; Q], [usize; Q]) = if odd {
                        (
                            std::array::from_fn(|i| {
                                let ys = wrap(y as isize - E[i][1] as isize, ny);
                                let zs = wrap(z as isize - E[i][2] as isize, nz);
                                row_index(OPP[i], ys, zs)
                            }),
                            std::array::from_fn(|i| {
                                let yd = wrap(y as isize + E[i][1] as isize, ny);
                                let zd = wrap(z as isize + E[i][2] as isize, nz);
                                row_index(i, yd, zd)
                            }),
                        )
                    } else {
                        (
                            std::array::from_fn(|i| row_index(i, y, z)),
                            std::array::from_fn(|i| row_index(OPP[i], y, z)),
                        )
                    };
                    // every row inside the array, and on the odd step the one site before
                    // or after a row that a vector load takes (its value replaced by the
                    // end fix-ups)
                    assert!((0..Q).all(|i| {
                        let ex = if odd { E[i][0] } else { 0 };
                        (ex <= 0 || from[i] >= 1)
                            && from[i] + nx + usize::from(ex < 0) <= len
                            && to[i] + nx <= len
                    }));
                    let vrow = &mut vel[y * nx..(y + 1) * nx];
                    let done = if simd {
                        // SAFETY: the rows are rows of the array (indices in bounds, the
                        // shifted lanes at the row ends fixed up by the kernel), and each
                        // site reads and writes only its own slots
                        unsafe {
                            let pattern = if odd {
                                S::inplace_simd::<2>
                            } else {
                                S::inplace_simd::<1>
                            };
                            pattern(base.ptr(), &from, &to, vrow, frow, nx, omega, omega_odd)
                        }
                    } else {
                        0
                    };
                    for x in done..nx {
                        let (src, dst): ([usize; Q], [usize; Q]) = if odd {
                            (
                                std::array::from_fn(|i| {
                                    from[i] + wrap(x as isize - E[i][0] as isize, nx)
                                }),
                                std::array::from_fn(|i| {
                                    to[i] + wrap(x as isize + E[i][0] as isize, nx)
                                }),
                            )
                        } else {
                            (
                                std::array::from_fn(|i| from[i] + x),
                                std::array::from_fn(|i| to[i] + x),
                            )
                        };
                        assert!((0..Q).all(|i| src[i] < len && dst[i] < len));
                        // SAFETY: in bounds (asserted); the site's own slots only
                        let f: [f64; Q] =
                            std::array::from_fn(|i| unsafe { *base.ptr().add(src[i]) }.load(W[i]));
                        let (post, v) = kernel::collide(&f, frow.map(|r| r[x]), omega, omega_odd);
                        vrow[x] = v;
                        for i in 0..Q {
                            // SAFETY: as above
                            unsafe { *base.ptr().add(dst[i]) = S::store(post[i], W[i]) };
                        }
                    }
                }
            });
        self.steps += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::UniformBlock;

    /// The in-place block gives the two-array block's populations and velocities bit
    /// for bit (f32 storage with the vector kernel: to 1e-8), after even and odd step counts, with and without force, for row
    /// lengths that are and are not multiples of the vector width, f64 and f32, both
    /// kernels.
    #[test]
    fn same_as_two_arrays() {
        fn check<S: Storage>(n: [usize; 3], collision: Collision, forced: bool, kernel: Kernel) {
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
            let mut ab = UniformBlock::<S>::new(n, 0.7, collision).with_kernel(kernel);
            let mut aa = InPlaceBlock::<S>::new(n, 0.7, collision).with_kernel(kernel);
            ab.initialise(state);
            aa.initialise(state);
            if forced {
                let [nx, ny, nz] = n;
                let g = |x: usize, y: usize, z: usize| {
                    if (y + z) % 3 == 0 {
                        [1e-4 * x as f64, -2e-4, 3e-5 * z as f64]
                    } else {
                        [0.0; 3]
                    }
                };
                let (fa, fb) = (ab.force_field_mut(), aa.force_field_mut());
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
            // f32 storage with the vector kernel computes in f32 on eight-site groups,
            // which the two blocks place differently at the row ends (two arrays: the
            // last group overlaps; in place: the rest one by one in f64): there the two
            // agree to f32 round-off, not bit for bit
            let exact = !(S::NAME == "f32" && kernel == Kernel::FusedSimd && kernel::has_avx2());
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
                let what = format!("{n:?} {collision:?} forced {forced} {kernel:?} step {step}");
                for z in 0..nz {
                    for y in 0..ny {
                        for x in 0..nx {
                            let (p, q) = (ab.site(x, y, z), aa.site(x, y, z));
                            assert!(
                                p.iter().zip(&q).all(|(a, b)| same(*a, *b)),
                                "populations differ at {:?}: {what}",
                                [x, y, z]
                            );
                        }
                    }
                }
                let (u, v) = (ab.velocity_field(), aa.velocity_field());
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
        for n in [
            [8, 5, 4],
            [13, 6, 5],
            [4, 3, 3],
            [3, 4, 2],
            [16, 4, 4],
            [5, 1, 1],
        ] {
            for collision in [Collision::Bgk, Collision::Trt { magic: 3.0 / 16.0 }] {
                for forced in [false, true] {
                    for kernel in [Kernel::Fused, Kernel::FusedSimd] {
                        check::<f64>(n, collision, forced, kernel);
                        check::<f32>(n, collision, forced, kernel);
                    }
                }
            }
        }
    }
}
