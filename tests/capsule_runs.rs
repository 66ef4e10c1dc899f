//! `capflow run`, `--resume` and `compare` end to end, at small resolution (R0 = 4
//! lattice spacings, a 24^3 box, 512-element mesh: about a second per run).

use capflow::run::{self, RunOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

/// An initially spherical neo-Hookean capsule in simple shear at Ca = 0.05.
pub(crate) const SMALL: &str = r#"name = "small"
[capsule]
r2 = 1.0
capillary = 0.05
[flow]
type = "planar"
xi = 1.0
[run]
t_end = 1.0
[simulation]
r0_cells = 4
box = 6
reynolds = 0.2
tau = 1.0
mesh = { subdivision = 3 }
output = { timeseries_dt = 0.1, vtk_dt = 0.5, fluid_slices = true }
"#;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("capflow-runs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scenario(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("scenario-in.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The rows of a runs table without their last column (the wall time).
fn strip_wall(t: String) -> Vec<String> {
    t.lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string())
        .collect()
}

fn quiet() -> RunOptions {
    RunOptions {
        quiet: true,
        ..RunOptions::default()
    }
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn count(dir: &Path, prefix: &str, ext: &str) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with(prefix) && n.ends_with(ext)
        })
        .count()
}

/// The outputs a user opens (CSV, JSON, VTK, PNG) exist and hold what they claim, and
/// the physics goes the right way: the capsule elongates along the extensional axis
/// (theta falls from pi/4 as it deforms: between 0.35 and 0.8 rad after T = 1), D_xy
/// grows monotonically at first, L > W > B, and the volume is kept (the published
/// IB-LBM drift is below 1 % over such runs; measured 3e-4 here).
#[test]
fn run_writes_its_outputs_and_the_capsule_deforms_along_the_extensional_axis() {
    let dir = tmp("outputs");
    let out = dir.join("out");
    let r = run::run(&scenario(&dir, SMALL), &out, quiet()).unwrap();
    assert!(r.finished);
    let csv = read(&out.join("timeseries.csv"));
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,T,D_xy,theta,phi,L,B,W,volume_rel,area_rel,max_mach,roughness,volume_flux,eta,min_angle,max_area_change"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 11, "rows at T = 0, 0.1, ..., 1");
    assert!((rows[10][1] - 1.0).abs() < 1e-12);
    let d: Vec<f64> = rows.iter().map(|r| r[2]).collect();
    assert!(d[..6].windows(2).all(|w| w[1] > w[0]), "D_xy grows: {d:?}");
    let last = &rows[10];
    assert!((0.35..0.8).contains(&last[3]), "theta {}", last[3]);
    assert!(
        last[5] > last[7] && last[7] > last[6],
        "L > W > B: {last:?}"
    );
    assert!((last[8] - 1.0).abs() < 1e-2, "volume {}", last[8]);
    assert!(last[9] > 1.0, "the membrane stretches: area {}", last[9]);
    assert!(last[10] > 0.0 && last[10] < 0.1, "Mach {}", last[10]);
    // the wrinkle indicator: positive and small on the smooth initial mesh (about
    // h^2 / (2 R0^2) for edge length h), and not grown over T = 1
    assert!(
        rows[0][11] > 0.0 && rows[0][11] < 0.1,
        "roughness {}",
        rows[0][11]
    );
    assert!(
        last[11] < 1.5 * rows[0][11],
        "roughness {} -> {}",
        rows[0][11],
        last[11]
    );

    let json: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    for key in ["regime", "tumbling_rate", "steps", "wall_s", "mlups"] {
        assert!(json.get(key).is_some(), "summary.json has {key}");
    }
    assert_eq!(json["regime"], "SW", "a sphere at Ca 0.05 tank-treads");
    assert_eq!(json["steps"], 480);
    assert!(json["mlups"].as_f64().unwrap() > 0.0);

    assert_eq!(count(&out, "membrane_", ".vtp"), 3, "T = 0, 0.5, 1");
    assert_eq!(count(&out, "fluid_", ".vti"), 3);
    let pvd = read(&out.join("membrane.pvd"));
    assert_eq!(pvd.matches("<DataSet").count(), 3);
    assert!(pvd.contains("membrane_00000480.vtp"));
    let vtp = read(&out.join("membrane_00000480.vtp"));
    assert!(vtp.contains("NumberOfPoints=\"258\" NumberOfPolys=\"512\""));
    for field in ["force", "velocity", "tension_1", "tension_2", "stretch_1"] {
        assert!(vtp.contains(&format!("Name=\"{field}\"")), "{field}");
    }
    let png = std::fs::read(out.join("timeseries.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert_eq!(read(&out.join("scenario.toml")), SMALL);
}

/// A run stopped part-way (as a killed run leaves its last checkpoint) and resumed
/// gives the same rows and the same final membrane, bit for bit, as a run never
/// interrupted. The stop is at step 130, between output intervals. A run killed before
/// its first checkpoint (its directory holds scenario.toml alone) is started again by
/// `--resume`, which says so, to the same rows.
#[test]
fn resume_continues_bit_for_bit() {
    let dir = tmp("resume");
    let file = scenario(&dir, SMALL);
    let (a, b) = (dir.join("a"), dir.join("b"));
    run::run(&file, &a, quiet()).unwrap();
    let stop = RunOptions {
        stop_after: Some(130),
        ..quiet()
    };
    let first = run::run(&file, &b, stop).unwrap();
    assert!(!first.finished);
    assert_eq!(first.summary.steps_done, 130);
    let second = run::resume(&b, quiet()).unwrap();
    assert!(second.finished);
    assert_eq!(second.summary.resumed, 1);
    for f in [
        "timeseries.csv",
        "membrane_00000480.vtp",
        "fluid_00000480.vti",
        "membrane.pvd",
    ] {
        assert!(
            read(&a.join(f)) == read(&b.join(f)),
            "{f} differs after resume"
        );
    }
    // killed before its first checkpoint: only scenario.toml is there; --resume starts
    // it again from that and says so, to the same rows
    let c = dir.join("c");
    std::fs::create_dir_all(&c).unwrap();
    std::fs::copy(a.join("scenario.toml"), c.join("scenario.toml")).unwrap();
    let again = run::resume(&c, quiet()).unwrap();
    assert!(again.finished && again.summary.resumed == 0);
    assert!(
        again
            .text
            .starts_with(&format!("{}: no checkpoint yet", c.display())),
        "{}",
        again.text
    );
    assert!(read(&a.join("timeseries.csv")) == read(&c.join("timeseries.csv")));
}

/// The rows do not depend on the number of threads.
#[test]
fn results_do_not_depend_on_the_thread_count() {
    let dir = tmp("threads");
    let text = SMALL.replace("t_end = 1.0", "t_end = 0.3");
    let file = scenario(&dir, &text);
    let one = RunOptions {
        threads: Some(1),
        ..quiet()
    };
    let two = RunOptions {
        threads: Some(2),
        ..quiet()
    };
    run::run(&file, &dir.join("one"), one).unwrap();
    run::run(&file, &dir.join("two"), two).unwrap();
    assert!(
        read(&dir.join("one/timeseries.csv")) == read(&dir.join("two/timeseries.csv")),
        "1 and 2 threads give identical rows"
    );
}

/// `compare` runs both and plots them; a case the theory cannot take (a sphere) is
/// refused before the simulation starts.
#[test]
fn compare_writes_both_and_refuses_what_the_theory_cannot_take() {
    let dir = tmp("compare");
    let text = SMALL
        .replace("r2 = 1.0", "r2 = 0.8")
        .replace("t_end = 1.0", "t_end = 0.5");
    let out = dir.join("out");
    let (report, cmp) = run::compare(&scenario(&dir, &text), &out, quiet()).unwrap();
    assert!(report.finished);
    for f in [
        "compare.png",
        "compare.json",
        "theory.csv",
        "timeseries.csv",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    assert!(cmp.rms_d_xy.is_finite() && cmp.rms_theta.is_finite());
    // both start at theta0 = pi/4 and turn the same way over T = 0.5
    assert!(
        cmp.rms_theta < 0.2,
        "theta agrees roughly: {}",
        cmp.rms_theta
    );

    let sphere = dir.join("sphere");
    let e = run::compare(&scenario(&dir, SMALL), &sphere, quiet()).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("capsule.r2"), "{e}");
    assert!(!sphere.join("timeseries.csv").exists());
}

fn capflow(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_capflow"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// What cannot work is refused by `check` and `run` with exit code 2 and one line
/// naming the key: tau out of range, Mach above the limit, a box or a two-level fine
/// block too small, a
/// membrane too stiff for the explicit coupling, a viscosity ratio other than 1, a
/// sweep with one impossible case (before any case runs), a damaged checkpoint, and a
/// resume of a directory that is not a run's (no scenario.toml).
#[test]
fn impossible_simulations_are_refused_with_one_line() {
    let dir = tmp("refuse");
    let cases: [(&str, String, &str); 7] = [
        (
            "tau.toml",
            SMALL.replace("tau = 1.0", "tau = 0.5"),
            "simulation.tau",
        ),
        (
            "mach.toml",
            SMALL.replace("reynolds = 0.2", "reynolds = 2.0"),
            "simulation.reynolds",
        ),
        (
            "box.toml",
            SMALL.replace("box = 6", "box = 3"),
            "simulation.box",
        ),
        (
            "block.toml",
            SMALL.replace(
                "tau = 1.0",
                "tau = 1.0\nfluid = { type = \"lbm_two_level\", fine_block = 3.0 }",
            ),
            "simulation.fluid.fine_block",
        ),
        (
            "stiff.toml",
            SMALL.replace("capillary = 0.05", "capillary = 0.0002"),
            "capsule: membrane number",
        ),
        (
            "ratio.toml",
            SMALL.replace(
                "capillary = 0.05",
                "capillary = 0.05\nviscosity_ratio = 5.0",
            ),
            "capsule.viscosity_ratio",
        ),
        (
            "sweepcase.toml",
            format!("{SMALL}[sweep]\n\"capsule.capillary\" = [0.05, 0.0002]\n"),
            "in the sweep case capsule.capillary = 0.0002",
        ),
    ];
    for (name, text, key) in &cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let ps = p.to_str().unwrap();
        let out = dir.join(format!("{name}.out"));
        let mut runs = vec![capflow(&["run", ps, "--out", out.to_str().unwrap()])];
        runs.push(capflow(&["check", ps]));
        for o in runs {
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{name}: {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{name}: one line: {err}");
            assert!(err.contains(key), "{name}: names {key}: {err}");
        }
        assert!(!out.join("timeseries.csv").exists(), "{name}: nothing run");
    }
    // a checkpoint cut short (a full disk, say) or from another scenario: one line
    let cut = dir.join("cut");
    run::run(
        &scenario(&dir, SMALL),
        &cut,
        RunOptions {
            stop_after: Some(10),
            ..quiet()
        },
    )
    .unwrap();
    let ckpt = cut.join("checkpoint.bin");
    let bytes = std::fs::read(&ckpt).unwrap();
    std::fs::write(&ckpt, &bytes[..bytes.len() / 2]).unwrap();
    let o = capflow(&["run", "--resume", cut.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("checkpoint"), "{err}");
    std::fs::write(&ckpt, &bytes).unwrap();
    std::fs::write(cut.join("scenario.toml"), SMALL.replace("0.05", "0.06")).unwrap();
    let o = capflow(&["run", "--resume", cut.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("different scenario"), "{err}");

    let o = capflow(&["run", "--resume", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("scenario.toml"), "{err}");
}

/// A sweep of runs: one directory per case and a row per case in runs.csv; stopped
/// part-way and resumed, it ends with the same rows as a sweep never interrupted.
#[test]
fn a_sweep_runs_every_case_and_resumes() {
    let dir = tmp("sweep");
    let text = format!(
        "{}[sweep]\n\"capsule.capillary\" = [0.05, 0.1]\n",
        SMALL.replace("t_end = 1.0", "t_end = 0.3")
    );
    let file = scenario(&dir, &text);
    let (a, b) = (dir.join("a"), dir.join("b"));
    let full = run::run_sweep(&file, &a, quiet()).unwrap();
    assert_eq!((full.done, full.failed), (2, 0));
    let rows = read(&a.join("runs.csv"));
    let lines: Vec<&str> = rows.lines().collect();
    assert_eq!(lines.len(), 3, "{rows}");
    assert!(lines[0].starts_with("case,capsule.capillary,status,regime,"));
    assert!(lines[1].starts_with("case_000,0.05,done,SW,"), "{rows}");
    assert!(lines[2].starts_with("case_001,0.1,done,SW,"), "{rows}");
    assert!(a.join("case_001/timeseries.csv").exists());
    // the softer capsule deforms more
    let col = lines[0]
        .split(',')
        .position(|h| h == "late_mean_D_xy")
        .unwrap();
    let late = |l: &str| -> f64 { l.split(',').nth(col).unwrap().parse().unwrap() };
    assert!(late(lines[2]) > late(lines[1]), "{rows}");

    let stop = RunOptions {
        stop_after: Some(40),
        ..quiet()
    };
    let part = run::run_sweep(&file, &b, stop).unwrap();
    assert_eq!(part.done, 0);
    assert!(read(&b.join("runs.csv")).contains(",stopped,"));
    run::resume_any(&b, quiet()).unwrap();
    assert_eq!(
        strip_wall(read(&b.join("runs.csv"))),
        strip_wall(rows),
        "resumed sweep = uninterrupted sweep (wall time aside)"
    );
}

/// Several small cases at once (the default on two or more threads where every case is
/// small, `cases_at_once`): the same runs.csv (wall time aside) and the same rows of
/// every case as one case after the other; the table is in case order whichever case
/// ends first.
#[test]
fn cases_at_once_give_the_sweep_run_one_after_the_other() {
    let dir = tmp("at-once");
    let text = format!(
        "{}[sweep]\n\"capsule.capillary\" = [0.05, 0.1, 0.2]\n",
        SMALL.replace("t_end = 1.0", "t_end = 0.2")
    );
    let file = scenario(&dir, &text);
    assert_eq!(capflow::driver::cases_at_once(2, &[1000, 2000, 3000]), 2);
    assert_eq!(capflow::driver::cases_at_once(1, &[1000, 2000]), 1);
    assert_eq!(capflow::driver::cases_at_once(4, &[1000, 50_000_000]), 1);
    let mut tables = Vec::new();
    for n in [1, 2, 3] {
        let out = dir.join(format!("n{n}"));
        let opts = RunOptions {
            threads: Some(2),
            cases_at_once: Some(n),
            ..quiet()
        };
        let r = run::run_sweep(&file, &out, opts).unwrap();
        assert_eq!((r.done, r.failed), (3, 0), "{}", r.text);
        tables.push(strip_wall(read(&out.join("runs.csv"))));
        for k in 0..3 {
            assert_eq!(
                read(&out.join(format!("case_00{k}/timeseries.csv"))),
                read(&dir.join(format!("n1/case_00{k}/timeseries.csv"))),
                "{n} at once, case {k}"
            );
        }
    }
    assert_eq!(tables[0], tables[1]);
    assert_eq!(tables[0], tables[2]);
}

/// A sweep over whole plugin specs (two fluid solvers' options, one with a comma in
/// its spec): runs.csv holds each spec as one quoted cell (pandas and Python's csv read
/// it back), and two shards merge to the whole sweep's table.
#[test]
fn a_sweep_over_plugin_specs_runs_and_merges() {
    let dir = tmp("spec-sweep");
    let text = format!(
        "{}[sweep]\n\"simulation.fluid\" = [{{ type = \"lbm_uniform\" }}, {{ type = \"lbm_uniform\", collision = \"bgk\" }}]\n",
        SMALL.replace("t_end = 1.0", "t_end = 0.2")
    );
    let file = scenario(&dir, &text);
    let whole = dir.join("whole");
    let r = run::run_sweep(&file, &whole, quiet()).unwrap();
    assert_eq!((r.done, r.failed), (2, 0), "{}", r.text);
    let table = read(&whole.join("runs.csv"));
    let lines: Vec<&str> = table.lines().collect();
    assert!(
        lines[0].starts_with("case,simulation.fluid,status,"),
        "{table}"
    );
    let cells = capflow::driver::output::csv_cells(lines[2]);
    assert_eq!(
        cells[1], "{ type = \"lbm_uniform\", collision = \"bgk\" }",
        "{table}"
    );
    assert_eq!(cells[2], "done");
    // BGK and TRT give different shapes (a test that the spec reached the solver)
    assert_ne!(
        read(&whole.join("case_000/timeseries.csv")),
        read(&whole.join("case_001/timeseries.csv"))
    );
    let parts = dir.join("parts");
    for k in 1..=2 {
        let opts = RunOptions {
            shard: Some(format!("{k}/2").parse().unwrap()),
            ..quiet()
        };
        run::run_sweep(&file, &parts, opts).unwrap();
    }
    let m = run::merge(std::slice::from_ref(&parts), &parts).unwrap();
    assert!(m.text.contains("2 done"), "{}", m.text);
    assert_eq!(strip_wall(read(&parts.join("runs.csv"))), strip_wall(table));
}

/// A case that fails during its computation (here a runaway guard set to trip at once)
/// is recorded in runs.csv with its status and one-line message, its rows are kept in
/// its directory, and the sweep goes on to the next case.
#[test]
fn a_failing_case_does_not_stop_a_sweep() {
    let dir = tmp("sweep-fail");
    let text = format!(
        "{}[sweep]\n\"simulation.guard.mach_stop\" = [0.3, 0.001, 0.3]\n",
        SMALL.replace("t_end = 1.0", "t_end = 0.2")
    );
    let file = scenario(&dir, &text);
    let out = dir.join("out");
    let r = run::run_sweep(&file, &out, quiet()).unwrap();
    assert_eq!((r.done, r.failed), (2, 1), "{}", r.text);
    let rows = read(&out.join("runs.csv"));
    let lines: Vec<&str> = rows.lines().collect();
    assert_eq!(lines.len(), 4, "{rows}");
    assert!(lines[1].starts_with("case_000,0.3,done,"), "{rows}");
    assert!(
        lines[2].starts_with("case_001,0.001,\"failed: ")
            && lines[2].contains("simulation.guard.mach_stop = 0.001"),
        "{rows}"
    );
    assert!(lines[3].starts_with("case_002,0.3,done,"), "{rows}");
    let kept = read(&out.join("case_001/timeseries.csv"));
    assert!(kept.lines().count() >= 2, "the failed case's rows are kept");
}

/// A sweep run as shards (`--shard 1/2` and `2/2`: the cases k with k mod 2 = 0 and 1),
/// in two directories or in one, then merged: the same runs.csv as the sweep run whole
/// (wall time aside). Merging shards of different scenarios is refused with one line;
/// `--shard` on a single run is refused; a bad shard is a usage error.
#[test]
fn a_sharded_sweep_merges_to_the_whole_sweep() {
    let dir = tmp("shards");
    let text = format!(
        "{}[sweep]\n\"capsule.capillary\" = [0.05, 0.1, 0.2]\n",
        SMALL.replace("t_end = 1.0", "t_end = 0.2")
    );
    let file = scenario(&dir, &text);
    let whole = dir.join("whole");
    run::run_sweep(&file, &whole, quiet()).unwrap();
    let want = strip_wall(read(&whole.join("runs.csv")));
    assert_eq!(want.len(), 4);
    let shard = |i: usize| RunOptions {
        shard: Some(capflow::driver::Shard { index: i, count: 2 }),
        ..quiet()
    };
    // two directories
    let (s1, s2) = (dir.join("s1"), dir.join("s2"));
    let r1 = run::run_sweep(&file, &s1, shard(1)).unwrap();
    let r2 = run::run_sweep(&file, &s2, shard(2)).unwrap();
    assert_eq!((r1.done, r2.done), (2, 1), "cases 0, 2 and 1");
    assert!(s1.join("case_000").exists() && !s1.join("case_001").exists());
    let m = dir.join("merged");
    let r = run::merge(&[s1.clone(), s2.clone()], &m).unwrap();
    assert_eq!((r.done, r.failed), (3, 0), "{}", r.text);
    assert_eq!(strip_wall(read(&m.join("runs.csv"))), want);
    // one directory for both shards, merged in place
    let one = dir.join("one");
    run::run_sweep(&file, &one, shard(2)).unwrap();
    run::run_sweep(&file, &one, shard(1)).unwrap();
    run::merge(std::slice::from_ref(&one), &one).unwrap();
    assert_eq!(strip_wall(read(&one.join("runs.csv"))), want);
    // only one shard: the report lists the missing case
    let part = run::merge(std::slice::from_ref(&s2), &dir.join("part")).unwrap();
    assert!(
        part.text
            .contains("not run by any shard: case_000, case_002"),
        "{}",
        part.text
    );
    // shards of another scenario
    let other = dir.join("other.toml");
    std::fs::write(&other, text.replace("0.2]", "0.3]")).unwrap();
    let o = dir.join("other");
    run::run_sweep(&other, &o, shard(1)).unwrap();
    let e = run::merge(&[s1, o.clone()], &dir.join("bad"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("another scenario") && !e.contains('\n'), "{e}");
    let e = run::run_sweep(&file, &o, shard(2)).unwrap_err().to_string();
    assert!(e.contains("another sweep"), "{e}");
    // --shard on one run, and a malformed shard
    let single = dir.join("single.toml");
    std::fs::write(&single, SMALL).unwrap();
    for (f, shard, says) in [
        (&single, "1/2", "not a sweep"),
        (&file, "3/2", "1 <= I <= N"),
    ] {
        let o = dir.join("x");
        let out = capflow(&[
            "run",
            f.to_str().unwrap(),
            "--out",
            o.to_str().unwrap(),
            "--shard",
            shard,
        ]);
        assert_eq!(out.status.code(), Some(2), "--shard {shard}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(says),
            "--shard {shard}"
        );
    }
}

/// The same capsule on the seed's two-level lattice and on the uniform fine lattice of
/// the same box (R0 = 4, box 10 R0, fine block 5 R0: 21^3 fine nodes in 21^3 coarse
/// ones against 40^3): after T = 1 the deformation agrees to 2 % and the inclination
/// to 0.01 rad (the capsule sees the same resolution; only the far field is coarser;
/// measured 0.004 % and 0.002 rad), with 6 times fewer site updates. `check` reports both
/// lattices.
#[test]
fn the_two_level_lattice_matches_the_uniform_one() {
    let dir = tmp("two-level");
    let base = SMALL
        .replace("box = 6", "box = 10")
        .replace("reynolds = 0.2", "reynolds = 0.1")
        .replace("tau = 1.0", "tau = 1.5")
        .replace(", fluid_slices = true", "");
    let two = base.replace(
        "tau = 1.5",
        "tau = 1.5\nfluid = { type = \"lbm_two_level\", fine_block = 5.0 }",
    );
    let last = |text: &str, name: &str| {
        let out = dir.join(name);
        run::run(&scenario(&dir, text), &out, quiet()).unwrap();
        let csv = read(&out.join("timeseries.csv"));
        let row: Vec<f64> = csv
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|c| c.parse().unwrap())
            .collect();
        (row[2], row[3])
    };
    let (d_uni, th_uni) = last(&base, "uniform");
    let (d_two, th_two) = last(&two, "two");
    eprintln!("D_xy uniform {d_uni:.5} two-level {d_two:.5}; theta {th_uni:.4} {th_two:.4}");
    assert!(d_uni > 0.1, "the capsule deforms: {d_uni}");
    assert!(
        (d_two - d_uni).abs() < 0.02 * d_uni,
        "D_xy {d_two} against {d_uni}"
    );
    assert!(
        (th_two - th_uni).abs() < 0.01,
        "theta {th_two} against {th_uni}"
    );
    let p = dir.join("two.toml");
    std::fs::write(&p, &two).unwrap();
    let o = capflow(&["check", p.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains("lbm_two_level: fine 21x21x21 (spacing 1) + coarse 21x21x21 (spacing 2)"),
        "{text}"
    );
    assert!(text.contains("lbm_uniform: uniform 40x40x40"), "{text}");
}

/// The seed's oblate capsule (r2 = 10/11, Lambda = 0.1, theta0 = pi/4) in a
/// rotation-dominated flow, Xi = 5, at small resolution (R0 = 4, box 6 R0, Re = 0.1,
/// tau = 1, 512 elements) to T = 4: about a flip and a half.
const ROTATING: &str = r#"name = "rotating"
[capsule]
r2 = 0.9090909090909091
theta0 = 0.7853981633974483
Lambda = 0.1
[flow]
type = "planar"
xi = 5.0
[run]
t_end = 4.0
[simulation]
r0_cells = 4
box = 6
reynolds = 0.1
tau = 1.0
mesh = { subdivision = 3 }
output = { timeseries_dt = 0.05, vtk_dt = 0.0 }
"#;

/// Volume in a rotation-dominated flow (docs/capsule.md, "Volume conservation"). With
/// the seed's Euler advection (Eq. 21) one step maps the imposed flow's volumes by
/// det(I + dt A) = 1 + (Xi^2 - 1) (s dt)^2, a drift of 12 s dt per unit T at Xi = 5:
/// 6.3e-3 here (s dt = 5.2e-4), 2.5 % by T = 4. Heun's advection leaves the flux of the
/// interpolated field, which was the fluid's dilatation from the Zou-He faces' mass
/// defect (7.8e-4 per unit T here, 3.1e-3 of drift by T = 4, with
/// `face_mass_correction = false`) and with the faces' mass held is 5e-6 per unit T
/// (largest drift 1.9e-4). Asserted: drift below 1e-3 over T = 4 (fails Euler by 25
/// times and the uncorrected faces by 3) and mean flux below 1e-4 per unit T (fails the
/// uncorrected faces by 8). The guard: Euler's run with volume_warn = 0.005
/// and volume_stop = 0.015 warns (summary.json) and stops with exit code 1 and one line
/// near T = 2.4 (0.015 / 6.3e-3), keeping its rows, summary and checkpoint; Heun's run
/// with the default guard warns of nothing.
#[test]
fn volume_is_kept_in_a_rotation_dominated_flow_and_a_drift_is_guarded() {
    let dir = tmp("volume");
    let out = dir.join("heun");
    let r = run::run(&scenario(&dir, ROTATING), &out, quiet()).unwrap();
    assert!(r.finished);
    let drift = r.summary.max_volume_drift;
    assert!(drift < 1e-3, "Heun: volume drift {drift} over T = 4");
    assert!(r.summary.warnings.is_empty(), "{:?}", r.summary.warnings);
    assert_eq!(r.summary.advection, "heun");
    // the interpolated field's flux is what is left: small, of either sign
    let flux = r.summary.mean_volume_flux;
    assert!(flux.abs() < 1e-4, "mean flux {flux}");

    let euler = ROTATING.replace(
        "tau = 1.0\n",
        "tau = 1.0\nadvection = \"euler\"\nguard = { volume_warn = 0.005, volume_stop = 0.015 }\n",
    );
    let file = dir.join("euler.toml");
    std::fs::write(&file, euler).unwrap();
    let out = dir.join("euler");
    let o = capflow(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    let last = err.trim_end().lines().last().unwrap_or("");
    assert!(
        last.contains("simulation.guard.volume_stop = 0.015"),
        "{err}"
    );
    assert!(
        err.contains("warning:") && err.contains("volume_warn = 0.005"),
        "{err}"
    );
    let json: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    let t = json["t"].as_f64().unwrap();
    assert!((1.8..3.2).contains(&t), "stopped at T = {t}");
    assert!(json["max_volume_drift"].as_f64().unwrap() > 0.015);
    let rate = json["volume_drift_rate"].as_f64().unwrap();
    assert!(
        (4e-3..9e-3).contains(&rate),
        "Euler's drift rate {rate} against 12 s dt = 6.3e-3"
    );
    assert_eq!(json["warnings"].as_array().unwrap().len(), 1);
    assert!(out.join("checkpoint.bin").exists() && out.join("timeseries.csv").exists());
}

/// The kernel's first moment (docs/capsule.md, "The kernel's first moment"): the seed's
/// oblate capsule at Xi = 10 (R0 = 4, box 6 R0, Re = 0.03, 512 elements, uniform
/// lattice) to T = 8. The cosine kernel interpolates the rotation with an error of up
/// to 0.021 spacings times the velocity gradient, which does not average out near the
/// vorticity axis: the membrane piles up at the poles and the volume falls (measured
/// 3.2e-3 by T = 8), and the set-up is warned about (drift bound 0.33 R0 > 0.25). The
/// Peskin 4-point kernel (first-moment condition) keeps the volume to 2e-5 with
/// everything else the same. Asserted: cosine above 1.5e-3 and warned, Peskin below
/// 5e-4 (16 times the measured) and not warned.
#[test]
fn a_kernel_without_the_first_moment_leaks_in_strong_rotation() {
    let dir = tmp("first-moment");
    let base = ROTATING
        .replace("xi = 5.0", "xi = 10.0")
        .replace("t_end = 4.0", "t_end = 8.0")
        .replace("reynolds = 0.1", "reynolds = 0.03")
        .replace("timeseries_dt = 0.05", "timeseries_dt = 0.1");
    let mut drift = Vec::new();
    for kernel in ["cosine", "peskin4"] {
        let text = base.replace(
            "[simulation]\n",
            &format!("[simulation]\nkernel = {{ type = \"{kernel}\" }}\n"),
        );
        let out = dir.join(kernel);
        let r = run::run(&scenario(&dir, &text), &out, quiet()).unwrap();
        assert!(r.finished);
        let warned = r
            .summary
            .warnings
            .iter()
            .any(|w| w.contains("no first moment"));
        assert_eq!(
            warned,
            kernel == "cosine",
            "{kernel}: {:?}",
            r.summary.warnings
        );
        drift.push(r.summary.max_volume_drift);
    }
    assert!(drift[0] > 1.5e-3, "cosine: volume drift {}", drift[0]);
    assert!(drift[1] < 5e-4, "peskin4: volume drift {}", drift[1]);
}

/// `capflow run` on the small shear run with `[simulation] guard = { guard }`, into
/// `dir/name`: the process's output and the run directory.
fn run_guarded(dir: &Path, name: &str, guard: &str) -> (std::process::Output, PathBuf) {
    let text = SMALL.replace(
        "tau = 1.0\n",
        &format!("tau = 1.0\nguard = {{ {guard} }}\n"),
    );
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join(name);
    let o = capflow(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    (o, out)
}

/// A degraded mesh is said, not stopped (`simulation.guard.min_angle_warn`): with the
/// threshold above the small run's smallest element angle from the start, the run
/// finishes, warns once on stderr and lists the warning (with the angle, the time and
/// the threshold) in summary.json; at the default (10 degrees) it says nothing.
#[test]
fn a_degraded_mesh_is_warned() {
    let dir = tmp("mesh-angle");
    let (o, out) = run_guarded(&dir, "angle", "min_angle_warn = 59.0");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(
        err.matches("min_angle_warn = 59").count(),
        1,
        "warned once: {err}"
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("warning: the smallest element angle"),
        "{text}"
    );
    let json: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    let warnings: Vec<&str> = json["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|w| w.as_str())
        .collect();
    assert!(
        warnings.len() == 1 && warnings[0].contains("smallest element angle fell to"),
        "{warnings:?}"
    );
    let r = run::run(&scenario(&dir, SMALL), &dir.join("default"), quiet()).unwrap();
    assert!(r.summary.warnings.is_empty(), "{:?}", r.summary.warnings);
}

/// Runaway detection (`[simulation.guard]`): a lattice Mach number past `mach_stop`,
/// or an element's area outside [`min_area_ratio`, `max_area_ratio`] of its reference,
/// stops the run at the next row with exit code 1 and one line naming the step, the
/// quantity and (for the membrane) the element; the rows so far and the summary are
/// kept, and no row holds a NaN. The thresholds are set so that the small shear run
/// trips them (its Mach number is about 0.01, its elements' areas move by a few per
/// cent); out-of-range thresholds are refused by `check` with exit code 2.
#[test]
fn a_runaway_stops_the_run_with_one_line() {
    let dir = tmp("runaway");
    for (name, guard, says) in [
        (
            "mach",
            "mach_stop = 0.001",
            "simulation.guard.mach_stop = 0.001",
        ),
        (
            "shrink",
            "min_area_ratio = 0.9999",
            "simulation.guard.min_area_ratio",
        ),
        (
            "grow",
            "max_area_ratio = 1.0001",
            "simulation.guard.max_area_ratio",
        ),
    ] {
        let (o, out) = run_guarded(&dir, name, guard);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        let last = err.trim_end().lines().last().unwrap_or("");
        assert!(
            last.contains(says) && last.contains("(step "),
            "{name}: {err}"
        );
        if name != "mach" {
            assert!(
                last.contains("element "),
                "{name}: names the element: {last}"
            );
        }
        let rows = read(&out.join("timeseries.csv"));
        assert!(rows.lines().count() >= 2, "{name}: rows kept");
        assert!(!rows.contains("NaN") && !rows.contains("inf"), "{name}");
        assert!(out.join("summary.json").exists(), "{name}: summary kept");
    }
    for bad in [
        "mach_stop = 0.0",
        "min_area_ratio = 1.5",
        "max_area_ratio = 0.5",
        "min_angle_warn = 75.0",
    ] {
        let text = SMALL.replace("tau = 1.0\n", &format!("tau = 1.0\nguard = {{ {bad} }}\n"));
        let file = dir.join("bad.toml");
        std::fs::write(&file, text).unwrap();
        let o = capflow(&["check", file.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("simulation.guard."), "{bad}: {err}");
    }
}

/// A run killed with SIGKILL at any moment loses nothing it had saved: for kills at
/// several points of a short run (before its first checkpoint, between checkpoints,
/// near the end while the final files are written), `--resume` (or a fresh start when
/// the kill came before scenario.toml was written) ends with the same timeseries.csv as
/// a run never interrupted, and no output file is truncated (summary.json parses, every
/// row of timeseries.csv is whole, every VTK frame ends with its closing tag). The
/// checkpoint interval is made tiny so that kills land between checkpoints; where a
/// kill lands depends on the machine's speed, the outcome must not.
#[test]
fn a_killed_run_resumes_to_the_same_rows() {
    let dir = tmp("kill");
    let text = SMALL.replace(
        "output = { timeseries_dt = 0.1, vtk_dt = 0.5, fluid_slices = true }",
        "output = { timeseries_dt = 0.1, vtk_dt = 0.5, fluid_slices = true, checkpoint_wall_s = 0.05 }",
    );
    let file = dir.join("kill.toml");
    std::fs::write(&file, &text).unwrap();
    let whole = dir.join("whole");
    let t0 = std::time::Instant::now();
    let o = capflow(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        whole.to_str().unwrap(),
        "--threads",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let wall = t0.elapsed().as_secs_f64();
    let want = read(&whole.join("timeseries.csv"));
    let bin = env!("CARGO_BIN_EXE_capflow");
    for (k, frac) in [0.0, 0.15, 0.4, 0.7, 0.95].into_iter().enumerate() {
        let out = dir.join(format!("killed{k}"));
        let mut child = std::process::Command::new(bin)
            .args([
                "run",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--threads",
                "1",
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_secs_f64(frac * wall));
        let _ = child.kill(); // SIGKILL; the run may have finished already
        let status = child.wait().unwrap();
        eprintln!(
            "kill {k} at {:.2} s: {}, checkpoint {}",
            frac * wall,
            if status.success() {
                "had finished"
            } else {
                "killed"
            },
            out.join("checkpoint.bin").exists()
        );
        let again = if out.join("scenario.toml").exists() {
            capflow(&["run", "--resume", out.to_str().unwrap(), "--threads", "1"])
        } else {
            capflow(&[
                "run",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--threads",
                "1",
            ])
        };
        assert!(
            again.status.success(),
            "kill {k}: {}",
            String::from_utf8_lossy(&again.stderr)
        );
        assert!(
            read(&out.join("timeseries.csv")) == want,
            "kill {k}: rows differ"
        );
        let summary: serde_json::Value =
            serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
        assert_eq!(summary["steps_done"], summary["steps"], "kill {k}");
        for e in std::fs::read_dir(&out).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.ends_with(".vtp") || name.ends_with(".vti") || name.ends_with(".pvd") {
                assert!(
                    read(&p).trim_end().ends_with("</VTKFile>"),
                    "kill {k}: {name} cut"
                );
            }
        }
        let cols = want.lines().next().unwrap().split(',').count();
        assert!(read(&out.join("timeseries.csv"))
            .lines()
            .all(|l| l.split(',').count() == cols));
    }
}

/// A full disk, stood in for by a file-size limit (`ulimit -f`, 500 KiB: the rows and
/// the first VTK frame fit, the 2 MB checkpoint does not), and an output directory that
/// cannot be made (under a regular file) each end the run with exit code 1 and one
/// line naming the file; the files already written are whole and no temporary file is
/// left behind (writes go to a temporary name and are renamed when complete).
#[cfg(unix)]
#[test]
fn a_full_disk_or_an_unwritable_directory_is_one_line() {
    let dir = tmp("full");
    let file = dir.join("small.toml");
    std::fs::write(&file, SMALL).unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -f 500; exec '{}' run '{}' --out '{}' --threads 1",
            env!("CARGO_BIN_EXE_capflow"),
            file.display(),
            out.display()
        ))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let last = err.trim_end().lines().last().unwrap_or("");
    assert!(
        last.starts_with("error: cannot write") && last.contains("checkpoint.bin"),
        "{err}"
    );
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    assert!(!names.contains(&"checkpoint.bin".to_string()), "{names:?}");
    let rows = read(&out.join("timeseries.csv"));
    let cols = rows.lines().next().unwrap().split(',').count();
    assert!(rows.lines().count() >= 2 && rows.lines().all(|l| l.split(',').count() == cols));

    let o = capflow(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        file.join("x").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("cannot write"), "{err}");
}

/// The intrinsic viscosity from the membrane's stresslet against Einstein's 5/2 for a
/// rigid sphere (docs/capsule.md, "The intrinsic viscosity"): a stiff spherical capsule
/// (Ca = 0.0125; the departure from the rigid sphere is of second order in Ca, measured
/// 1.3 % between Ca = 0.005 and 0.0125) in simple shear, box 12 R0, at R0 = 4, 5 and 6.
/// The immersed boundary's capsule is hydrodynamically larger than R0 by about a lattice
/// spacing, and the stresslet grows as the cube of the size, so [eta] falls with the
/// resolution (measured 4.40, 3.83, 3.52; 3.19 at R0 = 8) at an observed order near 2;
/// the Richardson extrapolation of the three is 2.81, and with R0 = 8 2.70: 8 to 12 %
/// above 5/2, of which the box's walls make a few per cent (box 8 to 12 lowers [eta] by
/// 7 % at R0 = 4 and 6). The test asserts the order in [1, 3] and the extrapolation
/// within 15 % of 5/2: a wrong sign, a factor of two or a missing volume fail it.
#[test]
fn a_stiff_sphere_has_einsteins_intrinsic_viscosity() {
    let dir = tmp("einstein");
    let mut eta = Vec::new();
    for r0 in [4, 5, 6] {
        let text = format!(
            r#"name = "einstein_r{r0}"
[capsule]
r2 = 1.0
capillary = 0.0125
[flow]
type = "planar"
xi = 1.0
[run]
t_end = 1.5
[simulation]
r0_cells = {r0}
box = 12
reynolds = 0.1
tau = 1.5
mesh = {{ subdivision = 4 }}
output = {{ timeseries_dt = 0.05, vtk_dt = 0.0 }}
"#
        );
        let file = dir.join(format!("r{r0}.toml"));
        std::fs::write(&file, text).unwrap();
        let report = run::run(&file, &dir.join(format!("r{r0}")), quiet()).unwrap();
        let s = &report.summary;
        // steady after the start: the rows of the averaging window agree to 1 %
        let window: Vec<f64> = report
            .samples
            .iter()
            .filter(|x| x.t >= s.eta_from)
            .map(|x| x.eta)
            .collect();
        let (lo, hi) = window
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(
            s.mean_eta.is_finite() && hi - lo < 0.01 * s.mean_eta,
            "R0 = {r0}: [eta] {lo} .. {hi}, mean {}",
            s.mean_eta
        );
        eta.push(s.mean_eta);
    }
    let (f4, f5, f6) = (eta[0], eta[1], eta[2]);
    assert!(
        f4 > f5 && f5 > f6,
        "[eta] does not fall with the resolution: {eta:?}"
    );
    // the order p of f(h) = f0 + c h^p from h = 1/4, 1/5, 1/6 (bisection on the ratio)
    let ratio = (f4 - f5) / (f5 - f6);
    let of = |p: f64| (4f64.powf(-p) - 5f64.powf(-p)) / (5f64.powf(-p) - 6f64.powf(-p));
    let (mut a, mut b) = (0.2, 6.0);
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if of(m) < ratio {
            a = m;
        } else {
            b = m;
        }
    }
    let p = 0.5 * (a + b);
    let f0 = f6 - (f5 - f6) / ((6.0f64 / 5.0).powf(p) - 1.0);
    eprintln!("[eta] at R0 = 4, 5, 6: {eta:?}; order {p:.2}; extrapolated {f0:.3}");
    assert!((1.0..=3.0).contains(&p), "order {p} from {eta:?}");
    assert!(
        (f0 - 2.5).abs() < 0.15 * 2.5,
        "extrapolated [eta] {f0} from {eta:?}"
    );
}

/// `capflow overlay`: two runs that differ in one key on one figure, labelled by it; a
/// column the runs lack and a directory that is not a run's are one-line errors.
#[test]
fn overlay_labels_runs_by_what_differs() {
    let dir = tmp("overlay");
    let mut outs = Vec::new();
    for ca in ["0.05", "0.1"] {
        let text = SMALL
            .replace("t_end = 1.0", "t_end = 0.2")
            .replace("capillary = 0.05", &format!("capillary = {ca}"));
        let file = dir.join(format!("c{ca}.toml"));
        std::fs::write(&file, text).unwrap();
        let out = dir.join(format!("c{ca}"));
        run::run(&file, &out, quiet()).unwrap();
        outs.push(out.to_str().unwrap().to_string());
    }
    let png = dir.join("both.png");
    let o = capflow(&[
        "overlay",
        &outs[0],
        &outs[1],
        "--out",
        png.to_str().unwrap(),
        "--columns",
        "D_xy,volume_rel",
    ]);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(said.contains("differing in capsule.capillary"), "{said}");
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    for (args, says) in [
        (
            vec![outs[0].as_str(), "--columns", "nope"],
            "no column `nope`",
        ),
        (vec![dir.to_str().unwrap()], "scenario.toml"),
    ] {
        let mut a = vec!["overlay"];
        a.extend(args.iter().copied());
        a.extend(["--out", png.to_str().unwrap()]);
        let o = capflow(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(says), "{err}");
    }
}

/// `capflow bench plugins`: every registered plugin gets a row on the same scenario,
/// measured or skipped with its reason (nothing else is asserted about speed).
#[test]
fn bench_plugins_lists_every_registered_plugin() {
    let dir = tmp("bench-plugins");
    let file = scenario(&dir, SMALL);
    let o = capflow(&[
        "bench",
        "plugins",
        file.to_str().unwrap(),
        "--steps",
        "2",
        "--warmup",
        "1",
        "--repeat",
        "1",
        "--threads",
        "1",
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = capflow::builtin_plugin_types();
    for d in capflow::core::plugin::registry() {
        let row = out
            .lines()
            .find(|l| l.split_whitespace().nth(1) == Some(d.tag))
            .unwrap_or_else(|| panic!("no row for {}: {out}", d.tag));
        assert!(row.starts_with(d.family.name()), "{row}");
    }
    assert!(
        out.contains("neo_hookean")
            && !out
                .lines()
                .any(|l| l.contains("neo_hookean") && l.contains("skipped")),
        "{out}"
    );
}

/// `capflow study`: three resolutions of the small capsule, scored against the
/// Richardson estimate and a reference; study.csv, study.md and study.png are written,
/// every choice has its wall time and site updates, the finest is on the Pareto front;
/// run again into the same directory, the finished choices are kept (same wall times).
/// A study with an unknown observable is one line with exit code 2.
#[test]
fn a_study_scores_resolutions_for_speed_against_error() {
    let dir = tmp("study");
    let text = format!(
        "{}[study]\nvary = {{ \"simulation.r0_cells\" = [4, 5, 6] }}\nobservables = [\"late_mean_d_xy\", \"max_volume_drift\", \"mean_d_xy(0.1, 0.3)\"]\nreference = {{ late_mean_d_xy = 0.2 }}\n",
        SMALL.replace("t_end = 1.0", "t_end = 0.3")
    );
    let file = scenario(&dir, &text);
    let out = dir.join("out");
    let r = run::study(&file, &out, quiet()).unwrap();
    assert_eq!(r.choices.len(), 3, "{}", r.text);
    for c in &r.choices {
        assert!(c.wall_s > 0.0 && c.site_updates > 0.0, "{c:?}");
        assert!(c.error_reference[0].is_finite() && c.error_reference[1].is_nan());
        // the window's mean: that of the case's own time series over 0.1 <= T <= 0.3
        let series = read(&out.join(&c.case).join("timeseries.csv"));
        let own = capflow::driver::study::window_mean(&series, "D_xy", 0.1, 0.3);
        assert!(own.is_finite() && own > 0.0);
        assert_eq!(c.observed[2], own);
    }
    for f in ["study.csv", "study.md", "study.png", "runs.csv"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let csv = read(&out.join("study.csv"));
    assert!(
        csv.starts_with("case,simulation.r0_cells,wall_s,site_updates,late_mean_d_xy,"),
        "{csv}"
    );
    // the window's name holds a comma: quoted, so that every row has the header's cells
    let lines: Vec<Vec<String>> = csv
        .lines()
        .map(capflow::driver::output::csv_cells)
        .collect();
    assert!(
        lines[0].contains(&"mean_d_xy(0.1, 0.3)".to_string()),
        "{csv}"
    );
    assert!(lines.iter().all(|l| l.len() == lines[0].len()), "{csv}");
    // the finest resolution costs the most; nothing is both slower and worse than the
    // point of least error, which is on the front
    let best = r.choices.iter().filter(|c| c.pareto).count();
    assert!(best >= 1);
    let again = run::study(&file, &out, quiet()).unwrap();
    let walls = |r: &capflow::driver::study::StudyReport| -> Vec<f64> {
        r.choices.iter().map(|c| c.wall_s).collect()
    };
    assert_eq!(walls(&again), walls(&r), "finished choices are kept");
    // one factor at a time: the resolution series (box held at 6) is extrapolated as
    // in the product study above (same cases, same estimate); the box = 7 choice is
    // scored against it, not put into the extrapolation
    let oat = text
        .replace(
            "vary = { \"simulation.r0_cells\" = [4, 5, 6] }",
            "design = \"one_at_a_time\"\nvary = { \"simulation.r0_cells\" = [4, 5, 6], \"simulation.box\" = [6, 7] }",
        )
        .replace("\"mean_d_xy(0.1, 0.3)\"]", "\"mean_eta\"]");
    let o = run::study(&scenario(&dir, &oat), &dir.join("oat"), quiet()).unwrap();
    assert_eq!(o.choices.len(), 4, "{}", o.text);
    assert_eq!(o.choices[3].values, ["4", "7"]);
    let eta: Vec<f64> = o.choices.iter().map(|c| c.observed[2]).collect();
    let (value, _, _) = capflow::driver::study::richardson(&[4.0, 5.0, 6.0], &eta[..3])
        .expect("mean_eta converges monotonically here");
    let e = o
        .estimates
        .iter()
        .find(|e| e.observable == "mean_eta")
        .unwrap();
    assert_eq!(e.value, value, "{}", o.text);
    assert_eq!(o.choices[3].error_estimate[2], (eta[3] - value).abs());
    assert_eq!(
        o.estimates
            .iter()
            .filter(|e| e.observable != "mean_eta")
            .count(),
        r.estimates.len()
    );
    // an estimate given in the file scores a study without a resolution series
    let given = text.replace(
        "vary = { \"simulation.r0_cells\" = [4, 5, 6] }",
        "vary = { \"simulation.box\" = [6, 7] }\nestimate = { late_mean_d_xy = [0.25, 0.01] }",
    );
    let g = run::study(&scenario(&dir, &given), &dir.join("given"), quiet()).unwrap();
    assert_eq!(g.estimates.len(), 1);
    assert!(
        g.estimates[0].given && g.text.contains("given in the file"),
        "{}",
        g.text
    );
    for c in &g.choices {
        assert_eq!(c.error_estimate[0], (c.observed[0] - 0.25).abs());
    }
    assert!(
        g.text
            .contains("within 2 % of the converged late_mean_d_xy"),
        "{}",
        g.text
    );
    let bad = text.replace("\"max_volume_drift\"", "\"max_drift\"");
    let bad_file = dir.join("bad.toml");
    std::fs::write(&bad_file, bad).unwrap();
    let o = capflow(&[
        "study",
        bad_file.to_str().unwrap(),
        "--out",
        dir.join("b").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("study.observables") && err.contains("max_drift"),
        "{err}"
    );
    // a window that is not 0 <= a < b, or ends after the run, is refused the same way
    for (window, why) in [
        ("mean_d_xy(0.3, 0.1)", "not an observable"),
        ("mean_d_xy(0.1, 2)", "ends after the run"),
    ] {
        std::fs::write(&bad_file, text.replace("mean_d_xy(0.1, 0.3)", window)).unwrap();
        let o = capflow(&[
            "study",
            bad_file.to_str().unwrap(),
            "--out",
            dir.join("b").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(window) && err.contains(why), "{err}");
    }
}

/// `[simulation] target_error`: `capflow check` names the set-up the committed studies'
/// error model chooses (the fields the file leaves out), its predicted error and cost;
/// `capflow run` runs that set-up (DIR/input.toml) and lands within the target of the
/// converged estimate. Loose target (12 %) and a short run (T = 3: the steady D_xy is
/// reached to within 0.3 % by then, docs/capsule.md's Ca = 0.05 run) so that the test
/// stays small; the tight-target run is in docs/study.md. A scene outside the model, a
/// target on a sweep and a fixed choice the model has no data for are one line with
/// exit code 2.
#[test]
fn an_error_target_chooses_a_set_up_that_meets_it() {
    let dir = tmp("target");
    let text = "name = \"target\"\n[capsule]\nr2 = 1.0\ncapillary = 0.05\n[flow]\ntype = \"planar\"\nxi = 1.0\n[run]\nt_end = 3.0\n[simulation]\ntarget_error = 0.12\nmesh = { subdivision = 5 }\noutput = { timeseries_dt = 0.1, vtk_dt = 0.0 }\n";
    let file = scenario(&dir, text);
    let f = file.to_str().unwrap();
    let o = capflow(&["check", f]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("target    steady D_xy within 12.0 %") && out.contains("predicted error"),
        "{out}"
    );
    let chosen = capflow::driver::target::choose(&file, text)
        .unwrap()
        .unwrap();
    assert!(chosen.predicted_error <= 0.12 && chosen.site_updates > 0.0);
    assert!(chosen
        .chosen
        .iter()
        .any(|c| c.starts_with("simulation.r0_cells")));
    let run_dir = dir.join("run");
    let o = capflow(&[
        "run",
        f,
        "--out",
        run_dir.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read(&run_dir.join("input.toml")), chosen.text);
    let s = capflow::driver::RunSummary::read(&run_dir).unwrap();
    let err = (s.late_mean_d_xy - chosen.estimate.0).abs() / chosen.estimate.0;
    assert!(
        err <= 0.12,
        "D_xy {} against {}: {err} ({})",
        s.late_mean_d_xy,
        chosen.estimate.0,
        chosen.describe()
    );
    for (bad, says) in [
        (text.replace("r2 = 1.0", "r2 = 0.5"), "outside it"),
        (
            text.replace("capillary = 0.05", "capillary = 0.9"),
            "capillary = 0.9",
        ),
        (
            text.replace("target_error = 0.12", "target_error = 0.12\nbox = 20"),
            "no data for simulation.box = 20",
        ),
        (
            format!("{text}[sweep]\n\"flow.xi\" = [1.0, 1.0]\n"),
            "one case",
        ),
        (
            text.replace("target_error = 0.12", "target_error = 1.5"),
            "(0, 1)",
        ),
    ] {
        let p = dir.join("bad.toml");
        std::fs::write(&p, &bad).unwrap();
        let o = capflow(&["check", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(
            err.lines().count() == 1 && err.contains(says),
            "{bad}: {err}"
        );
    }
}
