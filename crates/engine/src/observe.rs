//! What a run records: the shape measures of the seed (Eq. 28, Fig. 1) sampled in
//! time, with theta and phi unwrapped so that tumbling shows as a steady fall of theta,
//! and the capsule's intrinsic viscosity (Eq. 39) from the membrane's stresslet.
//!
//! ## The intrinsic viscosity from the membrane forces
//!
//! For a particle whose inner fluid has the outer fluid's viscosity (the seed's
//! lambda = 1), the particle stress of a dilute suspension (Batchelor 1970) is
//! n S with the stresslet S_ij = sym of the integral over the membrane of
//! -x_i q_j dA, q the force per area the membrane exerts on the fluid (the velocity
//! terms of Batchelor's integral cancel when the viscosities are equal). On the mesh,
//! q dA is the nodal force F_n that the immersed boundary spreads, so
//! S_ij = -sum_n (x_i F_j + x_j F_i) / 2 with x about the centroid (the forces sum to
//! zero and exert no torque, so the origin and the antisymmetric part drop out).
//! The seed's Eq. (39) with eta_eff = sigma_12 / (2 e_12) and e_12 = s for the flow
//! u1 = (s + w) x2, u2 = (s - w) x1 gives, per unit volume fraction,
//! \[eta\] = S_12 / (2 mu s V0), V0 the capsule's initial volume. A rigid sphere has
//! S_12 = 5 mu V s (Einstein): \[eta\] = 5/2; the shear viscosity is even in the shear
//! rate, so a stiff capsule departs from 5/2 at second order in the capillary number.

use crate::capsule::Capsule;
use capflow_core::glam::DVec3;
use capflow_membrane::geometry::area;
use std::f64::consts::PI;

/// Columns of timeseries.csv, in order.
pub const COLUMNS: [&str; NCOL] = [
    "step",
    "T",
    "D_xy",
    "theta",
    "phi",
    "L",
    "B",
    "W",
    "volume_rel",
    "area_rel",
    "max_mach",
    "roughness",
    "volume_flux",
    "eta",
    "min_angle",
    "max_area_change",
];

/// Number of columns of a [`Sample`].
pub const NCOL: usize = 16;

/// One row of the time series. Lengths in units of R0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Step number.
    pub step: u64,
    /// Time in the seed's unit 1/(2s).
    pub t: f64,
    /// Taylor deformation in the flow plane, Eq. (28).
    pub d_xy: f64,
    /// Inclination of the major axis from x1, unwrapped (radians).
    pub theta: f64,
    /// Tank-treading phase of the marker node, unwrapped (radians).
    pub phi: f64,
    /// Semi-major axis in the flow plane / R0.
    pub l: f64,
    /// Semi-minor axis in the flow plane / R0.
    pub b: f64,
    /// Semi-axis along the vorticity / R0.
    pub w: f64,
    /// Enclosed volume / initial volume.
    pub volume_rel: f64,
    /// Surface area / initial area.
    pub area_rel: f64,
    /// Largest Mach number in the fluid.
    pub max_mach: f64,
    /// Median over the nodes of |x - mean of its neighbours| / R0 (the "umbrella"
    /// Laplacian): a smooth surface keeps it near its initial value (about h^2 / (2 R)
    /// for edge length h); wrinkles of a membrane under compression (Lac et al. 2004)
    /// make it grow while the shape stays steady.
    pub roughness: f64,
    /// The flux of the interpolated velocity through the membrane, (dV/dT) / V0 for
    /// the surface at the last step's start moving with that step's interpolated
    /// node velocities ([`volume_rate`]): what the volume would do under exact time
    /// integration.
    /// It is zero for a divergence-free field interpolated without error, so it
    /// measures the interpolated field's divergence at the membrane; the difference
    /// between the slope of `volume_rel` and this column is the advection scheme's
    /// share of the drift.
    pub volume_flux: f64,
    /// The intrinsic viscosity \[eta\] of Eq. (39) from the membrane's stresslet
    /// (the module docs): 5/2 for a rigid sphere.
    pub eta: f64,
    /// The smallest interior angle of any element, in degrees (60 for an equilateral
    /// mesh; the seed's octahedral refinement starts at 45): mesh quality.
    pub min_angle: f64,
    /// The largest |A_e / A_e0 - 1| of any element's area against its reference: how
    /// far the most stretched or compressed element has gone.
    pub max_area_change: f64,
}

impl Sample {
    /// The row as numbers, in [`COLUMNS`] order.
    pub fn values(&self) -> [f64; NCOL] {
        [
            self.step as f64,
            self.t,
            self.d_xy,
            self.theta,
            self.phi,
            self.l,
            self.b,
            self.w,
            self.volume_rel,
            self.area_rel,
            self.max_mach,
            self.roughness,
            self.volume_flux,
            self.eta,
            self.min_angle,
            self.max_area_change,
        ]
    }

    /// The inverse of [`Sample::values`].
    pub fn from_values(v: [f64; NCOL]) -> Self {
        Self {
            step: v[0] as u64,
            t: v[1],
            d_xy: v[2],
            theta: v[3],
            phi: v[4],
            l: v[5],
            b: v[6],
            w: v[7],
            volume_rel: v[8],
            area_rel: v[9],
            max_mach: v[10],
            roughness: v[11],
            volume_flux: v[12],
            eta: v[13],
            min_angle: v[14],
            max_area_change: v[15],
        }
    }
}

/// The distinct neighbours of every node of a triangle mesh, as compressed rows.
fn neighbours(nodes: usize, tris: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>) {
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); nodes];
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            adj[a as usize].push(b);
            adj[b as usize].push(a);
        }
    }
    let mut start = Vec::with_capacity(nodes + 1);
    let mut list = Vec::new();
    start.push(0);
    for mut a in adj {
        a.sort_unstable();
        a.dedup();
        list.extend(a);
        start.push(list.len() as u32);
    }
    (start, list)
}

/// dV/dt of the closed triangulated surface with nodes `x` moving with velocities `u`:
/// exact for the piecewise-linear surface, from V = sum over triangles of
/// x_a . (x_b x x_c) / 6, so
/// dV/dt = sum of (u_a . (x_b x x_c) + u_b . (x_c x x_a) + u_c . (x_a x x_b)) / 6.
/// Positions are taken about the first node, which leaves a closed surface's rate
/// unchanged and keeps the products small.
pub fn volume_rate(x: &[DVec3], tris: &[[u32; 3]], u: &[DVec3]) -> f64 {
    let o = x.first().copied().unwrap_or(DVec3::ZERO);
    tris.iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| i as usize);
            let (xa, xb, xc) = (x[a] - o, x[b] - o, x[c] - o);
            u[a].dot(xb.cross(xc)) + u[b].dot(xc.cross(xa)) + u[c].dot(xa.cross(xb))
        })
        .sum::<f64>()
        / 6.0
}

/// The stresslet S_ij = -sum_n (x_i F_j + x_j F_i) / 2 of nodal forces `f` (exerted
/// on the fluid) at positions `x`, taken about the positions' mean (the module docs).
pub fn stresslet(x: &[DVec3], f: &[DVec3]) -> [[f64; 3]; 3] {
    let c = x.iter().sum::<DVec3>() / x.len().max(1) as f64;
    let mut s = [[0.0; 3]; 3];
    for (p, q) in x.iter().zip(f) {
        let (r, q) = ((*p - c).to_array(), q.to_array());
        for (i, row) in s.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v -= 0.5 * (r[i] * q[j] + r[j] * q[i]);
            }
        }
    }
    s
}

/// The smallest interior angle (degrees) of the triangles `tris` on nodes `x`.
pub fn min_angle(x: &[DVec3], tris: &[[u32; 3]]) -> f64 {
    let mut lo = f64::INFINITY;
    for t in tris {
        let p = t.map(|i| x[i as usize]);
        for k in 0..3 {
            let (a, b) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
            let cos = a.dot(b) / (a.length() * b.length());
            // a NaN (a degenerate element) is the worst angle
            let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
            lo = if angle.is_nan() {
                f64::NAN
            } else {
                lo.min(angle)
            };
            if lo.is_nan() {
                return lo;
            }
        }
    }
    lo
}

/// `x` moved by a multiple of `period` to lie within half a period of `reference`.
pub fn unwrap_near(x: f64, reference: f64, period: f64) -> f64 {
    x - period * ((x - reference) / period).round()
}

/// Samples a capsule's shape, keeping the unwrapping state between samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Observer {
    /// R0, to make lengths dimensionless.
    pub r0: f64,
    /// Initial enclosed volume.
    pub volume0: f64,
    /// Initial surface area.
    pub area0: f64,
    /// Last unwrapped theta (the reference of the next sample).
    pub theta: f64,
    /// Last unwrapped phi.
    pub phi: f64,
    /// The viscous stress of the imposed strain, 2 mu s, in the units of the capsule's
    /// forces and positions (the fluid's): \[eta\] = S_12 / (2 mu s V0).
    pub viscous_stress: f64,
    /// The rows so far.
    pub samples: Vec<Sample>,
    /// Each node's neighbours (compressed rows), for the roughness.
    neighbours: (Vec<u32>, Vec<u32>),
}

/// Below this D_xy the in-plane axes are not resolved and theta keeps its last value.
const ISOTROPIC: f64 = 1e-6;

impl Observer {
    /// An observer of `capsule` (at its initial shape) with radius `r0`. Theta starts
    /// from `theta0` (the scenario's initial inclination), which also fixes the branch
    /// of theta while the capsule is still a sphere. `viscous_stress` is 2 mu s, the
    /// fluid's dynamic viscosity times twice the flow's strain rate e_12, in the fluid's
    /// units, for [`Sample::eta`].
    pub fn new(capsule: &Capsule, r0: f64, theta0: f64, viscous_stress: f64) -> Self {
        let m = capsule.measures();
        Self {
            r0,
            volume0: m.volume,
            area0: area(&capsule.positions, capsule.triangles()),
            theta: theta0,
            phi: 0.0,
            viscous_stress,
            samples: Vec::new(),
            neighbours: neighbours(capsule.positions.len(), capsule.triangles()),
        }
    }

    /// The median umbrella distance of the nodes over R0 (see [`Sample::roughness`]).
    pub fn roughness(&self, x: &[DVec3]) -> f64 {
        let (start, list) = &self.neighbours;
        let mut d: Vec<f64> = (0..x.len())
            .map(|i| {
                let nb = &list[start[i] as usize..start[i + 1] as usize];
                let mean =
                    nb.iter().map(|&j| x[j as usize]).sum::<DVec3>() / nb.len().max(1) as f64;
                (x[i] - mean).length()
            })
            .collect();
        d.sort_by(f64::total_cmp);
        d.get(d.len() / 2).copied().unwrap_or(0.0) / self.r0
    }

    /// Record the capsule's state at `step`, time `t`, with the fluid's `max_mach`;
    /// `t_per_time` converts the fluid's time to the sample's (the seed's T per unit of
    /// lattice time, for [`Sample::volume_flux`]).
    pub fn sample(
        &mut self,
        capsule: &Capsule,
        step: u64,
        t: f64,
        max_mach: f64,
        t_per_time: f64,
    ) -> Sample {
        let m = capsule.measures();
        if m.d_xy > ISOTROPIC {
            self.theta = unwrap_near(m.theta, self.theta, PI);
        }
        let phase = m.phase(capsule.positions[capsule.marker]);
        self.phi = unwrap_near(phase, self.phi, 2.0 * PI);
        let s = Sample {
            step,
            t,
            d_xy: m.d_xy,
            theta: self.theta,
            phi: self.phi,
            l: m.l / self.r0,
            b: m.b / self.r0,
            w: m.w / self.r0,
            volume_rel: m.volume / self.volume0,
            area_rel: area(&capsule.positions, capsule.triangles()) / self.area0,
            max_mach,
            roughness: self.roughness(&capsule.positions),
            volume_flux: volume_rate(
                capsule.start_positions(),
                capsule.triangles(),
                capsule.velocities(),
            ) / (self.volume0 * t_per_time),
            eta: stresslet(capsule.start_positions(), capsule.forces())[0][1]
                / (self.viscous_stress * self.volume0),
            min_angle: min_angle(&capsule.positions, capsule.triangles()),
            max_area_change: capsule
                .element_stretches()
                .iter()
                .map(|(l1, l2)| (l1 * l2 - 1.0).abs())
                .fold(0.0, |a: f64, v| {
                    if v.is_nan() || a.is_nan() {
                        f64::NAN
                    } else {
                        a.max(v)
                    }
                }),
        };
        self.samples.push(s);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn volume_rate_is_the_derivative_of_the_volume() {
        use capflow_membrane::geometry::volume;
        use capflow_membrane::Mesh;
        let m = Mesh::octahedron_sphere(3).shaped(5.0, 0.8, 1.1, 0.4);
        let x = &m.nodes;
        // a smooth non-linear, non-solenoidal field
        let u: Vec<DVec3> = x
            .iter()
            .map(|p| {
                DVec3::new(
                    p.y * p.z + 0.3 * p.x,
                    (0.2 * p.x).sin() - p.y * p.y * 0.01,
                    p.x,
                )
            })
            .collect();
        let h = 1e-6;
        let moved =
            |sgn: f64| -> Vec<DVec3> { x.iter().zip(&u).map(|(p, v)| *p + sgn * h * *v).collect() };
        let fd =
            (volume(&moved(1.0), &m.triangles) - volume(&moved(-1.0), &m.triangles)) / (2.0 * h);
        let rate = volume_rate(x, &m.triangles, &u);
        assert!(
            (rate - fd).abs() < 1e-6 * fd.abs().max(1.0),
            "{rate} vs {fd}"
        );
        // a rigid motion and a linear trace-free field keep the volume exactly
        let w: Vec<DVec3> = x
            .iter()
            .map(|p| DVec3::new(0.7 * p.y + 1.0, -0.2 * p.x, 0.5))
            .collect();
        assert!(volume_rate(x, &m.triangles, &w).abs() < 1e-9 * volume(x, &m.triangles));
    }

    /// The stresslet's algebra on the mesh's nodes: a radial pull (a uniformly tense
    /// sphere) is isotropic, with trace -sum x . F and no shear part; forces that sum
    /// to zero give the same stresslet wherever the origin is; and the force pattern
    /// of a membrane resisting the strain e_12 > 0 (F = -k (x2, x1, 0)) has
    /// S_12 = k sum (x1^2 + x2^2) / 2 > 0 (the sign of a particle that thickens the
    /// suspension).
    #[test]
    fn the_stresslet_of_simple_force_patterns() {
        use capflow_membrane::Mesh;
        let m = Mesh::octahedron_sphere(3).shaped(4.0, 1.0, 1.0, 0.0);
        let c = m.nodes.iter().sum::<DVec3>() / m.nodes.len() as f64;
        let radial: Vec<DVec3> = m.nodes.iter().map(|x| -0.3 * (*x - c)).collect();
        let s = stresslet(&m.nodes, &radial);
        let virial: f64 = m
            .nodes
            .iter()
            .zip(&radial)
            .map(|(x, f)| (*x - c).dot(*f))
            .sum();
        let trace = s[0][0] + s[1][1] + s[2][2];
        assert!(
            (trace + virial).abs() < 1e-12 * virial.abs(),
            "{trace} vs {virial}"
        );
        for (i, row) in s.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if i != j {
                    assert!(v.abs() < 1e-9 * trace.abs(), "S_{i}{j} = {v}");
                }
            }
        }
        let k = 0.02;
        let strain: Vec<DVec3> = m
            .nodes
            .iter()
            .map(|x| {
                let r = *x - c;
                -k * DVec3::new(r.y, r.x, 0.0)
            })
            .collect();
        let s = stresslet(&m.nodes, &strain);
        let want: f64 = m
            .nodes
            .iter()
            .map(|x| {
                let r = *x - c;
                0.5 * k * (r.x * r.x + r.y * r.y)
            })
            .sum();
        assert!(want > 0.0 && (s[0][1] - want).abs() < 1e-12 * want);
        assert_eq!(s[0][1], s[1][0]);
        let shifted: Vec<DVec3> = m
            .nodes
            .iter()
            .map(|x| *x + DVec3::new(7.0, -3.0, 2.0))
            .collect();
        let t = stresslet(&shifted, &strain);
        assert!((t[0][1] - s[0][1]).abs() < 1e-12 * want);
    }

    #[test]
    fn unwrapping_follows_a_steady_rotation() {
        // theta falling steadily, reported modulo pi in (-pi/2, pi/2]
        let mut prev = 0.3;
        for k in 1..200 {
            let truth = 0.3 - 0.05 * k as f64;
            let mut wrapped = truth.rem_euclid(PI);
            if wrapped > PI / 2.0 {
                wrapped -= PI;
            }
            prev = unwrap_near(wrapped, prev, PI);
            assert!((prev - truth).abs() < 1e-12, "{prev} vs {truth}");
        }
    }
}
