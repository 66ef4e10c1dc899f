//! The hard cases of scenarios/hard/ (docs/hard_cases.md), each cut to a few hundred
//! steps (about a second): the run finishes, no output holds a NaN or an infinity, the
//! volume stays at its start and the membrane area in a sane range, and what a case is about holds
//! (f32 storage gives f64's shape at Re = 0.01; check accepts the tightest fine block
//! and refuses the next smaller one with one line). The whole runs and their outcomes
//! are in docs/hard_cases.md.

use capflow::run::{self, RunOptions};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("capflow-hard-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// scenarios/hard/`name`.toml with `t_end` replaced, and each `(from, to)` edit.
fn shortened(name: &str, t_end: f64, edits: &[(&str, &str)]) -> (PathBuf, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/hard/{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut out: String = text
        .lines()
        .map(|l| {
            if l.starts_with("t_end = ") {
                format!("t_end = {t_end}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    for (from, to) in edits {
        assert!(out.contains(from), "{name}: no `{from}`");
        out = out.replace(from, to);
    }
    let dir = tmp(name);
    let file = dir.join("scenario-in.toml");
    std::fs::write(&file, out).unwrap();
    (dir, file)
}

/// Run it quietly; check that it finished, that every row and the summary's numbers
/// are finite, and that the volume stays within `drift` of its start.
fn run_checked(name: &str, t_end: f64, edits: &[(&str, &str)], drift: f64) -> run::RunReport {
    let (dir, file) = shortened(name, t_end, edits);
    let opts = RunOptions {
        quiet: true,
        threads: Some(2),
        ..RunOptions::default()
    };
    let r = run::run(&file, &dir.join("out"), opts).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(r.finished, "{name}");
    assert!(r.samples.len() >= 2, "{name}: {} rows", r.samples.len());
    for s in &r.samples {
        assert!(
            s.values().iter().all(|v| v.is_finite()),
            "{name}: {:?}",
            s.values()
        );
        assert!(
            (s.volume_rel - 1.0).abs() < drift,
            "{name}: volume {}",
            s.volume_rel
        );
        // the area grows as the capsule deforms (the volume is what is kept): a sanity
        // range only, which an element inversion or a collapse would leave
        assert!(
            (0.95..2.0).contains(&s.area_rel),
            "{name}: area {}",
            s.area_rel
        );
    }
    let text = std::fs::read_to_string(dir.join("out/timeseries.csv")).unwrap();
    assert!(
        !text.contains("NaN") && !text.contains("inf"),
        "{name}: {text}"
    );
    r
}

/// The one-line error of `capflow check` on scenarios/hard/`name`.toml with `edit`
/// applied, asserting the exit code 2 and the single line.
fn refused_by_check(name: &str, edit: (&str, &str)) -> String {
    let (_, file) = shortened(name, 0.1, &[edit]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_capflow"))
        .args(["check", file.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{name}");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    err
}

/// The very soft capsule (capillary 0.78) and the flat one (r2 = 0.3) start without
/// trouble; over their first 300 steps the volume moves by less than 1e-4 (the whole
/// runs: docs/hard_cases.md).
#[test]
fn very_soft_and_flat_capsules_start_cleanly() {
    for name in ["very_soft", "flat"] {
        let r = run_checked(name, 0.1, &[], 1e-4);
        assert!(r.summary.final_d_xy > 0.0, "{name}");
    }
}

/// tau = 0.51 (a viscosity of 0.0033 in lattice units, 160,000 steps per unit T) and
/// tau = 3: both stable over a few hundred steps, volume kept to 1e-4; the first, below
/// `TAU_WARN`, is warned of.
#[test]
fn extreme_relaxation_times_are_stable() {
    let low = run_checked("tau_low", 0.002, &[], 1e-4);
    let high = run_checked("tau_high", 0.2, &[], 1e-4);
    // the whole tau = 0.51 run goes unstable (docs/hard_cases.md): it is warned of
    let tau_warned = |r: &run::RunReport| {
        r.summary
            .warnings
            .iter()
            .any(|w| w.starts_with("simulation.tau"))
    };
    assert!(tau_warned(&low), "{:?}", low.summary.warnings);
    assert!(!tau_warned(&high), "{:?}", high.summary.warnings);
}

/// f32 populations at Re = 0.01, where the flow's deviations from rest are a few
/// 1e-3 of a population: the capsule's shape follows the f64 run's to 1e-4 in D_xy
/// and theta over 384 steps (the f32 round-off of the deviations is about 1e-7 of a
/// population).
#[test]
fn f32_at_low_reynolds_number_follows_f64() {
    let f32 = run_checked("f32_low_re", 0.04, &[], 1e-4);
    let f64 = run_checked("f32_low_re", 0.04, &[(", precision = \"f32\"", "")], 1e-4);
    let (a, b) = (f32.samples.last().unwrap(), f64.samples.last().unwrap());
    assert!(
        (a.d_xy - b.d_xy).abs() < 1e-4,
        "D_xy {} vs {}",
        a.d_xy,
        b.d_xy
    );
    assert!(
        (a.theta - b.theta).abs() < 1e-4,
        "theta {} vs {}",
        a.theta,
        b.theta
    );
}

/// The tightest fine block `check` accepts for the capsule (4.5 R0 at R0 = 4: 21 fine
/// sites) runs; the next smaller one (4 R0: 17 sites) is refused with one line naming
/// the key and the sizes.
#[test]
fn the_tightest_fine_block_runs_and_a_smaller_one_is_refused() {
    run_checked("tight_block", 0.1, &[], 1e-4);
    let err = refused_by_check("tight_block", ("fine_block = 4.5", "fine_block = 4.0"));
    assert!(
        err.contains("simulation.fluid.fine_block") && err.contains("too small"),
        "{err}"
    );
}

/// The stiffest membrane the explicit coupling accepts (membrane number 18.9 of the
/// Peskin kernel's 20): the capsule stays at its stress-free shape (D_xy within 0.003 of
/// (1 - r2)/(1 + r2) = 0.0476) and turns as Jeffery's rigid spheroid of axis ratio
/// a1/a2 = 1.1: from theta0 = pi/4, tan theta = tan(psi)/1.1 with psi falling at
/// 1/(1.1 + 1/1.1) per unit T, so theta first passes -pi/2 at T = 4.830 (measured
/// 4.843; asserted within 2 %, the immersed boundary's effective shape). A membrane
/// number of 20.8 (capillary 2.0e-4) is refused by `check` with one line.
#[test]
fn the_stiffest_accepted_membrane_tumbles_like_a_rigid_spheroid() {
    let r = run_checked("stiff", 6.0, &[], 1e-3);
    let pi = std::f64::consts::PI;
    let d0 = (1.0 - 10.0 / 11.0) / (1.0 + 10.0 / 11.0);
    for s in r.samples.iter().filter(|s| s.t >= 1.0) {
        assert!((s.d_xy - d0).abs() < 3e-3, "T = {}: D_xy {}", s.t, s.d_xy);
    }
    let cross = r
        .samples
        .windows(2)
        .find(|w| w[0].theta > -pi / 2.0 && w[1].theta <= -pi / 2.0)
        .map(|w| {
            let (a, b) = (&w[0], &w[1]);
            a.t + (b.t - a.t) * (a.theta + pi / 2.0) / (a.theta - b.theta)
        })
        .expect("the stiff capsule tumbles past -pi/2 by T = 6");
    let ar: f64 = 1.1;
    let psi0 = ar.atan(); // tan(pi/4) * 1.1
    let jeffery = (psi0 + pi / 2.0) * (ar + 1.0 / ar);
    assert!(
        (cross - jeffery).abs() < 0.02 * jeffery,
        "first flip at T = {cross}, Jeffery {jeffery}"
    );
    let err = refused_by_check("stiff", ("capillary = 2.2e-4", "capillary = 2.0e-4"));
    assert!(
        err.contains("membrane number") && err.contains("exceeds 20"),
        "{err}"
    );
}

/// The long run's first T = 2 (3,840 steps): the capsule swings from theta0 = pi/4
/// without a flip (theta stays above -pi/2), the volume moves by less than 1e-4, and the
/// mesh keeps its quality (smallest angle above 30 degrees, every element's area within
/// 25 % of its reference; the whole run to T = 200: docs/hard_cases.md).
#[test]
fn a_long_run_starts_steady() {
    let r = run_checked("long", 2.0, &[], 1e-4);
    let pi = std::f64::consts::PI;
    for s in &r.samples {
        assert!(
            s.theta > -pi / 2.0 && s.theta < pi / 2.0,
            "theta {}",
            s.theta
        );
        assert!(s.min_angle > 30.0, "T = {}: angle {}", s.t, s.min_angle);
        assert!(
            s.max_area_change < 0.25,
            "T = {}: {}",
            s.t,
            s.max_area_change
        );
    }
    assert_eq!(r.summary.flips, 0);
    assert!(r.summary.min_angle > 30.0 && r.summary.max_area_change < 0.25);
}
