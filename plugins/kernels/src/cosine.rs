//! The seed's kernel, Eq. (24): phi(r) = (1 + cos(pi r / 2)) / 4 for |r| <= 2.
//! Partition of unity, even and odd sums 1/2, sum of squares 3/8; its first moment is
//! not exact (error up to 0.021, docs/references.md section 4).

use capflow_core::KernelProperties;
use std::f64::consts::FRAC_PI_2;

crate::declare::kernel_plugin!(
    CosineSpec,
    Cosine,
    "cosine",
    "cosine 4-point kernel (1 + cos(pi r/2))/4, |r| <= 2 (seed Eq. 24)",
    "The seed's smoothed delta, Eq. (24): phi(r) = (1 + cos(pi |r| / 2)) / 4 for |r| <= 2, 0 beyond.\nSupport 4 nodes. Partition of unity, even/odd sums 1/2, sum of phi^2 = 3/8;\nthe first moment is not exact (error up to 0.021 grid spacings). No parameters.",
    2,
    KernelProperties { even_odd: true, first_moment: false, sum_of_squares: Some(0.375), membrane_number_limit: 20.0 },
    |r| if r < 2.0 { 0.25 * (1.0 + (FRAC_PI_2 * r).cos()) } else { 0.0 },
    // the four weights at offsets 1 + frac - k, k = 0..3: their cosine arguments are a
    // quarter turn apart, cos(pi (1 + frac - k) / 2) = -sin t, cos t, sin t, -cos t with
    // t = pi frac / 2, so one sine and cosine give all four (a stencil took 12 cosines
    // a node)
    |_k: &Cosine, frac: f64, out: &mut [f64]| {
        out[..4].copy_from_slice(&weights::<1>([frac])[0]);
    },
    // four points at a time side by side (the same operations lane by lane, so the
    // same bits as one at a time), the rest one at a time
    |_k: &Cosine, frac: &[f64], out: &mut [f64]| {
        let mut quads = frac.chunks_exact(4);
        let mut outs = out.chunks_exact_mut(16);
        for (f, o) in (&mut quads).zip(&mut outs) {
            let w = weights::<4>(f.try_into().unwrap());
            for (o, w) in o.chunks_exact_mut(4).zip(&w) {
                o.copy_from_slice(w);
            }
        }
        for (f, o) in quads.remainder().iter().zip(outs.into_remainder().chunks_exact_mut(4)) {
            o.copy_from_slice(&weights::<1>([*f])[0]);
        }
    }
);

/// The four weights of each of `N` points at `frac` in [0, 1): (1 - s, 1 + c, 1 + s,
/// 1 - c) / 4 with (s, c) = (sin, cos)(pi frac / 2) by [`quarter_sin_cos`], from the
/// nearer end of the quarter turn (frac >= 1/2: u = 1 - frac, exact, and the sine and
/// cosine of pi u / 2 swapped). Lane by lane the same operations for any `N` (no fused
/// multiply-add): one point or four side by side give the same bits.
#[inline(always)]
fn weights<const N: usize>(frac: [f64; N]) -> [[f64; 4]; N] {
    let far: [bool; N] = std::array::from_fn(|j| frac[j] >= 0.5);
    let u: [f64; N] = std::array::from_fn(|j| if far[j] { 1.0 - frac[j] } else { frac[j] });
    let (su, cu) = quarter_sin_cos(u);
    std::array::from_fn(|j| {
        let (s, c) = if far[j] {
            (cu[j], su[j])
        } else {
            (su[j], cu[j])
        };
        [
            0.25 * (1.0 - s),
            0.25 * (1.0 + c),
            0.25 * (1.0 + s),
            0.25 * (1.0 - c),
        ]
    })
}

/// sin(pi u / 2) and cos(pi u / 2) for u in [0, 1/2], lane by lane: their Taylor
/// series in u through u^17 and u^18 by Horner's rule in u^2 (the first term left out
/// is below 1e-18 at u = 1/2; the coefficients (pi/2)^n / n! are the nearest doubles,
/// the first pi/2 itself).
/// Within 2.3e-16 of libm's `sin_cos` over the range (the tests), exact at u = 0 (0
/// and 1). What libm's `sincos` cost: half the stencils' time, as a call per axis that
/// no compiler can put side by side.
#[inline(always)]
fn quarter_sin_cos<const N: usize>(u: [f64; N]) -> ([f64; N], [f64; N]) {
    const SIN: [f64; 9] = [
        FRAC_PI_2,
        -0.6459640975062463,
        0.07969262624616705,
        -0.004681754135318688,
        0.00016044118478735983,
        -3.598843235212085e-06,
        5.692172921967927e-08,
        -6.688035109811468e-10,
        6.0669357311061955e-12,
    ];
    const COS: [f64; 10] = [
        1.0,
        -1.2337005501361697,
        0.25366950790104803,
        -0.02086348076335296,
        0.0009192602748394266,
        -2.5202042373060607e-05,
        4.710874778818172e-07,
        -6.386603083791852e-09,
        6.565963114979473e-11,
        -5.294400200734623e-13,
    ];
    let v: [f64; N] = std::array::from_fn(|j| u[j] * u[j]);
    let mut s = [SIN[8]; N];
    let mut c = [COS[9]; N];
    for k in (0..8).rev() {
        for j in 0..N {
            s[j] = s[j] * v[j] + SIN[k];
        }
    }
    for k in (0..9).rev() {
        for j in 0..N {
            c[j] = c[j] * v[j] + COS[k];
        }
    }
    (std::array::from_fn(|j| s[j] * u[j]), c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use capflow_core::DeltaKernel;

    /// The four weights from one sine and cosine are phi at the four offsets, to round-off
    /// (2e-16), over the whole cell; at a node the outermost weight is exactly 0.
    #[test]
    fn weights_from_one_sin_cos_are_phi() {
        let k = Cosine;
        crate::declare::assert_weights_are_phi(&k, 2e-16);
        let mut w = [0.0; 4];
        k.weights(0.0, &mut w);
        assert_eq!(w[3], 0.0);
    }

    /// The sine and cosine of a quarter turn by their series against libm's over
    /// 10,001 points of u in [0, 1/2]: within 2.3e-16 (about one unit in the last place
    /// near 1; measured 1.1e-16), exact at u = 0; four side by side give the bits of one
    /// at a time.
    #[test]
    fn quarter_sin_cos_is_libms_to_round_off() {
        assert_eq!(quarter_sin_cos([0.0]), ([0.0], [1.0]));
        let mut worst: f64 = 0.0;
        for j in 0..=10_000 {
            let u = j as f64 / 20_000.0;
            let (s, c) = quarter_sin_cos([u]);
            let (ls, lc) = (FRAC_PI_2 * u).sin_cos();
            worst = worst.max((s[0] - ls).abs()).max((c[0] - lc).abs());
            let four = [u, 0.5 - u, 0.5 * u, 0.25 + 0.5 * u];
            let (s4, c4) = quarter_sin_cos(four);
            for (i, v) in four.iter().enumerate() {
                let (s1, c1) = quarter_sin_cos([*v]);
                assert_eq!(
                    (s4[i].to_bits(), c4[i].to_bits()),
                    (s1[0].to_bits(), c1[0].to_bits())
                );
            }
        }
        assert!(worst < 2.3e-16, "{worst:e}");
        eprintln!("quarter-turn sine and cosine: within {worst:.2e} of libm");
    }

    /// The cosine kernel's first-moment error, sum_k (x - k) phi(x - k), reaches about
    /// 0.021 (docs/references.md section 4) and vanishes at nodes and midpoints.
    #[test]
    fn first_moment_error_is_bounded() {
        let k = Cosine;
        let mut w = [0.0; 4];
        let mut worst: f64 = 0.0;
        for j in 0..=1000 {
            let frac = j as f64 / 1000.0;
            k.weights(frac.min(1.0 - 1e-12), &mut w);
            let m: f64 = w
                .iter()
                .enumerate()
                .map(|(i, wi)| (1.0 + frac - i as f64) * wi)
                .sum();
            worst = worst.max(m.abs());
        }
        assert!((worst - 0.021).abs() < 1e-3, "{worst}");
    }
}
