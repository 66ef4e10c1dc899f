//! Bending resistance by the dihedral angles of the triangulated membrane (Kantor &
//! Nelson 1987; Seung & Nelson 1988; the bending model of many red-cell and capsule
//! codes, e.g. Fedosov, Caswell & Karniadakis 2010, Krueger 2012):
//!
//! E_b = k sum over edges (1 - cos(phi - phi0)),   k = sqrt(3) k_b,
//!
//! where phi is the dihedral angle at an edge (pi where the two triangles are
//! coplanar) and phi0 its spontaneous value: the reference shape's angle
//! (`spontaneous = "reference"`, the default: the stress-free shape is also free of
//! bending moments, as the seed's oblate capsule at rest) or pi (`"flat"`: zero
//! spontaneous curvature).
//!
//! The modulus. Two equilateral triangles of side l on a surface of curvatures c1, c2
//! have normals an angle psi = pi - phi apart with psi^2 = (l^2 / 3)(c . t)^2, t the
//! unit vector joining their centroids (a distance l / sqrt(3)); summed over the
//! three edge directions of the lattice (each 2 / (sqrt(3) l^2) edges per unit area)
//! the energy per area is (k / sqrt(3)) (c1^2 + c2^2) / 2. That is the Helfrich energy
//! (k_b / 2)(2H)^2 with k_b = k / sqrt(3), plus a Gaussian-curvature term -k_b K, the
//! continuum limit of Seung & Nelson's energy (Schmidt & Fraternali 2012; Dharmavaram
//! & Hanna 2024). On a closed surface the integral of K is 4 pi whatever the shape, so
//! the forces are those of the Helfrich energy with modulus k_b, and a sphere with
//! flat spontaneous angles has E_b = 8 pi k_b - 4 pi k_b = 4 pi k_b (tested: within
//! 1 % on icospheres of 1,280 to 20,480 elements). Papers differ in this factor (some
//! quote k = 2 k_b / sqrt(3)); a scenario's `kb` means the Helfrich modulus as derived
//! here.
//!
//! Forces: -dE_b/dx = -k sin(phi - phi0) dphi/dx, with the gradient of the dihedral
//! angle of four points in closed form (Blondel & Karplus 1996): for the wings r1, r4
//! and the edge r2-r3, F = r1 - r2, G = r2 - r3, H = r4 - r3, A = F x G, B = H x G,
//!
//! ```text
//! dphi/dr1 = -|G| A / A^2                 dphi/dr4 = |G| B / B^2
//! dphi/dr2 = |G| A / A^2 + (F.G) A / (A^2 |G|) - (H.G) B / (B^2 |G|)
//! dphi/dr3 = -|G| B / B^2 - (F.G) A / (A^2 |G|) + (H.G) B / (B^2 |G|)
//! ```
//!
//! These sum to zero and exert no torque; the conformance tests check them against
//! central differences of the energy. The triangle normals are formed once per
//! evaluation (each serves three edges); every edge writes its four forces to its own
//! slots (in parallel) and every node sums its slots in a fixed order, so the forces
//! do not depend on the thread count.

use capflow_core::glam::DVec3;
use capflow_core::{
    BendingContext, BendingModel, BendingSpec, CoreError, Family, PluginDescriptor,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Items per rayon task: large enough that scheduling costs nothing measurable.
const CHUNK: usize = 256;

/// The spontaneous dihedral angles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Spontaneous {
    /// The reference (stress-free) shape's angles: no bending moment at rest.
    #[default]
    Reference,
    /// Flat (phi0 = pi): the Helfrich energy with zero spontaneous curvature.
    Flat,
}

/// Scenario spec: `bending = { type = "dihedral", kb = 0.005 }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DihedralSpec {
    /// Helfrich bending modulus k_b in units of E R0^2 (E the in-plane modulus of
    /// Eq. 7, R0 the capsule radius); > 0. Capsule studies use 1e-3 to 1e-2.
    pub kb: f64,
    /// `"reference"` (default) or `"flat"`.
    #[serde(default)]
    pub spontaneous: Spontaneous,
}

#[typetag::serde(name = "dihedral")]
impl BendingSpec for DihedralSpec {
    fn build(&self, ctx: &BendingContext) -> Result<Box<dyn BendingModel>, CoreError> {
        if !(self.kb.is_finite() && self.kb > 0.0) {
            return Err(CoreError::bad(
                "kb",
                format!("must be positive and finite (got {})", self.kb),
            ));
        }
        if !(ctx.modulus.is_finite() && ctx.modulus > 0.0) {
            return Err(CoreError::bad("modulus", "must be positive and finite"));
        }
        if !(ctx.length.is_finite() && ctx.length > 0.0) {
            return Err(CoreError::bad("length", "must be positive and finite"));
        }
        let kb = self.kb * ctx.modulus * ctx.length * ctx.length;
        Dihedral::new(ctx.nodes, ctx.triangles, kb, self.spontaneous)
            .map(|d| Box::new(d) as Box<dyn BendingModel>)
    }
}

capflow_core::inventory::submit! {
    PluginDescriptor {
        family: Family::Bending,
        tag: "dihedral",
        summary: "bending by dihedral angles, E_b = sqrt(3) k_b sum_edges (1 - cos(phi - phi0)) (Kantor & Nelson 1987)",
        docs: "Bending energy of the triangulated membrane, added to any in-plane law:\n\
               E_b = k sum over edges (1 - cos(phi - phi0)), k = sqrt(3) k_b, phi the dihedral\n\
               angle at the edge (pi when flat). On fine, near-equilateral meshes its forces are\n\
               the Helfrich energy's with modulus k_b (a sphere: E_b = 4 pi k_b with phi0 = pi,\n\
               the Gaussian term -k_b K included). Parameters:\n\
               kb (> 0, units of E R0^2, E the in-plane modulus, R0 the capsule radius; capsule\n\
               studies use 1e-3 to 1e-2);\n\
               spontaneous = \"reference\" (default: the stress-free shape's angles, no bending\n\
               moment at rest) or \"flat\" (phi0 = pi, zero spontaneous curvature).",
        example: "{ type = \"dihedral\", kb = 0.005 }",
    }
}

/// One edge with its two triangles: the wings `r1`, `r4` and the edge `r2`-`r3` in the
/// order of Blondel & Karplus (A = (r1 - r2) x (r2 - r3) is the outward normal of the
/// first triangle).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Hinge {
    nodes: [u32; 4],
    /// The two triangles: (a, b, c) and (b, a, d) with r1 = c, r2 = a, r3 = b, r4 = d.
    tris: [u32; 2],
    /// cos and sin of the spontaneous angle phi0.
    cos0: f64,
    sin0: f64,
}

/// The compute object: the hinges of the mesh and the energy scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Dihedral {
    hinges: Vec<Hinge>,
    triangles: Vec<[u32; 3]>,
    /// Per-triangle normals (x1 - x0) x (x2 - x0) of the current evaluation (scratch).
    normals: Vec<DVec3>,
    /// Per-hinge forces of the current evaluation (scratch), gathered per node.
    slots: Vec<[DVec3; 4]>,
    /// For each node, the range in `incidence` of its (hinge, local vertex) slots.
    offsets: Vec<u32>,
    /// Flattened slot indices 4 * hinge + local vertex, sorted per node.
    incidence: Vec<u32>,
    /// The Helfrich modulus k_b (energy).
    kb: f64,
    /// The per-edge stiffness k = sqrt(3) k_b.
    k: f64,
}

/// The dihedral angle's cosine and sine at the points `r` (Blondel & Karplus
/// convention: pi when flat), with the pieces of its gradient.
struct Angle {
    cos: f64,
    sin: f64,
    /// dphi/dr for r1..r4.
    grad: [DVec3; 4],
}

#[inline]
fn angle(r: [DVec3; 4]) -> Angle {
    let g = r[1] - r[2];
    let a = (r[0] - r[1]).cross(g);
    let b = (r[3] - r[2]).cross(g);
    angle_with_normals(r, a, b)
}

/// [`angle`] with A = (r1 - r2) x (r2 - r3) and B = (r4 - r3) x (r2 - r3) given (the
/// first triangle's normal and minus the second's, computed once per triangle).
#[inline]
fn angle_with_normals(r: [DVec3; 4], a: DVec3, b: DVec3) -> Angle {
    let f = r[0] - r[1];
    let g = r[1] - r[2];
    let h = r[3] - r[2];
    let (a2, b2) = (a.length_squared(), b.length_squared());
    let gl = g.length();
    let ab = (a2 * b2).sqrt();
    let cos = a.dot(b) / ab;
    let sin = b.cross(a).dot(g) / (ab * gl);
    let ga = a * (gl / a2);
    let gb = b * (gl / b2);
    let fa = a * (f.dot(g) / (a2 * gl));
    let hb = b * (h.dot(g) / (b2 * gl));
    Angle {
        cos,
        sin,
        grad: [-ga, ga + fa - hb, -gb - fa + hb, gb],
    }
}

impl Dihedral {
    /// The model on the closed, consistently oriented surface (`nodes`, `triangles`)
    /// with Helfrich modulus `kb` (energy units).
    pub fn new(
        nodes: &[DVec3],
        triangles: &[[u32; 3]],
        kb: f64,
        spontaneous: Spontaneous,
    ) -> Result<Self, CoreError> {
        // directed edge (a, b) -> the third vertex of its triangle, and the triangle
        let mut wing: HashMap<(u32, u32), (u32, u32)> = HashMap::with_capacity(3 * triangles.len());
        for (k, t) in triangles.iter().enumerate() {
            for (a, b, c) in [(t[0], t[1], t[2]), (t[1], t[2], t[0]), (t[2], t[0], t[1])] {
                if wing.insert((a, b), (c, k as u32)).is_some() {
                    return Err(CoreError::Unsupported(format!(
                        "bending needs a consistently oriented manifold mesh: edge {a}-{b} is used twice in one direction"
                    )));
                }
            }
        }
        let mut hinges = Vec::with_capacity(wing.len() / 2);
        // triangle order, then edge order within the triangle: deterministic
        for (k, t) in triangles.iter().enumerate() {
            for (a, b, c) in [(t[0], t[1], t[2]), (t[1], t[2], t[0]), (t[2], t[0], t[1])] {
                if a > b {
                    continue; // each edge once, from the triangle that has it as (a < b)
                }
                let Some(&(d, other)) = wing.get(&(b, a)) else {
                    return Err(CoreError::Unsupported(format!(
                        "bending needs a closed mesh: edge {a}-{b} has one triangle"
                    )));
                };
                // triangle (a, b, c) and (b, a, d): r1 = c, edge a-b, r4 = d
                let idx = [c, a, b, d];
                let phi = angle(idx.map(|i| nodes[i as usize]));
                let (cos0, sin0) = match spontaneous {
                    Spontaneous::Reference => (phi.cos, phi.sin),
                    Spontaneous::Flat => (-1.0, 0.0),
                };
                if !(cos0.is_finite() && sin0.is_finite()) {
                    return Err(CoreError::Unsupported(format!(
                        "bending: a triangle at edge {a}-{b} has zero area"
                    )));
                }
                hinges.push(Hinge {
                    nodes: idx,
                    tris: [k as u32, other],
                    cos0,
                    sin0,
                });
            }
        }
        let nn = nodes.len();
        let mut offsets = vec![0u32; nn + 1];
        for h in &hinges {
            for &v in &h.nodes {
                offsets[v as usize + 1] += 1;
            }
        }
        for i in 0..nn {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut incidence = vec![0u32; offsets[nn] as usize];
        for (k, h) in hinges.iter().enumerate() {
            for (j, &v) in h.nodes.iter().enumerate() {
                incidence[fill[v as usize] as usize] = (4 * k + j) as u32;
                fill[v as usize] += 1;
            }
        }
        Ok(Self {
            slots: vec![[DVec3::ZERO; 4]; hinges.len()],
            hinges,
            triangles: triangles.to_vec(),
            normals: vec![DVec3::ZERO; triangles.len()],
            offsets,
            incidence,
            kb,
            k: 3f64.sqrt() * kb,
        })
    }

    /// Number of edges (hinges).
    pub fn hinge_count(&self) -> usize {
        self.hinges.len()
    }
}

impl BendingModel for Dihedral {
    fn energy(&self, x: &[DVec3]) -> f64 {
        let mut e = 0.0;
        for h in &self.hinges {
            let p = angle(h.nodes.map(|i| x[i as usize]));
            // cos(phi - phi0) = cos phi cos phi0 + sin phi sin phi0
            e += 1.0 - (p.cos * h.cos0 + p.sin * h.sin0);
        }
        self.k * e
    }

    fn add_forces(&mut self, x: &[DVec3], forces: &mut [DVec3]) {
        assert_eq!(forces.len(), self.offsets.len() - 1, "one force per node");
        let normals = &mut self.normals;
        self.triangles
            .par_iter()
            .zip(normals.par_iter_mut())
            .with_min_len(CHUNK)
            .for_each(|(t, n)| {
                let [x0, x1, x2] = t.map(|i| x[i as usize]);
                *n = (x1 - x0).cross(x2 - x0);
            });
        let (normals, k) = (&self.normals, self.k);
        self.hinges
            .par_iter()
            .zip(self.slots.par_iter_mut())
            .with_min_len(CHUNK)
            .for_each(|(h, slot)| {
                let r = h.nodes.map(|i| x[i as usize]);
                let (a, b) = (normals[h.tris[0] as usize], -normals[h.tris[1] as usize]);
                let p = angle_with_normals(r, a, b);
                // dE/dphi = k sin(phi - phi0)
                let de = k * (p.sin * h.cos0 - p.cos * h.sin0);
                *slot = p.grad.map(|g| -de * g);
            });
        // every node sums its slots in a fixed order: independent of the thread count
        let slots: &[DVec3] = self.slots.as_flattened();
        for (i, f) in forces.iter_mut().enumerate() {
            let (lo, hi) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
            for &s in &self.incidence[lo..hi] {
                *f += slots[s as usize];
            }
        }
    }

    fn modulus(&self) -> f64 {
        self.kb
    }
}
