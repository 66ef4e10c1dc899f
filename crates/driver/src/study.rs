//! `capflow study FILE --out DIR`: the choices of a `[study]` run as a sweep (resumable
//! and shardable like one), then scored: per choice the wall time, the site updates and
//! the observables; a converged estimate of each observable by Richardson extrapolation
//! where the study varies `simulation.r0_cells` over three or more values; each choice's
//! error against that estimate and against the published reference; the choices that no
//! other choice beats in both wall time and error (the Pareto front).
//!
//! Richardson: with h = 1 / R0 and the three finest resolutions h1 < h2 < h3, the
//! observed order p solves (f3 - f2)/(f2 - f1) = (h3^p - h2^p)/(h2^p - h1^p) (by
//! bisection on p in (0.1, 8)); the estimate is f0 = f1 - (f2 - f1)/((h2/h1)^p - 1).
//! Its uncertainty is the spread between the two finest extrapolations where there are
//! four or more resolutions (the estimate from the next three), else |f0 - f1|. Where
//! the three differences do not have one sign (no monotone convergence), there is no
//! estimate and the errors are taken against the reference only.

use crate::output::{csv_cells, num, quote, write_atomic, Csv};
use crate::run::{run_sweep, Options, RunObserver, RunSummary};
use crate::Error;
use capflow_scenario::{Design, ScenarioFile};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A converged estimate of one observable.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// The observable.
    pub observable: String,
    /// The extrapolated value.
    pub value: f64,
    /// Its uncertainty (see the module docs).
    pub uncertainty: f64,
    /// The observed order of convergence (NaN for a given estimate).
    pub order: f64,
    /// Whether it is the file's `estimate` (from another study) rather than this
    /// study's own extrapolation.
    pub given: bool,
}

/// One scored choice of a study.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// The case directory's name.
    pub case: String,
    /// The varied values, as table cells.
    pub values: Vec<String>,
    /// Wall-clock seconds of the run.
    pub wall_s: f64,
    /// Lattice site updates of the run.
    pub site_updates: f64,
    /// The observables, in the study's order.
    pub observed: Vec<f64>,
    /// |observed - estimate| per observable (NaN without an estimate).
    pub error_estimate: Vec<f64>,
    /// |observed - reference| per observable (NaN without a reference).
    pub error_reference: Vec<f64>,
    /// Whether no other choice is both faster and more accurate (in the first
    /// observable's error: against the estimate where there is one, else the reference).
    pub pareto: bool,
}

/// What a study found.
#[derive(Debug)]
pub struct StudyReport {
    /// Human-readable summary (also study.md).
    pub text: String,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The choices, in case order.
    pub choices: Vec<Choice>,
    /// The converged estimates (empty without a resolution axis).
    pub estimates: Vec<Estimate>,
}

/// The observable `name` of the run in `dir` with summary `s`: one of
/// `capflow_scenario::STUDY_OBSERVABLES`, or a window's mean ([`window_mean`]).
fn observable(s: &RunSummary, dir: &Path, name: &str) -> f64 {
    if let Some((column, a, b)) = capflow_scenario::windowed_observable(name) {
        let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap_or_default();
        return window_mean(&text, column, a, b);
    }
    match name {
        "late_mean_d_xy" => s.late_mean_d_xy,
        "period_mean_d_xy" => s.period_mean_d_xy,
        "mean_eta" => s.mean_eta,
        "deformation_period" => s.deformation_period,
        "tumbling_rate" => s.tumbling_rate,
        "late_mean_theta" => s.late_mean_theta,
        "final_d_xy" => s.final_d_xy,
        "final_theta" => s.final_theta,
        "max_volume_drift" => s.max_volume_drift,
        _ => f64::NAN,
    }
}

/// The mean of `column` over the rows of a timeseries.csv `text` with a <= T <= b (the
/// rows are at a fixed interval); NaN where the column is missing or the series does
/// not reach the window's end (a run stopped early).
pub fn window_mean(text: &str, column: &str, a: f64, b: f64) -> f64 {
    let mut lines = text.lines();
    let header = csv_cells(lines.next().unwrap_or_default());
    let at = |name: &str| header.iter().position(|h| h == name);
    let (Some(t), Some(c)) = (at("T"), at(column)) else {
        return f64::NAN;
    };
    let (mut sum, mut n, mut last) = (0.0, 0usize, f64::NEG_INFINITY);
    for line in lines {
        let cells = csv_cells(line);
        let value = |k: usize| cells.get(k).and_then(|v| v.parse::<f64>().ok());
        let Some(time) = value(t) else { continue };
        last = last.max(time);
        if (a..=b).contains(&time) {
            sum += value(c).unwrap_or(f64::NAN);
            n += 1;
        }
    }
    // the last row within half a row interval of the end counts as reaching it
    let dt = (b - a) / n.max(1) as f64;
    if n == 0 || last < b - dt {
        return f64::NAN;
    }
    sum / n as f64
}

/// Richardson extrapolation of `f` at resolutions `r0` (any order; the module docs).
pub fn richardson(r0: &[f64], f: &[f64]) -> Option<(f64, f64, f64)> {
    let mut pts: Vec<(f64, f64)> = r0
        .iter()
        .zip(f)
        .map(|(r, v)| (1.0 / r, *v))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0)); // finest (smallest h) first
    let extrapolate = |p: &[(f64, f64)]| -> Option<(f64, f64)> {
        let [(h1, f1), (h2, f2), (h3, f3)] = [p[0], p[1], p[2]];
        let (d21, d32) = (f2 - f1, f3 - f2);
        if d21 == 0.0 || d21.signum() != d32.signum() {
            return None;
        }
        let ratio = d32 / d21;
        let of = |q: f64| (h3.powf(q) - h2.powf(q)) / (h2.powf(q) - h1.powf(q));
        let (mut a, mut b) = (0.1, 8.0);
        if !(of(a) <= ratio && ratio <= of(b)) {
            return None;
        }
        for _ in 0..80 {
            let m = 0.5 * (a + b);
            if of(m) < ratio {
                a = m;
            } else {
                b = m;
            }
        }
        let q = 0.5 * (a + b);
        Some((f1 - d21 / ((h2 / h1).powf(q) - 1.0), q))
    };
    if pts.len() < 3 {
        return None;
    }
    let (f0, p) = extrapolate(&pts[..3])?;
    let spread = if pts.len() >= 4 {
        extrapolate(&pts[1..4]).map_or((f0 - pts[0].1).abs(), |(g, _)| (f0 - g).abs())
    } else {
        (f0 - pts[0].1).abs()
    };
    Some((f0, spread, p))
}

/// Which of the `points` (wall, error) no other point beats in both (smaller or equal
/// in both, smaller in one).
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    points
        .iter()
        .map(|&(w, e)| {
            e.is_finite()
                && !points
                    .iter()
                    .any(|&(w2, e2)| e2.is_finite() && w2 <= w && e2 <= e && (w2 < w || e2 < e))
        })
        .collect()
}

/// Run the study of `path` into `out` (the module docs): the cases through
/// [`run_sweep`], then study.csv and study.md; the speed-against-error figure is the
/// caller's (the CLI's study.png).
pub fn run_study(
    path: &Path,
    out: &Path,
    opts: &Options,
    obs: &mut dyn RunObserver,
) -> Result<StudyReport, Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Input(format!("{}: cannot read the file: {e}", path.display())))?;
    let file = ScenarioFile::parse(path, &text).map_err(|e| Error::Input(e.to_string()))?;
    let Some(study) = file.study.clone() else {
        return Err(Error::Input(format!(
            "{}: no [study] table (a study names the choices to vary and the observables to score)",
            path.display()
        )));
    };
    // run again into the same directory: the finished choices are kept
    let again = std::fs::read_to_string(out.join("scenario.toml")).is_ok_and(|t| t == text);
    let sweep_report = if again {
        crate::run::continue_sweep(path, &text, out, opts, obs)?
    } else {
        run_sweep(path, out, opts, obs)?
    };
    let runs = out.join(opts.shard.map_or("runs.csv".to_string(), |s| s.table()));
    let body = std::fs::read_to_string(&runs)
        .map_err(|e| Error::Failed(format!("{}: {e}", runs.display())))?;
    let sweep_axes = file
        .sweep
        .as_ref()
        .map(|s| s.axes.clone())
        .unwrap_or_default();
    let mut choices = Vec::new();
    for line in body.lines().skip(1) {
        let cells = csv_cells(line);
        let case = cells[0].clone();
        let values = cells[1..=sweep_axes.len()].to_vec();
        let Some(s) = RunSummary::read(&out.join(&case)).filter(RunSummary::finished) else {
            continue; // failed or not finished: in runs.csv with its status
        };
        let dir = out.join(&case);
        choices.push(Choice {
            case,
            values,
            wall_s: s.wall_s,
            site_updates: (s.mlups * 1e6 * s.wall_s).round(),
            observed: study
                .observables
                .iter()
                .map(|o| observable(&s, &dir, o))
                .collect(),
            error_estimate: Vec::new(),
            error_reference: Vec::new(),
            pareto: false,
        });
    }
    // the converged estimate: Richardson along the resolution axis, the other axes held
    // (a product with one varied axis, or one at a time around the file's set-up);
    // else the estimate the file gives
    let res_axis = sweep_axes
        .iter()
        .position(|a| a.path == "simulation.r0_cells");
    let held: Option<Vec<String>> = match file.sweep.as_ref().map(|s| &s.design) {
        Some(Design::OneAtATime { base }) => Some(base.iter().map(|v| v.to_string()).collect()),
        _ if sweep_axes.iter().filter(|a| a.values.len() > 1).count() == 1 => {
            Some(sweep_axes.iter().map(|a| a.values[0].to_string()).collect())
        }
        _ => None,
    };
    let mut estimates = Vec::new();
    if let (Some(k), Some(held)) = (res_axis, held) {
        let series: Vec<&Choice> = choices
            .iter()
            .filter(|c| (0..held.len()).all(|j| j == k || c.values[j] == held[j]))
            .collect();
        let r0: Vec<f64> = series
            .iter()
            .map(|c| c.values[k].parse().unwrap_or(f64::NAN))
            .collect();
        for (j, o) in study.observables.iter().enumerate() {
            let f: Vec<f64> = series.iter().map(|c| c.observed[j]).collect();
            if let Some((value, uncertainty, order)) = richardson(&r0, &f) {
                estimates.push(Estimate {
                    observable: o.clone(),
                    value,
                    uncertainty,
                    order,
                    given: false,
                });
            }
        }
    }
    for (o, value, uncertainty) in &study.estimate {
        if !estimates.iter().any(|e| &e.observable == o) {
            estimates.push(Estimate {
                observable: o.clone(),
                value: *value,
                uncertainty: *uncertainty,
                order: f64::NAN,
                given: true,
            });
        }
    }
    for c in &mut choices {
        for (j, o) in study.observables.iter().enumerate() {
            let est = estimates.iter().find(|e| &e.observable == o);
            c.error_estimate
                .push(est.map_or(f64::NAN, |e| (c.observed[j] - e.value).abs()));
            let r = study.reference.iter().find(|(k, _)| k == o);
            c.error_reference
                .push(r.map_or(f64::NAN, |(_, v)| (c.observed[j] - v).abs()));
        }
    }
    let first_error = |c: &Choice| {
        if c.error_estimate[0].is_finite() {
            c.error_estimate[0]
        } else {
            c.error_reference[0]
        }
    };
    let front = pareto_front(
        &choices
            .iter()
            .map(|c| (c.wall_s, first_error(c)))
            .collect::<Vec<_>>(),
    );
    for (c, p) in choices.iter_mut().zip(front) {
        c.pareto = p;
    }
    // study.csv
    let mut header: Vec<String> = vec!["case".into()];
    header.extend(sweep_axes.iter().map(|a| a.path.clone()));
    header.extend(["wall_s".into(), "site_updates".into()]);
    for o in &study.observables {
        header.extend([
            o.clone(),
            format!("{o}_error_estimate"),
            format!("{o}_error_reference"),
        ]);
    }
    header.push("pareto".into());
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut csv = Csv::new(&h);
    for c in &choices {
        let mut row = vec![c.case.clone()];
        row.extend(c.values.iter().map(|v| quote(v)));
        row.extend([num(c.wall_s), num(c.site_updates)]);
        for j in 0..study.observables.len() {
            row.extend([
                num(c.observed[j]),
                num(c.error_estimate[j]),
                num(c.error_reference[j]),
            ]);
        }
        row.push(c.pareto.to_string());
        csv.row(&row);
    }
    let csv_path = out.join("study.csv");
    write_atomic(&csv_path, csv.as_str().as_bytes())?;
    // study.md
    let mut md = String::new();
    let _ = writeln!(md, "# Study: {}\n", file.base.name);
    let _ = writeln!(
        md,
        "{} choices run ({}), {} scored; observables: {}.\n",
        sweep_report.done + sweep_report.failed,
        sweep_axes
            .iter()
            .map(|a| a.path.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        choices.len(),
        study.observables.join(", ")
    );
    for e in &estimates {
        if e.given {
            let _ = writeln!(
                md,
                "- converged {} = {:.6} +- {:.2e} (given in the file: from another study)",
                e.observable, e.value, e.uncertainty
            );
        } else {
            let _ = writeln!(
                md,
                "- converged {} = {:.6} +- {:.2e} (Richardson over simulation.r0_cells, observed order {:.2})",
                e.observable, e.value, e.uncertainty, e.order
            );
        }
    }
    if let Some(e) = estimates
        .iter()
        .find(|e| e.observable == study.observables[0])
    {
        let within = choices
            .iter()
            .filter(|c| {
                c.observed[0].is_finite() && (c.observed[0] - e.value).abs() <= 0.02 * e.value.abs()
            })
            .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
        let _ = match within {
            Some(c) => writeln!(
                md,
                "- cheapest choice within 2 % of the converged {}: {} ({}) in {:.1} s",
                e.observable,
                c.case,
                c.values.join(", "),
                c.wall_s
            ),
            None => writeln!(
                md,
                "- no choice lies within 2 % of the converged {}",
                e.observable
            ),
        };
    }
    for (k, v) in &study.reference {
        let _ = writeln!(md, "- reference {k} = {v}");
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "| {} |", header.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(header.len()));
    for line in csv.as_str().lines().skip(1) {
        let _ = writeln!(md, "| {} |", csv_cells(line).join(" | "));
    }
    let md_path = out.join("study.md");
    write_atomic(&md_path, md.as_bytes())?;
    let mut files = sweep_report.files;
    files.extend([csv_path, md_path]);
    Ok(StudyReport {
        text: md,
        files,
        choices,
        estimates,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f = 2 + 3 h^2 exactly: the order 2 and the limit 2 come back; with a fourth
    /// resolution the spread is zero; a non-monotone series has no estimate.
    #[test]
    fn richardson_recovers_a_known_limit() {
        let r0 = [4.0, 5.0, 6.0, 8.0];
        let f: Vec<f64> = r0.iter().map(|r: &f64| 2.0 + 3.0 / (r * r)).collect();
        let (f0, spread, p) = richardson(&r0, &f).unwrap();
        assert!(
            (f0 - 2.0).abs() < 1e-9 && (p - 2.0).abs() < 1e-6,
            "{f0} {p}"
        );
        assert!(spread < 1e-9);
        let (g0, _, q) = richardson(&r0[..3], &f[..3]).unwrap();
        assert!((g0 - 2.0).abs() < 1e-9 && (q - 2.0).abs() < 1e-6);
        assert!(richardson(&[4.0, 5.0, 6.0], &[1.0, 1.2, 1.1]).is_none());
        assert!(richardson(&[4.0, 5.0], &[1.0, 1.2]).is_none());
    }

    /// A window's mean: the rows inside the window only, NaN for a missing column or a
    /// series that stops before the window's end.
    #[test]
    fn a_window_mean_averages_the_rows_inside_it() {
        let mut text = String::from("step,T,D_xy,theta\n");
        for k in 0..=100 {
            let t = k as f64 * 0.1;
            text.push_str(&format!("{k},{t},{},0.5\n", if t < 4.0 { 9.0 } else { t }));
        }
        // T = 4.0 .. 6.0 in steps of 0.1 (the rows at 4.0 and 6.0 included): mean 5.0
        let m = window_mean(&text, "D_xy", 4.0, 6.0);
        assert!((m - 5.0).abs() < 1e-12, "{m}");
        assert_eq!(window_mean(&text, "theta", 0.0, 10.0), 0.5);
        assert!(window_mean(&text, "eta", 4.0, 6.0).is_nan());
        assert!(window_mean(&text, "D_xy", 4.0, 12.0).is_nan());
        assert!(window_mean("", "D_xy", 4.0, 6.0).is_nan());
    }

    #[test]
    fn the_pareto_front_is_what_nothing_beats() {
        let pts = [(1.0, 0.5), (2.0, 0.1), (3.0, 0.2), (0.5, 0.9), (4.0, 0.01)];
        assert_eq!(pareto_front(&pts), [true, true, false, true, true]);
    }
}
