//! What bounds a block along each axis ([`AxisBoundary`]): periodic, half-way
//! bounce-back walls (the pull's rule, in [`crate::block`]), Zou-He velocity faces
//! driven by an imposed flow (Zou & He 1997, in the D3Q19 form of Hecht & Harting 2010;
//! edges and corners set to the imposed state), or a multi-block interface. The face
//! rules here act on pulled populations, site by site (`face_site`) or population row
//! by population row (`zou_he_row`, the same bits).

use crate::d3q19::{equilibrium, CS2, E, OPP, Q, W};
use crate::init::grad_rows;
use crate::storage::Storage;
use capflow_core::glam::DVec3;
use capflow_core::FlowField;
use std::cell::RefCell;

/// What bounds the block along one axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AxisBoundary {
    /// Periodic.
    Periodic,
    /// Half-way bounce-back walls at -1/2 and n - 1/2, moving with velocities `lo`, `hi`
    /// (lattice units; a wall velocity normal to the wall is not allowed).
    Walls {
        /// Velocity of the wall at -1/2.
        lo: [f64; 3],
        /// Velocity of the wall at n - 1/2.
        hi: [f64; 3],
    },
    /// Zou-He velocity faces (Zou & He 1997, in the D3Q19 form of Hecht & Harting 2010)
    /// on the first and last sites, driven by the block's imposed flow
    /// ([`crate::UniformBlock::with_imposed_flow`]); the seed's boundary, Eq. (3) on all faces.
    Velocity,
    /// Faces whose sites a multi-block solver overwrites after every step (the fine
    /// block's interface): the step does not update the rows on these faces (they keep
    /// stale values until overwritten) and pulls across them with periodic wrap-around,
    /// the wrapped values landing on the face sites only.
    Interface,
}

/// The imposed flow that drives the `Velocity` faces, with the lattice position of the
/// flow's origin.
pub(crate) struct Imposed {
    pub(crate) flow: Box<dyn FlowField>,
    pub(crate) origin: [f64; 3],
}

impl Imposed {
    /// Site `p`'s position relative to the flow's origin.
    #[inline]
    pub(crate) fn position(&self, p: [usize; 3]) -> DVec3 {
        DVec3::new(
            p[0] as f64 - self.origin[0],
            p[1] as f64 - self.origin[1],
            p[2] as f64 - self.origin[2],
        )
    }
}

impl std::fmt::Debug for Imposed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Imposed")
            .field("flow", &self.flow)
            .field("origin", &self.origin)
            .finish()
    }
}

thread_local! {
    /// The prescribed velocities of a face row's sites (scratch).
    static FACE_U: RefCell<Vec<[f64; 3]>> = const { RefCell::new(Vec::new()) };
}

/// Rebuild the populations of the `Velocity`-face sites of row (y, z), after pulling and
/// before collision (`row`: the pulled rows, population i of site x at `i nx + x`).
///
/// - A site on one face: Zou-He. With n the inward normal, the density follows from
///   the known populations, rho = (sum_{e.n = 0} f + 2 sum_{e.n < 0} f) / (1 - u.n); the
///   unknown (incoming) populations are their opposites plus the equilibrium difference,
///   f_i = f_opp + 2 w_i rho (e_i . u) / c_s^2, and for the diagonal ones minus the
///   transverse-momentum correction sum_t e_it N_t, N_t = (1/2) sum_{e.n = 0} f e_t - rho u_t / 3,
///   which makes the site's momentum exactly rho u.
/// - A site on an edge or corner (two or three faces): Zou-He is under-determined there
///   (populations along the edge are "buried"). The site is set to the imposed state,
///   f = f_eq(rho, u) + f_neq(rho, grad u) with the pre-collision first-order
///   non-equilibrium part -tau w_i rho Q_i : grad u / c_s^2 (the flow's gradient is known),
///   and rho taken from the neighbouring site one step inward along every face normal
///   (density is unchanged by collision, so the previous step's populations give it).
#[allow(clippy::too_many_arguments)]
pub(crate) fn velocity_faces<S: Storage>(
    row: &mut [f64],
    src: &[S],
    bounds: [AxisBoundary; 3],
    [nx, ny, nz]: [usize; 3],
    y: usize,
    z: usize,
    im: &Imposed,
    time: f64,
    tau: f64,
) {
    let dims = [nx, ny, nz];
    let face = |axis: usize, c: usize| -> i32 {
        if bounds[axis] != AxisBoundary::Velocity {
            0
        } else if c == 0 {
            1
        } else if c == dims[axis] - 1 {
            -1
        } else {
            0
        }
    };
    let (fy, fz) = (face(1, y), face(2, z));
    // the whole row on a y or z face, else only its two ends on the x faces
    let stride = if fy != 0 || fz != 0 {
        1
    } else if bounds[0] == AxisBoundary::Velocity {
        nx - 1
    } else {
        return;
    };
    let row = &mut row[..Q * nx];
    // a row on one y or z face: its sites off the x faces by Zou-He along the row (the
    // same operations per site as `zou_he`), the others one by one below
    let x_faces = bounds[0] == AxisBoundary::Velocity;
    let (x0, x1) = if x_faces { (1, nx - 1) } else { (0, nx) };
    let single = (fy == 0) != (fz == 0);
    if single && x1 > x0 {
        let (axis, sign) = if fy != 0 { (1, fy) } else { (2, fz) };
        FACE_U.with(|u| {
            let mut u = u.borrow_mut();
            u.clear();
            u.extend((x0..x1).map(|x| im.flow.velocity(im.position([x, y, z]), time).to_array()));
            zou_he_row(row, nx, x0, axis, sign, &u);
        });
    }
    for x in (0..nx).step_by(stride) {
        let normals = [face(0, x), fy, fz];
        if normals.iter().all(|&s| s == 0) || (single && (x0..x1).contains(&x)) {
            continue;
        }
        let mut f = [0.0; Q];
        for i in 0..Q {
            f[i] = row[i * nx + x];
        }
        face_site(&mut f, [x, y, z], normals, im, time, tau, |nb| {
            site_density(src, [nx, ny], nb)
        });
        for i in 0..Q {
            row[i * nx + x] = f[i];
        }
    }
}

/// The rule of [`velocity_faces`] for one site with face normals `normals` (nonzero on
/// at least one axis), applied to its pulled populations `f`; `inward_rho(nb)` is the
/// density of site `nb` before the step (asked for on edges and corners only).
pub(crate) fn face_site(
    f: &mut [f64; Q],
    [x, y, z]: [usize; 3],
    normals: [i32; 3],
    im: &Imposed,
    time: f64,
    tau: f64,
    inward_rho: impl FnOnce([usize; 3]) -> f64,
) {
    let count = normals.iter().filter(|&&s| s != 0).count();
    let r = im.position([x, y, z]);
    let u = im.flow.velocity(r, time).to_array();
    if count == 1 {
        let axis = normals.iter().position(|&s| s != 0).unwrap_or(0);
        zou_he(f, axis, normals[axis], u);
    } else {
        // density of the inward neighbour
        let nb = [0, 1, 2].map(|a| (([x, y, z][a] as i64) + normals[a] as i64) as usize);
        let rho = inward_rho(nb);
        let grad = grad_rows(im.flow.gradient(r, time));
        for i in 0..Q {
            let e = E[i].map(|v| v as f64);
            let mut qg = 0.0;
            for a in 0..3 {
                for b in 0..3 {
                    qg += (e[a] * e[b] - if a == b { CS2 } else { 0.0 }) * grad[a][b];
                }
            }
            f[i] = equilibrium(i, rho, u) - tau * W[i] * rho * qg / CS2;
        }
    }
}

/// The density of site `nb` of a two-array block's populations `src` (rows of `nx`,
/// planes of `ny` rows), summed in the order of the populations.
pub(crate) fn site_density<S: Storage>(src: &[S], [nx, ny]: [usize; 2], nb: [usize; 3]) -> f64 {
    let mut rho = 0.0;
    for i in 0..Q {
        rho += src[((nb[2] * Q + i) * ny + nb[1]) * nx + nb[0]].load(W[i]);
    }
    rho
}

/// Zou-He reconstruction of the incoming populations at a face site with inward normal
/// `sign` along `axis`, for the prescribed velocity `u`.
pub(crate) fn zou_he(f: &mut [f64; Q], axis: usize, sign: i32, u: [f64; 3]) {
    // one copy per face, so that the velocity set's tests fold away
    match (axis, sign > 0) {
        (0, true) => zou_he_on::<0, 1>(f, u),
        (0, false) => zou_he_on::<0, -1>(f, u),
        (1, true) => zou_he_on::<1, 1>(f, u),
        (1, false) => zou_he_on::<1, -1>(f, u),
        (2, true) => zou_he_on::<2, 1>(f, u),
        _ => zou_he_on::<2, -1>(f, u),
    }
}

/// The populations of a face with inward normal `sign` along `axis`, each set in
/// ascending order: those parallel to the face (e.n = 0, the rest population first),
/// the outgoing ones (e.n < 0) and the incoming ones (e.n > 0, the unknowns).
const fn face_sets(axis: usize, sign: i32) -> ([usize; 9], [usize; 5], [usize; 5]) {
    let (mut zero, mut out, mut inc) = ([0; 9], [0; 5], [0; 5]);
    let (mut a, mut b, mut c) = (0, 0, 0);
    let mut i = 0;
    while i < Q {
        let d = E[i][axis] * sign;
        if d == 0 {
            zero[a] = i;
            a += 1;
        } else if d < 0 {
            out[b] = i;
            b += 1;
        } else {
            inc[c] = i;
            c += 1;
        }
        i += 1;
    }
    (zero, out, inc)
}

/// The populations that Zou-He rebuilds on the face with inward normal `sign` along
/// `axis` (those with e.n > 0), in ascending order (a table built at compile time).
#[inline]
pub(crate) fn incoming(axis: usize, sign: i32) -> [usize; 5] {
    const SETS: [[[usize; 5]; 2]; 3] = {
        let mut t = [[[0; 5]; 2]; 3];
        let mut a = 0;
        while a < 3 {
            t[a][0] = face_sets(a, -1).2;
            t[a][1] = face_sets(a, 1).2;
            a += 1;
        }
        t
    };
    SETS[axis][usize::from(sign > 0)]
}

/// [`zou_he`] on the face with inward normal `SIGN` along `AXIS`, its sums over the
/// face's population sets (compile-time lists, each in ascending order).
#[inline(always)]
fn zou_he_on<const AXIS: usize, const SIGN: i32>(f: &mut [f64; Q], u: [f64; 3]) {
    let (zero, out, inc) = const { face_sets(AXIS, SIGN) };
    let (mut s0, mut sout) = (0.0, 0.0);
    for i in zero {
        s0 += f[i];
    }
    for i in out {
        sout += f[i];
    }
    let rho = (s0 + 2.0 * sout) / (1.0 - u[AXIS] * SIGN as f64);
    let mut nt = [0.0; 3];
    for t in 0..3 {
        if t != AXIS {
            let m: f64 = zero.iter().map(|&i| f[i] * E[i][t] as f64).sum();
            nt[t] = 0.5 * m - rho * u[t] / 3.0;
        }
    }
    for i in inc {
        let e = E[i].map(|v| v as f64);
        let eu = e[0] * u[0] + e[1] * u[1] + e[2] * u[2];
        f[i] = f[OPP[i]] + 6.0 * W[i] * rho * eu;
        for t in 0..3 {
            if t != AXIS {
                f[i] -= e[t] * nt[t];
            }
        }
    }
}

/// [`zou_he`] on the sites `x0..x0 + u.len()` of a row of pulled populations
/// (population `i` of site `x` at `f[i * nx + x]`), all on the face with inward normal
/// `sign` along `axis`, with prescribed velocities `u`: each site by [`zou_he`]'s own
/// rule (the same bits), its known populations read from the rows and its unknowns
/// written back.
pub(crate) fn zou_he_row(
    f: &mut [f64],
    nx: usize,
    x0: usize,
    axis: usize,
    sign: i32,
    u: &[[f64; 3]],
) {
    match (axis, sign > 0) {
        (0, true) => zou_he_row_on::<0, 1>(f, nx, x0, u),
        (0, false) => zou_he_row_on::<0, -1>(f, nx, x0, u),
        (1, true) => zou_he_row_on::<1, 1>(f, nx, x0, u),
        (1, false) => zou_he_row_on::<1, -1>(f, nx, x0, u),
        (2, true) => zou_he_row_on::<2, 1>(f, nx, x0, u),
        _ => zou_he_row_on::<2, -1>(f, nx, x0, u),
    }
}

/// [`zou_he_row`] on the face with inward normal `SIGN` along `AXIS`. One pass over the
/// sites, each one's sums in registers: the population-row-by-row form this replaced
/// (a pass per population over buffers of sums) cost about as much per face site as a
/// whole bulk update.
fn zou_he_row_on<const AXIS: usize, const SIGN: i32>(
    f: &mut [f64],
    nx: usize,
    x0: usize,
    u: &[[f64; 3]],
) {
    let (_, _, inc) = const { face_sets(AXIS, SIGN) };
    assert!(Q * nx <= f.len() && x0 + u.len() <= nx);
    for (k, u) in u.iter().enumerate() {
        let x = x0 + k;
        let mut site: [f64; Q] = std::array::from_fn(|i| f[i * nx + x]);
        zou_he_on::<AXIS, SIGN>(&mut site, *u);
        for i in inc {
            f[i * nx + x] = site[i];
        }
    }
}

/// The velocity of the wall crossed when pulling from coordinate `s` of an axis of `n`
/// sites, or `None` when `s` is inside (or the axis is periodic).
#[inline]
pub(crate) fn outside(b: AxisBoundary, s: isize, n: usize) -> Option<[f64; 3]> {
    match b {
        AxisBoundary::Walls { lo, .. } if s < 0 => Some(lo),
        AxisBoundary::Walls { hi, .. } if s >= n as isize => Some(hi),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `zou_he_row` gives each site `zou_he`'s bits, on all six faces (the x faces
    /// included, which the in-place block sets along a column of rows): the row form is
    /// what both blocks run, the per-site form what their x faces, edges and corners
    /// run. Fails if the row form's order of operations strays from the per-site one's.
    #[test]
    fn the_row_form_is_the_site_form() {
        let (nx, x0, n) = (11, 2, 7);
        let value = |i: usize, x: usize| ((i * 37 + x * 11) % 23) as f64 / 23.0 * 0.1 + W[i];
        let velocity = |k: usize| {
            let h = |a: usize| ((k * 5 + a * 7) % 13) as f64 / 13.0 - 0.5;
            [0.03 * h(0), 0.03 * h(1), 0.03 * h(2)]
        };
        let u: Vec<[f64; 3]> = (0..n).map(velocity).collect();
        for axis in 0..3 {
            for sign in [1, -1] {
                let mut rows: Vec<f64> = (0..Q * nx).map(|j| value(j / nx, j % nx)).collect();
                let before = rows.clone();
                zou_he_row(&mut rows, nx, x0, axis, sign, &u);
                for x in 0..nx {
                    let mut f: [f64; Q] = std::array::from_fn(|i| before[i * nx + x]);
                    if (x0..x0 + n).contains(&x) {
                        zou_he(&mut f, axis, sign, u[x - x0]);
                    }
                    for i in 0..Q {
                        assert_eq!(
                            rows[i * nx + x].to_bits(),
                            f[i].to_bits(),
                            "axis {axis} sign {sign} site {x} population {i}"
                        );
                    }
                }
            }
        }
    }
}
