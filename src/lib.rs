//! # capflow
//!
//! Elastic capsules (a liquid drop inside a hyperelastic membrane) in general planar
//! linear flows, with the full simulation set side by side with reduced-order theory.
//! This facade re-exports the framework crates and links every built-in plugin crate,
//! so that their registrations (typetag tags and plugin descriptors) are present in
//! any binary or test that uses `capflow`.
//!
//! - [`core`]: the five plugin families and the registry;
//! - [`theory`]: the fixed-shape model of the seed (Eq. 11, 34, 36-40, appendix A);
//! - [`scenario`]: scenario files, validation, sweeps;
//! - [`lbm`]: the D3Q19 lattice Boltzmann solvers (uniform block so far, the `lbm_uniform` plugin);
//! - [`engine`]: the immersed-boundary time loop coupling fluid, membrane and kernel;
//! - [`membrane`]: surface meshes, geometry and shape measures, finite-element forces;
//! - [`flows`], [`laws`], [`kernels`]: built-in plugins;
//! - [`driver`]: runs, checkpoints and sweeps as a library ([`output`] and [`vtk`] are
//!   its writers);
//! - [`commands`], [`run`], [`plot`]: what the `capflow` binary adds (CLI, progress,
//!   plots, `compare`).
#![warn(missing_docs)]

pub use capflow_core as core;
pub use capflow_engine as engine;
pub use capflow_flows as flows;
pub use capflow_kernels as kernels;
pub use capflow_laws as laws;
pub use capflow_lbm as lbm;
pub use capflow_membrane as membrane;
pub use capflow_scenario as scenario;
pub use capflow_theory as theory;

pub mod bench;
pub mod commands;
pub mod plot;
pub mod run;

pub use capflow_driver as driver;
pub use capflow_driver::{output, vtk};

/// Names of the built-in plugin crates' types, referenced so that the linker keeps
/// those crates (and their `inventory` registrations) in every binary using the facade.
pub fn builtin_plugin_types() -> [&'static str; 6] {
    [
        std::any::type_name::<lbm::UniformLbmSpec>(),
        std::any::type_name::<flows::PlanarFlowSpec>(),
        std::any::type_name::<kernels::CosineSpec>(),
        std::any::type_name::<laws::NeoHookeanSpec>(),
        std::any::type_name::<laws::SkalakSpec>(),
        std::any::type_name::<laws::DihedralSpec>(),
    ]
}
