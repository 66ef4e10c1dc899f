//! The reduced-order model of the seed (Eq. 11) for a scenario, as library calls: one
//! case's trajectory with its summary ([`single`]), or a sweep's cases in parallel as
//! typed rows ([`sweep`], the rows of phase_diagram.csv), and the CSV and JSON texts
//! `capflow theory` writes ([`trajectory_csv`], [`phase_diagram_csv`],
//! [`single_summary_json`], [`sweep_summary_json`]); a run set beside the theory of its
//! scenario ([`over_run`], [`compare`]: what `capflow compare` reports). The plots stay
//! in the CLI.

use crate::output::{num, Csv};
use crate::{Error, RunSummary};
use capflow_engine::{regime, Sample};
use capflow_scenario::{Case, ScenarioFile, TheoryCase};
use capflow_theory::{solve, Summary, Trajectory};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// theory.csv: `T,theta,phi,R,D_xy,eta` of a sampled trajectory.
pub fn trajectory_csv(traj: &Trajectory) -> Csv {
    let mut csv = Csv::new(&["T", "theta", "phi", "R", "D_xy", "eta"]);
    for i in 0..traj.t.len() {
        csv.row(
            &[
                traj.t[i],
                traj.theta[i],
                traj.phi[i],
                traj.r[i],
                traj.d_xy[i],
                traj.eta[i],
            ]
            .map(num),
        );
    }
    csv
}

/// One row of phase_diagram.csv.
#[derive(Clone, Debug, Serialize)]
pub struct TheoryRow {
    /// Swept values of the case.
    #[serde(skip)]
    pub values: Vec<(String, capflow_scenario::SweepValue)>,
    /// Xi.
    pub xi: f64,
    /// Lambda.
    #[serde(rename = "Lambda")]
    pub lambda: f64,
    /// r2.
    pub r2: f64,
    /// r3.
    pub r3: f64,
    /// Viscosity ratio.
    pub viscosity_ratio: f64,
    /// Initial inclination.
    pub theta0: f64,
    /// Capillary number mu 2s R0 / E.
    pub capillary: f64,
    /// The case's long-time figures.
    pub summary: Summary,
}

/// The columns of phase_diagram.csv, in order.
pub const SWEEP_COLUMNS: [&str; 15] = [
    "xi",
    "Lambda",
    "r2",
    "r3",
    "viscosity_ratio",
    "tumbling_rate",
    "regime",
    "mean_dtheta",
    "mean_dphi",
    "T_D",
    "mean_R",
    "mean_D_xy",
    "mean_eta",
    "capillary",
    "theta0",
];

impl TheoryRow {
    /// The value of a numeric column by its CSV name.
    pub fn column(&self, name: &str) -> f64 {
        let s = &self.summary;
        match name {
            "xi" => self.xi,
            "Lambda" => self.lambda,
            "r2" => self.r2,
            "r3" => self.r3,
            "viscosity_ratio" => self.viscosity_ratio,
            "tumbling_rate" => s.tumbling_rate,
            "mean_dtheta" => s.mean_dtheta,
            "mean_dphi" => s.mean_dphi,
            "T_D" => s.deformation_period.unwrap_or(f64::NAN),
            "mean_R" => s.mean_r,
            "mean_D_xy" => s.mean_d_xy,
            "mean_eta" => s.mean_eta,
            "capillary" => self.capillary,
            "theta0" => self.theta0,
            _ => f64::NAN,
        }
    }

    /// The row's cells in the order of [`SWEEP_COLUMNS`].
    pub fn cells(&self) -> Vec<String> {
        SWEEP_COLUMNS
            .iter()
            .map(|c| {
                if *c == "regime" {
                    self.summary.regime.to_string()
                } else {
                    num(self.column(c))
                }
            })
            .collect()
    }
}

/// One case of a scenario without a sweep: its sampled trajectory (for theory.csv and
/// the plot) and summary; `path` names the scenario in an error.
pub fn single(path: &Path, tc: &TheoryCase) -> Result<(Trajectory, Summary), Error> {
    solve(&tc.model, &tc.options, true)
        .map_err(|e| Error::Failed(format!("{}: {e}", path.display())))
}

/// The summary.json of a single case: its figures, the model's coefficients and the
/// averaging window, with the wall time `wall_s`.
pub fn single_summary_json(
    name: &str,
    tc: &TheoryCase,
    s: &Summary,
    wall_s: f64,
) -> Result<String, Error> {
    json(&SingleSummary {
        scenario: name,
        tumbling_rate: s.tumbling_rate,
        regime: s.regime.to_string(),
        mean_dtheta: s.mean_dtheta,
        mean_dphi: s.mean_dphi,
        deformation_period: s.deformation_period,
        deformation_period_times_xi: s.deformation_period.map(|p| p * tc.xi),
        mean_r: s.mean_r,
        mean_d_xy: s.mean_d_xy,
        mean_eta: s.mean_eta,
        xi: tc.xi,
        lambda: tc.lambda,
        capillary: tc.capillary,
        coefficients: coeffs(tc),
        averaging_window: [
            tc.options.t_transient,
            tc.options.t_transient + tc.options.t_average,
        ],
        wall_s,
    })
}

/// Every case of `cases` (a sweep of the scenario at `path`, with their theory cases
/// `theory_cases`) solved in parallel on `threads` workers (None: all cores), results
/// in case order; `on_case` is called once per finished case (from the workers), for
/// a progress display. A failed case is an error naming its swept values.
pub fn sweep(
    path: &Path,
    cases: &[Case],
    theory_cases: &[TheoryCase],
    threads: Option<usize>,
    on_case: &(dyn Fn() + Sync),
) -> Result<Vec<TheoryRow>, Error> {
    let results: Vec<Result<Summary, String>> = crate::run::pool(threads)?.install(|| {
        theory_cases
            .par_iter()
            .map(|tc| {
                let r = solve(&tc.model, &tc.options, false)
                    .map(|(_, s)| s)
                    .map_err(|e| e.to_string());
                on_case();
                r
            })
            .collect()
    });
    let mut rows = Vec::with_capacity(cases.len());
    for ((case, tc), r) in cases.iter().zip(theory_cases).zip(results) {
        let summary = r.map_err(|e| {
            let at: Vec<String> = case
                .values
                .iter()
                .map(|(p, v)| format!("{p} = {v}"))
                .collect();
            Error::Failed(format!(
                "{}: the case {} failed: {e}",
                path.display(),
                at.join(", ")
            ))
        })?;
        rows.push(row(case, tc, summary));
    }
    Ok(rows)
}

/// phase_diagram.csv: one row per case, [`SWEEP_COLUMNS`].
pub fn phase_diagram_csv(rows: &[TheoryRow]) -> Csv {
    let mut csv = Csv::new(&SWEEP_COLUMNS);
    for r in rows {
        csv.row(&r.cells());
    }
    csv
}

/// The regimes of `rows` and how many cases each has, by name.
pub fn regime_counts(rows: &[TheoryRow]) -> std::collections::BTreeMap<String, usize> {
    let mut counts = std::collections::BTreeMap::new();
    for r in rows {
        *counts.entry(r.summary.regime.to_string()).or_insert(0usize) += 1;
    }
    counts
}

/// The summary.json of a sweep: the cases, the regime counts, the wall time, the
/// threads and the axes.
pub fn sweep_summary_json(
    file: &ScenarioFile,
    rows: &[TheoryRow],
    wall_s: f64,
    threads: Option<usize>,
) -> Result<String, Error> {
    let summary = serde_json::json!({
        "scenario": file.base.name,
        "cases": rows.len(),
        "regime_counts": regime_counts(rows),
        "wall_s": wall_s,
        "threads": threads.unwrap_or_else(rayon::current_num_threads),
        "axes": file.sweep.as_ref().map(|s| s.axes.iter().map(|a| serde_json::json!({"path": a.path, "values": a.values.iter().map(|v| match v.as_f64() { Some(x) => serde_json::json!(x), None => serde_json::json!(v.to_string()) }).collect::<Vec<_>>()})).collect::<Vec<_>>()),
    });
    json(&summary)
}

fn json<T: Serialize>(v: &T) -> Result<String, Error> {
    serde_json::to_string_pretty(v)
        .map(|s| s + "\n")
        .map_err(|e| Error::Failed(format!("cannot encode the summary: {e}")))
}

#[derive(Serialize)]
struct SingleSummary<'a> {
    scenario: &'a str,
    tumbling_rate: f64,
    regime: String,
    mean_dtheta: f64,
    mean_dphi: f64,
    deformation_period: Option<f64>,
    deformation_period_times_xi: Option<f64>,
    mean_r: f64,
    mean_d_xy: f64,
    mean_eta: f64,
    xi: f64,
    #[serde(rename = "Lambda")]
    lambda: f64,
    capillary: f64,
    coefficients: Coeffs,
    averaging_window: [f64; 2],
    wall_s: f64,
}

#[derive(Serialize)]
struct Coeffs {
    z1: f64,
    z2: f64,
    f1: f64,
    f2: f64,
    f3: f64,
    h1: f64,
    h2: f64,
    h3: f64,
    excess_area: f64,
    gamma: f64,
    pi: f64,
}

fn coeffs(tc: &TheoryCase) -> Coeffs {
    let k = &tc.model.c;
    Coeffs {
        z1: k.z1,
        z2: k.z2,
        f1: k.f1,
        f2: k.f2,
        f3: k.f3,
        h1: k.h1,
        h2: k.h2,
        h3: k.h3,
        excess_area: k.delta,
        gamma: tc.model.gamma,
        pi: tc.model.pi,
    }
}

fn row(case: &Case, tc: &TheoryCase, summary: Summary) -> TheoryRow {
    let c = &case.scenario.capsule;
    TheoryRow {
        values: case.values.clone(),
        xi: tc.xi,
        lambda: tc.lambda,
        r2: c.r2,
        r3: c.r3,
        viscosity_ratio: c.viscosity_ratio,
        theta0: c.theta0,
        capillary: tc.capillary,
        summary,
    }
}

/// The theory of `tc` (the scenario at `path`) over a run's whole span, 0 to `t_end`,
/// sampled at least 20 times, for setting beside the run's rows.
pub fn over_run(path: &Path, tc: &TheoryCase, t_end: f64) -> Result<Trajectory, Error> {
    let mut o = tc.options;
    o.t_end = t_end;
    o.t_transient = 0.0;
    o.t_average = o.t_end;
    o.sample_dt = o.sample_dt.min(o.t_end / 20.0);
    solve(&tc.model, &o, true)
        .map(|(traj, _)| traj)
        .map_err(|e| Error::Failed(format!("{}: theory: {e}", path.display())))
}

/// A run set beside the theory of its scenario (what `capflow compare` adds to a run).
#[derive(Debug, Serialize)]
pub struct Comparison {
    /// The simulation's regime (theta(T) rule).
    pub simulation_regime: String,
    /// The theory's regime by the same rule over the same time span.
    pub theory_regime: String,
    /// The simulation's tumbling rate (second half of the run).
    pub simulation_tumbling_rate: f64,
    /// The theory's tumbling rate over the same second half.
    pub theory_tumbling_rate: f64,
    /// Root-mean-square difference of D_xy over the simulation's samples.
    pub rms_d_xy: f64,
    /// Root-mean-square difference of theta (radians).
    pub rms_theta: f64,
    /// The simulation's intrinsic viscosity \[eta\] (Eq. 39, from the membrane's
    /// stresslet), averaged from `eta_from` to the end (summary.json's `mean_eta`).
    pub simulation_mean_eta: f64,
    /// The theory's \[eta\] (Eq. 39-40) averaged over the same window.
    pub theory_mean_eta: f64,
    /// Start of the averaging window of both (the seed's T).
    pub eta_from: f64,
}

/// The run's rows `samples` and summary set beside the theory's trajectory `traj` over
/// the same span ([`over_run`]): regimes by the same rule, tumbling rates over the
/// second half, root-mean-square differences of D_xy and theta at the run's samples,
/// and the mean intrinsic viscosity over the summary's window.
pub fn compare(samples: &[Sample], summary: &RunSummary, traj: &Trajectory) -> Comparison {
    let interp = |v: &[f64], t: f64| -> f64 {
        let k = traj
            .t
            .partition_point(|&x| x < t)
            .clamp(1, traj.t.len() - 1);
        let (t0, t1) = (traj.t[k - 1], traj.t[k]);
        let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        v[k - 1] + s * (v[k] - v[k - 1])
    };
    let s = samples;
    let n = s.len().max(1) as f64;
    let rms = |f: &dyn Fn(&Sample) -> f64, v: &[f64]| {
        (s.iter()
            .map(|x| (f(x) - interp(v, x.t)).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    };
    let t_end = s.last().map_or(0.0, |x| x.t);
    let half = 0.5 * t_end;
    let (th_a, th_b) = (interp(&traj.theta, half), interp(&traj.theta, t_end));
    let (ph_a, ph_b) = (interp(&traj.phi, half), interp(&traj.phi, t_end));
    let (theory_regime, _) = regime::classify(&traj.t, &traj.theta);
    Comparison {
        simulation_regime: summary.regime.clone(),
        theory_regime,
        simulation_tumbling_rate: summary.tumbling_rate,
        theory_tumbling_rate: (th_b - th_a) / ((th_b - th_a) + (ph_b - ph_a)),
        rms_d_xy: rms(&|x| x.d_xy, &traj.d_xy),
        rms_theta: rms(&|x| x.theta, &traj.theta),
        simulation_mean_eta: summary.mean_eta,
        theory_mean_eta: window_mean(&traj.t, &traj.eta, summary.eta_from, t_end),
        eta_from: summary.eta_from,
    }
}

/// The time average of `v(t)` (trapezoids over the samples) from `a` to `b`; NaN
/// for an empty window.
fn window_mean(t: &[f64], v: &[f64], a: f64, b: f64) -> f64 {
    let mut sum = 0.0;
    for k in 1..t.len() {
        let (t0, t1) = (t[k - 1].max(a), t[k].min(b));
        if t1 > t0 {
            let at = |x: f64| v[k - 1] + (v[k] - v[k - 1]) * (x - t[k - 1]) / (t[k] - t[k - 1]);
            sum += 0.5 * (at(t0) + at(t1)) * (t1 - t0);
        }
    }
    if b > a {
        sum / (b - a)
    } else {
        f64::NAN
    }
}
