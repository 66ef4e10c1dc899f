//! Peskin's 4-point kernel (Peskin 2002, Acta Numerica):
//! phi(r) = (3 - 2|r| + sqrt(1 + 4|r| - 4 r^2)) / 8 for |r| <= 1,
//! phi(r) = (5 - 2|r| - sqrt(-7 + 12|r| - 4 r^2)) / 8 for 1 <= |r| <= 2.
//! Partition of unity, even/odd sums 1/2, exact first moment, sum of squares 3/8.
//!
//! The four weights of a point share one square root: at the offsets 1 + f, f, 1 - f
//! and 2 - f (f the point's fraction of a cell) both radicands are 1 + 4 f - 4 f^2, so
//! with q its root the weights are (3 - 2f - q, 3 - 2f + q, 1 + 2f + q, 1 + 2f - q) / 8
//! (summing to one by construction); `weights` computes them so, one sqrt a point
//! and axis instead of four.

use capflow_core::KernelProperties;

crate::declare::kernel_plugin!(
    Peskin4Spec,
    Peskin4,
    "peskin4",
    "Peskin 4-point kernel: unity, even/odd, first moment, sum phi^2 = 3/8",
    "Peskin's (2002) 4-point kernel: phi(r) = (3 - 2r + sqrt(1 + 4r - 4r^2))/8 for r = |r| <= 1,\n(5 - 2r - sqrt(-7 + 12r - 4r^2))/8 for 1 <= r <= 2. Support 4 nodes. Partition of unity,\neven/odd sums 1/2, exact first moment, sum of phi^2 = 3/8. No parameters.",
    2,
    KernelProperties { even_odd: true, first_moment: true, sum_of_squares: Some(0.375), membrane_number_limit: 20.0 },
    |r| {
        if r <= 1.0 {
            (3.0 - 2.0 * r + (1.0 + 4.0 * r - 4.0 * r * r).sqrt()) / 8.0
        } else if r < 2.0 {
            (5.0 - 2.0 * r - (-7.0 + 12.0 * r - 4.0 * r * r).max(0.0).sqrt()) / 8.0
        } else {
            0.0
        }
    },
    |_k: &Peskin4, frac: f64, out: &mut [f64]| {
        let q = (1.0 + 4.0 * frac - 4.0 * frac * frac).sqrt();
        let (a, b) = (3.0 - 2.0 * frac, 1.0 + 2.0 * frac);
        out[0] = (a - q) / 8.0;
        out[1] = (a + q) / 8.0;
        out[2] = (b + q) / 8.0;
        out[3] = (b - q) / 8.0;
    }
);

#[cfg(test)]
mod tests {
    use super::*;

    /// The four weights from one square root are phi at the four offsets, to round-off
    /// (4e-16: the two forms round differently), over the whole cell.
    #[test]
    fn weights_from_one_sqrt_are_phi() {
        crate::declare::assert_weights_are_phi(&Peskin4, 4e-16);
    }
}
