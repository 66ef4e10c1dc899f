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
    let nums = |p: &str| -> Vec<f64> {
        let a = s.axis(p).unwrap();
        a.values.iter().map(|v| v.as_f64().unwrap()).collect()
    };
    let (xi, l) = (nums("flow.xi"), nums("capsule.Lambda"));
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

/// A pulsating planar flow, u = a(T) ((s + w) x2, (s - w) x1, 0) with
/// a(T) = 1 + 0.5 sin(T) (T the scenario's time, as every flow is asked: one period is
/// 2 pi units of T on any lattice), registered by this test binary only: unsteady,
/// planar.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct PulsatingSpec {
    xi: f64,
}

#[typetag::serde(name = "test_pulsating")]
impl capflow::core::FlowSpec for PulsatingSpec {
    fn build(
        &self,
        ctx: &capflow::core::BuildContext,
    ) -> Result<Box<dyn capflow::core::FlowField>, capflow::core::CoreError> {
        Ok(Box::new(Pulsating {
            s: ctx.strain_rate,
            w: self.xi * ctx.strain_rate,
        }))
    }
}

#[derive(Debug)]
struct Pulsating {
    s: f64,
    w: f64,
}

impl capflow::core::FlowField for Pulsating {
    fn velocity(&self, x: capflow::core::glam::DVec3, t: f64) -> capflow::core::glam::DVec3 {
        let a = 1.0 + 0.5 * t.sin();
        capflow::core::glam::DVec3::new(
            a * (self.s + self.w) * x.y,
            a * (self.s - self.w) * x.x,
            0.0,
        )
    }
    fn gradient(&self, _: capflow::core::glam::DVec3, t: f64) -> capflow::core::glam::DMat3 {
        use capflow::core::glam::{DMat3, DVec3};
        let a = 1.0 + 0.5 * t.sin();
        DMat3::from_cols(
            DVec3::new(0.0, a * (self.s - self.w), 0.0),
            DVec3::new(a * (self.s + self.w), 0.0, 0.0),
            DVec3::ZERO,
        )
    }
    fn steady(&self) -> bool {
        false
    }
    fn planar(&self) -> bool {
        true
    }
}

/// An unsteady flow: the theory refuses it with one line naming `flow` (it would have
/// read the rates at t = 0), and the corner-Mach check covers the whole run: a set-up
/// whose Mach number at t = 0 is 0.08, within the limit, but 1 + 0.5 sin(1) = 1.42 times
/// that by the run's end (T = 1: the pulsation's phase is T) is refused at Mach 0.114,
/// and the same set-up with the steady flow passes.
#[test]
fn an_unsteady_flow_is_refused_by_the_theory_and_checked_over_the_run() {
    let text = crate::capsule_runs::SMALL.replace(
        "type = \"planar\"\nxi = 1.0",
        "type = \"test_pulsating\"\nxi = 1.0",
    );
    let path = Path::new("pulsating.toml");
    let file = ScenarioFile::parse(path, &text).unwrap();
    let case = &file.cases().unwrap()[0].scenario;
    let e = TheoryCase::new(path, case).unwrap_err().to_string();
    assert!(
        e.contains("flow") && e.contains("unsteady") && !e.contains('\n'),
        "{e}"
    );
    // corner Mach: Re chosen so that the steady flow is at about 0.08 < 0.1
    let steady = SimulationCase::new(
        path,
        &ScenarioFile::parse(path, crate::capsule_runs::SMALL)
            .unwrap()
            .base,
    )
    .unwrap();
    let re = 0.2 * 0.08 / steady.corner_mach;
    let at = |t: &str| t.replace("reynolds = 0.2", &format!("reynolds = {re}"));
    let ok = ScenarioFile::parse(path, &at(crate::capsule_runs::SMALL)).unwrap();
    let m = SimulationCase::new(path, &ok.base).unwrap().corner_mach;
    assert!((m - 0.08).abs() < 1e-9, "steady corner Mach {m}");
    let pulsing = ScenarioFile::parse(path, &at(&text)).unwrap();
    let e = SimulationCase::new(path, &pulsing.base)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("simulation.reynolds") && e.contains("Mach 0.114"),
        "{e}"
    );
}

/// A small deterministic generator (splitmix64) for the fuzzer.
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One random edit of a scenario text: a character deleted, inserted or replaced, a
/// line deleted or doubled, a number replaced by an extreme one, or a value by another
/// type; edits keep to ASCII so that every byte offset is a character boundary.
fn mutate(text: &str, rng: &mut Mix) -> String {
    let mut s = text.to_string();
    let pieces = [
        "0",
        "-1",
        "1e308",
        "-1e308",
        "nan",
        "inf",
        "1e-300",
        "\"x\"",
        "[]",
        "[1, [2]]",
        "{}",
        "true",
        "=",
        "[",
        "]",
        "{",
        "}",
        "\"",
        "\n",
        ",",
        ".",
        "#",
        "9999999999999",
        "[sweep]\n\"flow.xi\" = { from = 1.0, to = 2.0, steps = 3 }\n",
        "type = \"planar\"",
    ];
    for _ in 0..1 + rng.below(3) {
        let n = s.len().max(1);
        match rng.below(6) {
            0 if !s.is_empty() => {
                s.remove(rng.below(n).min(s.len() - 1));
            }
            1 => {
                let at = rng.below(n + 1).min(s.len());
                s.insert_str(at, pieces[rng.below(pieces.len())]);
            }
            2 => {
                let lines: Vec<&str> = s.lines().collect();
                let k = rng.below(lines.len());
                s = lines
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i != k)
                    .map(|(_, l)| *l)
                    .collect::<Vec<_>>()
                    .join("\n");
            }
            3 => {
                let lines: Vec<&str> = s.lines().collect();
                let k = rng.below(lines.len());
                let mut v: Vec<&str> = lines.clone();
                if let Some(l) = lines.get(k) {
                    v.insert(k, l);
                }
                s = v.join("\n");
            }
            _ => {
                // replace the value after an `=` on a random line
                let mut lines: Vec<String> = s.lines().map(str::to_string).collect();
                let k = rng.below(lines.len());
                if let Some(l) = lines.get_mut(k) {
                    if let Some((key, _)) = l.split_once('=') {
                        *l = format!("{key}= {}", pieces[rng.below(pieces.len())]);
                    }
                }
                s = lines.join("\n");
            }
        }
    }
    s
}

/// The scenario reader under random edits of every shipped scenario (a mutation
/// fuzzer: `CAPFLOW_FUZZ_CASES` edits per file, default 40 in the suite): parsing, the
/// sweep's cases, the simulation's derived numbers and the theory's model either give
/// a value or an error whose message is one line; nothing panics.
#[test]
fn the_reader_survives_random_edits() {
    let _ = capflow::builtin_plugin_types();
    let per_file: usize = std::env::var("CAPFLOW_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let mut files = Vec::new();
    scenario_files(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios"),
        &mut files,
    );
    files.sort();
    let mut rng = Mix(2026);
    let (mut ok, mut refused) = (0usize, 0usize);
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for _ in 0..per_file {
            let edited = mutate(&text, &mut rng);
            let path = Path::new("fuzz.toml");
            let outcome = std::panic::catch_unwind(|| -> Result<(), String> {
                let file = ScenarioFile::parse(path, &edited).map_err(|e| e.to_string())?;
                let cases = file.cases().map_err(|e| e.to_string())?;
                for c in cases.iter().take(3) {
                    if c.scenario.simulation.is_some() {
                        SimulationCase::new(path, &c.scenario).map_err(|e| e.to_string())?;
                    }
                    TheoryCase::new(path, &c.scenario).map_err(|e| e.to_string())?;
                }
                Ok(())
            });
            match outcome {
                Ok(Ok(())) => ok += 1,
                Ok(Err(msg)) => {
                    refused += 1;
                    assert!(
                        !msg.contains('\n'),
                        "a two-line error for\n{edited}\n---\n{msg}"
                    );
                }
                Err(_) => panic!("the reader panicked on\n{edited}"),
            }
        }
    }
    eprintln!(
        "fuzz: {} edits, {ok} accepted, {refused} refused",
        ok + refused
    );
}

/// A sweep axis may take any TOML values, not only numbers: plugin tags and whole
/// plugin specs (`"simulation.kernel" = [{ type = "cosine" }, { type = "peskin4" }]`),
/// each case's scenario built with its value; a tag the registry lacks is refused with
/// the nearest known one, a value the field cannot take names the path, and mixing
/// numbers and tables on one axis is allowed where the field takes both (here it does
/// not: refused).
#[test]
fn sweeps_take_plugin_specs_and_tags_as_values() {
    let _ = capflow::builtin_plugin_types();
    let base = "name = \"k\"\n[capsule]\nr2 = 1.0\ncapillary = 0.05\n[flow]\ntype = \"planar\"\nxi = 1.0\n[run]\nt_end = 0.2\n[simulation]\nr0_cells = 4\nbox = 6\nreynolds = 0.2\ntau = 1.0\nmesh = { subdivision = 3 }\n";
    let path = Path::new("k.toml");
    for sweep in [
        "\"simulation.kernel\" = [{ type = \"cosine\" }, { type = \"peskin4\" }]",
        "\"simulation.kernel.type\" = [\"cosine\", \"peskin4\"]",
    ] {
        let text = format!("{base}[sweep]\n{sweep}\n");
        let file = ScenarioFile::parse(path, &text).unwrap_or_else(|e| panic!("{sweep}: {e}"));
        let cases = file.cases().unwrap();
        assert_eq!(cases.len(), 2, "{sweep}");
        assert!(
            cases[1].text.contains("type = \"peskin4\""),
            "{}",
            cases[1].text
        );
        assert!(!cases[0].text.contains("peskin4"));
        for c in &cases {
            SimulationCase::new(path, &c.scenario).unwrap();
        }
        let cell = capflow::driver::output::quote(&cases[1].values[0].1.to_string());
        assert!(
            cell == "peskin4" || cell == "\"{ type = \"\"peskin4\"\" }\"",
            "{cell}"
        );
    }
    for (sweep, says) in [
        ("\"simulation.kernel.type\" = [\"cosin\"]", "cosine"),
        ("\"flow.xi\" = [\"fast\"]", "flow.xi"),
        (
            "\"simulation.kernel\" = [1.0, { type = \"cosine\" }]",
            "simulation.kernel",
        ),
    ] {
        let text = format!("{base}[sweep]\n{sweep}\n");
        let e = ScenarioFile::parse(path, &text)
            .and_then(|f| f.cases().map(|_| ()))
            .expect_err(sweep)
            .to_string();
        assert!(!e.contains('\n') && e.contains(says), "{sweep}: {e}");
    }
}

/// An axis of whole numbers sweeps an integer field (the mesh subdivision) as well as
/// a real one (the box): each case's scenario holds the value, and the real field reads
/// it as the same f64.
#[test]
fn whole_numbers_sweep_integer_and_real_fields() {
    let _ = capflow::builtin_plugin_types();
    let base = "name = \"k\"\n[capsule]\nr2 = 1.0\ncapillary = 0.05\n[flow]\ntype = \"planar\"\nxi = 1.0\n[run]\nt_end = 0.2\n[simulation]\nr0_cells = 4\nbox = 6\nreynolds = 0.2\ntau = 1.0\nmesh = { subdivision = 3 }\n";
    let path = Path::new("k.toml");
    let text = format!(
        "{base}[sweep]\n\"simulation.mesh.subdivision\" = [2, 4]\n\"simulation.box\" = [5, 6.5]\n"
    );
    let file = ScenarioFile::parse(path, &text).unwrap();
    let cases = file.cases().unwrap();
    assert_eq!(cases.len(), 4);
    let mut seen = Vec::new();
    for c in &cases {
        let case = SimulationCase::new(path, &c.scenario).unwrap();
        let sim = c.scenario.simulation.as_ref().unwrap();
        assert_eq!(case.dims[0], (sim.box_r0 * 4.0).round() as usize);
        seen.push((sim.mesh.subdivision, sim.box_r0));
    }
    seen.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(seen, [(2, 5.0), (2, 6.5), (4, 5.0), (4, 6.5)]);
}

/// `[study] design = "one_at_a_time"`: the file's own set-up first, then each axis's
/// other values with the rest held at the file's values (1 + 3 + 1 cases for axes of 3
/// and 2 values whose lists hold the base), every case listing all axes; a varied field
/// not written in the file, an unknown design and a malformed `estimate` are one line
/// naming the key.
#[test]
fn one_at_a_time_varies_each_factor_alone_around_the_file() {
    let _ = capflow::builtin_plugin_types();
    let base = "name = \"k\"\n[capsule]\nr2 = 1.0\ncapillary = 0.05\n[flow]\ntype = \"planar\"\nxi = 1.0\n[run]\nt_end = 0.2\n[simulation]\nr0_cells = 4\nbox = 6\nreynolds = 0.2\ntau = 1.0\nkernel = { type = \"cosine\" }\nmesh = { subdivision = 3 }\n";
    let path = Path::new("k.toml");
    let study = "[study]\ndesign = \"one_at_a_time\"\nvary = { \"simulation.box\" = [5, 6, 7, 8], \"simulation.kernel.type\" = [\"cosine\", \"peskin4\"] }\nestimate = { late_mean_d_xy = [0.27, 0.01] }\n";
    let file = ScenarioFile::parse(path, &format!("{base}{study}")).unwrap();
    let cases = file.cases().unwrap();
    assert_eq!(file.sweep.as_ref().unwrap().len(), 5);
    let got: Vec<String> = cases
        .iter()
        .map(|c| {
            c.values
                .iter()
                .map(|(_, v)| v.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    assert_eq!(
        got,
        ["6 cosine", "5 cosine", "7 cosine", "8 cosine", "6 peskin4"]
    );
    assert!(
        cases[4].text.contains("peskin4")
            && cases[4].scenario.simulation.as_ref().unwrap().box_r0 == 6.0
    );
    assert_eq!(
        file.study.as_ref().unwrap().estimate,
        [("late_mean_d_xy".to_string(), 0.27, 0.01)]
    );
    // the product of the same axes has 4 x 2 cases
    let product = ScenarioFile::parse(
        path,
        &format!(
            "{base}{}",
            study.replace("design = \"one_at_a_time\"\n", "")
        ),
    )
    .unwrap();
    assert_eq!(product.cases().unwrap().len(), 8);
    for (bad, says) in [
        (
            study.replace("simulation.box", "simulation.tau"),
            "simulation.tau",
        ),
        (study.replace("one_at_a_time", "latin"), "study.design"),
        (
            study.replace("[0.27, 0.01]", "0.27"),
            "study.estimate.late_mean_d_xy",
        ),
        (
            study.replace("[0.27, 0.01]", "[0.27, -1.0]"),
            "study.estimate",
        ),
    ] {
        let text = if bad.contains("simulation.tau") {
            format!("{}{bad}", base.replace("tau = 1.0\n", ""))
        } else {
            format!("{base}{bad}")
        };
        let e = ScenarioFile::parse(path, &text)
            .expect_err(&bad)
            .to_string();
        assert!(!e.contains('\n') && e.contains(says), "{bad}: {e}");
    }
}
