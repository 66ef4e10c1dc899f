//! The figure of docs/capsule.md: D_xy(T) of the validation runs against the published
//! steady values (docs/references.md section 1).
//!
//! ```sh
//! for ca in 0.0125 0.05 0.2; do
//!   capflow run scenarios/validation/shear_ca$ca.toml --out out/val/shear_ca$ca
//! done
//! cargo run --release --example validation_figure -- out/val docs/img/validation_dxy.png
//! ```

use capflow::plot::{self, Line};
use std::path::Path;

/// (run directory name, capillary number, published steady D_xy range)
const CASES: [(&str, f64, [f64; 2]); 3] = [
    ("shear_ca0.0125", 0.0125, [0.0819, 0.083]),
    ("shear_ca0.05", 0.05, [0.26, 0.28]),
    ("shear_ca0.2", 0.2, [0.494, 0.508]),
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (dir, png) = match args.as_slice() {
        [_, d, p] => (Path::new(d).to_path_buf(), Path::new(p).to_path_buf()),
        _ => return Err("usage: validation_figure RUNS_DIR OUT.png".into()),
    };
    let mut lines = Vec::new();
    for (name, ca, [lo, hi]) in CASES {
        let csv = std::fs::read_to_string(dir.join(name).join("timeseries.csv"))?;
        let mut pts = Vec::new();
        for row in csv.lines().skip(1) {
            let c: Vec<f64> = row
                .split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect();
            pts.push((c[1], c[2]));
        }
        let t_end = pts.last().map_or(1.0, |p| p.0);
        lines.push(Line {
            label: format!("Ca = {ca}: simulation"),
            points: pts,
        });
        for (v, what) in [(lo, "low"), (hi, "high")] {
            lines.push(Line {
                label: format!("Ca = {ca}: published {what} ({v})"),
                points: vec![(0.0, v), (t_end, v)],
            });
        }
    }
    plot::lines(
        &png,
        "Spherical neo-Hookean capsule in shear: D_xy(T) against published steady values",
        "T = gammadot t",
        "D_xy",
        &lines,
    )?;
    println!("wrote {}", png.display());
    Ok(())
}
