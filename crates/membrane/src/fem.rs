//! Finite-element membrane forces for any constitutive law (seed section 2.2.1,
//! Eq. 13-15; Charrier, Shrivastava & Wu 1989; Sui et al. 2008).
//!
//! Each flat triangle maps its reference shape to its deformed shape linearly. The
//! seed rotates both to a common plane; equivalently, and with fewer operations, the
//! reference triangle is written once in 2-D coordinates of its own plane
//! (P1 = (|E1|, 0), P2 = (E2.a, E2.b)), and the deformed edges e1, e2 stay in 3-D:
//!
//! ```text
//! F = [e1 e2] [P1 P2]^-1          (3 x 2: in-plane deformation gradient)
//! C = F^T F                        (2 x 2: the seed's G = D^T D of Eq. 13)
//! l1^2, l2^2 = eigenvalues of C    (Eq. 13)
//! ```
//!
//! A rigid motion of the deformed triangle changes F by a rotation on the left and
//! leaves C unchanged: the forces are objective by construction. The element energy
//! is A0 W(l1, l2); with t_k = dW/dl_k from the law and N_k the eigenvectors of C, the
//! second Piola-Kirchhoff tension is S = sum_k (t_k / l_k) N_k N_k^T (or, for a law that
//! gives dW/dI1 and dW/dI2, S = 2 dW/dI1 I + 2 dW/dI2 adj(C): the same tensor without a
//! square root, twice as fast: 634 to 324 microseconds for the seed's 8192 elements on
//! one core), and the virtual work (Eq. 14-15) gives the
//! force on vertex i
//!
//! ```text
//! f_i = -A0 F S grad N_i,   grad N_1, grad N_2 = rows of [P1 P2]^-1,  grad N_0 = -(grad N_1 + grad N_2).
//! ```
//!
//! These are exactly minus the gradient of the discrete energy (tested by finite
//! differences), sum to zero (sum_i grad N_i = 0), and exert no torque (F S F^T is
//! symmetric).
//!
//! Assembly is race-free and deterministic: elements write their three forces to their
//! own slots (parallel over elements), then every node sums its elements' slots in a
//! fixed order. The node sums run on one thread: at the seed's 4098 nodes a parallel
//! pass cost more than it saved (n = 5, 2 threads: 0.199 ms with it, 0.183 ms without).
//! The result does not depend on the thread count.

use crate::Mesh;
use capflow_core::glam::DVec3;
use capflow_core::ConstitutiveLaw;
use rayon::prelude::*;

/// How to run a force evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parallelism {
    /// One thread, in element order.
    Sequential,
    /// Rayon's current pool.
    Rayon,
}

/// Elements per block: the kernel works on blocks in structure-of-arrays form, so
/// that the per-element arithmetic vectorises and the law is called once per block.
const LANES: usize = 8;

/// Reference-configuration data of up to `LANES` elements, computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Block {
    /// Node indices per lane; padding lanes repeat a real element (with zero area).
    nodes: [[u32; 3]; LANES],
    /// Reference areas A0 (zero on padding lanes).
    area: [f64; LANES],
    /// [P1 P2]^-1 row-major per lane: grad N_1 = (q[0], q[1]), grad N_2 = (q[2], q[3]).
    q: [[f64; LANES]; 4],
}

/// A membrane: its mesh connectivity and stress-free reference configuration.
#[derive(Clone, Debug)]
pub struct Membrane {
    blocks: Vec<Block>,
    elements: usize,
    /// For each node, the range in `incidence` of its (element, local vertex) slots.
    offsets: Vec<u32>,
    /// Flattened slot indices 3 * element + local vertex, sorted per node.
    incidence: Vec<u32>,
    /// Per-element force slots (padded to whole blocks), reused between calls.
    scratch: Vec<[DVec3; 3]>,
}

/// Blocks per rayon task: large enough that scheduling costs nothing measurable.
const CHUNK: usize = 32;

impl Membrane {
    /// The membrane whose stress-free shape is `reference`.
    ///
    /// Panics if a triangle is degenerate (zero reference area): a degenerate
    /// reference element has no defined strain. The meshes built by [`Mesh`] have none,
    /// and [`Mesh::read_obj`] refuses such a file with an error.
    pub fn new(reference: &Mesh) -> Self {
        let ne = reference.triangles.len();
        let mut blocks = Vec::with_capacity(ne.div_ceil(LANES));
        for chunk in reference.triangles.chunks(LANES) {
            let mut b = Block {
                nodes: [chunk[0]; LANES],
                area: [0.0; LANES],
                q: [[0.0; LANES]; 4],
            };
            for (l, &t) in chunk.iter().enumerate() {
                let [x0, x1, x2] = t.map(|i| reference.nodes[i as usize]);
                let (e1, e2) = (x1 - x0, x2 - x0);
                let n = e1.cross(e2);
                let area = 0.5 * n.length();
                assert!(area > 0.0, "degenerate reference triangle {t:?}");
                let a = e1.normalize();
                let bb = n.normalize().cross(a);
                // [P1 P2] = [[|e1|, e2.a], [0, e2.b]]
                let (p11, p12, p22) = (e1.length(), e2.dot(a), e2.dot(bb));
                let det = p11 * p22;
                b.nodes[l] = t;
                b.area[l] = area;
                b.q[0][l] = p22 / det;
                b.q[1][l] = -p12 / det;
                b.q[2][l] = 0.0;
                b.q[3][l] = p11 / det;
            }
            // padding lanes: a copy of the first element's geometry with zero area
            for l in chunk.len()..LANES {
                for r in 0..4 {
                    b.q[r][l] = b.q[r][0];
                }
            }
            blocks.push(b);
        }
        let nn = reference.nodes.len();
        let mut counts = vec![0u32; nn + 1];
        for t in &reference.triangles {
            for &v in t {
                counts[v as usize + 1] += 1;
            }
        }
        for i in 0..nn {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut incidence = vec![0u32; counts[nn] as usize];
        for (k, t) in reference.triangles.iter().enumerate() {
            for (j, &v) in t.iter().enumerate() {
                incidence[fill[v as usize] as usize] = (3 * k + j) as u32;
                fill[v as usize] += 1;
            }
        }
        let scratch = vec![[DVec3::ZERO; 3]; blocks.len() * LANES];
        Self {
            blocks,
            elements: ne,
            offsets: counts,
            incidence,
            scratch,
        }
    }

    /// Number of elements.
    pub fn element_count(&self) -> usize {
        self.elements
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Total reference area.
    pub fn reference_area(&self) -> f64 {
        self.blocks.iter().flat_map(|b| b.area).sum()
    }

    /// Nodal elastic forces at the deformed `positions` (the force the membrane exerts
    /// on each node, -dE/dx), written to `forces`. The energy is not computed here
    /// (see [`Membrane::energy`]): a time step needs only the forces.
    pub fn forces(
        &mut self,
        law: &dyn ConstitutiveLaw,
        positions: &[DVec3],
        forces: &mut [DVec3],
        par: Parallelism,
    ) {
        assert_eq!(positions.len(), self.node_count(), "one position per node");
        assert_eq!(forces.len(), self.node_count(), "one force per node");
        let blocks = &self.blocks;
        let kernel =
            |(b, slots): (&Block, &mut [[DVec3; 3]])| block_forces(law, b, positions, slots);
        match par {
            Parallelism::Sequential => blocks
                .iter()
                .zip(self.scratch.chunks_mut(LANES))
                .for_each(kernel),
            Parallelism::Rayon => blocks
                .par_iter()
                .zip(self.scratch.par_chunks_mut(LANES))
                .with_min_len(CHUNK)
                .for_each(kernel),
        }
        let slots: &[DVec3] = self.scratch.as_flattened();
        let (offsets, incidence) = (&self.offsets, &self.incidence);
        let gather = |(i, f): (usize, &mut DVec3)| {
            let mut acc = DVec3::ZERO;
            for &s in &incidence[offsets[i] as usize..offsets[i + 1] as usize] {
                acc += slots[s as usize];
            }
            *f = acc;
        };
        match par {
            Parallelism::Sequential => forces.iter_mut().enumerate().for_each(gather),
            Parallelism::Rayon => forces.iter_mut().enumerate().for_each(gather),
        }
    }

    /// Total elastic energy at `positions`, sum of A0 W(l1, l2) in element order.
    pub fn energy(&self, law: &dyn ConstitutiveLaw, positions: &[DVec3]) -> f64 {
        let mut total = 0.0;
        for b in &self.blocks {
            for l in 0..LANES {
                if b.area[l] == 0.0 {
                    continue;
                }
                let [x0, x1, x2] = b.nodes[l].map(|i| positions[i as usize]);
                let (e1, e2) = (x1 - x0, x2 - x0);
                let f1 = e1 * b.q[0][l] + e2 * b.q[2][l];
                let f2 = e1 * b.q[1][l] + e2 * b.q[3][l];
                let (l1, l2, _, _) = principal((f1.dot(f1), f1.dot(f2), f2.dot(f2)));
                total += b.area[l] * law.energy(l1, l2);
            }
        }
        total
    }
}

impl Membrane {
    /// Principal stretches (l1 >= l2) of every element at `positions`, in triangle
    /// order (Eq. 13): for output (tensions, strain maps), not for the time step.
    pub fn element_stretches(&self, positions: &[DVec3]) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(self.elements);
        for b in &self.blocks {
            for l in 0..LANES {
                if out.len() == self.elements {
                    break;
                }
                let [x0, x1, x2] = b.nodes[l].map(|i| positions[i as usize]);
                let (e1, e2) = (x1 - x0, x2 - x0);
                let f1 = e1 * b.q[0][l] + e2 * b.q[2][l];
                let f2 = e1 * b.q[1][l] + e2 * b.q[3][l];
                let (l1, l2, _, _) = principal((f1.dot(f1), f1.dot(f2), f2.dot(f2)));
                out.push((l1, l2));
            }
        }
        out
    }
}

/// Principal stretches l1 >= l2 of C = (c11, c12, c22) (Eq. 13), and the eigenvalues.
#[inline]
fn principal((c11, c12, c22): (f64, f64, f64)) -> (f64, f64, f64, f64) {
    let mean = 0.5 * (c11 + c22);
    let rad = (0.25 * (c11 - c22) * (c11 - c22) + c12 * c12).sqrt();
    let (g1, g2) = (mean + rad, mean - rad);
    (g1.sqrt(), g2.max(0.0).sqrt(), g1, g2)
}

/// Second Piola-Kirchhoff tension S = 2 dW/dC (2 x 2 symmetric, as (s11, s12, s22))
/// from the principal stretches, for laws without an invariant form.
fn tension_from_stretches(law: &dyn ConstitutiveLaw, c: (f64, f64, f64)) -> (f64, f64, f64) {
    let (c11, c12, c22) = c;
    let (l1, l2, g1, g2) = principal(c);
    let (t1, t2) = law.tensions(l1, l2);
    let (s1, s2) = (t1 / l1, t2 / l2);
    // S = sum_k s_k N_k N_k^T = alpha C + beta I (2 x 2, exact for distinct eigenvalues);
    // for (nearly) equal stretches S = s I, the limit of the same expression.
    let gap = g1 - g2;
    let (alpha, beta) = if gap > 1e-12 * (g1 + g2) {
        ((s1 - s2) / gap, (s2 * g1 - s1 * g2) / gap)
    } else {
        (0.0, 0.5 * (s1 + s2))
    };
    (alpha * c11 + beta, alpha * c12, alpha * c22 + beta)
}

/// Forces of one block of elements into its slots.
#[inline]
fn block_forces(law: &dyn ConstitutiveLaw, b: &Block, x: &[DVec3], slots: &mut [[DVec3; 3]]) {
    // gather the deformed edges, structure of arrays
    let mut e = [[0.0; LANES]; 6];
    for l in 0..LANES {
        let [x0, x1, x2] = b.nodes[l].map(|i| x[i as usize]);
        let (u, v) = (x1 - x0, x2 - x0);
        (e[0][l], e[1][l], e[2][l], e[3][l], e[4][l], e[5][l]) = (u.x, u.y, u.z, v.x, v.y, v.z);
    }
    let q = &b.q;
    // F = [e1 e2] Q (columns f1, f2), C = F^T F, invariants
    let mut f = [[0.0; LANES]; 6];
    let (mut c11, mut c12, mut c22) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut i1, mut i2) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        for d in 0..3 {
            f[d][l] = e[d][l] * q[0][l] + e[3 + d][l] * q[2][l];
            f[3 + d][l] = e[d][l] * q[1][l] + e[3 + d][l] * q[3][l];
        }
        c11[l] = f[0][l] * f[0][l] + f[1][l] * f[1][l] + f[2][l] * f[2][l];
        c12[l] = f[0][l] * f[3][l] + f[1][l] * f[4][l] + f[2][l] * f[5][l];
        c22[l] = f[3][l] * f[3][l] + f[4][l] * f[4][l] + f[5][l] * f[5][l];
        i1[l] = c11[l] + c22[l] - 2.0;
        i2[l] = c11[l] * c22[l] - c12[l] * c12[l] - 1.0;
    }
    let (mut s11, mut s12, mut s22) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut w1, mut w2) = ([0.0; LANES], [0.0; LANES]);
    if law.invariant_derivatives_batch(&i1, &i2, &mut w1, &mut w2) {
        // S = 2 W1 I + 2 W2 adj(C): dI1/dC = I, dI2/dC = det(C) C^-1 = adj(C).
        for l in 0..LANES {
            s11[l] = 2.0 * (w1[l] + w2[l] * c22[l]);
            s12[l] = -2.0 * w2[l] * c12[l];
            s22[l] = 2.0 * (w1[l] + w2[l] * c11[l]);
        }
    } else {
        for l in 0..LANES {
            (s11[l], s12[l], s22[l]) = tension_from_stretches(law, (c11[l], c12[l], c22[l]));
        }
    }
    // f_i = -A0 P grad N_i with P = F S
    for (l, slot) in slots.iter_mut().enumerate() {
        let a = b.area[l];
        let mut g1 = [0.0; 3];
        let mut g2 = [0.0; 3];
        for d in 0..3 {
            let p1 = f[d][l] * s11[l] + f[3 + d][l] * s12[l];
            let p2 = f[d][l] * s12[l] + f[3 + d][l] * s22[l];
            g1[d] = a * (p1 * q[0][l] + p2 * q[1][l]);
            g2[d] = a * (p1 * q[2][l] + p2 * q[3][l]);
        }
        let (g1, g2) = (DVec3::from_array(g1), DVec3::from_array(g2));
        *slot = [g1 + g2, -g1, -g2];
    }
}
