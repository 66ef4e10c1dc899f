//! Immersed-boundary delta kernels: smoothed 1-D Dirac deltas, used as tensor products
//! (seed Eq. 23).

use crate::{BuildContext, CoreError};

/// Scenario-side description of a delta kernel (deserialised by tag).
#[typetag::serde(tag = "type")]
pub trait KernelSpec: std::fmt::Debug + Send + Sync {
    /// Build the compute object.
    fn build(&self, ctx: &BuildContext) -> Result<Box<dyn DeltaKernel>, CoreError>;
}

/// The discrete moment conditions a kernel satisfies, summed over the grid nodes around
/// any point (docs/references.md section 4); the conformance tests check each claim.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelProperties {
    /// The weights at even and at odd nodes each sum to 1/2 (no checkerboard coupling).
    pub even_odd: bool,
    /// The first moment sum_k (x - k) phi(x - k) vanishes: linear fields are
    /// interpolated exactly.
    pub first_moment: bool,
    /// sum_k phi(x - k)^2, if it is the same constant for every x.
    pub sum_of_squares: Option<f64>,
    /// The largest membrane number E dt / (mu dx) (membrane modulus over viscosity, per
    /// step and grid spacing) at which the explicit immersed-boundary coupling is
    /// accepted with this kernel: half the largest value measured stable (a spherical
    /// neo-Hookean capsule in shear, R0 = 4, meshes of 512 to 8192 elements; the
    /// onset lies between that value and twice it; docs/capsule.md). Narrow kernels
    /// couple a node more strongly to itself and need softer membranes or smaller steps.
    pub membrane_number_limit: f64,
}

/// The widest support a kernel may have: `half_width()` at most 4 (an 8-point kernel).
/// Fluid solvers size their stencils by it; scenarios with a wider kernel are refused.
pub const MAX_HALF_WIDTH: usize = 4;

/// A 1-D kernel phi(r), r in grid spacings, with support |r| < `half_width()`.
///
/// Contract, checked for every registered kernel by the conformance tests:
/// `half_width()` is in 1..=[`MAX_HALF_WIDTH`], the weights at all grid offsets of any
/// point sum to one (partition of unity), and any further moment condition the kernel
/// claims holds. The machinery calls [`DeltaKernel::weights_many`] for four
/// Lagrangian nodes' three axes at a time ([`DeltaKernel::weights`] for one node's
/// axis) and forms the 3-D tensor product itself, so a virtual call costs nothing
/// measurable.
pub trait DeltaKernel: std::fmt::Debug + Send + Sync {
    /// Support half-width in grid spacings (2 for a 4-point kernel).
    fn half_width(&self) -> usize;

    /// phi(r); zero for |r| >= `half_width()`.
    fn weight(&self, r: f64) -> f64;

    /// The moment conditions this kernel claims.
    fn properties(&self) -> KernelProperties;

    /// Weights at the `2 * half_width()` grid nodes around a point whose offset from
    /// the lowest of those nodes is `half_width() - 1 + frac`, `frac` in [0, 1):
    /// `out[k] = phi(half_width() - 1 + frac - k)`.
    fn weights(&self, frac: f64, out: &mut [f64]) {
        let h = self.half_width() as f64;
        for (k, w) in out.iter_mut().enumerate() {
            *w = self.weight(h - 1.0 + frac - k as f64);
        }
    }

    /// [`DeltaKernel::weights`] of several points at once (the stencils of four
    /// points, three axes each, in one call): `out[j * 2 h..][..2 h]` the weights of
    /// `frac[j]`, bit for bit those of `weights` (the transfers take either and must
    /// agree; the conformance tests check it). A kernel may evaluate them side by side
    /// in vector registers. Default: one call of `weights` each.
    fn weights_many(&self, frac: &[f64], out: &mut [f64]) {
        let n = 2 * self.half_width();
        for (f, o) in frac.iter().zip(out.chunks_exact_mut(n)) {
            self.weights(*f, o);
        }
    }
}

/// The largest first moment |sum_k r_k phi(r_k)| of `kernel` over the positions within a
/// cell (1,001 samples; r_k the signed distances from the point to the support's grid
/// nodes), in grid spacings. Zero (to round-off) for a kernel with the first-moment
/// condition; the seed's cosine kernel has 0.0211 (at frac 0.2 and 0.8).
///
/// What it costs: interpolating a linear velocity field u = G x gives G (X + m(X)),
/// the velocity at a point displaced by the moment m(X), a periodic function of the
/// position in the cell. Where the membrane moves slowly through the grid (near the
/// vorticity axis of a rotating capsule) m(X) does not average out, and the membrane
/// there drifts at up to |G| |m| (docs/capsule.md, "The kernel's first moment").
pub fn first_moment_error(kernel: &dyn DeltaKernel) -> f64 {
    let n = 2 * kernel.half_width();
    let h = kernel.half_width() as f64;
    let mut w = vec![0.0; n];
    let mut worst = 0.0_f64;
    for j in 0..=1000 {
        let frac = (j as f64 / 1000.0).min(1.0 - 1e-12);
        kernel.weights(frac, &mut w);
        let m: f64 = w
            .iter()
            .enumerate()
            .map(|(k, wk)| (h - 1.0 + frac - k as f64) * wk)
            .sum();
        worst = worst.max(m.abs());
    }
    worst
}
