//! `[study]`: the numerical choices of one physical case varied, and what to score.
//!
//! ```toml
//! [study]
//! vary = { "simulation.r0_cells" = [4, 5, 6, 8] }      # axes as in [sweep]: any field, any values
//! observables = ["late_mean_d_xy", "mean_eta"]          # summary.json figures to score
//! reference = { late_mean_d_xy = 0.29 }                 # optional published values
//! ```
//!
//! The `vary` axes are the file's sweep (every choice is a complete run); `capflow
//! study` runs them and scores each against the converged estimate (Richardson, where
//! `simulation.r0_cells` is the one axis with three or more values) and the reference.

use crate::sweep::Sweep;
use crate::ScenarioError;
use std::path::Path;

/// The figures of a run's summary.json a study can score.
pub const STUDY_OBSERVABLES: [&str; 8] = [
    "late_mean_d_xy",
    "mean_eta",
    "deformation_period",
    "tumbling_rate",
    "late_mean_theta",
    "final_d_xy",
    "final_theta",
    "max_volume_drift",
];

/// A parsed `[study]` (its axes are the file's [`Sweep`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Study {
    /// The observables to score, in order (names of [`STUDY_OBSERVABLES`]).
    pub observables: Vec<String>,
    /// Published values to score against, by observable.
    pub reference: Vec<(String, f64)>,
}

impl Study {
    pub(crate) fn from_value(
        file: &Path,
        raw: &toml::Table,
        v: toml::Value,
    ) -> Result<(Self, Sweep), ScenarioError> {
        let at = |k: &str, r: String| ScenarioError::new(file, Some(format!("study.{k}")), r);
        let toml::Value::Table(mut t) = v else {
            return Err(ScenarioError::new(
                file,
                Some("study".into()),
                "must be a table with `vary` and `observables`",
            ));
        };
        let vary = t.remove("vary").ok_or_else(|| {
            at(
                "vary",
                "is missing: the choices to vary, as in [sweep]".into(),
            )
        })?;
        let sweep = Sweep::from_value(file, raw, vary).map_err(|e| ScenarioError {
            key: e.key.map(|k| k.replacen("sweep", "study.vary", 1)),
            ..e
        })?;
        let observables = match t.remove("observables") {
            None => vec!["late_mean_d_xy".to_string()],
            Some(toml::Value::Array(a)) if !a.is_empty() => a
                .iter()
                .map(|o| match o.as_str() {
                    Some(s) if STUDY_OBSERVABLES.contains(&s) => Ok(s.to_string()),
                    _ => Err(at(
                        "observables",
                        format!(
                            "`{o}` is not an observable (expected some of {})",
                            STUDY_OBSERVABLES.join(", ")
                        ),
                    )),
                })
                .collect::<Result<_, _>>()?,
            Some(_) => {
                return Err(at(
                    "observables",
                    "must be a non-empty list of names".into(),
                ))
            }
        };
        let mut reference = Vec::new();
        match t.remove("reference") {
            None => {}
            Some(toml::Value::Table(r)) => {
                for (k, v) in r {
                    let x = match v {
                        toml::Value::Float(f) => f,
                        toml::Value::Integer(i) => i as f64,
                        _ => return Err(at(&format!("reference.{k}"), "must be a number".into())),
                    };
                    if !observables.contains(&k) || !x.is_finite() {
                        return Err(at(
                            &format!("reference.{k}"),
                            "must be a finite value of one of the study's observables".into(),
                        ));
                    }
                    reference.push((k, x));
                }
            }
            Some(_) => return Err(at("reference", "must be a table of numbers".into())),
        }
        if let Some(k) = t.keys().next() {
            return Err(at(
                k,
                "unknown key (expected vary, observables, reference)".into(),
            ));
        }
        Ok((
            Self {
                observables,
                reference,
            },
            sweep,
        ))
    }
}
