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

/// A 10-point kernel, wider than any fluid solver's stencils take (the contract's
/// `MAX_HALF_WIDTH` = 4), registered by this test binary only.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct WideSpec {}

#[typetag::serde(name = "test_wide_10")]
impl capflow::core::KernelSpec for WideSpec {
    fn build(
        &self,
        _: &capflow::core::BuildContext,
    ) -> Result<Box<dyn capflow::core::DeltaKernel>, capflow::core::CoreError> {
        Ok(Box::new(Wide))
    }
}

#[derive(Debug)]
struct Wide;

impl capflow::core::DeltaKernel for Wide {
    fn half_width(&self) -> usize {
        5
    }
    fn weight(&self, r: f64) -> f64 {
        if r.abs() < 5.0 {
            (1.0 + (std::f64::consts::PI * r / 5.0).cos()) / 10.0
        } else {
            0.0
        }
    }
    fn properties(&self) -> capflow::core::KernelProperties {
        capflow::core::KernelProperties {
            even_odd: true,
            first_moment: false,
            sum_of_squares: None,
            membrane_number_limit: 1.0,
        }
    }
}

/// A kernel wider than the fluid solvers take is refused when the run is set up, with
/// one line naming the key and the limit (it used to pass `check` and then panic in
/// `run`).
#[test]
fn a_kernel_wider_than_the_solvers_take_is_refused() {
    let text = crate::capsule_runs::SMALL.replace(
        "[simulation]\n",
        "[simulation]\nkernel = { type = \"test_wide_10\" }\n",
    );
    let path = Path::new("wide.toml");
    let file = ScenarioFile::parse(path, &text).unwrap();
    let case = &file.cases().unwrap()[0];
    let e = SimulationCase::new(path, &case.scenario)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("simulation.kernel") && e.contains("half-width is 5") && !e.contains('\n'),
        "{e}"
    );
}
