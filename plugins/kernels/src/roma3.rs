//! Roma, Peskin & Berger's (1999) 3-point kernel:
//! phi(r) = (1 + sqrt(1 - 3 r^2)) / 3 for |r| <= 1/2,
//! phi(r) = (5 - 3|r| - sqrt(1 - 3 (1 - |r|)^2)) / 6 for 1/2 <= |r| <= 3/2.
//! Partition of unity, exact first moment, sum of squares 1/2; no even/odd condition.
//! Its support spans three nodes; the 4-node stencil (half-width 2) always holds one
//! zero weight.

use capflow_core::KernelProperties;

crate::declare::kernel_plugin!(
    Roma3Spec,
    Roma3,
    "roma3",
    "Roma 3-point kernel: unity, first moment, sum phi^2 = 1/2 (support 3 nodes)",
    "Roma, Peskin & Berger's (1999) 3-point kernel: phi(r) = (1 + sqrt(1 - 3r^2))/3 for r = |r| <= 1/2,\n(5 - 3r - sqrt(1 - 3(1 - r)^2))/6 for 1/2 <= r <= 3/2. Partition of unity, exact first moment,\nsum of phi^2 = 1/2; no even/odd condition. No parameters.",
    2,
    KernelProperties { even_odd: false, first_moment: true, sum_of_squares: Some(0.5), membrane_number_limit: 2.5 },
    |r| {
        if r <= 0.5 {
            (1.0 + (1.0 - 3.0 * r * r).sqrt()) / 3.0
        } else if r < 1.5 {
            (5.0 - 3.0 * r - (1.0 - 3.0 * (1.0 - r) * (1.0 - r)).max(0.0).sqrt()) / 6.0
        } else {
            0.0
        }
    }
);
