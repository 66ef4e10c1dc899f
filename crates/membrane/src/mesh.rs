//! Closed triangulated surfaces: generation, scaling, and OBJ input/output.

use capflow_core::glam::{DMat3, DVec3};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// A triangulated surface: node positions and triangles of node indices, oriented
/// counter-clockwise seen from outside (outward normals).
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Node positions.
    pub nodes: Vec<DVec3>,
    /// Triangles (indices into `nodes`).
    pub triangles: Vec<[u32; 3]>,
}

/// A mesh file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file cannot be read.
    #[error("{path}: cannot read the mesh: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A line of the file is malformed.
    #[error("{path}: line {line}: {reason}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// Why.
        reason: String,
    },
    /// The surface is not usable as a capsule membrane.
    #[error("{path}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
}

impl Mesh {
    /// The seed's mesh of the unit sphere: a regular octahedron, each face subdivided
    /// into 4^n triangles, nodes projected radially onto the sphere.
    /// 8 * 4^n triangles, 4 * 4^n + 2 nodes.
    pub fn octahedron_sphere(n: u32) -> Self {
        let nodes = vec![
            DVec3::X,
            DVec3::NEG_X,
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::Z,
            DVec3::NEG_Z,
        ];
        let triangles = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        Self { nodes, triangles }
            .subdivided(n)
            .projected_to_unit_sphere()
    }

    /// The same construction from a regular icosahedron: 20 * 4^n triangles,
    /// 10 * 4^n + 2 nodes, more uniform elements than the octahedron's.
    pub fn icosahedron_sphere(n: u32) -> Self {
        let p = (1.0 + 5.0_f64.sqrt()) / 2.0;
        let v = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        let nodes = vec![
            v(-1.0, p, 0.0),
            v(1.0, p, 0.0),
            v(-1.0, -p, 0.0),
            v(1.0, -p, 0.0),
            v(0.0, -1.0, p),
            v(0.0, 1.0, p),
            v(0.0, -1.0, -p),
            v(0.0, 1.0, -p),
            v(p, 0.0, -1.0),
            v(p, 0.0, 1.0),
            v(-p, 0.0, -1.0),
            v(-p, 0.0, 1.0),
        ];
        let triangles = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        Self { nodes, triangles }
            .subdivided(n)
            .projected_to_unit_sphere()
    }

    /// The seed's capsule: the octahedral sphere mesh scaled to the ellipsoid of equal
    /// volume with a2/a1 = `r2`, a3/a1 = `r3`, radius `r0`, then turned by `theta0`
    /// about the vorticity axis x3.
    pub fn capsule(n: u32, r0: f64, r2: f64, r3: f64, theta0: f64) -> Self {
        Self::octahedron_sphere(n).shaped(r0, r2, r3, theta0)
    }

    /// A unit-sphere mesh (octahedral or icosahedral) scaled to the ellipsoid of equal
    /// volume with a2/a1 = `r2`, a3/a1 = `r3`, radius `r0`, and turned by `theta0`
    /// about x3: semi-axes (a1, a2, a3) = r0 (1, r2, r3) / (r2 r3)^(1/3).
    pub fn shaped(mut self, r0: f64, r2: f64, r3: f64, theta0: f64) -> Self {
        let c = (r2 * r3).cbrt();
        let a = DVec3::new(1.0, r2, r3) * (r0 / c);
        let rot = DMat3::from_rotation_z(theta0);
        for x in &mut self.nodes {
            *x = rot * (*x * a);
        }
        self
    }

    /// Each triangle split into four at its edge midpoints, `n` times (shared edges
    /// share their midpoint node, so the surface stays closed).
    pub fn subdivided(mut self, n: u32) -> Self {
        for _ in 0..n {
            let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
            let mut tris = Vec::with_capacity(self.triangles.len() * 4);
            for &[a, b, c] in &self.triangles {
                let mut m = |i: u32, j: u32| {
                    let key = (i.min(j), i.max(j));
                    *mid.entry(key).or_insert_with(|| {
                        self.nodes
                            .push(0.5 * (self.nodes[i as usize] + self.nodes[j as usize]));
                        (self.nodes.len() - 1) as u32
                    })
                };
                let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
                tris.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            }
            self.triangles = tris;
        }
        self
    }

    /// Every node moved radially onto the unit sphere.
    pub fn projected_to_unit_sphere(mut self) -> Self {
        for x in &mut self.nodes {
            *x = x.normalize();
        }
        self
    }

    /// Read an OBJ file (`v x y z` and `f i j k ...` lines; polygons are fanned into
    /// triangles; `vt`/`vn` references and other statements are ignored). The surface
    /// must be closed and consistently oriented; it is re-oriented outward if its
    /// enclosed volume comes out negative.
    pub fn read_obj(path: &Path) -> Result<Self, MeshError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| MeshError::Io {
            path: p.clone(),
            source,
        })?;
        Self::parse_obj(&p, &text)
    }

    /// Parse OBJ text; `name` is used in messages.
    pub fn parse_obj(name: &str, text: &str) -> Result<Self, MeshError> {
        let err = |line: usize, reason: String| MeshError::Parse {
            path: name.to_string(),
            line,
            reason,
        };
        let mut nodes = Vec::new();
        let mut triangles = Vec::new();
        for (k, line) in text.lines().enumerate() {
            let mut it = line.split_whitespace();
            match it.next() {
                Some("v") => {
                    let c: Vec<f64> = it
                        .take(3)
                        .map(|s| {
                            s.parse::<f64>()
                                .map_err(|_| err(k + 1, format!("`{s}` is not a number")))
                        })
                        .collect::<Result<_, _>>()?;
                    if c.len() != 3 || c.iter().any(|v| !v.is_finite()) {
                        return Err(err(k + 1, "a vertex needs three finite coordinates".into()));
                    }
                    nodes.push(DVec3::new(c[0], c[1], c[2]));
                }
                Some("f") => {
                    let idx: Vec<u32> = it
                        .map(|s| {
                            let first = s.split('/').next().unwrap_or("");
                            let i: i64 = first
                                .parse()
                                .map_err(|_| err(k + 1, format!("`{s}` is not a vertex index")))?;
                            let n = nodes.len() as i64;
                            let i = if i < 0 { n + i } else { i - 1 };
                            if i < 0 || i >= n {
                                return Err(err(
                                    k + 1,
                                    format!("vertex index {first} is out of range (1..={n})"),
                                ));
                            }
                            Ok(i as u32)
                        })
                        .collect::<Result<_, _>>()?;
                    if idx.len() < 3 {
                        return Err(err(k + 1, "a face needs at least three vertices".into()));
                    }
                    for j in 1..idx.len() - 1 {
                        triangles.push([idx[0], idx[j], idx[j + 1]]);
                    }
                }
                _ => {}
            }
        }
        let mut m = Self { nodes, triangles };
        m.check_closed().map_err(|reason| MeshError::Invalid {
            path: name.to_string(),
            reason,
        })?;
        if crate::geometry::volume(&m.nodes, &m.triangles) < 0.0 {
            for t in &mut m.triangles {
                t.swap(1, 2);
            }
        }
        Ok(m)
    }

    /// OBJ text of this mesh.
    pub fn to_obj(&self) -> String {
        let mut s = String::from("# capflow membrane mesh\n");
        for x in &self.nodes {
            let _ = writeln!(s, "v {} {} {}", x.x, x.y, x.z);
        }
        for t in &self.triangles {
            let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        s
    }

    /// Every edge must be shared by exactly two triangles, traversed in opposite
    /// directions (closed, manifold, consistently oriented), and no triangle degenerate.
    pub fn check_closed(&self) -> Result<(), String> {
        if self.triangles.is_empty() {
            return Err("the mesh has no triangles".into());
        }
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for (k, t) in self.triangles.iter().enumerate() {
            if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
                return Err(format!("triangle {} repeats a vertex", k + 1));
            }
            let [a, b, c] = t.map(|i| self.nodes[i as usize]);
            let n = (b - a).cross(c - a);
            let scale = (b - a).length_squared().max((c - a).length_squared());
            if n.length() <= 1e-14 * scale || !n.is_finite() {
                return Err(format!("triangle {} has zero area", k + 1));
            }
            for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                if directed.insert(e, k).is_some() {
                    return Err(format!("edge {}-{} is used twice in the same direction (inconsistent orientation or a non-manifold edge)", e.0 + 1, e.1 + 1));
                }
            }
        }
        for &(a, b) in directed.keys() {
            if !directed.contains_key(&(b, a)) {
                return Err(format!(
                    "edge {}-{} has only one triangle: the surface is not closed",
                    a + 1,
                    b + 1
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_mesh_counts() {
        for n in 0..=5 {
            let m = Mesh::octahedron_sphere(n);
            assert_eq!(m.triangles.len(), 8 * 4usize.pow(n));
            assert_eq!(m.nodes.len(), 4 * 4usize.pow(n) + 2);
            m.check_closed().unwrap();
        }
        let m = Mesh::octahedron_sphere(5);
        assert_eq!((m.triangles.len(), m.nodes.len()), (8192, 4098));
        let ico = Mesh::icosahedron_sphere(3);
        assert_eq!((ico.triangles.len(), ico.nodes.len()), (1280, 642));
        ico.check_closed().unwrap();
    }

    #[test]
    fn obj_round_trip_and_errors() {
        let m = Mesh::icosahedron_sphere(1);
        let back = Mesh::parse_obj("m.obj", &m.to_obj()).unwrap();
        assert_eq!(back.triangles, m.triangles);
        for (a, b) in back.nodes.iter().zip(&m.nodes) {
            assert!((*a - *b).length() < 1e-15);
        }
        // A reversed mesh is turned outward.
        let mut rev = m.clone();
        rev.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        let fixed = Mesh::parse_obj("r.obj", &rev.to_obj()).unwrap();
        assert_eq!(fixed.triangles, m.triangles);
        // Errors name the line.
        let e = Mesh::parse_obj("bad.obj", "v 0 0 0\nv 1 0 x\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.obj: line 2"), "{e}");
        let e = Mesh::parse_obj("open.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not closed"), "{e}");
        let e = Mesh::parse_obj("idx.obj", "v 0 0 0\nf 1 2 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("out of range"), "{e}");
    }
}
