//! # capflow-core
//!
//! The five plugin families of capflow and the machinery that lists them.
//!
//! | family | spec trait (scenario files) | compute trait (hot loops) |
//! |---|---|---|
//! | imposed flow | [`FlowSpec`] | [`FlowField`] |
//! | membrane law | [`LawSpec`] | [`ConstitutiveLaw`] |
//! | bending resistance | [`BendingSpec`] | [`BendingModel`] |
//! | delta kernel | [`KernelSpec`] | [`DeltaKernel`] |
//! | fluid solver | [`FluidSpec`] | [`FluidSolver`] |
//!
//! ## Why two traits per family
//!
//! `typetag` deserialises trait objects by a tag (`type = "planar"`), but it cannot
//! handle generic traits or traits with associated types, and a virtual call per
//! lattice site would cost more than the work it does. So each family has a small,
//! object-safe *spec* trait, deserialised from a scenario file, whose `build` method
//! constructs the *compute* object the machinery calls. Compute calls are
//! coarse-grained (a whole time step, the weights of one node along one axis, the
//! tensions of one element), so dynamic dispatch costs nothing measurable.
//!
//! ## Lifecycle of a plugin
//!
//! 1. The plugin crate implements the spec trait with `#[typetag::serde(name = "...")]`
//!    (the tag is pinned, so renaming the Rust type never breaks a scenario file) and
//!    submits a [`PluginDescriptor`] with [`inventory::submit!`].
//! 2. A scenario file names the tag; deserialisation yields a `Box<dyn ...Spec>`.
//! 3. `spec.build(&ctx)` validates the parameters against the run's units and returns
//!    the compute object, or a [`CoreError`] that names the bad parameter.
//! 4. The machinery calls the compute object in its loops.
//!
//! A plugin crate that nobody references is dropped by the linker together with its
//! registrations: binaries and test crates use the `capflow` facade, which links
//! every built-in plugin crate.
#![warn(missing_docs)]

pub mod advection;
pub mod bending;
pub mod error;
pub mod flow;
pub mod fluid;
pub mod kernel;
pub mod law;
pub mod plugin;
pub mod stencil;

pub use advection::{Advection, HeunReads};
pub use bending::{BendingContext, BendingModel, BendingSpec};
pub use error::CoreError;
pub use flow::{BuildContext, FlowField, FlowSpec, InSteps, PlanarRates};
pub use fluid::{
    BlockLayout, FluidDiagnostics, FluidLayout, FluidSolver, FluidSpec, GridGeometry, GridSetup,
    VelocityDemand,
};
pub use kernel::{first_moment_error, DeltaKernel, KernelProperties, KernelSpec, MAX_HALF_WIDTH};
pub use law::{ConstitutiveLaw, LawSpec};
pub use plugin::{registry, Family, PluginDescriptor};
pub use stencil::{Stencils, UniformGrid};

/// Math crates re-exported so that every plugin uses the same versions.
pub use glam;
pub use inventory;
pub use nalgebra;
pub use typetag;
