//! The seed's Fig. 3: D_xy(T) families of the oblate capsule from capsule runs, one
//! panel per sweep directory (docs/reproduction.md, "Fig. 3").
//!
//! ```sh
//! capflow run scenarios/paper/fig3a.toml --out out/fig3a      # and fig3b, fig3c, fig3d
//! cargo run --release --example fig3_figure -- docs/img/fig3.png \
//!     out/fig3a out/fig3b out/fig3c out/fig3d
//! ```
//!
//! Each directory is a sweep's (runs.csv and case_NNN/timeseries.csv); a line per case,
//! labelled by its swept values, with the run's T_D (runs.csv) where it has one; the
//! caption is the sweep's description (scenario.toml).

use capflow::plot::{self, Line, Panel};
use std::error::Error;
use std::path::Path;

/// A CSV file's header and rows of cells.
type Table = (Vec<String>, Vec<Vec<String>>);

/// The header and rows of the CSV file at `path`.
fn table(path: &Path) -> Result<Table, Box<dyn Error>> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let head = lines
        .next()
        .ok_or_else(|| format!("{}: empty", path.display()))?
        .split(',')
        .map(str::to_string)
        .collect();
    Ok((
        head,
        lines.map(capflow::driver::output::csv_cells).collect(),
    ))
}

fn column(head: &[String], name: &str, path: &Path) -> Result<usize, Box<dyn Error>> {
    Ok(head
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| format!("{}: no column {name}", path.display()))?)
}

/// How a swept path reads in a legend.
fn symbol(path: &str) -> &str {
    match path {
        "flow.xi" => "Xi",
        "capsule.Lambda" => "Lambda",
        "capsule.r2" => "r2",
        other => other,
    }
}

fn panel(dir: &Path, letter: char) -> Result<Panel, Box<dyn Error>> {
    let runs = dir.join("runs.csv");
    let (head, rows) = table(&runs)?;
    let status = column(&head, "status", &runs)?;
    let t_d = column(&head, "T_D", &runs)?;
    let axes: Vec<usize> = (1..status).collect();
    let mut lines = Vec::new();
    for r in &rows {
        let series = dir.join(&r[0]).join("timeseries.csv");
        let (th, ts) = table(&series)?;
        let (it, id) = (column(&th, "T", &series)?, column(&th, "D_xy", &series)?);
        let mut label: Vec<String> = axes
            .iter()
            .map(|&k| format!("{} = {}", symbol(&head[k]), r[k]))
            .collect();
        if let Ok(p) = r[t_d].parse::<f64>() {
            if p.is_finite() {
                label.push(format!("T_D = {p:.2}"));
            }
        }
        lines.push(Line {
            label: label.join(", "),
            points: ts
                .iter()
                .filter_map(|c| Some((c.get(it)?.parse().ok()?, c.get(id)?.parse().ok()?)))
                .collect(),
        });
    }
    let text = std::fs::read_to_string(dir.join("scenario.toml")).unwrap_or_default();
    let description = text
        .lines()
        .find_map(|l| l.strip_prefix("description = "))
        .map(|d| {
            // "seed Fig. 3(a): D_xy(T) for Lambda = 0.2 at ..., r2 = 10/11, ...": the part
            // after "for " up to the common set-up
            let d = d.trim_matches('"');
            let d = d.split_once(" for ").map_or(d, |(_, r)| r);
            d.split_once(", r2").map_or(d, |(l, _)| l).to_string()
        })
        .unwrap_or_else(|| dir.display().to_string());
    Ok(Panel {
        caption: format!("({letter}) {description}"),
        y_desc: "D_xy".into(),
        lines,
    })
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: fig3_figure OUT.png SWEEP_DIR...".into());
    }
    let panels = args[2..]
        .iter()
        .zip('a'..='z')
        .map(|(d, c)| panel(Path::new(d), c))
        .collect::<Result<Vec<_>, _>>()?;
    plot::grid(
        Path::new(&args[1]),
        "D_xy(T) of the oblate capsule r2 = 10/11 (seed Fig. 3)",
        "T = 2 s t",
        &panels,
        2,
    )?;
    println!("wrote {}", args[1]);
    Ok(())
}
