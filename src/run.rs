//! `capflow run`, `capflow run --resume` and `capflow compare` for the command line: the
//! runs themselves are capflow-driver's ([`capflow_driver::run`](mod@capflow_driver::run); its module docs list
//! the output directory and the restart); this module adds what a terminal user sees
//! (a progress bar or a line every 10 %, warnings on stderr), the timeseries.png plot,
//! and `compare`, which sets a run beside the reduced-order theory.

use crate::output::write_atomic;
use crate::plot::{self, Line};
use capflow_driver::theory::{self, Comparison};
use capflow_driver::Error as CommandError;
use capflow_driver::{Options, Run, RunObserver};
use capflow_engine::Sample;
use capflow_scenario::{ScenarioFile, TheoryCase};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use capflow_driver::{
    capsule_mesh, checked_cases, LatticeSummary, Printed, RunReport, RunSummary, SweepReport,
};

/// Options of `capflow run`.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunOptions {
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Draw a progress bar (otherwise a line every 10 % on stderr, unless `quiet`).
    pub progress: bool,
    /// No progress output at all (tests).
    pub quiet: bool,
    /// Stop after this many steps with a checkpoint, as a killed run would have left
    /// it (for tests of `--resume`).
    pub stop_after: Option<u64>,
    /// Run only this shard of a sweep (`--shard I/N`).
    pub shard: Option<capflow_driver::Shard>,
    /// How many cases of a sweep at once (`--cases-at-once N`); None: decided from the
    /// case sizes ([`capflow_driver::cases_at_once`]).
    pub cases_at_once: Option<usize>,
}

impl RunOptions {
    fn driver(&self) -> Options {
        Options {
            threads: self.threads,
            stop_after: self.stop_after,
            shard: self.shard,
            cases_at_once: self.cases_at_once,
        }
    }
}

/// Progress output: a bar on a terminal, a line every 10 % otherwise.
struct Progress {
    bar: Option<ProgressBar>,
    quiet: bool,
    start: Instant,
    start_step: u64,
    total: u64,
    next_line: u64,
    sites: f64,
    dt_seed: f64,
    t_end: f64,
    /// A short flag shown on every progress line once the run has warned.
    flag: String,
}

impl Progress {
    fn new(opts: &RunOptions, st: &Run) -> Self {
        let total = st.case().steps;
        let bar = (opts.progress && !opts.quiet).then(|| {
            let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template(
                    "{bar:30.cyan/blue} {pos}/{len} steps  {msg}  eta {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b.set_position(st.steps());
            b
        });
        Self {
            bar,
            quiet: opts.quiet,
            start: Instant::now(),
            start_step: st.steps(),
            total,
            next_line: st.steps() + total.div_ceil(10),
            sites: st.case().updates_per_step(),
            dt_seed: st.case().dt_seed(),
            t_end: st.t_end(),
            // a resumed run that had warned says so from its first line
            flag: [
                (st.volume_warnings(), " | VOLUME DRIFT (see summary.json)"),
                (st.mesh_warnings(), " | MESH ANGLE (see summary.json)"),
            ]
            .iter()
            .filter(|(w, _)| !w.is_empty())
            .map(|(_, f)| *f)
            .collect(),
        }
    }

    /// Say `msg` once, above the bar or on its own line, and flag every later line.
    fn warn(&mut self, msg: &str, flag: String) {
        if let Some(b) = &self.bar {
            b.println(format!("warning: {msg}"));
        } else if !self.quiet {
            eprintln!("warning: {msg}");
        }
        // the flags add up (a volume drift and a degraded mesh)
        self.flag.push_str(&flag);
    }

    fn update(&mut self, step: u64) {
        let el = self.start.elapsed().as_secs_f64().max(1e-9);
        let done = (step - self.start_step) as f64;
        let mlups = done * self.sites / el * 1e-6;
        let t = step as f64 * self.dt_seed;
        if let Some(b) = &self.bar {
            if step.is_multiple_of(20) || step == self.total {
                b.set_position(step);
                b.set_message(format!(
                    "T = {t:.2}/{} | {mlups:.1} MLUPS{}",
                    self.t_end, self.flag
                ));
            }
        } else if !self.quiet && (step >= self.next_line || step == self.total) {
            let left = (self.total - step) as f64 / (done / el);
            eprintln!(
                "step {step}/{} ({:.0} %), T = {t:.2}/{}, {mlups:.1} MLUPS, {left:.0} s left{}",
                self.total,
                100.0 * step as f64 / self.total as f64,
                self.t_end,
                self.flag
            );
            self.next_line = step + self.total.div_ceil(10);
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// The command line's observer: progress and warnings on stderr, the plot in the
/// results.
struct Terminal {
    opts: RunOptions,
    progress: Option<Progress>,
}

impl Terminal {
    fn new(opts: RunOptions) -> Self {
        Self {
            opts,
            progress: None,
        }
    }
}

impl RunObserver for Terminal {
    fn started(&mut self, run: &Run) {
        if !self.opts.quiet {
            for w in run.case().warnings() {
                eprintln!("warning: {w}");
            }
        }
        self.progress = Some(Progress::new(&self.opts, run));
    }

    fn stepped(&mut self, run: &Run) {
        if let Some(p) = &mut self.progress {
            p.update(run.steps());
        }
    }

    fn warned(&mut self, _run: &Run, message: &str, flag: &str) {
        if let Some(p) = &mut self.progress {
            p.warn(message, flag.to_string());
        }
    }

    fn stopped(&mut self) {
        if let Some(p) = self.progress.take() {
            p.finish();
        }
    }

    fn results(
        &mut self,
        run: &Run,
        out: &Path,
        summary: &RunSummary,
    ) -> Result<Vec<PathBuf>, CommandError> {
        let s = run.samples();
        let pts = |f: fn(&Sample) -> f64| s.iter().map(|x| (x.t, f(x))).collect::<Vec<_>>();
        let png = out.join("timeseries.png");
        let title = format!("{}: regime {}", run.name(), summary.regime);
        plot::stacked(
            &png,
            &title,
            "T = 2 s t",
            &[
                (
                    "D_xy",
                    vec![Line {
                        label: "simulation".into(),
                        points: pts(|x| x.d_xy),
                    }],
                ),
                (
                    "theta (rad)",
                    vec![Line {
                        label: "simulation".into(),
                        points: pts(|x| x.theta),
                    }],
                ),
                (
                    "V/V0, A/A0",
                    vec![
                        Line {
                            label: "volume".into(),
                            points: pts(|x| x.volume_rel),
                        },
                        Line {
                            label: "area".into(),
                            points: pts(|x| x.area_rel),
                        },
                    ],
                ),
            ],
        )
        .map_err(|e| CommandError::Failed(format!("{}: {e}", png.display())))?;
        Ok(vec![png])
    }

    fn case_started(&mut self, name: &str, index: usize, count: usize, label: &str) {
        if !self.opts.quiet {
            eprintln!("{name} ({}/{count}): {label}", index + 1);
        }
    }

    fn case_ended(&mut self, name: &str, ok: bool) {
        if !self.opts.quiet {
            eprintln!(
                "{name}: {}",
                if ok { "ended" } else { "failed (see runs.csv)" }
            );
        }
    }

    fn note(&mut self, message: &str) {
        if !self.opts.quiet {
            eprintln!("{message}");
        }
    }

    fn concurrent(&self) -> Box<dyn RunObserver> {
        // the plots, no progress lines (they would interleave with the other cases')
        Box::new(Terminal::new(RunOptions {
            quiet: true,
            progress: false,
            ..self.opts
        }))
    }
}

/// `capflow run FILE --out DIR` for a file of one case (a sweep is refused here: see
/// [`run_any`]).
pub fn run(path: &Path, out: &Path, opts: RunOptions) -> Result<RunReport, CommandError> {
    capflow_driver::run(path, out, &opts.driver(), &mut Terminal::new(opts))
}

/// `capflow run FILE --out DIR`: one case, or every case of a sweep ([`run_sweep`]).
pub fn run_any(path: &Path, out: &Path, opts: RunOptions) -> Result<Printed, CommandError> {
    capflow_driver::run_any(path, out, &opts.driver(), &mut Terminal::new(opts))
}

/// `capflow run --resume DIR`: a run, or a sweep of runs, continued.
pub fn resume_any(dir: &Path, opts: RunOptions) -> Result<Printed, CommandError> {
    capflow_driver::resume_any(dir, &opts.driver(), &mut Terminal::new(opts))
}

/// `capflow run --resume DIR`: continue the run whose checkpoint is in `dir`.
pub fn resume(dir: &Path, opts: RunOptions) -> Result<RunReport, CommandError> {
    capflow_driver::resume(dir, &opts.driver(), &mut Terminal::new(opts))
}

/// `capflow run FILE --out DIR` for a file with a `[sweep]`: every case a complete run
/// in `DIR/case_NNN/`, `DIR/runs.csv` the simulated phase diagram
/// ([`capflow_driver::run_sweep`]).
pub fn run_sweep(path: &Path, out: &Path, opts: RunOptions) -> Result<SweepReport, CommandError> {
    capflow_driver::run_sweep(path, out, &opts.driver(), &mut Terminal::new(opts))
}

/// `capflow merge DIR... --out DIR`: a sweep's shards joined into one runs.csv
/// ([`capflow_driver::merge`]).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<SweepReport, CommandError> {
    capflow_driver::merge(dirs, out)
}

fn input(e: capflow_scenario::ScenarioError) -> CommandError {
    CommandError::Input(e.to_string())
}

/// `capflow compare FILE --out DIR`: the simulation and the reduced-order theory of the
/// same scenario, theta(T) and D_xy(T) of both on one figure (compare.png).
pub fn compare(
    path: &Path,
    out: &Path,
    opts: RunOptions,
) -> Result<(RunReport, Comparison), CommandError> {
    let file = ScenarioFile::load(path).map_err(input)?;
    // Fail before the long run if the theory cannot take this case.
    let tc = TheoryCase::new(path, &file.base).map_err(input)?;
    let mut report = run(path, out, opts)?;
    let traj = theory::over_run(path, &tc, file.base.run.t_end)?;
    let csv = theory::trajectory_csv(&traj);
    let theory_csv = out.join("theory.csv");
    write_atomic(&theory_csv, csv.as_str().as_bytes())?;
    let cmp = theory::compare(&report.samples, &report.summary, &traj);
    let s = &report.samples;
    let json_path = out.join("compare.json");
    let json = serde_json::to_string_pretty(&cmp)
        .map_err(|e| CommandError::Failed(format!("compare.json: {e}")))?;
    write_atomic(&json_path, json.as_bytes())?;
    let sim_pts = |f: fn(&Sample) -> f64| s.iter().map(|x| (x.t, f(x))).collect::<Vec<_>>();
    let th_pts = |v: &[f64]| {
        traj.t
            .iter()
            .copied()
            .zip(v.iter().copied())
            .collect::<Vec<_>>()
    };
    let png = out.join("compare.png");
    let line = |label: &str, points| Line {
        label: label.into(),
        points,
    };
    plot::stacked(
        &png,
        &format!(
            "{}: simulation ({}) and theory ({})",
            file.base.name, cmp.simulation_regime, cmp.theory_regime
        ),
        "T = 2 s t",
        &[
            (
                "D_xy",
                vec![
                    line("simulation", sim_pts(|x| x.d_xy)),
                    line("theory (Eq. 34-35)", th_pts(&traj.d_xy)),
                ],
            ),
            (
                "theta (rad)",
                vec![
                    line("simulation", sim_pts(|x| x.theta)),
                    line("theory (Eq. 11)", th_pts(&traj.theta)),
                ],
            ),
            (
                "[eta]",
                vec![
                    line("simulation (stresslet)", sim_pts(|x| x.eta)),
                    line("theory (Eq. 39-40)", th_pts(&traj.eta)),
                ],
            ),
        ],
    )
    .map_err(|e| CommandError::Failed(format!("{}: {e}", png.display())))?;
    report.files.extend([theory_csv, json_path, png]);
    let _ = writeln!(
        report.text,
        "theory: regime {}, tumbling rate {:.4}; rms difference D_xy {:.4}, theta {:.4} rad; mean [eta] from T = {:.2}: simulation {:.4}, theory {:.4}",
        cmp.theory_regime,
        cmp.theory_tumbling_rate,
        cmp.rms_d_xy,
        cmp.rms_theta,
        cmp.eta_from,
        cmp.simulation_mean_eta,
        cmp.theory_mean_eta
    );
    Ok((report, cmp))
}

/// The dotted keys and values of a TOML table, flattened (`simulation.kernel.type` =
/// `"peskin4"`), for telling runs apart.
fn flatten(prefix: &str, t: &toml::Table, out: &mut std::collections::BTreeMap<String, String>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(inner) => flatten(&key, inner, out),
            toml::Value::String(s) => {
                out.insert(key, s.clone());
            }
            other => {
                out.insert(key, other.to_string());
            }
        }
    }
}

/// `capflow overlay DIR... --out FILE.png`: the time series of several runs on one
/// figure, one panel per column of timeseries.csv (`columns`, e.g. D_xy and theta), a
/// line per run labelled by what differs between the runs' scenarios (the dotted keys
/// whose values are not the same in all of them, those the run sets; the directory's
/// name where it sets none of them).
pub fn overlay(dirs: &[PathBuf], columns: &[String], png: &Path) -> Result<String, CommandError> {
    if dirs.is_empty() {
        return Err(CommandError::Input(
            "overlay: give at least one run directory".into(),
        ));
    }
    let mut keys = Vec::new();
    let mut series = Vec::new();
    for d in dirs {
        let scen = d.join("scenario.toml");
        let text = std::fs::read_to_string(&scen).map_err(|e| {
            CommandError::Input(format!(
                "{}: {e}; is {} a `capflow run` directory?",
                scen.display(),
                d.display()
            ))
        })?;
        let table: toml::Table = toml::from_str(&text)
            .map_err(|e| CommandError::Input(format!("{}: {}", scen.display(), e.message())))?;
        let mut flat = std::collections::BTreeMap::new();
        flatten("", &table, &mut flat);
        keys.push(flat);
        let ts = d.join("timeseries.csv");
        let body = std::fs::read_to_string(&ts)
            .map_err(|e| CommandError::Input(format!("{}: {e}", ts.display())))?;
        let mut lines = body.lines();
        let head: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
        let col = |name: &str| {
            head.iter().position(|h| *h == name).ok_or_else(|| {
                CommandError::Input(format!(
                    "{}: no column `{name}` (it has {})",
                    ts.display(),
                    head.join(", ")
                ))
            })
        };
        let it = col("T")?;
        let ks = columns
            .iter()
            .map(|c| col(c))
            .collect::<Result<Vec<_>, _>>()?;
        let rows: Vec<Vec<f64>> = lines
            .map(|l| {
                l.split(',')
                    .map(|v| v.parse().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect();
        series.push((it, ks, rows));
    }
    // what differs between the runs (the name and description aside)
    let all: std::collections::BTreeSet<&String> = keys.iter().flat_map(|k| k.keys()).collect();
    let differing: Vec<&String> = all
        .into_iter()
        .filter(|k| !["name", "description"].contains(&k.as_str()))
        .filter(|k| {
            let first = keys[0].get(*k);
            keys.iter().any(|m| m.get(*k) != first)
        })
        .collect();
    let labels: Vec<String> = dirs
        .iter()
        .zip(&keys)
        .map(|(d, k)| {
            // the keys this run sets (one it lacks takes the default)
            let parts: Vec<String> = differing
                .iter()
                .filter_map(|key| k.get(*key).map(|v| format!("{key} = {v}")))
                .collect();
            if parts.is_empty() {
                d.file_name()
                    .map_or_else(|| d.display().to_string(), |n| n.to_string_lossy().into())
            } else {
                parts.join(", ")
            }
        })
        .collect();
    let panels: Vec<(&str, Vec<Line>)> = columns
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let lines = series
                .iter()
                .zip(&labels)
                .map(|((it, ks, rows), label)| Line {
                    label: label.clone(),
                    points: rows.iter().map(|r| (r[*it], r[ks[c]])).collect(),
                })
                .collect();
            (name.as_str(), lines)
        })
        .collect();
    let title = if differing.is_empty() {
        format!("{} runs", dirs.len())
    } else {
        format!(
            "{} runs differing in {}",
            dirs.len(),
            differing
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    plot::stacked(png, &title, "T = 2 s t", &panels)
        .map_err(|e| CommandError::Failed(format!("{}: {e}", png.display())))?;
    Ok(format!("{title}\nwrote {}\n", png.display()))
}

/// `capflow study FILE --out DIR`: the study's choices run as a sweep, scored
/// ([`capflow_driver::study`]: study.csv, study.md), and the speed-against-error
/// figure study.png (the first observable's error against wall time, log-log, the
/// Pareto front marked).
pub fn study(
    path: &Path,
    out: &Path,
    opts: RunOptions,
) -> Result<capflow_driver::study::StudyReport, CommandError> {
    let mut report =
        capflow_driver::study::run_study(path, out, &opts.driver(), &mut Terminal::new(opts))?;
    // the text the study ran with (its copy in DIR), not the file as it may be now
    let text = std::fs::read_to_string(out.join("scenario.toml")).map_err(|e| {
        CommandError::Input(format!("{}: {e}", out.join("scenario.toml").display()))
    })?;
    let file = ScenarioFile::parse(path, &text).map_err(input)?;
    let first = file
        .study
        .as_ref()
        .and_then(|s| s.observables.first().cloned())
        .unwrap_or_default();
    let against = if report.estimates.iter().any(|e| e.observable == first) {
        "the converged estimate"
    } else {
        "the reference"
    };
    let points: Vec<(f64, f64, String)> = report
        .choices
        .iter()
        .map(|c| {
            let e = if c.error_estimate[0].is_finite() {
                c.error_estimate[0]
            } else {
                c.error_reference[0]
            };
            let names = file.sweep.as_ref().map(|s| &s.axes[..]).unwrap_or(&[]);
            // one at a time: only the value that differs from the base ("base" for it)
            let base: Option<Vec<String>> = match file.sweep.as_ref().map(|s| &s.design) {
                Some(capflow_scenario::Design::OneAtATime { base }) => {
                    Some(base.iter().map(|v| v.to_string()).collect())
                }
                _ => None,
            };
            let label: Vec<String> = names
                .iter()
                .zip(&c.values)
                .enumerate()
                .filter(|(j, (_, v))| base.as_ref().is_none_or(|b| &b[*j] != *v))
                .map(|(_, (a, v))| {
                    let name = a.path.strip_prefix("simulation.").unwrap_or(&a.path);
                    format!("{name} = {}", short_value(v))
                })
                .collect();
            let label = if label.is_empty() {
                "base".to_string()
            } else {
                label.join(", ")
            };
            (c.wall_s, e, label)
        })
        .collect();
    let front: Vec<bool> = report.choices.iter().map(|c| c.pareto).collect();
    let png = out.join("study.png");
    plot::pareto(
        &png,
        &format!("{}: speed against error", file.base.name),
        &format!("|{first} - {against}|"),
        &points,
        &front,
    )
    .map_err(|e| CommandError::Failed(format!("{}: {e}", png.display())))?;
    report.files.push(png);
    Ok(report)
}

/// A plugin spec as a plot label: its values without the key names' quoting
/// (`{ type = "lbm_two_level", precision = "f32" }` -> `lbm_two_level, precision f32`).
fn short_value(v: &str) -> String {
    if !v.starts_with('{') {
        return v.to_string();
    }
    v.trim_matches(|c| c == '{' || c == '}' || c == ' ')
        .replace("type = ", "")
        .replace(" = ", " ")
        .replace('"', "")
}
