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
    // t = pi frac / 2, so one sin_cos gives all four (a stencil took 12 cosines a node)
    |_k: &Cosine, frac: f64, out: &mut [f64]| {
        let (s, c) = (FRAC_PI_2 * frac).sin_cos();
        out[0] = 0.25 * (1.0 - s);
        out[1] = 0.25 * (1.0 + c);
        out[2] = 0.25 * (1.0 + s);
        out[3] = 0.25 * (1.0 - c);
    }
);

#[cfg(test)]
mod tests {
    use super::*;
    use capflow_core::DeltaKernel;

    /// The four weights from one sin_cos are phi at the four offsets, to round-off
    /// (2e-16), over the whole cell; at a node the outermost weight is exactly 0.
    #[test]
    fn weights_from_one_sin_cos_are_phi() {
        let k = Cosine;
        crate::declare::assert_weights_are_phi(&k, 2e-16);
        let mut w = [0.0; 4];
        k.weights(0.0, &mut w);
        assert_eq!(w[3], 0.0);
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
