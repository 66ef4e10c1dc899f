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
//! a case that did not finish is drawn with its status instead of a regime. Where the
//! sweep has a `capsule.r2` axis (the seed's Fig. 7) there is one panel per r2, with
//! the theory's cells of the same r2 (its column `r2`; a finer theory sweep such as
//! scenarios/theory/fig7.toml may hold more r2 values than the runs: those are left out):
//!
//! ```sh
//! capflow theory scenarios/theory/fig7.toml --out out/fig7_theory
//! cargo run --release --example fig5_figure -- docs/img/fig7_r4.png \
//!     out/fig7_theory/phase_diagram.csv out/fig7/runs.csv
//! ```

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
        .map(capflow::driver::output::csv_cells)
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
    let (sim, sim_rows) = table(runs)?;
    // the panels: one per r2 of the runs where r2 is swept, else one
    let by_r2 = sim.iter().any(|h| h == "capsule.r2");
    let mut r2s: Vec<f64> = Vec::new();
    if by_r2 {
        for r in &sim_rows {
            let v = number(cell(runs, &sim, r, "capsule.r2")?)?;
            if !r2s.iter().any(|x| (x - v).abs() < 1e-9) {
                r2s.push(v);
            }
        }
    } else {
        r2s.push(f64::NAN);
    }
    let same = |a: f64, b: f64| a.is_nan() || (a - b).abs() < 1e-9;
    let mut panels = Vec::new();
    for &r2 in &r2s {
        let mut cells = Vec::new();
        for r in &th_rows {
            if by_r2 && !same(r2, number(cell(theory, &th, r, "r2")?)?) {
                continue;
            }
            let xi = number(cell(theory, &th, r, "xi")?)?;
            let lambda = number(cell(theory, &th, r, "Lambda")?)?;
            cells.push((xi, lambda, cell(theory, &th, r, "regime")?.to_string()));
        }
        let mut symbols = Vec::new();
        for r in &sim_rows {
            if by_r2 && !same(r2, number(cell(runs, &sim, r, "capsule.r2")?)?) {
                continue;
            }
            symbols.push(symbol(runs, &sim, r)?);
        }
        panels.push(RegimePanel {
            title: if by_r2 {
                format!("r2 = {r2}: {} cases", symbols.len())
            } else {
                format!("{} cases", symbols.len())
            },
            cells,
            symbols,
        });
    }
    plot::phase_diagram(
        png,
        "simulated regimes (symbols, flips) over the theory's (cells)",
        &panels,
    )?;
    println!("wrote {}", png.display());
    Ok(())
}

/// (xi, Lambda, label) of one run: its regime with the number of flips, or its status
/// where it did not finish.
fn symbol(runs: &Path, sim: &[String], r: &[String]) -> Result<(f64, f64, String), Error> {
    let xi = number(cell(runs, sim, r, "flow.xi")?)?;
    let lambda = number(cell(runs, sim, r, "capsule.Lambda")?)?;
    let status = cell(runs, sim, r, "status")?;
    let label = if status == "done" {
        let regime = cell(runs, sim, r, "regime")?;
        match cell(runs, sim, r, "flips")? {
            "0" | "" => regime.to_string(),
            flips => format!("{regime} ({flips})"),
        }
    } else {
        // "failed: <why>": the status word only (the reason is in runs.csv)
        status.split(':').next().unwrap_or(status).to_string()
    };
    Ok((xi, lambda, label))
}
