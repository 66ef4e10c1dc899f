//! capflow's integration tests: one binary, a module per subject.

mod architecture;
mod capsule_runs;
mod cli;
mod conformance;
mod driver;
mod hard_cases;
mod scenarios;
mod theory_physics;
