//! The D3Q19 velocity set in the seed's order (Eq. 17) and its weights (after Eq. 18).

/// Number of discrete velocities.
pub const Q: usize = 19;

/// Discrete velocities e_i, in the order of the seed's Eq. (17).
pub const E: [[i32; 3]; Q] = [
    [0, 0, 0],
    [1, 0, 0],
    [-1, 0, 0],
    [0, 1, 0],
    [0, -1, 0],
    [0, 0, 1],
    [0, 0, -1],
    [1, 1, 0],
    [1, -1, 0],
    [-1, 1, 0],
    [-1, -1, 0],
    [1, 0, 1],
    [-1, 0, 1],
    [1, 0, -1],
    [-1, 0, -1],
    [0, 1, 1],
    [0, 1, -1],
    [0, -1, 1],
    [0, -1, -1],
];

/// Weights w_i: 1/3 at rest, 1/18 along the axes, 1/36 along the diagonals.
pub const W: [f64; Q] = [
    1.0 / 3.0,
    1.0 / 18.0,
    1.0 / 18.0,
    1.0 / 18.0,
    1.0 / 18.0,
    1.0 / 18.0,
    1.0 / 18.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
    1.0 / 36.0,
];

/// The opposite velocity: `E[OPP[i]] = -E[i]`.
pub const OPP: [usize; Q] = [
    0, 2, 1, 4, 3, 6, 5, 10, 9, 8, 7, 14, 13, 12, 11, 18, 17, 16, 15,
];

/// Speed of sound squared, c_s^2 = 1/3 (lattice units).
pub const CS2: f64 = 1.0 / 3.0;

/// Equilibrium of Eq. (18): w_i rho (1 + e.u/cs2 + (e.u)^2/(2 cs2^2) - u^2/(2 cs2)).
#[inline(always)]
pub fn equilibrium(i: usize, rho: f64, u: [f64; 3]) -> f64 {
    let e = E[i];
    let eu = e[0] as f64 * u[0] + e[1] as f64 * u[1] + e[2] as f64 * u[2];
    let uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    W[i] * rho * (1.0 + 3.0 * eu + 4.5 * eu * eu - 1.5 * uu)
}

/// Every population's equilibrium at once: `equilibrium(i, rho, u)` for i in 0..Q, bit
/// for bit, with u.u computed once and each e_i.u summed from its nonzero components
/// only (adding or subtracting the components exactly as the full sum does; a zero
/// product it leaves out changes at most the sign of a zero e_i.u, which no equilibrium
/// sees: 1 + 3 (+-0) + 4.5 (+-0)^2 = 1).
#[inline]
pub fn equilibria(rho: f64, u: [f64; 3]) -> [f64; Q] {
    let uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    let [x, y, z] = u;
    // e_i.u in the velocity set's order (E)
    let eu = [
        0.0,
        x,
        -x,
        y,
        -y,
        z,
        -z,
        x + y,
        x - y,
        -x + y,
        -x - y,
        x + z,
        -x + z,
        x - z,
        -x - z,
        y + z,
        y - z,
        -y + z,
        -y - z,
    ];
    std::array::from_fn(|i| {
        let eu = eu[i];
        W[i] * rho * (1.0 + 3.0 * eu + 4.5 * eu * eu - 1.5 * uu)
    })
}

/// Density and momentum of the populations `f`: rho = sum_i f_i and m = sum_i f_i e_i,
/// each summed over i in order from 0.0, bit for bit the plain sums over all 19 terms
/// (the terms with e_ia = 0 add a signed zero, which changes no sum that starts at +0.0,
/// and f_i e_ia is exactly +-f_i), written out so that no product or conversion is left.
#[inline(always)]
pub fn density_momentum(f: &[f64; Q]) -> (f64, [f64; 3]) {
    let [f0, f1, f2, f3, f4, f5, f6, f7, f8, f9, f10, f11, f12, f13, f14, f15, f16, f17, f18] = *f;
    let rho = 0.0
        + f0
        + f1
        + f2
        + f3
        + f4
        + f5
        + f6
        + f7
        + f8
        + f9
        + f10
        + f11
        + f12
        + f13
        + f14
        + f15
        + f16
        + f17
        + f18;
    let mx = 0.0 + f1 - f2 + f7 + f8 - f9 - f10 + f11 - f12 + f13 - f14;
    let my = 0.0 + f3 - f4 + f7 - f8 + f9 - f10 + f15 + f16 - f17 - f18;
    let mz = 0.0 + f5 - f6 + f11 + f12 - f13 - f14 + f15 - f16 + f17 - f18;
    (rho, [mx, my, mz])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `density_momentum` gives the plain sums' bits (every term, in order, from 0.0),
    /// signed zeros included.
    #[test]
    fn density_momentum_is_the_plain_sum_bit_for_bit() {
        let plain = |f: &[f64; Q]| {
            let (mut rho, mut m) = (0.0, [0.0; 3]);
            for (i, fi) in f.iter().enumerate() {
                rho += fi;
                for a in 0..3 {
                    m[a] += fi * E[i][a] as f64;
                }
            }
            (rho, m)
        };
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let values = [0.0, -0.0, 1.0 / 3.0, 1.0 / 18.0, -1e-3, 2.5e-17, 0.0277];
        for _ in 0..20_000 {
            let f: [f64; Q] = std::array::from_fn(|_| {
                let r = next();
                if r % 3 == 0 {
                    values[(r >> 8) as usize % values.len()]
                } else {
                    (r >> 11) as f64 / (1u64 << 53) as f64 * 0.1 - 0.01
                }
            });
            let ((r1, m1), (r2, m2)) = (density_momentum(&f), plain(&f));
            assert_eq!(r1.to_bits(), r2.to_bits(), "{f:?}");
            for a in 0..3 {
                assert_eq!(m1[a].to_bits(), m2[a].to_bits(), "axis {a}: {f:?}");
            }
        }
    }

    /// `equilibria` gives `equilibrium`'s bits, zeros and signed zeros included.
    #[test]
    fn equilibria_are_the_equilibrium_bit_for_bit() {
        let values = [0.0, -0.0, 1e-3, -2.5e-2, 0.07, -0.11, 1e-17, 0.3];
        for &x in &values {
            for &y in &values {
                for &z in &values {
                    for rho in [1.0, 0.97, 1.0321] {
                        let all = equilibria(rho, [x, y, z]);
                        for (i, f) in all.iter().enumerate() {
                            assert_eq!(
                                f.to_bits(),
                                equilibrium(i, rho, [x, y, z]).to_bits(),
                                "i {i} rho {rho} u {:?}",
                                [x, y, z]
                            );
                        }
                    }
                }
            }
        }
    }

    /// The lattice tensors that make D3Q19 recover Navier-Stokes: sum w = 1,
    /// sum w e = 0, sum w e e = cs2 I, third moments zero, and opposites are opposite.
    #[test]
    fn lattice_isotropy() {
        assert!((W.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        for a in 0..3 {
            let m1: f64 = (0..Q).map(|i| W[i] * E[i][a] as f64).sum();
            assert!(m1.abs() < 1e-15);
            for b in 0..3 {
                let m2: f64 = (0..Q).map(|i| W[i] * (E[i][a] * E[i][b]) as f64).sum();
                assert!((m2 - if a == b { CS2 } else { 0.0 }).abs() < 1e-15);
                for c in 0..3 {
                    let m3: f64 = (0..Q)
                        .map(|i| W[i] * (E[i][a] * E[i][b] * E[i][c]) as f64)
                        .sum();
                    assert!(m3.abs() < 1e-15);
                }
            }
        }
        for i in 0..Q {
            for a in 0..3 {
                assert_eq!(E[OPP[i]][a], -E[i][a]);
            }
        }
    }
}
