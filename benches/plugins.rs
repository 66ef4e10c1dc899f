//! The coupled step with each registered plugin in its family's place (the criterion
//! counterpart of `capflow bench plugins`): a spherical capsule in simple shear (R0 = 6,
//! 36^3 box, 512 elements), the plugin's documented example as `capsule.law`,
//! `capsule.bending`, `simulation.kernel`, `simulation.fluid` or `flow`. The registry
//! is iterated, so a newly registered plugin is benchmarked without editing this file;
//! one the scenario cannot take is left out with a printed notice.
//! `cargo bench --bench plugins`.
#![allow(missing_docs)]

use capflow::bench::family_key;
use capflow::core::registry;
use capflow::driver::Run;
use capflow::scenario::overrides::{apply, Setting};
use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;

const BASE: &str = r#"name = "plugins"
[capsule]
r2 = 1.0
capillary = 0.05
[flow]
type = "planar"
xi = 1.0
[run]
t_end = 100.0
[simulation]
r0_cells = 6
box = 6
reynolds = 0.2
tau = 1.0
mesh = { subdivision = 3 }
output = { timeseries_dt = 100.0, vtk_dt = 0.0 }
"#;

fn coupled_step(c: &mut Criterion) {
    let _ = capflow::builtin_plugin_types();
    let path = Path::new("plugins.toml");
    let mut g = c.benchmark_group("coupled_step");
    g.sample_size(20);
    for d in registry() {
        let set = Setting::parse(&format!("{}={}", family_key(d.family), d.example)).unwrap();
        let built = apply(path, BASE, &[set])
            .map_err(|e| e.to_string())
            .and_then(|t| Run::from_text(path, &t).map_err(|e| e.to_string()));
        let mut run = match built {
            Ok(r) => r,
            Err(e) => {
                eprintln!("{}/{}: not benchmarked: {e}", d.family.name(), d.tag);
                continue;
            }
        };
        run.step_timed(5).unwrap();
        g.bench_function(format!("{}/{}", d.family.name(), d.tag), |b| {
            b.iter(|| run.step_timed(1).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, coupled_step);
criterion_main!(benches);
