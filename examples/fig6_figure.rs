//! theta(T) and D_xy(T) of the seed's Fig. 6 case (r2 = 10/11, Xi = 5, Lambda = 0.1)
//! from capsule runs and the fixed-shape theory, on one figure (docs/reproduction.md).
//!
//! ```sh
//! capflow theory scenarios/theory/fig6.toml --out out/theory_fig6
//! capflow run scenarios/volume/xi5_r6.toml --out out/xi5_r6        # and the others
//! cargo run --release --example fig6_figure -- docs/img/fig6_theta.png \
//!     out/theory_fig6/theory.csv "R0 = 6, cosine=out/xi5_r6" ...
//! ```
//!
//! Each run is `LABEL=DIR` (DIR holding its timeseries.csv); theta is shifted by a
//! multiple of pi to start in (-pi/2, pi/2] (the unwrapped angle of a tumbling capsule
//! falls without bound; a swinging one stays near its start). The D_xy panel has the
//! runs only.

use capflow::plot::{self, Line};
use std::path::Path;

/// (T, theta, D_xy) of a CSV with those columns named in its header.
fn read(
    path: &Path,
    t: &str,
    theta: &str,
    d: &str,
) -> Result<Vec<[f64; 3]>, Box<dyn std::error::Error>> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().ok_or("empty file")?.split(',').collect();
    let col = |name: &str| {
        head.iter()
            .position(|h| *h == name)
            .ok_or_else(|| format!("{}: no column {name}", path.display()))
    };
    let (it, ith, id) = (col(t)?, col(theta)?, col(d)?);
    let mut rows = Vec::new();
    for l in lines {
        let c: Vec<f64> = l
            .split(',')
            .map(|v| v.parse().unwrap_or(f64::NAN))
            .collect();
        rows.push([c[it], c[ith], c[id]]);
    }
    Ok(rows)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: fig6_figure OUT.png THEORY_CSV LABEL=RUN_DIR...".into());
    }
    let png = Path::new(&args[1]);
    let mut runs = vec![(
        "theory (fixed shape)".to_string(),
        read(Path::new(&args[2]), "T", "theta", "D_xy")?,
    )];
    for a in &args[3..] {
        let (label, dir) = a.rsplit_once('=').ok_or("each run is LABEL=DIR")?;
        runs.push((
            label.to_string(),
            read(&Path::new(dir).join("timeseries.csv"), "T", "theta", "D_xy")?,
        ));
    }
    let pi = std::f64::consts::PI;
    let mut theta = Vec::new();
    let mut dxy = Vec::new();
    for (k, (label, rows)) in runs.iter().enumerate() {
        let shift = rows.first().map_or(0.0, |r| (r[1] / pi).round() * pi);
        theta.push(Line {
            label: label.clone(),
            points: rows.iter().map(|r| (r[0], r[1] - shift)).collect(),
        });
        // the theory's D_xy is that of its shape equation (34), not a simulated shape:
        // left out of the D_xy panel (an empty line keeps the colours of both panels)
        dxy.push(Line {
            label: if k == 0 { String::new() } else { label.clone() },
            points: if k == 0 {
                Vec::new()
            } else {
                rows.iter().map(|r| (r[0], r[2])).collect()
            },
        });
    }
    plot::stacked(
        png,
        "Xi = 5, Lambda = 0.1, r2 = 10/11 (the seed's Fig. 6 case)",
        "T = 2 s t",
        &[("theta (rad)", theta), ("D_xy", dxy)],
    )?;
    println!("wrote {}", png.display());
    Ok(())
}
