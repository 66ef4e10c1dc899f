//! `[simulation] target_error`: the cheapest numerical set-up predicted to meet an
//! accuracy, from an error model fitted to committed studies.
//!
//! **The studies** (docs/studies/*.csv, the `study.csv` of `capflow study` for the
//! scenario files of the same name in scenarios/study/, compiled in): per capillary
//! number a resolution study (`simulation.r0_cells` varied on the base set-up; its
//! `period_mean_d_xy` where it has one, else a windowed `mean_d_xy(a, b)`, else
//! `late_mean_d_xy`) and, where one was run, a one-at-a-time study of the other choices
//! around that base at R0 = 8 (Reynolds number, tau, box, kernel, lattice and
//! precision). A second resolution study at the same Ca whose base differs in one
//! modelled choice gives that choice's shift at R0 = 8: at Ca = 0.0125 the base is the
//! Peskin-kernel study (the cosine kernel's D_xy drifts there) and the cosine series
//! gives the cosine kernel's shift.
//!
//! **The model**, per studied Ca: the converged steady D_xy `f0` is the resolution
//! study's Richardson estimate ([`crate::study::richardson`]) with observed order p;
//! the relative bias of a set-up is the resolution term `b(R0) = b1 (R1 / R0)^p` (b1 the
//! finest run's relative bias, the same power law the extrapolation assumes) plus, for
//! every other choice that differs from the base, its measured relative shift (its
//! D_xy minus the base's, over f0), linearly interpolated between studied numeric
//! values (the Reynolds number in its logarithm). The shifts are added (first order:
//! the choices are taken as independent). Between two studied capillary numbers the
//! bias is interpolated linearly in log Ca; a choice one of them lacks takes the
//! other's shift, taken against its own base value where the two bases differ (the
//! shift of Roma's kernel at Ca = 0.0125, whose base kernel is Peskin's, is Roma's
//! shift at 0.05 less Peskin's). The predicted error is the bias's magnitude; the estimate's own
//! uncertainty is printed beside it, not added.
//!
//! **The cost**: the set-up's steps and site updates ([`capflow_scenario::SimulationCase`],
//! exact) times the seconds per step that do not scale with the lattice (the membrane's
//! forces, the coupling, a step's fixed work) and the seconds per site update of its
//! lattice and precision, fitted to the studies' runs: a straight line, seconds per
//! step against updates per step, through the lower hull of the least disturbed run of
//! each lattice size (runs shared the cores with others and can only have been slowed;
//! the two-level f64 runs span the sizes), then each lattice's seconds per update from
//! its least disturbed run. One core per run, on the machine that ran them; a study run
//! on another machine is left out.
//!
//! **The choice**: the fields the file writes are kept; the others range over the
//! studied values (R0 over the resolution study's coarsest value to 24), every
//! combination that `capflow run` accepts (Mach, fine-block and membrane-number limits)
//! and whose predicted error is within the target is costed, and the cheapest wins.
//! The model covers what was studied: an initially spherical neo-Hookean capsule of
//! viscosity ratio 1 in simple shear (Xi = 1) on the studies' mesh, between the
//! smallest and largest studied Ca; any other scene is refused with one line.

use crate::output::csv_cells;
use crate::study::richardson;
use crate::Error;
use capflow_scenario::{get_path, set_path, toml_number, ScenarioFile, SimulationCase, SweepValue};
use std::fmt::Write as _;
use std::path::Path;

/// What a committed study gives the model.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Role {
    /// `simulation.r0_cells` varied on a base set-up. The first such study of a
    /// capillary number gives its converged estimate, order and resolution bias; a later
    /// one whose base differs from the first's in one modelled choice gives that
    /// choice's shift, at the factor studies' resolution [`FACTOR_R0`].
    Resolution,
    /// One choice at a time around the base at R0 = [`FACTOR_R0`].
    Factors,
}

/// One committed study.
struct Study {
    /// The scenario file's name in scenarios/study/.
    name: &'static str,
    text: &'static str,
    /// Its study.csv (docs/studies/NAME.csv).
    csv: &'static str,
    role: Role,
    /// Whether its wall times join the cost rates: the studies run on the model's
    /// machine (one core per run) do; a study run on another machine does not, its
    /// seconds per update not being the same machine's.
    timed: bool,
}

/// The resolution of the one-factor studies.
const FACTOR_R0: f64 = 8.0;

/// The committed studies. At Ca = 0.0125 the Peskin-kernel study comes first: with the
/// cosine kernel D_xy oscillates and drifts there (the kernel's tangential node drift,
/// docs/study.md), and that series' extrapolation (0.0847) is 6 % above the Peskin
/// one's (0.0798), which meets the small-deformation limit; the cosine series then gives
/// the cosine kernel's shift at R0 = 8. The Peskin study ran on another machine (AMD
/// EPYC, 2026-12-18), so its seconds are not in the cost rates.
const STUDIES: [Study; 6] = [
    Study {
        name: "ca00125_peskin",
        text: include_str!("../../../scenarios/study/ca00125_peskin.toml"),
        csv: include_str!("../../../docs/studies/ca00125_peskin.csv"),
        role: Role::Resolution,
        timed: false,
    },
    Study {
        name: "ca00125_resolution",
        text: include_str!("../../../scenarios/study/ca00125_resolution.toml"),
        csv: include_str!("../../../docs/studies/ca00125_resolution.csv"),
        role: Role::Resolution,
        timed: true,
    },
    Study {
        name: "ca005_resolution",
        text: include_str!("../../../scenarios/study/ca005_resolution.toml"),
        csv: include_str!("../../../docs/studies/ca005_resolution.csv"),
        role: Role::Resolution,
        timed: true,
    },
    Study {
        name: "ca005_factors",
        text: include_str!("../../../scenarios/study/ca005_factors.toml"),
        csv: include_str!("../../../docs/studies/ca005_factors.csv"),
        role: Role::Factors,
        timed: true,
    },
    Study {
        name: "ca02_resolution",
        text: include_str!("../../../scenarios/study/ca02_resolution.toml"),
        csv: include_str!("../../../docs/studies/ca02_resolution.csv"),
        role: Role::Resolution,
        timed: true,
    },
    Study {
        name: "ca02_factors",
        text: include_str!("../../../scenarios/study/ca02_factors.toml"),
        csv: include_str!("../../../docs/studies/ca02_factors.csv"),
        role: Role::Factors,
        timed: true,
    },
];

/// The numerical choices the model knows beside the resolution (the factor studies'
/// axes).
const MODELLED: [&str; 5] = [
    "simulation.reynolds",
    "simulation.tau",
    "simulation.box",
    "simulation.kernel.type",
    "simulation.fluid",
];

/// The largest R0 a target may choose.
pub const MAX_R0: u32 = 24;

/// One studied choice of a factor: its value and its relative shift of D_xy.
#[derive(Clone, Debug)]
struct Point {
    value: toml::Value,
    shift: f64,
}

/// One factor of a one-at-a-time study.
#[derive(Clone, Debug)]
struct Factor {
    path: String,
    base: toml::Value,
    points: Vec<Point>,
}

/// The model at one studied capillary number.
#[derive(Clone, Debug)]
struct Entry {
    ca: f64,
    study: &'static str,
    /// The base set-up (the resolution study's scenario table).
    base: toml::Table,
    estimate: f64,
    uncertainty: f64,
    order: f64,
    /// Finest resolution and its relative bias.
    finest: (f64, f64),
    coarsest: f64,
    /// The resolution study's (R0, D_xy).
    series: Vec<(f64, f64)>,
    factors: Vec<Factor>,
}

/// The value of a modelled path in a base set-up, the kernel's default written out.
fn base_value(base: &toml::Table, path: &str) -> Option<toml::Value> {
    get_path(base, path).cloned().or_else(|| {
        (path == "simulation.kernel.type").then(|| toml::Value::String("cosine".into()))
    })
}

impl Entry {
    fn bias(&self, r0: f64) -> f64 {
        self.finest.1 * (self.finest.0 / r0).powf(self.order)
    }

    /// The factor on `path`, if one was studied.
    fn factor(&self, path: &str) -> Option<&Factor> {
        self.factors.iter().find(|f| f.path == path)
    }

    /// The factor on `path`, made with the base value `base` if there is none yet.
    fn factor_mut(&mut self, path: &str, base: toml::Value) -> &mut Factor {
        let i = match self.factors.iter().position(|f| f.path == path) {
            Some(i) => i,
            None => {
                self.factors.push(Factor {
                    path: path.to_string(),
                    base,
                    points: Vec::new(),
                });
                self.factors.len() - 1
            }
        };
        &mut self.factors[i]
    }

    /// A second resolution study at this capillary number (its base `other`, its runs
    /// `r0` and `d`): where its base differs from this entry's in exactly one modelled
    /// choice and both ran R0 = [`FACTOR_R0`], that difference is a point of the
    /// choice's factor (a one-at-a-time comparison like the factor studies'). Anything
    /// else adds nothing.
    fn add_series(&mut self, other: &toml::Table, r0: &[f64], d: &[f64]) {
        let differs: Vec<(&str, Option<toml::Value>, Option<toml::Value>)> = MODELLED
            .iter()
            .map(|&p| (p, base_value(&self.base, p), base_value(other, p)))
            .filter(|(_, a, b)| match (a, b) {
                (Some(a), Some(b)) => !same(a, b),
                (a, b) => a.is_some() != b.is_some(),
            })
            .collect();
        let at = |s: &[(f64, f64)]| s.iter().find(|x| x.0 == FACTOR_R0).map(|x| x.1);
        let theirs: Vec<(f64, f64)> = r0.iter().copied().zip(d.iter().copied()).collect();
        let ([(path, Some(mine), Some(value))], Some(d0), Some(d1)) =
            (&differs[..], at(&self.series), at(&theirs))
        else {
            return;
        };
        let shift = (d1 - d0) / self.estimate;
        let value = value.clone();
        self.factor_mut(path, mine.clone())
            .points
            .push(Point { value, shift });
    }
}

/// The error model: the entries by capillary number, the cost rates by lattice.
#[derive(Clone, Debug)]
pub struct ErrorModel {
    entries: Vec<Entry>,
    /// The cost of a run (module docs): seconds per step that do not scale with the
    /// lattice (the membrane, the coupling, the step's fixed work) ...
    per_step: f64,
    /// ... and (fluid type, precision) -> seconds per site update.
    rates: Vec<Rate>,
}

/// A lattice kind (fluid type, precision) and its seconds per site update.
type Rate = ((String, String), f64);

/// One timed run of a committed study: its lattice kind, steps, site updates and wall
/// time.
#[derive(Clone, Debug)]
struct Timing {
    kind: (String, String),
    steps: f64,
    updates: f64,
    wall: f64,
}

/// The steps of the study case named `cell` (`case_NNN`, the index in `cases`).
fn case_steps(name: &str, cases: &[capflow_scenario::Case], cell: &str) -> Option<f64> {
    let k: usize = cell.strip_prefix("case_")?.parse().ok()?;
    let case = SimulationCase::new(Path::new(name), &cases.get(k)?.scenario).ok()?;
    Some(case.steps as f64)
}

/// The lower convex hull of points (x, y), in increasing x: the runs least slowed by
/// others that shared the cores (a run can only be slowed, so the machine's own cost
/// line lies along the bottom of the cloud).
fn lower_hull(mut p: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut h: Vec<(f64, f64)> = Vec::new();
    for q in p {
        while h.len() >= 2 {
            let (a, b) = (h[h.len() - 2], h[h.len() - 1]);
            // b lies on or above the chord a-q: not on the lower hull
            if (b.0 - a.0) * (q.1 - a.1) - (b.1 - a.1) * (q.0 - a.0) <= 0.0 {
                h.pop();
            } else {
                break;
            }
        }
        h.push(q);
    }
    h
}

/// The cost model from the timed runs (module docs): the seconds per step `c` that do
/// not scale with the lattice, fitted with the per-update seconds of the kind with
/// the most distinct lattice sizes (a least-squares line, seconds per step against
/// updates per step, through the lower hull of the least disturbed run of each size;
/// `c` = 0 where fewer than two sizes or the line's intercept is negative), then each
/// kind's seconds per update from its least disturbed run less `c` per step.
fn cost_rates(samples: &[Timing]) -> (f64, Vec<Rate>) {
    let mut kinds: Vec<&(String, String)> = Vec::new();
    for t in samples {
        if !kinds.contains(&&t.kind) {
            kinds.push(&t.kind);
        }
    }
    // per kind, the least disturbed run of each size: (updates per step, s per step)
    let sizes = |k: &(String, String)| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = Vec::new();
        for t in samples.iter().filter(|t| t.kind == *k) {
            let (u, w) = (t.updates / t.steps, t.wall / t.steps);
            if !(u.is_finite() && w.is_finite() && u > 0.0) {
                continue;
            }
            match v.iter_mut().find(|p| (p.0 - u).abs() <= 1e-3 * u) {
                Some(p) => p.1 = p.1.min(w),
                None => v.push((u, w)),
            }
        }
        v
    };
    let per_step = kinds
        .iter()
        .map(|k| sizes(k))
        .max_by_key(Vec::len)
        .map(lower_hull)
        .filter(|v| v.len() >= 2)
        .map_or(0.0, |v| {
            let n = v.len() as f64;
            let (mu, mw) = v
                .iter()
                .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
            let (sxy, sxx) = v.iter().fold((0.0, 0.0), |a, p| {
                (a.0 + (p.0 - mu) * (p.1 - mw), a.1 + (p.0 - mu) * (p.0 - mu))
            });
            if sxx > 0.0 {
                (mw - sxy / sxx * mu).max(0.0)
            } else {
                0.0
            }
        });
    let rates = kinds
        .iter()
        .filter_map(|k| {
            let r = sizes(k)
                .iter()
                .map(|(u, w)| (w - per_step) / u)
                .filter(|r| *r > 0.0)
                .fold(f64::INFINITY, f64::min);
            r.is_finite().then(|| ((*k).clone(), r))
        })
        .collect();
    (per_step, rates)
}

/// A CSV cell of a study as the TOML value it was (a bare word is a string).
fn cell_value(cell: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {cell}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(cell.to_string()))
}

/// Whether two values are the same choice: numbers by value, plugin specs by what
/// they deserialise to (a field left at its default is the same as one written with
/// it: `{ type = "lbm_two_level", fine_block = 4.0 }` is the f64 one).
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    match (toml_number(a), toml_number(b)) {
        (Some(x), Some(y)) => x == y,
        _ if a.is_table() && b.is_table() => {
            let spec = |v: &toml::Value| {
                v.clone()
                    .try_into::<Box<dyn capflow_core::FluidSpec>>()
                    .ok()
                    .map(|s| format!("{s:?}"))
            };
            match (spec(a), spec(b)) {
                (Some(x), Some(y)) => x == y,
                _ => a == b,
            }
        }
        _ => a == b,
    }
}

/// The lattice kind of a fluid spec: (type, precision).
fn kind(fluid: Option<&toml::Value>) -> (String, String) {
    let t = fluid.and_then(toml::Value::as_table);
    let s = |k: &str, d: &str| {
        t.and_then(|t| t.get(k))
            .and_then(toml::Value::as_str)
            .unwrap_or(d)
            .to_string()
    };
    (s("type", "lbm_uniform"), s("precision", "f64"))
}

/// The rows of a study.csv: header and cells.
fn rows(csv: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = csv.lines();
    let header = lines.next().map(csv_cells).unwrap_or_default();
    (header, lines.map(csv_cells).collect())
}

fn column(header: &[String], name: &str) -> Option<usize> {
    header.iter().position(|h| h == name)
}

impl ErrorModel {
    /// The model of the committed studies.
    pub fn committed() -> Result<Self, Error> {
        let bad = |name: &str, r: String| Error::Failed(format!("error model, study {name}: {r}"));
        let mut entries: Vec<Entry> = Vec::new();
        let mut samples: Vec<Timing> = Vec::new();
        let num = |c: &str| c.parse::<f64>().unwrap_or(f64::NAN);
        for st in STUDIES.iter().filter(|s| s.role == Role::Resolution) {
            let name = st.name;
            let file = ScenarioFile::parse(Path::new(name), st.text)
                .map_err(|e| bad(name, e.to_string()))?;
            let ca = file
                .base
                .capsule
                .capillary
                .ok_or_else(|| bad(name, "no capillary number".into()))?;
            let (h, r) = rows(st.csv);
            // the period mean where the study has it (a slightly oscillating D_xy),
            // else a windowed mean, else the last quarter's
            let windowed = h.iter().position(|c| c.starts_with("mean_d_xy("));
            let (Some(kr), Some(kd), Some(kw), Some(ku)) = (
                column(&h, "simulation.r0_cells"),
                column(&h, "period_mean_d_xy")
                    .or(windowed)
                    .or(column(&h, "late_mean_d_xy")),
                column(&h, "wall_s"),
                column(&h, "site_updates"),
            ) else {
                return Err(bad(name, "study.csv lacks a column".into()));
            };
            let r0: Vec<f64> = r.iter().map(|c| num(&c[kr])).collect();
            let d: Vec<f64> = r.iter().map(|c| num(&c[kd])).collect();
            if st.timed {
                let cases = file.cases().map_err(|e| bad(name, e.to_string()))?;
                let fluid_kind = kind(get_path(file.raw(), "simulation.fluid"));
                for c in &r {
                    samples.push(Timing {
                        kind: fluid_kind.clone(),
                        steps: case_steps(name, &cases, &c[0]).unwrap_or(f64::NAN),
                        updates: num(&c[ku]),
                        wall: num(&c[kw]),
                    });
                }
            }
            if let Some(e) = entries.iter_mut().find(|e| e.ca == ca) {
                // a second resolution study: the one modelled choice its base differs
                // in, at the factor studies' resolution
                e.add_series(file.raw(), &r0, &d);
                continue;
            }
            // no monotone convergence (no estimate): this Ca is not modelled
            let Some((estimate, uncertainty, order)) = richardson(&r0, &d) else {
                continue;
            };
            let (i, _) = r0
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .expect("rows");
            let finest = (r0[i], (d[i] - estimate) / estimate);
            let coarsest = r0.iter().copied().fold(f64::INFINITY, f64::min);
            entries.push(Entry {
                ca,
                study: name,
                base: file.raw().clone(),
                estimate,
                uncertainty,
                order,
                finest,
                coarsest,
                series: r0.into_iter().zip(d).collect(),
                factors: Vec::new(),
            });
        }
        for st in STUDIES.iter().filter(|s| s.role == Role::Factors) {
            let name = st.name;
            let file = ScenarioFile::parse(Path::new(name), st.text)
                .map_err(|e| bad(name, e.to_string()))?;
            let ca = file.base.capsule.capillary.unwrap_or(f64::NAN);
            let (h, r) = rows(st.csv);
            let (Some(kd), Some(kw), Some(ku)) = (
                column(&h, "late_mean_d_xy"),
                column(&h, "wall_s"),
                column(&h, "site_updates"),
            ) else {
                return Err(bad(name, "study.csv lacks a column".into()));
            };
            let axes: Vec<String> = h[1..kw].to_vec();
            let Some(base_row) = r.first() else {
                continue; // a study with no finished choice adds nothing
            };
            let d_base = num(&base_row[kd]);
            let kf = axes.iter().position(|a| a == "simulation.fluid");
            let Some(entry) = entries.iter_mut().find(|e| e.ca == ca) else {
                continue; // no converged estimate at this Ca
            };
            for (j, p) in axes.iter().enumerate() {
                // one base per factor: a second resolution series' factor on this path
                // must share the factor study's base
                let b = cell_value(&base_row[1 + j]);
                if !same(&entry.factor_mut(p, b.clone()).base, &b) {
                    return Err(bad(
                        name,
                        format!("its base {p} = {b} is not the resolution study's"),
                    ));
                }
            }
            let cases = if st.timed {
                file.cases().map_err(|e| bad(name, e.to_string()))?
            } else {
                Vec::new()
            };
            for c in &r {
                if st.timed {
                    let fluid = kf.map(|k| cell_value(&c[1 + k]));
                    let fluid = fluid.as_ref().or(get_path(file.raw(), "simulation.fluid"));
                    samples.push(Timing {
                        kind: kind(fluid),
                        steps: case_steps(name, &cases, &c[0]).unwrap_or(f64::NAN),
                        updates: num(&c[ku]),
                        wall: num(&c[kw]),
                    });
                }
                let differs: Vec<usize> = (0..axes.len())
                    .filter(|&j| c[1 + j] != base_row[1 + j])
                    .collect();
                if let [j] = differs[..] {
                    let shift = (num(&c[kd]) - d_base) / entry.estimate;
                    let f = entry.factor_mut(&axes[j], cell_value(&base_row[1 + j]));
                    f.points.push(Point {
                        value: cell_value(&c[1 + j]),
                        shift,
                    });
                }
            }
        }
        entries.sort_by(|a, b| a.ca.total_cmp(&b.ca));
        let (per_step, rates) = cost_rates(&samples);
        if entries.is_empty() {
            return Err(Error::Failed(
                "error model: no committed study has a converged estimate".into(),
            ));
        }
        Ok(Self {
            entries,
            per_step,
            rates,
        })
    }

    /// The studies whose runs the cost model is fitted to (those run on the model's
    /// machine).
    pub fn timed_studies(&self) -> Vec<&'static str> {
        STUDIES.iter().filter(|s| s.timed).map(|s| s.name).collect()
    }

    /// The studied range of capillary numbers.
    pub fn capillary_range(&self) -> (f64, f64) {
        (self.entries[0].ca, self.entries[self.entries.len() - 1].ca)
    }

    /// The two entries around `ca` and the weight of the second (log Ca).
    fn around(&self, ca: f64) -> Option<(&Entry, &Entry, f64)> {
        let (lo, hi) = self.capillary_range();
        if !(ca >= lo * (1.0 - 1e-9) && ca <= hi * (1.0 + 1e-9)) {
            return None;
        }
        let i = self
            .entries
            .iter()
            .rposition(|e| e.ca <= ca * (1.0 + 1e-9))
            .unwrap_or(0);
        let a = &self.entries[i];
        let b = self.entries.get(i + 1).unwrap_or(a);
        let w = if b.ca > a.ca {
            ((ca.ln() - a.ca.ln()) / (b.ca.ln() - a.ca.ln())).clamp(0.0, 1.0)
        } else {
            0.0
        };
        Some((a, b, w))
    }
}

/// The relative shift of `value` on the factor `f` (None: no data at this value).
fn shift(f: &Factor, value: &toml::Value) -> Option<f64> {
    if same(value, &f.base) {
        return Some(0.0);
    }
    if let Some(p) = f.points.iter().find(|p| same(&p.value, value)) {
        return Some(p.shift);
    }
    // numeric: interpolate between the studied values (the base included)
    let x = toml_number(value)?;
    let log = f.path == "simulation.reynolds";
    let tr = |v: f64| if log { v.ln() } else { v };
    let mut pts: Vec<(f64, f64)> = std::iter::once((toml_number(&f.base)?, 0.0))
        .chain(
            f.points
                .iter()
                .filter_map(|p| Some((toml_number(&p.value)?, p.shift))),
        )
        .map(|(v, s)| (tr(v), s))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let x = tr(x);
    pts.windows(2).find_map(|w| {
        let ((x0, s0), (x1, s1)) = (w[0], w[1]);
        (x >= x0 && x <= x1 && x1 > x0).then(|| s0 + (s1 - s0) * (x - x0) / (x1 - x0))
    })
}

/// The relative shift of `value` on `path` against the base of `e`: its own factor's
/// where it has data there, else that of `o` (the other studied capillary number),
/// taken against `e`'s base value (at Ca = 0.0125 the base kernel is Peskin's, at
/// 0.05 and 0.2 the cosine one: there Roma's kernel shifts D_xy by its shift at the
/// other Ca less Peskin's). None: neither has data.
fn shift_on(e: &Entry, o: &Entry, path: &str, value: &toml::Value) -> Option<f64> {
    if let Some(s) = e.factor(path).and_then(|f| shift(f, value)) {
        return Some(s);
    }
    let f = o.factor(path)?;
    let s = shift(f, value)?;
    match base_value(&e.base, path) {
        Some(own) if !same(&own, &f.base) => Some(s - shift(f, &own)?),
        _ => Some(s),
    }
}

/// The set-up a target chose, with what the model predicts for it.
#[derive(Clone, Debug)]
pub struct Chosen {
    /// The scenario with the chosen set-up written in (TOML; the target kept).
    pub text: String,
    /// The chosen values of the fields the file left out, as `path = value`.
    pub chosen: Vec<String>,
    /// The target (relative error of the steady D_xy).
    pub target: f64,
    /// The predicted relative error of the chosen set-up.
    pub predicted_error: f64,
    /// Its predicted wall time, seconds on one core of the studies' machine.
    pub predicted_wall_s: f64,
    /// Its site updates.
    pub site_updates: f64,
    /// The converged D_xy the error is taken against, and its uncertainty.
    pub estimate: (f64, f64),
    /// The studies the model used at this capillary number.
    pub studies: String,
    /// Set-ups considered, and how many of them were predicted to meet the target.
    pub considered: (usize, usize),
}

impl Chosen {
    /// What `capflow check` prints.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "target    steady D_xy within {:.1} % of the converged {:.4} +- {:.4} (error model of {})",
            100.0 * self.target,
            self.estimate.0,
            self.estimate.1,
            self.studies
        );
        let _ = writeln!(
            s,
            "  chose   {}",
            if self.chosen.is_empty() {
                "nothing (the file fixes every modelled choice)".to_string()
            } else {
                self.chosen.join(", ")
            }
        );
        let _ = write!(
            s,
            "  predicted error {:.2} %, cost {:.3e} site updates, about {:.0} s on one core of the studies' machine ({} of {} set-ups considered meet the target)",
            100.0 * self.predicted_error,
            self.site_updates,
            self.predicted_wall_s,
            self.considered.1,
            self.considered.0
        );
        s
    }
}

/// A modelled path in a target's search: whether the file leaves it free, and its
/// candidate values with their relative shifts of D_xy.
type Axis = (String, bool, Vec<(toml::Value, f64)>);

/// The paths the model chooses, beside `simulation.r0_cells`, each with whether the
/// file leaves it free.
fn free_paths(model_paths: &[String], raw: &toml::Table) -> Vec<(String, bool)> {
    model_paths
        .iter()
        .map(|p| {
            // a plugin's sub-field is fixed when the file writes the plugin
            let written = p.strip_suffix(".type").map_or_else(
                || get_path(raw, p).is_some(),
                |t| get_path(raw, t).is_some(),
            );
            (p.clone(), !written)
        })
        .collect()
}

/// The set-up chosen for the file `path` with `text`, if its `[simulation]` has a
/// `target_error` (the module docs); `Ok(None)` without one.
pub fn choose(path: &Path, text: &str) -> Result<Option<Chosen>, Error> {
    let file = ScenarioFile::parse(path, text).map_err(|e| Error::Input(e.to_string()))?;
    let Some(target) = file.base.simulation.as_ref().and_then(|s| s.target_error) else {
        return Ok(None);
    };
    let refuse =
        |r: String| Error::Input(format!("{}: simulation.target_error: {r}", path.display()));
    if file.sweep.is_some() {
        return Err(refuse(
            "applies to one case, not to a [sweep] or [study] (they choose their set-ups themselves)".into(),
        ));
    }
    let model = ErrorModel::committed()?;
    let (lo, hi) = model.capillary_range();
    let scope = format!(
        "the error model covers an initially spherical neo-Hookean capsule of viscosity ratio 1 in simple shear (flow.xi = 1) at {lo} <= capillary <= {hi} (committed studies, docs/study.md)"
    );
    let raw = file.raw();
    let c = &file.base.capsule;
    let law_ok = get_path(raw, "capsule.law").is_none_or(|l| {
        l.as_table().is_some_and(|t| {
            t.len() == 1 && t.get("type").and_then(toml::Value::as_str) == Some("neo_hookean")
        })
    });
    let flow_ok = get_path(raw, "flow.type").and_then(toml::Value::as_str) == Some("planar")
        && get_path(raw, "flow.xi").and_then(toml_number) == Some(1.0)
        && raw
            .get("flow")
            .and_then(toml::Value::as_table)
            .is_some_and(|t| t.len() == 2);
    if !(c.r2 == 1.0
        && c.r3 == 1.0
        && c.viscosity_ratio == 1.0
        && law_ok
        && c.bending.is_none()
        && flow_ok)
    {
        return Err(refuse(format!("this scene is outside it: {scope}")));
    }
    let Some(ca) = c.capillary else {
        return Err(refuse(format!("give capsule.capillary: {scope}")));
    };
    let Some((a, b, w)) = model.around(ca) else {
        return Err(refuse(format!("capillary = {ca} is outside it: {scope}")));
    };
    let near = if w < 0.5 { a } else { b };
    // the studies' mesh
    let mesh = |t: &toml::Table| get_path(t, "simulation.mesh").cloned();
    if mesh(raw).is_some() && mesh(raw) != mesh(&near.base) {
        return Err(refuse(format!(
            "the studies used simulation.mesh = {}; the model has no data for another mesh",
            mesh(&near.base).map_or("the default".into(), |m| m.to_string())
        )));
    }
    if get_path(raw, "simulation.advection").is_some_and(|v| v.as_str() != Some("heun")) {
        return Err(refuse(
            "the studies advect the membrane with Heun's method; the model has no data for another simulation.advection".into(),
        ));
    }
    let shift_at = |path: &str, v: &toml::Value| -> Option<f64> {
        match (shift_on(a, b, path, v), shift_on(b, a, path, v)) {
            (Some(x), Some(y)) => Some((1.0 - w) * x + w * y),
            (Some(x), None) | (None, Some(x)) => Some(x),
            (None, None) => None,
        }
    };
    let bias_r0 = |r0: f64| (1.0 - w) * a.bias(r0) + w * b.bias(r0);
    let other = if std::ptr::eq(near, a) { b } else { a };
    // the studied values of a path, in both entries' factors (each once)
    let studied = |p: &str| -> Vec<toml::Value> {
        let mut v: Vec<toml::Value> = Vec::new();
        for f in near.factors.iter().chain(&other.factors) {
            if f.path != p {
                continue;
            }
            for x in std::iter::once(&f.base).chain(f.points.iter().map(|q| &q.value)) {
                if !v.iter().any(|y| same(x, y)) {
                    v.push(x.clone());
                }
            }
        }
        v
    };
    let paths = free_paths(&MODELLED.map(String::from), raw);
    // every modelled path: its candidate values (the file's one where written)
    let mut axes: Vec<Axis> = Vec::new();
    for (p, free) in &paths {
        let written = || {
            get_path(raw, p).cloned().unwrap_or_else(|| {
                // a plugin written without the sub-field: no tag to match
                toml::Value::String(String::new())
            })
        };
        let known = studied(p);
        if known.is_empty() {
            // no study varied it: the resolution study's own value, and only that
            match (free, base_value(&near.base, p)) {
                (true, Some(b)) => axes.push((p.clone(), true, vec![(b, 0.0)])),
                (true, None) => {} // the study's default is the file's
                (false, Some(b)) if same(&b, &written()) => {
                    axes.push((p.clone(), false, vec![(b, 0.0)]))
                }
                (false, b) => {
                    return Err(refuse(format!(
                        "the model has no data for {p} = {} (scenarios/study/{} uses {})",
                        written(),
                        near.study,
                        b.map_or("the default".into(), |b| b.to_string())
                    )))
                }
            }
            continue;
        }
        let values: Vec<toml::Value> = if *free {
            known.clone()
        } else {
            vec![written()]
        };
        let mut with = Vec::new();
        for v in values {
            match shift_at(p, &v) {
                Some(s) => with.push((v, s)),
                None if !*free => {
                    return Err(refuse(format!(
                    "the model has no data for {p} = {v} (the committed studies vary it over {})",
                    known.iter().map(toml::Value::to_string).collect::<Vec<_>>().join(", ")
                )))
                }
                None => {}
            }
        }
        axes.push((p.clone(), *free, with));
    }
    let r0_fixed = get_path(raw, "simulation.r0_cells").and_then(toml_number);
    let r0_lo = a.coarsest.max(b.coarsest);
    if let Some(r) = r0_fixed {
        if r < r0_lo {
            return Err(refuse(format!(
                "simulation.r0_cells = {r} is below the studies' coarsest resolution {r0_lo} (the model does not extrapolate below it)"
            )));
        }
    }
    let r0s: Vec<f64> = match r0_fixed {
        Some(r) => vec![r],
        None => (r0_lo.ceil() as u32..=MAX_R0).map(f64::from).collect(),
    };
    let mut considered = 0usize;
    let mut meeting = 0usize;
    let mut uncosted = 0usize;
    let mut best: Option<(f64, f64, f64, toml::Table, Vec<String>)> = None;
    let n: usize = axes.iter().map(|a| a.2.len()).product();
    for &r0 in &r0s {
        let rb = bias_r0(r0);
        'candidates: for k in 0..n {
            considered += 1;
            let mut idx = k;
            let mut bias = rb;
            let mut pick = Vec::with_capacity(axes.len());
            for (_, _, vals) in &axes {
                let (v, s) = &vals[idx % vals.len()];
                idx /= vals.len();
                bias += s;
                pick.push(v);
            }
            if bias.abs() > target {
                continue;
            }
            meeting += 1;
            let mut t = raw.clone();
            let mut chosen = Vec::new();
            if r0_fixed.is_none() {
                let r = SweepValue::Other(toml::Value::Integer(r0 as i64));
                if set_path(&mut t, "simulation.r0_cells", &r).is_err() {
                    continue;
                }
                chosen.push(format!("simulation.r0_cells = {r0}"));
            }
            for ((p, free, _), v) in axes.iter().zip(&pick) {
                if *free {
                    if set_path(&mut t, p, &SweepValue::Other((*v).clone())).is_err() {
                        continue 'candidates;
                    }
                    chosen.push(format!("{p} = {v}"));
                }
            }
            let Ok(text) = toml::to_string(&t) else {
                continue;
            };
            let Ok(f) = ScenarioFile::parse(path, &text) else {
                continue;
            };
            let Ok(case) = SimulationCase::new(path, &f.base) else {
                continue; // refused by `capflow run`: not a candidate
            };
            let updates = case.steps as f64 * case.updates_per_step();
            let k = kind(get_path(&t, "simulation.fluid"));
            let Some(rate) = model.rates.iter().find(|(r, _)| *r == k).map(|r| r.1) else {
                uncosted += 1;
                continue; // no study measured this lattice's speed
            };
            let wall = case.steps as f64 * model.per_step + updates * rate;
            if best.as_ref().is_none_or(|b| wall < b.0) {
                best = Some((wall, bias.abs(), updates, t, chosen));
            }
        }
    }
    let studies = if a.study == b.study || w == 0.0 {
        format!("scenarios/study/{}", a.study)
    } else if w == 1.0 {
        format!("scenarios/study/{}", b.study)
    } else {
        format!("scenarios/study/{} and {}", a.study, b.study)
    };
    let Some((wall, err, updates, t, chosen)) = best else {
        return Err(refuse(format!(
            "no set-up the model knows is predicted to meet {target} ({meeting} of {considered} predicted to; of those {uncosted} on a lattice no study timed, the rest refused by `capflow run`); loosen the target or leave more of the set-up to it"
        )));
    };
    let text = toml::to_string(&t).map_err(|e| Error::Failed(format!("{e}")))?;
    Ok(Some(Chosen {
        text,
        chosen,
        target,
        predicted_error: err,
        predicted_wall_s: wall,
        site_updates: updates,
        estimate: (
            (1.0 - w) * a.estimate + w * b.estimate,
            (1.0 - w) * a.uncertainty + w * b.uncertainty,
        ),
        studies,
        considered: (considered, meeting),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    // linked for their plugin registrations (the studies' flow, lattices and law)
    use capflow_flows as _;
    use capflow_laws as _;
    use capflow_lbm as _;

    fn entry(base: &str, series: &[(f64, f64)], factors: Vec<Factor>) -> Entry {
        Entry {
            ca: 0.05,
            study: "synthetic",
            base: toml::from_str(base).unwrap(),
            estimate: 0.08,
            uncertainty: 0.0,
            order: 1.0,
            finest: (10.0, 0.01),
            coarsest: 6.0,
            series: series.to_vec(),
            factors,
        }
    }

    fn s(v: &str) -> toml::Value {
        toml::Value::String(v.into())
    }

    /// A second resolution study whose base differs in one modelled choice gives that
    /// choice's shift at R0 = 8, relative to the estimate; one that differs in two, or
    /// did not run R0 = 8, adds nothing.
    #[test]
    fn a_second_resolution_series_gives_the_choice_it_differs_in() {
        let base = "[simulation]\nbox = 12\nkernel = { type = \"peskin4\" }\n";
        let mut e = entry(
            base,
            &[(6.0, 0.089), (8.0, 0.086), (10.0, 0.084)],
            Vec::new(),
        );
        // differs in the kernel (the cosine one by default) and the box: nothing
        e.add_series(
            &toml::from_str("[simulation]\nbox = 16\n").unwrap(),
            &[8.0],
            &[0.087],
        );
        assert!(e.factors.is_empty());
        // the kernel alone, but no R0 = 8: nothing
        let cosine: toml::Table = toml::from_str("[simulation]\nbox = 12\n").unwrap();
        e.add_series(&cosine, &[6.0, 10.0], &[0.089, 0.0859]);
        assert!(e.factors.is_empty());
        e.add_series(&cosine, &[6.0, 8.0, 10.0], &[0.0893, 0.0868, 0.0859]);
        let f = e.factor("simulation.kernel.type").expect("a kernel factor");
        assert!(same(&f.base, &s("peskin4")) && f.points.len() == 1);
        assert!(same(&f.points[0].value, &s("cosine")));
        assert!((f.points[0].shift - (0.0868 - 0.086) / 0.08).abs() < 1e-15);
    }

    /// A shift taken from the other capillary number's factor is rebased onto this
    /// entry's base value; this entry's own data win where it has them.
    #[test]
    fn a_shift_from_the_other_capillary_number_is_taken_against_this_base() {
        let path = "simulation.kernel.type";
        let kernels = |base: &str, pts: &[(&str, f64)]| Factor {
            path: path.into(),
            base: s(base),
            points: pts
                .iter()
                .map(|(v, shift)| Point {
                    value: s(v),
                    shift: *shift,
                })
                .collect(),
        };
        let o = entry(
            "[simulation]\n",
            &[],
            vec![kernels("cosine", &[("peskin4", -0.01), ("roma3", -0.03)])],
        );
        let e = entry(
            "[simulation]\nkernel = { type = \"peskin4\" }\n",
            &[],
            vec![kernels("peskin4", &[("cosine", 0.004)])],
        );
        let at = |x: &Entry, y: &Entry, v: &str| shift_on(x, y, path, &s(v)).unwrap();
        assert!((at(&e, &o, "roma3") - (-0.02)).abs() < 1e-15);
        assert_eq!(at(&e, &o, "peskin4"), 0.0);
        assert_eq!(at(&e, &o, "cosine"), 0.004); // its own measurement
        assert_eq!(at(&o, &e, "roma3"), -0.03);
        assert_eq!(at(&o, &e, "cosine"), 0.0);
        assert!(shift_on(&e, &o, path, &s("linear2")).is_none());
    }

    /// The committed model takes Ca = 0.0125 from the Peskin study (its base kernel
    /// Peskin's), the cosine series giving the cosine kernel's shift at R0 = 8, and
    /// keeps the Peskin study's seconds (another machine) out of the cost rates.
    #[test]
    fn the_committed_model_takes_ca00125_from_the_peskin_study() {
        let m = ErrorModel::committed().unwrap();
        let e = &m.entries[0];
        assert_eq!((e.ca, e.study), (0.0125, "ca00125_peskin"));
        let f = e.factor("simulation.kernel.type").expect("kernel factor");
        assert!(same(&f.base, &s("peskin4")));
        let d8 = |csv: &str, col: &str| {
            let (h, r) = rows(csv);
            let (kr, kd) = (column(&h, "simulation.r0_cells"), column(&h, col));
            let row = r.iter().find(|c| c[kr.unwrap()] == "8").unwrap();
            row[kd.unwrap()].parse::<f64>().unwrap()
        };
        let shift = (d8(STUDIES[1].csv, "period_mean_d_xy")
            - d8(STUDIES[0].csv, "mean_d_xy(4, 12)"))
            / e.estimate;
        assert!(same(&f.points[0].value, &s("cosine")));
        assert!((f.points[0].shift - shift).abs() < 1e-15);
        let timed = m.timed_studies();
        assert!(!timed.contains(&"ca00125_peskin") && timed.contains(&"ca005_resolution"));
        // a per-step part and a rate for each timed lattice kind
        assert!(m.per_step > 0.0 && m.rates.len() >= 3);
    }

    /// The cost model recovers a machine's seconds per step and per update from runs
    /// of several sizes, some slowed by others sharing the cores, and a second kind's
    /// rate from its runs of one size.
    #[test]
    fn the_cost_model_finds_the_per_step_and_per_update_seconds() {
        let (c, r, r32) = (2e-3, 5e-8, 3e-8);
        let k64 = ("lbm_two_level".to_string(), "f64".to_string());
        let k32 = ("lbm_two_level".to_string(), "f32".to_string());
        let run = |k: &(String, String), steps: f64, u: f64, rate: f64, slow: f64| Timing {
            kind: k.clone(),
            steps,
            updates: steps * u,
            wall: slow * steps * (c + u * rate),
        };
        let mut s = vec![
            run(&k64, 1000.0, 4e4, r, 1.0),
            run(&k64, 2000.0, 1e5, r, 1.0),
            run(&k64, 3000.0, 3e5, r, 1.0),
            run(&k64, 500.0, 1e5, r, 1.7), // disturbed, a size also seen undisturbed
            run(&k64, 800.0, 2e5, r, 1.4), // disturbed, a size seen only so
            run(&k32, 2000.0, 1e5, r32, 1.0),
            run(&k32, 2000.0, 1e5, r32, 2.0),
        ];
        let rate =
            |k: &(String, String), rates: &[Rate]| rates.iter().find(|x| x.0 == *k).unwrap().1;
        let (per_step, rates) = cost_rates(&s);
        assert!((per_step - c).abs() < 1e-9 * c, "{per_step}");
        assert!((rate(&k64, &rates) - r).abs() < 1e-9 * r);
        assert!((rate(&k32, &rates) - r32).abs() < 1e-9 * r32);
        // one size only: no per-step part, the least disturbed run's seconds per update
        s.retain(|t| t.kind == k32);
        let (per_step, rates) = cost_rates(&s);
        assert_eq!(per_step, 0.0);
        assert!((rate(&k32, &rates) - (c / 1e5 + r32)).abs() < 1e-9 * r32);
    }
}
