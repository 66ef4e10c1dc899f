//! The `capflow` subcommands as library functions (the binary only parses arguments
//! and maps errors to exit codes), so tests call them directly.

use crate::output::{num, write_atomic};
use crate::plot::{self, Line, RegimePanel};
use capflow_core::{registry, Family};
use capflow_driver::theory::{self, TheoryRow};
use capflow_scenario::{ScenarioError, ScenarioFile, SimulationCase, TheoryCase};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a command failed, and its exit code: the driver's error type.
pub use capflow_driver::Error as CommandError;

/// `capflow plugins [TAG]`: the registry, or one plugin's documentation.
pub fn plugins(tag: Option<&str>) -> Result<String, CommandError> {
    let all = registry();
    let mut out = String::new();
    match tag {
        None => {
            let _ = writeln!(out, "{:<8} {:<14} summary", "family", "tag");
            for d in &all {
                let _ = writeln!(out, "{:<8} {:<14} {}", d.family.name(), d.tag, d.summary);
            }
            for fam in [
                Family::Flow,
                Family::Law,
                Family::Bending,
                Family::Kernel,
                Family::Fluid,
            ] {
                if !all.iter().any(|d| d.family == fam) {
                    let _ = writeln!(out, "{:<8} {:<14} (none registered yet)", fam.name(), "-");
                }
            }
        }
        Some(t) => {
            let d = capflow_core::plugin::find(t).ok_or_else(|| {
                let tags: Vec<&str> = all.iter().map(|d| d.tag).collect();
                CommandError::Input(format!(
                    "no plugin has the tag `{t}` (registered: {})",
                    tags.join(", ")
                ))
            })?;
            let _ = writeln!(
                out,
                "{} ({}): {}\n\n{}\n\nexample:\n  {}",
                d.tag, d.family, d.summary, d.docs, d.example
            );
        }
    }
    Ok(out)
}

/// The scenario file to use for `path` changed by `--set` `settings`
/// ([`capflow_scenario::overrides`]) and, where its `[simulation]` has a
/// `target_error`, with the set-up that target chose written in
/// ([`capflow_driver::target`]; the choice is returned for printing): `path` itself
/// without either; otherwise the changed text written to `out/input.toml` (the run's
/// own directory, so that the scenario that ran stays beside its outputs) or, for
/// `check`, which has no directory, to a file in the system's temporary directory.
pub fn with_settings(
    path: &Path,
    settings: &[capflow_scenario::overrides::Setting],
    out: Option<&Path>,
) -> Result<(PathBuf, Option<capflow_driver::target::Chosen>), CommandError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CommandError::Input(format!("{}: cannot read the file: {e}", path.display()))
    })?;
    let mut changed = if settings.is_empty() {
        None
    } else {
        Some(capflow_scenario::overrides::apply(path, &text, settings)?)
    };
    let chosen = capflow_driver::target::choose(path, changed.as_deref().unwrap_or(&text))?;
    if let Some(c) = &chosen {
        changed = Some(c.text.clone());
    }
    let Some(changed) = changed else {
        return Ok((path.to_path_buf(), None));
    };
    let target = match out {
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .map_err(|e| CommandError::Failed(format!("{}: {e}", dir.display())))?;
            dir.join("input.toml")
        }
        None => std::env::temp_dir().join(format!(
            "capflow-check-{}-{}",
            std::process::id(),
            path.file_name()
                .map_or("scenario.toml".into(), |n| n.to_string_lossy())
        )),
    };
    write_atomic(&target, changed.as_bytes())?;
    Ok((target, chosen))
}

/// `capflow check FILE`: validate every case and print the derived quantities.
pub fn check(path: &Path) -> Result<String, CommandError> {
    let file = ScenarioFile::load(path)?;
    let cases = file.cases()?;
    let mut out = String::new();
    let _ = writeln!(out, "scenario  {} ({})", file.base.name, path.display());
    if let Some(s) = &file.sweep {
        let _ = writeln!(out, "sweep     {} cases", s.len());
        for a in &s.axes {
            let (lo, hi) = (&a.values[0], &a.values[a.values.len() - 1]);
            let _ = writeln!(
                out,
                "  {:<24} {} values, {} .. {}",
                a.path,
                a.values.len(),
                lo,
                hi
            );
        }
        if let Some(x) = &file.base.plot.x {
            if s.axis(x).is_none() {
                return Err(ScenarioError::new_at(
                    path,
                    "plot.x",
                    format!("`{x}` is not a sweep axis"),
                )
                .into());
            }
            if s.axis(x).is_some_and(|a| !a.is_numeric()) {
                return Err(ScenarioError::new_at(
                    path,
                    "plot.x",
                    format!("the sweep axis `{x}` has values that are not numbers; a line plot needs a numeric axis"),
                )
                .into());
            }
        }
    }
    // Every case must be usable by the theory; report the first that is not.
    let mut theory_note = None;
    for case in &cases {
        if let Err(e) = TheoryCase::new(path, &case.scenario) {
            theory_note = Some(e.to_string());
            break;
        }
    }
    let first = &cases[0].scenario;
    let c = &first.capsule;
    let _ = writeln!(
        out,
        "{}",
        if file.sweep.is_some() {
            "first case:"
        } else {
            "case:"
        }
    );
    let _ = writeln!(
        out,
        "  capsule   r2 = {}, r3 = {}, theta0 = {} rad, viscosity ratio = {}, law = {}",
        c.r2,
        c.r3,
        c.theta0,
        c.viscosity_ratio,
        c.law_tag()
    );
    let shape = capflow_theory::Ellipsoid::equal_volume(c.r2, c.r3);
    let a = shape.a;
    let _ = writeln!(
        out,
        "  axes      a/R0 = ({:.6}, {:.6}, {:.6}), excess area Delta = {:.6e}",
        a[0],
        a[1],
        a[2],
        shape.excess_area()
    );
    let ints = shape.integrals();
    let _ = writeln!(
        out,
        "  g         ({:.8}, {:.8}, {:.8})",
        ints.g[0], ints.g[1], ints.g[2]
    );
    let _ = writeln!(
        out,
        "  g'        ({:.8}, {:.8}, {:.8})",
        ints.gp[0], ints.gp[1], ints.gp[2]
    );
    let _ = writeln!(
        out,
        "  g''       ({:.8}, {:.8}, {:.8})",
        ints.gpp[0], ints.gpp[1], ints.gpp[2]
    );
    match TheoryCase::new(path, first) {
        Ok(tc) => {
            let k = &tc.model.c;
            let _ = writeln!(
                out,
                "  A.10      z1 = {:.8}, z2 = {:.8}, f1 = {:.8}, f2 = {:.8}, f3 = {:.8}",
                k.z1, k.z2, k.f1, k.f2, k.f3
            );
            let _ = writeln!(
                out,
                "  Eq. 11    h1 = {:.8}, h2 = {:.8}, h3 = {:.8}",
                k.h1, k.h2, k.h3
            );
            let _ = writeln!(out, "  flow      Xi = {}", tc.xi);
            let given = if c.lambda.is_some() {
                "Lambda given"
            } else {
                "capillary given"
            };
            let _ = writeln!(out, "  stiffness Lambda = {:.8}, E/(mu s R0) = {:.8}, capillary mu 2s R0/E = {:.8} ({given})", tc.lambda, tc.modulus, tc.capillary);
            let _ = writeln!(
                out,
                "  Eq. 34    Gamma = {:.6}, Pi = {:.6}, R(0) = {:.6}",
                tc.model.gamma,
                tc.model.pi,
                tc.model.initial_r()
            );
            let o = &tc.options;
            let _ = writeln!(
                out,
                "  numerics  {:?}, transient {} + window {} (1/(2s)), samples every {}",
                o.integrator, o.t_transient, o.t_average, o.sample_dt
            );
        }
        Err(e) => {
            let _ = writeln!(out, "  theory    not applicable: {e}");
        }
    }
    simulation_report(&mut out, path, &file, first)?;
    if file.base.simulation.is_some() && file.sweep.is_some() {
        // a sweep of runs: every case must be runnable (as `capflow run` checks)
        capflow_driver::checked_cases(path, &file)?;
        let _ = writeln!(out, "ok: {} case(s) valid for `capflow run`", cases.len());
    }
    if let Some(note) = theory_note {
        let _ = writeln!(out, "theory: {note}");
    } else {
        let _ = writeln!(
            out,
            "ok: {} case(s) valid for `capflow theory`",
            cases.len()
        );
    }
    Ok(out)
}

/// The lattice numbers of the full simulation (`capflow run`) of `sc`. A file with a
/// `[simulation]` table asks for a simulation: what cannot work is refused (exit 2).
/// Without one, the defaults are reported and a problem is only noted.
fn simulation_report(
    out: &mut String,
    path: &Path,
    file: &ScenarioFile,
    sc: &capflow_scenario::Scenario,
) -> Result<(), CommandError> {
    match SimulationCase::new(path, sc) {
        Ok(c) => {
            let origin = if sc.simulation.is_some() {
                "[simulation]"
            } else {
                "defaults, no [simulation] table"
            };
            let _ = writeln!(out, "simulation ({origin}):");
            let describe = |l: &capflow_core::FluidLayout| {
                l.blocks
                    .iter()
                    .map(|b| {
                        format!(
                            "{} {}x{}x{} (spacing {})",
                            b.name, b.dims[0], b.dims[1], b.dims[2], b.spacing
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(" + ")
            };
            let mib = |l: &capflow_core::FluidLayout| l.bytes as f64 / (1u64 << 20) as f64;
            let _ = writeln!(
                out,
                "  lattice   {}: {}; {:.2} M sites, {:.3} M updates per step, about {:.0} MiB; R0 = {} cells",
                c.fluid_tag,
                describe(&c.layout),
                c.sites() as f64 * 1e-6,
                c.updates_per_step() * 1e-6,
                mib(&c.layout),
                c.r0,
            );
            if let Some((tag, l)) = &c.alternative {
                let _ = writeln!(
                    out,
                    "  or        {tag}: {}; {:.2} M sites, {:.3} M updates per step, about {:.0} MiB ({:.2} x the updates)",
                    describe(l),
                    l.sites() as f64 * 1e-6,
                    l.updates_per_step() * 1e-6,
                    mib(l),
                    l.updates_per_step() / c.updates_per_step()
                );
            }
            let _ = writeln!(
                out,
                "  fluid     tau = {}, nu = {:.6}, strain rate s = {:.6e} per step, 2s = {:.6e}",
                c.tau,
                c.nu,
                c.strain_rate,
                c.dt_seed()
            );
            let _ = writeln!(
                out,
                "  membrane  E = {:.6e} (lattice), capillary = {:.6}, membrane number E dt/(mu dx) = {:.4}",
                c.modulus, c.capillary, c.membrane_number
            );
            // the law and the bending model are built as `capflow run` builds them
            let ctx = c.context();
            capflow_scenario::law(path, sc, &ctx)?;
            let mesh = capflow_driver::capsule_mesh(&c, &sc.capsule);
            if let Some(b) =
                capflow_scenario::bending(path, sc, &ctx, c.r0, &mesh.nodes, &mesh.triangles)?
            {
                let unit = c.modulus * c.r0 * c.r0;
                let _ = writeln!(
                    out,
                    "  bending   {}: k_b = {:.6e} (lattice) = {} E R0^2",
                    sc.capsule.bending.as_ref().map_or("", |s| s.typetag_name()),
                    b.modulus(),
                    b.modulus() / unit
                );
            }
            let _ = writeln!(
                out,
                "  limits    corner Mach {:.4} (limit {}), coupling-grid half-width {:.1} >= {:.1} needed",
                c.corner_mach,
                capflow_scenario::MACH_LIMIT,
                (c.layout.coupling_dims[0] as f64 - 1.0) / 2.0,
                capflow_scenario::ROOM_FACTOR * c.max_semi_axis + c.kernel_half_width as f64 + 1.0
            );
            let _ = writeln!(
                out,
                "  run       {} steps to T = {}, {:.3e} site updates; rows every {} steps, VTK every {}",
                c.steps,
                sc.run.t_end,
                c.steps as f64 * c.updates_per_step(),
                c.timeseries_every,
                c.vtk_every
            );
            let _ = writeln!(
                out,
                "  kernel    first moment up to {:.4} spacings: membrane drift near the vorticity axis up to {:.3} R0 over the run (warned above {})",
                c.kernel_first_moment,
                c.kernel_drift,
                capflow_scenario::KERNEL_DRIFT_WARN
            );
            for w in c.warnings() {
                let _ = writeln!(out, "warning: {w}");
            }
            let leak = c.euler_leak_per_t;
            let _ = writeln!(
                out,
                "  advection {} (Euler's volume leak in this flow: {leak:+.2e} per unit T, {:+.2e} by T = {}); volume drift warns above {}, stops above {}",
                c.advection.name(),
                leak * sc.run.t_end,
                sc.run.t_end,
                c.guard.volume_warn,
                c.guard.volume_stop
            );
            let _ = writeln!(
                out,
                "  runaway   stops at a lattice Mach number above {}, or an element area outside [{}, {}] of its reference",
                c.guard.mach_stop, c.guard.min_area_ratio, c.guard.max_area_ratio
            );
            let _ = writeln!(
                out,
                "  mesh      warns when the smallest element angle falls below {} degrees{}",
                c.guard.min_angle_warn,
                if c.guard.min_angle_warn == 0.0 {
                    " (off)"
                } else {
                    ""
                }
            );
            Ok(())
        }
        Err(e) if sc.simulation.is_some() && file.sweep.is_none() => Err(e.into()),
        Err(e) => {
            let _ = writeln!(out, "simulation: not possible as set up: {e}");
            Ok(())
        }
    }
}

/// Options of `capflow theory`.
#[derive(Clone, Copy, Debug, Default)]
pub struct TheoryOptions {
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Show a progress bar on standard error.
    pub progress: bool,
}

/// What `capflow theory` did.
#[derive(Debug)]
pub struct TheoryReport {
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Number of cases.
    pub cases: usize,
    /// Wall time in seconds.
    pub wall_s: f64,
    /// One line per case for a single case, a regime count for a sweep.
    pub text: String,
}

/// `capflow theory FILE --out DIR`: the model solved by [`capflow_driver::theory`],
/// its files written, the plot drawn.
pub fn theory(path: &Path, out: &Path, opts: TheoryOptions) -> Result<TheoryReport, CommandError> {
    if opts.threads == Some(0) {
        return Err(CommandError::Input("--threads: must be at least 1".into()));
    }
    let file = ScenarioFile::load(path)?;
    let cases = file.cases()?;
    let theory_cases = cases
        .iter()
        .map(|c| TheoryCase::new(path, &c.scenario))
        .collect::<Result<Vec<_>, _>>()?;
    if let (Some(x), Some(s)) = (&file.base.plot.x, &file.sweep) {
        if s.axis(x).is_none_or(|a| !a.is_numeric()) {
            return Err(ScenarioError::new_at(
                path,
                "plot.x",
                format!("`{x}` is not a numeric sweep axis"),
            )
            .into());
        }
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| CommandError::Input(format!("{}: {e}", path.display())))?;
    let start = Instant::now();
    let mut files = vec![out.join("scenario.toml")];
    write_atomic(&files[0], text.as_bytes())?;
    if file.sweep.is_none() {
        let tc = &theory_cases[0];
        let (traj, s) = theory::single(path, tc)?;
        let csv = theory::trajectory_csv(&traj);
        let wall_s = start.elapsed().as_secs_f64();
        let csv_path = out.join("theory.csv");
        write_atomic(&csv_path, csv.as_str().as_bytes())?;
        let json_path = out.join("summary.json");
        let summary = theory::single_summary_json(&file.base.name, tc, &s, wall_s)?;
        write_atomic(&json_path, summary.as_bytes())?;
        let png = out.join("theory.png");
        let pts = |v: &[f64]| {
            traj.t
                .iter()
                .copied()
                .zip(v.iter().copied())
                .collect::<Vec<_>>()
        };
        let title = format!(
            "{}: Xi = {}, Lambda = {:.4}, regime {}",
            file.base.name, tc.xi, tc.lambda, s.regime
        );
        plot::stacked(
            &png,
            &title,
            "T (units of 1/(2s))",
            &[
                (
                    "theta (rad)",
                    vec![Line {
                        label: String::new(),
                        points: pts(&traj.theta),
                    }],
                ),
                (
                    "D_xy (Eq. 35)",
                    vec![Line {
                        label: String::new(),
                        points: pts(&traj.d_xy),
                    }],
                ),
            ],
        )
        .map_err(|e| CommandError::Failed(format!("cannot draw {}: {e}", png.display())))?;
        files.extend([csv_path, json_path, png]);
        let line = format!(
            "{}: regime {}, tumbling rate {}, T_D = {}, mean D_xy = {:.5}, mean [eta] = {:.5}",
            file.base.name,
            s.regime,
            num(s.tumbling_rate),
            s.deformation_period
                .map_or("-".into(), |p| format!("{p:.5}")),
            s.mean_d_xy,
            s.mean_eta
        );
        return Ok(TheoryReport {
            files,
            cases: 1,
            wall_s,
            text: line,
        });
    }

    // A sweep: all cases in parallel, results in case order.
    let bar = ProgressBar::with_draw_target(
        Some(cases.len() as u64),
        if opts.progress {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} cases  {elapsed} elapsed, about {eta} left",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let rows = theory::sweep(path, &cases, &theory_cases, opts.threads, &|| bar.inc(1));
    bar.finish_and_clear();
    let rows = rows?;
    let wall_s = start.elapsed().as_secs_f64();
    let csv_path = out.join("phase_diagram.csv");
    write_atomic(
        &csv_path,
        theory::phase_diagram_csv(&rows).as_str().as_bytes(),
    )?;
    let json_path = out.join("summary.json");
    let summary = theory::sweep_summary_json(&file, &rows, wall_s, opts.threads)?;
    write_atomic(&json_path, summary.as_bytes())?;
    let png = out.join("phase_diagram.png");
    sweep_plot(&png, &file, &rows)
        .map_err(|e| CommandError::Failed(format!("cannot draw {}: {e}", png.display())))?;
    files.extend([csv_path, json_path, png]);
    let counts: Vec<String> = theory::regime_counts(&rows)
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    Ok(TheoryReport {
        files,
        cases: rows.len(),
        wall_s,
        text: format!(
            "{}: {} cases ({})",
            file.base.name,
            rows.len(),
            counts.join(", ")
        ),
    })
}

/// Label of a group of rows: the swept values other than `skip`.
fn group_label(values: &[(String, capflow_scenario::SweepValue)], skip: &[&str]) -> String {
    let parts: Vec<String> = values
        .iter()
        .filter(|(p, _)| !skip.contains(&p.as_str()))
        .map(|(p, v)| {
            let v = v.as_f64().map_or_else(|| v.to_string(), trim);
            format!("{} = {v}", p.rsplit('.').next().unwrap_or(p))
        })
        .collect();
    parts.join(", ")
}

fn trim(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Group rows by a label, keeping the first-seen order.
fn groups(
    rows: &[TheoryRow],
    label: impl Fn(&TheoryRow) -> String,
) -> Vec<(String, Vec<&TheoryRow>)> {
    let mut out: Vec<(String, Vec<&TheoryRow>)> = Vec::new();
    for r in rows {
        let l = label(r);
        match out.iter_mut().find(|(k, _)| *k == l) {
            Some((_, v)) => v.push(r),
            None => out.push((l, vec![r])),
        }
    }
    out
}

fn sweep_plot(png: &Path, file: &ScenarioFile, rows: &[TheoryRow]) -> plot::PlotResult {
    let Some(sweep) = &file.sweep else {
        return Ok(());
    };
    let spec = &file.base.plot;
    let title = format!("{}: reduced-order model (Eq. 11)", file.base.name);
    let axes2 = ["flow.xi", "capsule.Lambda"];
    let phase = spec.y == "regime"
        && axes2
            .iter()
            .all(|a| sweep.axis(a).is_some_and(|x| x.values.len() > 1));
    if phase {
        let panels = groups(rows, |r| {
            let l = group_label(&r.values, &axes2);
            if l.is_empty() {
                format!("r2 = {}", trim(r.r2))
            } else {
                l
            }
        })
        .into_iter()
        .map(|(title, rs)| RegimePanel {
            title,
            cells: rs
                .iter()
                .map(|r| (r.xi, r.lambda, r.summary.regime.to_string()))
                .collect(),
            symbols: Vec::new(),
        })
        .collect::<Vec<_>>();
        return plot::phase_diagram(png, &title, &panels);
    }
    let y = if spec.y == "regime" {
        "tumbling_rate"
    } else {
        spec.y.as_str()
    };
    let x_path = spec
        .x
        .clone()
        .or_else(|| {
            sweep
                .axes
                .iter()
                .find(|a| a.values.len() > 1 && a.is_numeric())
                .map(|a| a.path.clone())
        })
        .unwrap_or_else(|| sweep.axes[0].path.clone());
    let x_of = |r: &TheoryRow| {
        r.values
            .iter()
            .find(|(p, _)| *p == x_path)
            .and_then(|(_, v)| v.as_f64())
            .unwrap_or(f64::NAN)
    };
    let lines: Vec<Line> = groups(rows, |r| group_label(&r.values, &[x_path.as_str()]))
        .into_iter()
        .map(|(label, rs)| Line {
            label,
            points: rs.iter().map(|r| (x_of(r), r.column(y))).collect(),
        })
        .collect();
    let x_desc = match x_path.as_str() {
        "flow.xi" => "Xi = w / s".to_string(),
        other => other.to_string(),
    };
    let y_desc = match y {
        "mean_R" => "period-averaged R (Eq. 34)",
        "mean_D_xy" => "period-averaged D_xy (Eq. 35)",
        "mean_eta" => "period-averaged intrinsic viscosity [eta]",
        "T_D" => "deformation period T_D",
        _ => "mean tumbling rate (Eq. 36)",
    };
    plot::lines(png, &title, &x_desc, y_desc, &lines)
}
