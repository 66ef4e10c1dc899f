//! The linear 2-point kernel (trilinear interpolation): phi(r) = 1 - |r| for |r| <= 1.
//! Partition of unity and exact first moment; the sum of squares varies with position.

use capflow_core::KernelProperties;

crate::declare::kernel_plugin!(
    Linear2Spec,
    Linear2,
    "linear2",
    "linear 2-point kernel 1 - |r| (trilinear): unity, first moment",
    "The linear 2-point kernel: phi(r) = 1 - |r| for |r| <= 1 (trilinear interpolation in 3-D).\nSupport 2 nodes. Partition of unity and exact first moment; no even/odd condition, and\nsum phi^2 depends on the position. Cheapest and roughest. No parameters.",
    1,
    KernelProperties { even_odd: false, first_moment: true, sum_of_squares: None, membrane_number_limit: 0.25 },
    |r| if r < 1.0 { 1.0 - r } else { 0.0 }
);
