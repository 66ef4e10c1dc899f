//! capflow-driver as a library: a run built in code is the run read from a file.

#[path = "../examples/scenario_in_code.rs"]
mod scenario_in_code;

/// The example program's check (examples/scenario_in_code.rs): the scenario built as
/// Rust values and the same scenario read from TOML give the same rows, bit for bit,
/// and the capsule deforms (D_xy at T = 1 between 0.1 and 0.4 for Ca = 0.05 at this
/// coarse resolution; the published steady value is about 0.3, docs/capsule.md).
#[test]
fn a_run_built_in_code_is_the_run_from_a_file() {
    let d = scenario_in_code::run_both().unwrap();
    assert!((0.1..0.4).contains(&d), "D_xy = {d}");
}

/// A run's checkpoint restores into a run built the same way and continues to the
/// same rows as one never interrupted.
#[test]
fn a_run_in_memory_checkpoints_and_restores() {
    use capflow::driver::Run;
    let _ = capflow::builtin_plugin_types();
    let sc = scenario_in_code::scenario();
    let mut whole = Run::from_scenario("whole", &sc).unwrap();
    whole.step_until(1.0).unwrap();
    let mut first = Run::from_scenario("first", &sc).unwrap();
    first.step_until(0.5).unwrap();
    let bytes = first.checkpoint().unwrap();
    let mut second = Run::from_scenario("second", &sc).unwrap();
    second
        .restore_from(std::path::Path::new("memory"), &bytes)
        .unwrap();
    second.step_until(1.0).unwrap();
    let bits = |r: &Run| -> Vec<[u64; capflow::engine::observe::NCOL]> {
        r.samples()
            .iter()
            .map(|s| s.values().map(f64::to_bits))
            .collect()
    };
    assert_eq!(bits(&whole), bits(&second));
    assert_eq!(
        whole.summary_now().steps_done,
        second.summary_now().steps_done
    );
}

/// The timed step (`capflow bench coupled`) is the step: the same rows bit for bit, and
/// every stage measured.
#[test]
fn a_timed_run_is_the_same_run() {
    use capflow::driver::Run;
    let _ = capflow::builtin_plugin_types();
    let sc = scenario_in_code::scenario();
    let mut plain = Run::from_scenario("plain", &sc).unwrap();
    plain.step_until(0.5).unwrap();
    let mut timed = Run::from_scenario("timed", &sc).unwrap();
    let times = timed.step_timed(plain.steps()).unwrap();
    assert_eq!(timed.steps(), plain.steps());
    assert_eq!(times.steps, plain.steps());
    let bits = |r: &Run| -> Vec<[u64; capflow::engine::observe::NCOL]> {
        r.samples()
            .iter()
            .map(|s| s.values().map(f64::to_bits))
            .collect()
    };
    assert_eq!(bits(&plain), bits(&timed));
    for t in [
        times.membrane,
        times.stencils,
        times.spread,
        times.fluid,
        times.interpolate,
    ] {
        assert!(t > 0.0, "{times:?}");
    }
    assert!(
        (times.total()
            - (times.membrane + times.stencils + times.spread + times.fluid + times.interpolate))
            .abs()
            < 1e-12
    );
}

/// The reduced-order theory as library calls: a sweep held in memory solved by
/// `capflow_driver::theory::sweep` gives the rows, and the phase_diagram.csv text, that
/// `capflow theory` writes for the same file (byte for byte); one case's trajectory
/// starts at the scenario's inclination; a case that fails names its values.
#[test]
fn the_theory_is_a_library_call() {
    use capflow::driver::theory;
    use capflow::scenario::{ScenarioFile, TheoryCase};
    let text = "name = \"small\"\n[capsule]\nr2 = 0.9090909090909091\nr3 = 1.0\ntheta0 = 0.7853981633974483\nLambda = 0.2\n[flow]\ntype = \"planar\"\nxi = 1.0\n[run]\nt_end = 40.0\n[sweep]\n\"flow.xi\" = [1.0, 5.0]\n\"capsule.Lambda\" = [0.1, 1.1]\n";
    let dir = std::env::temp_dir().join(format!("capflow-tests-{}-theory-lib", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("small.toml");
    std::fs::write(&path, text).unwrap();
    let file = ScenarioFile::parse(&path, text).unwrap();
    let cases = file.cases().unwrap();
    let tcs: Vec<TheoryCase> = cases
        .iter()
        .map(|c| TheoryCase::new(&path, &c.scenario).unwrap())
        .collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let rows = theory::sweep(&path, &cases, &tcs, Some(2), &|| {
        done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(done.into_inner(), 4);
    assert_eq!((rows[0].xi, rows[3].xi), (1.0, 5.0));
    // the seed's Fig. 5: at Xi = 5 and Lambda = 0.1 the capsule swings, at Xi = 1 and
    // Lambda = 1.1 it tumbles (the fig5 phase diagram, docs/theory.md)
    let regime = |xi: f64, l: f64| {
        rows.iter()
            .find(|r| r.xi == xi && r.lambda == l)
            .map(|r| r.summary.regime.to_string())
            .unwrap()
    };
    assert_eq!(regime(5.0, 0.1), "SW");
    assert_eq!(regime(1.0, 1.1), "TU");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    capflow::commands::theory(&path, &out, Default::default()).unwrap();
    let written = std::fs::read_to_string(out.join("phase_diagram.csv")).unwrap();
    assert_eq!(theory::phase_diagram_csv(&rows).as_str(), written);
    let (traj, summary) = theory::single(&path, &tcs[0]).unwrap();
    assert!((traj.theta[0] - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    assert!(summary.mean_d_xy > 0.0);
    let _ = std::fs::remove_dir_all(&dir);
}
