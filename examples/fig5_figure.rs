//! The simulated regimes of a capsule sweep over the theory's regimes at the same
//! points, one figure (the seed's Fig. 5; docs/reproduction.md).
//!
//! ```sh
//! capflow run scenarios/paper/fig5_r4.toml --out out/fig5_r4
//! capflow theory scenarios/paper/fig5_r4.toml --out out/fig5_r4_theory
//! cargo run --release --example fig5_figure -- docs/img/fig5_r4.png \
//!     out/fig5_r4_theory/phase_diagram.csv out/fig5_r4/runs.csv
//! ```
//!
//! The theory's table gives the cells (columns `xi`, `Lambda`, `regime`), the sweep's
//! table the symbols (columns `flow.xi`, `capsule.Lambda`, `regime`, `flips`, `status`);
//! a case that did not finish is drawn with its status instead of a regime.

use capflow::plot::{self, RegimePanel};
use std::path::Path;

type Error = Box<dyn std::error::Error>;
/// A CSV file's header and rows.
type Table = (Vec<String>, Vec<Vec<String>>);

/// The rows of a CSV file as (header, cells).
fn table(path: &Path) -> Result<Table, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let head = lines.next().ok_or(format!("{}: empty", path.display()))?;
    let head = head.split(',').map(str::to_string).collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    Ok((head, rows))
}

/// The value of column `name` in `row`.
fn cell<'a>(path: &Path, head: &[String], row: &'a [String], name: &str) -> Result<&'a str, Error> {
    let k = head
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| format!("{}: no column {name}", path.display()))?;
    Ok(row.get(k).map(String::as_str).unwrap_or(""))
}

fn number(s: &str) -> Result<f64, Error> {
    Ok(s.parse::<f64>().map_err(|e| format!("{s:?}: {e}"))?)
}

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        return Err("usage: fig5_figure OUT.png THEORY_PHASE_DIAGRAM_CSV RUNS_CSV".into());
    }
    let (png, theory, runs) = (
        Path::new(&args[1]),
        Path::new(&args[2]),
        Path::new(&args[3]),
    );
    let (th, th_rows) = table(theory)?;
    let mut cells = Vec::new();
    for r in &th_rows {
        let xi = number(cell(theory, &th, r, "xi")?)?;
        let lambda = number(cell(theory, &th, r, "Lambda")?)?;
        cells.push((xi, lambda, cell(theory, &th, r, "regime")?.to_string()));
    }
    let (sim, sim_rows) = table(runs)?;
    let mut symbols = Vec::new();
    for r in &sim_rows {
        let xi = number(cell(runs, &sim, r, "flow.xi")?)?;
        let lambda = number(cell(runs, &sim, r, "capsule.Lambda")?)?;
        let status = cell(runs, &sim, r, "status")?;
        let label = if status == "done" {
            let regime = cell(runs, &sim, r, "regime")?;
            match cell(runs, &sim, r, "flips")? {
                "0" | "" => regime.to_string(),
                flips => format!("{regime} ({flips})"),
            }
        } else {
            status.to_string()
        };
        symbols.push((xi, lambda, label));
    }
    plot::phase_diagram(
        png,
        "simulated regimes (symbols, flips) over the theory's (cells)",
        &[RegimePanel {
            title: format!("{} cases", symbols.len()),
            cells,
            symbols,
        }],
    )?;
    println!("wrote {}", png.display());
    Ok(())
}
