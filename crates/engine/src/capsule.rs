//! A capsule: its reference mesh, the membrane mechanics (law and bending) and the
//! current node state.

use capflow_core::glam::DVec3;
use capflow_core::{BendingModel, ConstitutiveLaw};
use capflow_membrane::{Membrane, Mesh, ShapeMeasures};

/// A capsule: its reference mesh, the membrane mechanics and the current node state.
#[derive(Debug)]
pub struct Capsule {
    /// The reference (stress-free) mesh.
    pub(crate) reference: Mesh,
    /// The finite-element membrane on it.
    pub(crate) membrane: Membrane,
    /// The constitutive law.
    pub(crate) law: Box<dyn ConstitutiveLaw>,
    /// Bending resistance added to the law's forces, if any ([`Capsule::with_bending`]).
    pub(crate) bending: Option<Box<dyn BendingModel>>,
    /// Node positions (the fluid's coordinates).
    pub positions: Vec<DVec3>,
    /// The nodes' membrane forces of the last step.
    pub(crate) forces: Vec<DVec3>,
    /// The nodes' velocities of the last step.
    pub(crate) velocities: Vec<DVec3>,
    /// Node positions at the start of the last step (where `velocities` were taken).
    pub(crate) start_positions: Vec<DVec3>,
    /// A material node on the initial major axis, for the tank-treading phase.
    pub marker: usize,
}

impl Capsule {
    /// A capsule whose stress-free shape is `reference`, placed as it is, with `law`.
    /// The marker is the node farthest along the major axis of the flow plane.
    pub fn new(reference: Mesh, law: Box<dyn ConstitutiveLaw>) -> Self {
        let membrane = Membrane::new(&reference);
        let s = ShapeMeasures::of(&reference.nodes, &reference.triangles);
        let axis = DVec3::new(s.theta.cos(), s.theta.sin(), 0.0);
        let marker = (0..reference.nodes.len())
            .max_by(|&a, &b| {
                let pa = (reference.nodes[a] - s.centroid).dot(axis);
                let pb = (reference.nodes[b] - s.centroid).dot(axis);
                pa.total_cmp(&pb)
            })
            .unwrap_or(0);
        let n = reference.nodes.len();
        Self {
            positions: reference.nodes.clone(),
            start_positions: reference.nodes.clone(),
            reference,
            membrane,
            law,
            bending: None,
            forces: vec![DVec3::ZERO; n],
            velocities: vec![DVec3::ZERO; n],
            marker,
        }
    }

    /// The capsule with a bending resistance added to its in-plane law (built on this
    /// capsule's reference mesh).
    pub fn with_bending(mut self, bending: Box<dyn BendingModel>) -> Self {
        self.bending = Some(bending);
        self
    }

    /// Shape measures of the current shape (Eq. 28 and the inclination).
    pub fn measures(&self) -> ShapeMeasures {
        ShapeMeasures::of(&self.positions, &self.reference.triangles)
    }

    /// The current nodal elastic forces (last step's).
    pub fn forces(&self) -> &[DVec3] {
        &self.forces
    }

    /// Triangles of the mesh.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.reference.triangles
    }

    /// The fluid velocity interpolated in the last step at the positions the step
    /// started from ([`Capsule::start_positions`]; Heun's corrector also used the
    /// velocity at the predicted positions, which is not kept).
    pub fn velocities(&self) -> &[DVec3] {
        &self.velocities
    }

    /// The node positions at the start of the last step: where the forces and
    /// [`Capsule::velocities`] were evaluated.
    pub fn start_positions(&self) -> &[DVec3] {
        &self.start_positions
    }

    /// Principal stretches (l1 >= l2) of every element, in triangle order.
    pub fn element_stretches(&self) -> Vec<(f64, f64)> {
        self.membrane.element_stretches(&self.positions)
    }

    /// Cauchy principal tensions (per deformed length), (dW/dl1 / l2, dW/dl2 / l1), of
    /// elements with the principal `stretches` (from [`Capsule::element_stretches`]).
    pub fn element_tensions(&self, stretches: &[(f64, f64)]) -> Vec<(f64, f64)> {
        stretches
            .iter()
            .map(|&(l1, l2)| {
                let (t1, t2) = self.law.tensions(l1, l2);
                (t1 / l2, t2 / l1)
            })
            .collect()
    }
}
