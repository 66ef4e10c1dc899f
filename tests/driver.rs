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
