//! Every shipped scenario parses, and bad scenarios fail with one clear line.

use capflow::scenario::{ScenarioFile, SimulationCase, TheoryCase};
use std::path::{Path, PathBuf};

fn scenario_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            scenario_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p);
        }
    }
}

#[test]
fn every_shipped_scenario_is_valid() {
    let mut files = Vec::new();
    scenario_files(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios"),
        &mut files,
    );
    assert!(
        files.len() >= 5,
        "scenarios/ holds the theory figures, the demo and the validation runs: {files:?}"
    );
    // A file with a [simulation] table is a simulation scenario: `capflow run` must
    // accept it (and `compare` too if its capsule is nonspherical); the others are
    // theory scenarios, every case valid for `capflow theory`.
    let mut simulations = 0;
    for f in files {
        let file = ScenarioFile::load(&f).unwrap_or_else(|e| panic!("{e}"));
        for case in file.cases().unwrap_or_else(|e| panic!("{e}")) {
            let sc = &case.scenario;
            if sc.simulation.is_some() {
                simulations += 1;
                SimulationCase::new(&f, sc).unwrap_or_else(|e| panic!("{e}"));
                if sc.capsule.r2 < 1.0 {
                    TheoryCase::new(&f, sc).unwrap_or_else(|e| panic!("{e}"));
                }
            } else {
                TheoryCase::new(&f, sc).unwrap_or_else(|e| panic!("{e}"));
            }
        }
    }
    assert!(simulations >= 6, "the demo and the validation runs");
}

#[test]
fn fig5_sweep_is_the_seeds_grid() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/theory/fig5.toml");
    let file = ScenarioFile::load(&f).unwrap();
    let s = file.sweep.as_ref().unwrap();
    assert!(s.len() >= 37 * 49);
    let xi = &s.axis("flow.xi").unwrap().values;
    let l = &s.axis("capsule.Lambda").unwrap().values;
    assert_eq!(
        (xi[0], xi[xi.len() - 1], l[0], l[l.len() - 1]),
        (1.0, 10.0, 0.0, 1.2)
    );
    assert!(
        (l[1] - 0.025).abs() < 1e-15,
        "steps counts values, both ends included"
    );
    assert!((file.base.capsule.r2 - 10.0 / 11.0).abs() < 1e-15);
}
