//! Initial states: the imposed flow's state at a site ([`imposed_state`]) and the
//! populations of a smooth flow state with their first-order non-equilibrium part
//! ([`smooth_state`]).

use crate::d3q19::{CS2, E, Q, W};
use capflow_core::glam::DVec3;
use capflow_core::FlowField;

/// The state (rho, u, grad u) of site x in the imposed flow `flow` whose origin is at
/// lattice position `origin`: its velocity and gradient, with the density that carries
/// the flow's steady pressure, rho = 1 + p / c_s^2, where for a linear flow u = G x the
/// steady Navier-Stokes equations need grad p = -rho G^2 x, i.e.
/// p = -x . (G^2 x) / 2 (for the planar flow of Eq. 3, G^2 = (s^2 - w^2) diag(1, 1, 0)).
pub fn imposed_state(
    flow: &dyn FlowField,
    origin: [f64; 3],
) -> impl Fn([usize; 3]) -> (f64, [f64; 3], [[f64; 3]; 3]) + '_ {
    move |[x, y, z]| {
        let r = DVec3::new(
            x as f64 - origin[0],
            y as f64 - origin[1],
            z as f64 - origin[2],
        );
        let g = flow.gradient(r, 0.0);
        let u = flow.velocity(r, 0.0);
        let p = -0.5 * r.dot(g * (g * r));
        (1.0 + p / CS2, u.to_array(), grad_rows(g))
    }
}

/// The populations of a smooth flow state to first order in the gradients: the
/// equilibrium (Eq. 18) plus the Chapman-Enskog non-equilibrium part
/// f1_i = -tau (d_t + e_i . grad) f_eq_i, which for an incompressible flow (d_t u =
/// -u . grad u - grad p / rho, the pressure terms cancelling) is, to O(u grad u),
///
/// f1_i = -tau+ w_i rho (3 e_i.G.e_i - tr G)
///        -tau- w_i rho (9 (e_i.u)(e_i.G.e_i) - 3 (u_a e_ib + e_ia u_b) G_ab),
///
/// with `grad[a][b] = G_ab = d u_b / d x_a` in lattice units: the even part (the viscous
/// stress) with the even relaxation time, the odd part (no mass, no momentum: it only
/// sets the third moment) with the odd one (the same for BGK). `factors` are the
/// multipliers of the two parts: (tau+, tau-) before collision, (tau+ - 1, tau- - 1)
/// after it (see [`crate::UniformBlock::initialise`]). The odd part is what makes the state of
/// a linear flow the lattice's own steady state to O(u grad u), not only to O(grad u):
/// a multi-block interface built from the even part alone sheds an error of that order.
#[inline]
pub fn smooth_state(
    rho: f64,
    u: [f64; 3],
    grad: &[[f64; 3]; 3],
    [even, odd]: [f64; 2],
) -> [f64; Q] {
    let g = grad;
    let trace = g[0][0] + g[1][1] + g[2][2];
    // e.G.e = e.S.e with S the symmetric part; (u_a e_b + e_a u_b) G_ab = e.v with
    // v_b = sum_a (u_a G_ab + G_ba u_a)
    let s = [
        [
            g[0][0],
            0.5 * (g[0][1] + g[1][0]),
            0.5 * (g[0][2] + g[2][0]),
        ],
        [0.0, g[1][1], 0.5 * (g[1][2] + g[2][1])],
        [0.0, 0.0, g[2][2]],
    ];
    let mut v = [0.0; 3];
    for (b, vb) in v.iter_mut().enumerate() {
        *vb = u[0] * (g[0][b] + g[b][0]) + u[1] * (g[1][b] + g[b][1]) + u[2] * (g[2][b] + g[b][2]);
    }
    let uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    let mut f = [0.0; Q];
    for (i, fi) in f.iter_mut().enumerate() {
        let e = E[i];
        let ef = e.map(|c| c as f64);
        let mut ege = 0.0;
        for a in 0..3 {
            if e[a] != 0 {
                ege += s[a][a];
                for b in a + 1..3 {
                    ege += 2.0 * ef[a] * ef[b] * s[a][b];
                }
            }
        }
        let eu = ef[0] * u[0] + ef[1] * u[1] + ef[2] * u[2];
        let ev = ef[0] * v[0] + ef[1] * v[1] + ef[2] * v[2];
        let plus = 3.0 * ege - trace;
        let minus = 9.0 * eu * ege - 3.0 * ev;
        let feq = 1.0 + 3.0 * eu + 4.5 * eu * eu - 1.5 * uu;
        *fi = W[i] * rho * (feq - even * plus - odd * minus);
    }
    f
}

/// grad[a][b] = d u_b / d x_a from a glam gradient with col(j)[i] = d u_i / d x_j.
pub(crate) fn grad_rows(g: capflow_core::glam::DMat3) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|a| [0, 1, 2].map(|b| g.col(a)[b]))
}
