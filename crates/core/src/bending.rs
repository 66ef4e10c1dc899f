//! Bending resistance of the membrane: an energy of the triangulated surface's
//! curvature, added to the in-plane law's forces (any [`crate::ConstitutiveLaw`]).
//!
//! The seed's capsule has none (seed section 1: "the bending effect is not
//! considered"), and a membrane without it wrinkles under compression at the mesh
//! scale (the seed's refs. 19-21). A small bending modulus, k_b = 0.001-0.01 E R0^2,
//! is the usual remedy in capsule simulations; a scenario opts in with
//! `capsule.bending = { type = "dihedral", kb = 0.005 }` (docs/capsule.md, "Bending").

use crate::CoreError;
use glam::DVec3;

/// What a bending model is built from: the membrane's reference surface and the units.
#[derive(Clone, Copy, Debug)]
pub struct BendingContext<'a> {
    /// The in-plane modulus E of Eq. (7) (force per length), in the run's units.
    pub modulus: f64,
    /// The capsule's radius R0 in the run's length unit: a spec states k_b in units of
    /// E R0^2, the build turns it into energy units with `modulus * length^2`.
    pub length: f64,
    /// Reference (stress-free) node positions.
    pub nodes: &'a [DVec3],
    /// Triangles, consistently oriented (outward normals by the right-hand rule) and
    /// closed: every edge is shared by exactly two triangles.
    pub triangles: &'a [[u32; 3]],
}

/// Scenario-side description of a bending model (deserialised by tag), e.g.
/// `bending = { type = "dihedral", kb = 0.005 }`.
#[typetag::serde(tag = "type")]
pub trait BendingSpec: std::fmt::Debug + Send + Sync {
    /// Build the compute object for the surface and units of `ctx`; an error names the
    /// bad parameter or says why the surface cannot carry the model.
    fn build(&self, ctx: &BendingContext) -> Result<Box<dyn BendingModel>, CoreError>;
}

/// A bending energy E_b(x) of the node positions.
///
/// Contract, checked for every registered model by the conformance tests:
/// - [`BendingModel::add_forces`] adds exactly -dE_b/dx (central differences);
/// - E_b and the forces are invariant under rigid motions: the forces sum to zero and
///   exert no torque;
/// - the result does not depend on the thread count (fixed summation order).
pub trait BendingModel: std::fmt::Debug + Send + Sync {
    /// The bending energy at `positions`.
    fn energy(&self, positions: &[DVec3]) -> f64;

    /// Adds the bending force on each node, -dE_b/dx, to `forces`.
    fn add_forces(&mut self, positions: &[DVec3], forces: &mut [DVec3]);

    /// The bending modulus k_b in energy units (the Helfrich modulus the model stands
    /// for, for output and checks).
    fn modulus(&self) -> f64;
}
