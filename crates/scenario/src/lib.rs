//! # capflow-scenario
//!
//! Scenario files: strict TOML in the seed's dimensionless groups. One file drives the
//! reduced-order theory (`capflow theory`) and the full simulation (`capflow run`, with
//! its numerics in `[simulation]`) of the same case, so the two are compared on the
//! same capsule and flow (`capflow compare`).
//!
//! ```toml
//! name = "fig6"
//! [capsule]
//! r2 = 0.9090909        # a2/a1, > 0 (the theory needs 0 < r2 < 1)
//! r3 = 1.0              # a3/a1, > 0, default 1 (the seed's oblate capsule)
//! theta0 = 0.7853982    # initial inclination (rad), default pi/4
//! Lambda = 0.1          # Eq. (12), >= 0; or capillary = mu 2s R0 / E, > 0: exactly one
//! viscosity_ratio = 1.0 # mu'/mu, > 0, default 1
//! law = { type = "neo_hookean" }   # default neo_hookean
//! # bending = { type = "dihedral", kb = 0.005 }  # k_b / (E R0^2); default none (the seed's)
//! [flow]
//! type = "planar"
//! xi = 5.0              # w/s (Eq. 2), >= 0
//! [run]
//! t_end = 40.0          # end time in the seed's unit 1/(2s), > 0
//! ```
//!
//! Optional tables: `[simulation]` ([`SimulationSpec`]: resolution, box, Reynolds
//! number, tau, fluid solver, kernel, mesh and output intervals of `capflow run`),
//! `[theory]` ([`TheorySpec`]: integrator and averaging window),
//! `[plot]` ([`PlotSpec`]: what a sweep plots) and `[sweep]` ([`Sweep`]: dotted paths of
//! numeric fields mapped to a list or to `{ from, to, steps }`; the cases are the
//! Cartesian product, the first key outermost).
//!
//! Every error is one line, `FILE: KEY: REASON`, with KEY the dotted path of the field.
#![warn(missing_docs)]

mod error;
mod lattice;
pub mod overrides;
mod simulation;
mod spec;
mod study;
mod sweep;
mod theory_case;

pub use error::ScenarioError;
pub use lattice::{bending, fluid, kernel, law, SimulationCase, KERNEL_DRIFT_WARN, TAU_WARN};
pub use simulation::{
    GuardSpec, MeshKind, MeshSpec, OutputSpec, SimulationSpec, MACH_LIMIT, ROOM_FACTOR, TAU_RANGE,
};
pub use spec::{CapsuleSpec, Integrator, PlotSpec, RunSpec, Scenario, TheorySpec};
pub use study::{windowed_observable, Study, STUDY_OBSERVABLES, WINDOWED_SERIES};
pub use sweep::{get_path, set_path, toml_number, Case, Design, Sweep, SweepAxis, SweepValue};
pub use theory_case::{theory_error, TheoryCase};

use std::path::{Path, PathBuf};

/// A parsed scenario file: the base scenario and its sweep, if any.
#[derive(Debug)]
pub struct ScenarioFile {
    /// Where it was read from (used in error messages).
    pub path: PathBuf,
    /// The scenario without its `[sweep]` table.
    pub base: Scenario,
    /// The sweep, if the file has one.
    pub sweep: Option<Sweep>,
    /// The study, if the file has one (`[study]`; its `vary` axes are also the
    /// file's sweep, so `cases` gives the study's choices).
    pub study: Option<Study>,
    /// The raw table without `[sweep]`, from which sweep cases are made.
    raw: toml::Table,
}

impl ScenarioFile {
    /// Read, parse and validate a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::new(path, None, format!("cannot read the file: {e}")))?;
        Self::parse(path, &text)
    }

    /// Parse and validate scenario text; `path` is only used in messages.
    pub fn parse(path: &Path, text: &str) -> Result<Self, ScenarioError> {
        if text.trim().is_empty() {
            return Err(ScenarioError::new(
                path,
                None,
                "the file is empty (a scenario needs at least `name`, [capsule], [flow] and [run])",
            ));
        }
        let mut raw: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let at = match e.span() {
                Some(s) => {
                    // 1-based line and column (in characters) of the span's start
                    let before = &text[..s.start.min(text.len())];
                    let line = 1 + before.matches('\n').count();
                    let col = 1 + before
                        .rfind('\n')
                        .map_or(before, |k| &before[k + 1..])
                        .chars()
                        .count();
                    format!(" at line {line}, column {col}")
                }
                None => String::new(),
            };
            ScenarioError::new(
                path,
                None,
                format!("TOML syntax error{at}: {}", e.message().trim()),
            )
        })?;
        let sweep_table = raw.remove("sweep");
        let study_table = raw.remove("study");
        let base = spec::from_table(path, &raw)?;
        let mut sweep = match sweep_table {
            None => None,
            Some(v) => Some(Sweep::from_value(path, &raw, v)?),
        };
        let study =
            match study_table {
                None => None,
                Some(_) if sweep.is_some() => return Err(ScenarioError::new(
                    path,
                    Some("study".into()),
                    "a file has a [sweep] or a [study], not both (a study's `vary` is its sweep)",
                )),
                Some(v) => {
                    let (st, axes) = Study::from_value(path, &raw, v)?;
                    sweep = Some(axes);
                    Some(st)
                }
            };
        Ok(Self {
            path: path.to_path_buf(),
            base,
            sweep,
            study,
            raw,
        })
    }

    /// The file's TOML table without `[sweep]` and `[study]` (what it writes, before
    /// defaults: which fields a file leaves out).
    pub fn raw(&self) -> &toml::Table {
        &self.raw
    }

    /// The cases of this file: the sweep's Cartesian product, or the base scenario alone.
    pub fn cases(&self) -> Result<Vec<Case>, ScenarioError> {
        match &self.sweep {
            None => Ok(vec![Case {
                values: Vec::new(),
                scenario: spec::from_table(&self.path, &self.raw)?,
                text: toml::to_string(&self.raw).map_err(|e| {
                    ScenarioError::new(
                        &self.path,
                        None,
                        format!("cannot write the case as TOML: {e}"),
                    )
                })?,
            }]),
            Some(s) => s.cases(&self.path, &self.raw),
        }
    }
}
