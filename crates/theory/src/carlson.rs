//! Carlson's symmetric elliptic integrals R_F, R_D, R_G by the duplication theorem
//! (B. C. Carlson, "Numerical computation of real or complex elliptic integrals",
//! Numer. Algorithms 10, 1995; DLMF 19.36).
//!
//! Each iteration replaces (x, y, z) by ((x + l)/4, (y + l)/4, (z + l)/4) with
//! l = sqrt(x y) + sqrt(y z) + sqrt(z x), which leaves the integral unchanged (up to a
//! known factor) and shrinks the spread of the arguments by 4. When the relative
//! spread is below `TOL` a fifth-order Taylor series finishes the job: its truncation
//! error is of order TOL^6 (about 1e-24 here), far below round-off, so the result is
//! accurate to a few units of the last place. Equal arguments (spheroids, a sphere)
//! need no special case.

/// Relative spread of the arguments at which the series takes over.
const TOL: f64 = 1e-4;

/// Duplication steps after which an integral is given up as NaN: each step divides the
/// arguments' spread by about 4, so finite arguments whose ratio is below 1e300 take
/// fewer than 260; non-finite or overflowing arguments would never converge.
const MAX_STEPS: usize = 400;

/// R_F(x, y, z) = 1/2 int_0^inf dt / sqrt((t+x)(t+y)(t+z)), x, y, z >= 0, at most one zero.
pub fn rf(x: f64, y: f64, z: f64) -> f64 {
    let (mut x, mut y, mut z) = (x, y, z);
    for _ in 0..MAX_STEPS {
        let mu = (x + y + z) / 3.0;
        let (dx, dy, dz) = (1.0 - x / mu, 1.0 - y / mu, 1.0 - z / mu);
        if dx.abs().max(dy.abs()).max(dz.abs()) < TOL {
            let e2 = dx * dy - dz * dz;
            let e3 = dx * dy * dz;
            return (1.0 - e2 / 10.0 + e3 / 14.0 + e2 * e2 / 24.0 - 3.0 * e2 * e3 / 44.0)
                / mu.sqrt();
        }
        let (sx, sy, sz) = (x.sqrt(), y.sqrt(), z.sqrt());
        let l = sx * (sy + sz) + sy * sz;
        x = 0.25 * (x + l);
        y = 0.25 * (y + l);
        z = 0.25 * (z + l);
    }
    f64::NAN
}

/// R_D(x, y, z) = 3/2 int_0^inf dt / ((t+z) sqrt((t+x)(t+y)(t+z))), z > 0.
pub fn rd(x: f64, y: f64, z: f64) -> f64 {
    let (mut x, mut y, mut z) = (x, y, z);
    let mut sum = 0.0;
    let mut fac = 1.0;
    for _ in 0..MAX_STEPS {
        let mu = (x + y + 3.0 * z) / 5.0;
        let (dx, dy, dz) = (1.0 - x / mu, 1.0 - y / mu, 1.0 - z / mu);
        if dx.abs().max(dy.abs()).max(dz.abs()) < TOL {
            // DLMF 19.36.2 in the elementary symmetric functions of (dx, dy, dz, dz, dz).
            let ea = dx * dy;
            let eb = dz * dz;
            let ec = ea - eb;
            let ed = ea - 6.0 * eb;
            let ee = ed + ec + ec;
            let series = 1.0
                + ed * (-3.0 / 14.0 + 9.0 / 88.0 * ed - 9.0 / 52.0 * dz * ee)
                + dz * (ee / 6.0 + dz * (-9.0 / 22.0 * ec + 3.0 / 26.0 * dz * ea));
            return 3.0 * sum + fac * series / (mu * mu.sqrt());
        }
        let (sx, sy, sz) = (x.sqrt(), y.sqrt(), z.sqrt());
        let l = sx * (sy + sz) + sy * sz;
        sum += fac / (sz * (z + l));
        fac *= 0.25;
        x = 0.25 * (x + l);
        y = 0.25 * (y + l);
        z = 0.25 * (z + l);
    }
    f64::NAN
}

/// R_G(x, y, z) = 1/(4 pi) int int sqrt(x sin^2 t cos^2 p + y sin^2 t sin^2 p + z cos^2 t) dOmega.
///
/// From DLMF 19.21.10 with the median argument in the distinguished place, so that
/// (x - z)(y - z) <= 0 and no term cancels.
pub fn rg(x: f64, y: f64, z: f64) -> f64 {
    let mut v = [x, y, z];
    v.sort_by(f64::total_cmp);
    let (x, z, y) = (v[0], v[1], v[2]);
    if z == 0.0 {
        // two zero arguments: R_G(0, 0, y) = sqrt(y)/2
        return 0.5 * y.sqrt();
    }
    0.5 * (z * rf(x, y, z) - (x - z) * (y - z) * rd(x, y, z) / 3.0 + (x * y / z).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn special_values() {
        // DLMF 19.20.1-19.20.3: R_F(x,x,x) = x^-1/2, R_D(x,x,x) = x^-3/2, R_G(x,x,x) = x^1/2.
        for x in [0.3, 1.0, 7.5] {
            assert!((rf(x, x, x) - x.powf(-0.5)).abs() < 1e-15);
            assert!((rd(x, x, x) - x.powf(-1.5)).abs() < 1e-14);
            assert!((rg(x, x, x) - x.sqrt()).abs() < 1e-15);
        }
        // Carlson (1995), section 3: the test values printed to 13 digits.
        assert!((rf(1.0, 2.0, 0.0) - 1.311_028_777_146_1).abs() < 1e-12);
        assert!((rd(0.0, 2.0, 1.0) - 1.797_210_352_103_4).abs() < 1e-12);
        assert!((rg(0.0, 16.0, 16.0) - PI).abs() < 1e-12);
        assert!((rg(2.0, 3.0, 4.0) - 1.725_503_028_069_2).abs() < 1e-12);
    }
}
