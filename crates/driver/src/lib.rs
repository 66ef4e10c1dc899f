//! # capflow-driver
//!
//! capflow as a library: what `capflow run`, `run --resume` and the sweeps of runs do,
//! callable from Rust without files or exit codes. A run is built from a scenario
//! file's text or from a [`capflow_scenario::Scenario`] held in memory
//! ([`Run::from_text`], [`Run::from_scenario`]), stepped ([`Run::step_until`]),
//! checkpointed and restored; [`run()`], [`resume`] and [`run_sweep`] add the output
//! directory (rows, summary, VTK, checkpoints); [`theory`] solves the reduced-order model
//! for a case or a sweep. Errors are typed ([`Error`]: input or
//! failure, which the CLI maps to exit codes 2 and 1 in one place); what a caller shows
//! while a run goes (a progress bar, a plot) is a [`RunObserver`]. The CLI's clap,
//! indicatif and plotters stay in the `capflow` package.
#![warn(missing_docs)]

pub mod error;
pub mod output;
pub mod run;
pub mod study;
pub mod target;
pub mod theory;
pub mod vtk;

pub use error::Error;
pub use run::{
    capsule_mesh, cases_at_once, checked_cases, deformation_period, merge, period_mean, resume,
    resume_any, run, run_any, run_sweep, LatticeSummary, Options, Printed, Quiet, Run, RunObserver,
    RunReport, RunSummary, Shard, SweepReport, SMALL_CASE_SITES,
};
