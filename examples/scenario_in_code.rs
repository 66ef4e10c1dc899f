//! A capsule run built in code, with no file: the scenario as Rust values, stepped with
//! capflow-driver, and checked against the same scenario read from a file's text (the
//! same rows, bit for bit).
//!
//! `cargo run --release --example scenario_in_code` (a few seconds). The test suite runs
//! it too (tests/driver.rs).

use capflow::driver::Run;
use capflow::scenario::{CapsuleSpec, MeshSpec, OutputSpec, RunSpec, Scenario, SimulationSpec};
use std::path::Path;

/// The scenario as values: an initially spherical neo-Hookean capsule in simple shear
/// at Ca = 0.05 (R0 = 4 lattice spacings, box 6 R0, 512 elements), to T = 1.
pub fn scenario() -> Scenario {
    Scenario {
        name: "in_code".into(),
        description: Some("spherical capsule in shear, built in code".into()),
        capsule: CapsuleSpec {
            r2: 1.0,
            r3: 1.0,
            theta0: std::f64::consts::FRAC_PI_4,
            lambda: None,
            capillary: Some(0.05),
            viscosity_ratio: 1.0,
            law: Some(Box::new(capflow::laws::NeoHookeanSpec {})),
            bending: None,
        },
        flow: Box::new(capflow::flows::PlanarFlowSpec { xi: 1.0 }),
        run: RunSpec { t_end: 1.0 },
        theory: Default::default(),
        plot: Default::default(),
        simulation: Some(SimulationSpec {
            r0_cells: 4.0,
            box_r0: 6.0,
            reynolds: 0.2,
            tau: 1.0,
            mesh: MeshSpec {
                subdivision: 3,
                ..MeshSpec::default()
            },
            output: OutputSpec {
                timeseries_dt: 0.1,
                vtk_dt: 0.0,
                ..OutputSpec::default()
            },
            ..SimulationSpec::default()
        }),
    }
}

/// The same scenario as a file would say it.
pub const FILE: &str = r#"name = "in_code"
[capsule]
r2 = 1.0
capillary = 0.05
law = { type = "neo_hookean" }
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
output = { timeseries_dt = 0.1, vtk_dt = 0.0 }
"#;

/// Run both to T = 1 and check that their rows are the same bits; returns the final
/// D_xy.
pub fn run_both() -> Result<f64, capflow::driver::Error> {
    let _ = capflow::builtin_plugin_types();
    let mut in_code = Run::from_scenario("in code", &scenario())?;
    in_code.step_until(1.0)?;
    let mut from_file = Run::from_text(Path::new("in_code.toml"), FILE)?;
    from_file.step_until(1.0)?;
    let (a, b) = (in_code.samples(), from_file.samples());
    assert_eq!(a.len(), b.len(), "the same number of rows");
    for (x, y) in a.iter().zip(b) {
        let bits = |s: &capflow::engine::Sample| s.values().map(f64::to_bits);
        assert_eq!(bits(x), bits(y), "row at T = {}", x.t);
    }
    let last = a.last().expect("rows");
    Ok(last.d_xy)
}

#[allow(dead_code)]
fn main() -> Result<(), capflow::driver::Error> {
    let d = run_both()?;
    println!("T = 1: D_xy = {d:.6}, the same bits built in code and read from a file");
    Ok(())
}
