//! `[study]`: the numerical choices of one physical case varied, and what to score.
//!
//! ```toml
//! [study]
//! vary = { "simulation.r0_cells" = [4, 5, 6, 8] }      # axes as in [sweep]: any field, any values
//! observables = ["late_mean_d_xy", "mean_d_xy(4, 16)"] # summary.json figures, or a window's mean
//! reference = { late_mean_d_xy = 0.29 }                 # optional published values
//! design = "one_at_a_time"                              # optional; default "product"
//! estimate = { late_mean_d_xy = [0.268, 0.016] }        # optional: from another study
//! ```
//!
//! The `vary` axes are the file's sweep (every choice is a complete run); `capflow
//! study` runs them and scores each against the converged estimate (Richardson, where
//! `simulation.r0_cells` is an axis with three or more values and the others are held;
//! else the `estimate` given, value and uncertainty, from a committed resolution study)
//! and the reference. `design = "product"` runs every combination of the axes;
//! `"one_at_a_time"` runs the file's own set-up and then each axis's other values with
//! the rest held at the file's values (every varied field must be written in the file).

use crate::sweep::{toml_number, Sweep};
use crate::ScenarioError;
use std::path::Path;

/// The figures of a run's summary.json a study can score.
pub const STUDY_OBSERVABLES: [&str; 9] = [
    "late_mean_d_xy",
    "period_mean_d_xy",
    "mean_eta",
    "deformation_period",
    "tumbling_rate",
    "late_mean_theta",
    "final_d_xy",
    "final_theta",
    "max_volume_drift",
];

/// The time series a windowed observable `mean_<name>(a, b)` averages: its name in the
/// observable and its column in a run's timeseries.csv.
pub const WINDOWED_SERIES: [(&str, &str); 3] =
    [("d_xy", "D_xy"), ("theta", "theta"), ("eta", "eta")];

/// A windowed observable `mean_<name>(a, b)`, the mean of a time series over
/// a <= T <= b (for a D_xy that drifts late in a run, as when a membrane without bending
/// wrinkles): its timeseries.csv column and the window, or `None` where `name` is not of
/// that form or the window is not 0 <= a < b.
pub fn windowed_observable(name: &str) -> Option<(&'static str, f64, f64)> {
    let rest = name.strip_prefix("mean_")?;
    let (series, args) = rest.split_once('(')?;
    let (a, b) = args.strip_suffix(')')?.split_once(',')?;
    let (a, b) = (a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?);
    let column = WINDOWED_SERIES.iter().find(|(n, _)| *n == series)?.1;
    (a.is_finite() && b.is_finite() && 0.0 <= a && a < b).then_some((column, a, b))
}

/// A parsed `[study]` (its axes are the file's [`Sweep`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Study {
    /// The observables to score, in order (names of [`STUDY_OBSERVABLES`]).
    pub observables: Vec<String>,
    /// Published values to score against, by observable.
    pub reference: Vec<(String, f64)>,
    /// Converged estimates given in the file (value, uncertainty), by observable: used
    /// where the study has no resolution series of its own.
    pub estimate: Vec<(String, f64, f64)>,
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
        let mut sweep = Sweep::from_value(file, raw, vary).map_err(|e| ScenarioError {
            key: e.key.map(|k| k.replacen("sweep", "study.vary", 1)),
            ..e
        })?;
        match t.remove("design") {
            None => {}
            Some(toml::Value::String(d)) if d == "product" => {}
            Some(toml::Value::String(d)) if d == "one_at_a_time" => {
                sweep.one_at_a_time(file, raw)?;
            }
            Some(d) => {
                return Err(at(
                    "design",
                    format!("`{d}` is not a design (expected \"product\" or \"one_at_a_time\")"),
                ))
            }
        }
        let observables = match t.remove("observables") {
            None => vec!["late_mean_d_xy".to_string()],
            Some(toml::Value::Array(a)) if !a.is_empty() => a
                .iter()
                .map(|o| match o.as_str() {
                    Some(s) if STUDY_OBSERVABLES.contains(&s) => Ok(s.to_string()),
                    Some(s) if windowed_observable(s).is_some() => {
                        let (_, _, b) = windowed_observable(s).unwrap_or_default();
                        match raw.get("run").and_then(|r| r.get("t_end")).and_then(toml_number) {
                            Some(t_end) if b > t_end => Err(at(
                                "observables",
                                format!("`{s}`: the window ends after the run (t_end = {t_end})"),
                            )),
                            _ => Ok(s.to_string()),
                        }
                    }
                    _ => Err(at(
                        "observables",
                        format!(
                            "`{o}` is not an observable (expected some of {}, or mean_<series>(a, b) with 0 <= a < b for the mean of {} over a <= T <= b)",
                            STUDY_OBSERVABLES.join(", "),
                            WINDOWED_SERIES.map(|(n, _)| n).join(", ")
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
                    let Some(x) = toml_number(&v) else {
                        return Err(at(&format!("reference.{k}"), "must be a number".into()));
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
        let mut estimate = Vec::new();
        match t.remove("estimate") {
            None => {}
            Some(toml::Value::Table(r)) => {
                for (k, v) in r {
                    let pair = v.as_array().and_then(|a| match a.as_slice() {
                        [x, u] => Some((toml_number(x)?, toml_number(u)?)),
                        _ => None,
                    });
                    match pair {
                        Some((x, u))
                            if observables.contains(&k)
                                && x.is_finite()
                                && u.is_finite()
                                && u >= 0.0 =>
                        {
                            estimate.push((k, x, u))
                        }
                        _ => {
                            return Err(at(
                                &format!("estimate.{k}"),
                                "must be [value, uncertainty] (finite, the uncertainty >= 0) of one of the study's observables".into(),
                            ))
                        }
                    }
                }
            }
            Some(_) => {
                return Err(at(
                    "estimate",
                    "must be a table of [value, uncertainty] pairs".into(),
                ))
            }
        }
        if let Some(k) = t.keys().next() {
            return Err(at(
                k,
                "unknown key (expected vary, observables, reference, design, estimate)".into(),
            ));
        }
        Ok((
            Self {
                observables,
                reference,
                estimate,
            },
            sweep,
        ))
    }
}
