//! `[sweep]`: one file, a grid of cases.

use crate::spec::from_table;
use crate::{Scenario, ScenarioError};
use std::path::Path;

/// One value of a swept field: a number, or any other TOML value (a plugin tag such
/// as `"peskin4"`, a whole plugin spec such as `{ type = "peskin4" }`, a boolean).
#[derive(Clone, Debug, PartialEq)]
pub enum SweepValue {
    /// A number (a TOML integer or float).
    Number(f64),
    /// Anything else, put into the scenario as it is.
    Other(toml::Value),
}

impl SweepValue {
    /// The number, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Self::Number(v) => Some(*v),
            Self::Other(_) => None,
        }
    }

    /// The TOML value put into the scenario: a whole number as a TOML integer (which
    /// a real-valued field reads as the same f64 and an integer field, such as
    /// `simulation.mesh.subdivision`, accepts), any other number as a float.
    pub fn to_toml(&self) -> toml::Value {
        match self {
            Self::Number(v) if v.fract() == 0.0 && v.abs() < 9.007_199_254_740_992e15 => {
                toml::Value::Integer(*v as i64)
            }
            Self::Number(v) => toml::Value::Float(*v),
            Self::Other(v) => v.clone(),
        }
    }
}

/// A number in its shortest round-trip form (the values are finite), a string as it
/// is, anything else as inline TOML.
impl std::fmt::Display for SweepValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Number(v) => write!(f, "{v}"),
            Self::Other(toml::Value::String(s)) => f.write_str(s),
            Self::Other(v) => write!(f, "{v}"),
        }
    }
}

/// One swept field.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepAxis {
    /// Dotted path of a field, e.g. `flow.xi`, `capsule.Lambda`, `simulation.kernel`.
    pub path: String,
    /// Its values, in order.
    pub values: Vec<SweepValue>,
}

impl SweepAxis {
    /// Whether every value is a number (an axis a line plot can use).
    pub fn is_numeric(&self) -> bool {
        self.values.iter().all(|v| v.as_f64().is_some())
    }
}

/// The most cases a sweep may expand to: the theory's Fig. 5 grid has 1,813; a sweep of
/// full simulations a few hundred. Beyond it a file is refused with one line instead of
/// allocating the cases.
pub const MAX_CASES: usize = 100_000;

/// The sweep of a file: its axes in the order written (the first is outermost).
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// The axes.
    pub axes: Vec<SweepAxis>,
    /// How the axes combine into cases.
    pub design: Design,
}

/// How a sweep's axes combine into cases.
#[derive(Clone, Debug, PartialEq)]
pub enum Design {
    /// Every combination of the axes' values (the last axis fastest): `[sweep]`, and a
    /// `[study]` by default.
    Product,
    /// One factor at a time around a base set-up: first the file's own scenario, then
    /// each axis's values that differ from the file's own value, the other axes held at
    /// theirs (a `[study]` with `design = "one_at_a_time"`). `base` holds the file's
    /// value of each axis, in the axes' order.
    OneAtATime {
        /// The file's own value at each axis's path.
        base: Vec<SweepValue>,
    },
}

/// One case of a sweep.
#[derive(Debug)]
pub struct Case {
    /// The swept values of this case, one per axis (empty without a sweep).
    pub values: Vec<(String, SweepValue)>,
    /// The scenario with those values applied, validated.
    pub scenario: Scenario,
    /// That scenario as TOML text, without the `[sweep]` table (comments are not
    /// kept): a file of its own for a case run on its own.
    pub text: String,
}

impl Sweep {
    /// Number of cases (the product of the axes' lengths; one at a time, the base and
    /// every value that differs from it).
    pub fn len(&self) -> usize {
        match &self.design {
            Design::Product => self.axes.iter().map(|a| a.values.len()).product(),
            Design::OneAtATime { base } => {
                1 + self
                    .axes
                    .iter()
                    .zip(base)
                    .map(|(a, b)| a.values.iter().filter(|v| *v != b).count())
                    .sum::<usize>()
            }
        }
    }

    /// The value index of every axis, case by case (values not in an axis's list, the
    /// one-at-a-time base, are `None`).
    fn index_rows(&self) -> Vec<Vec<Option<usize>>> {
        match &self.design {
            Design::Product => {
                let n = self.len();
                let mut rows = Vec::with_capacity(n);
                let mut idx = vec![0usize; self.axes.len()];
                for _ in 0..n {
                    rows.push(idx.iter().map(|&i| Some(i)).collect());
                    // odometer: last axis fastest
                    for k in (0..idx.len()).rev() {
                        idx[k] += 1;
                        if idx[k] < self.axes[k].values.len() {
                            break;
                        }
                        idx[k] = 0;
                    }
                }
                rows
            }
            Design::OneAtATime { base } => {
                let mut rows = vec![vec![None; self.axes.len()]];
                for (k, (a, b)) in self.axes.iter().zip(base).enumerate() {
                    for (i, v) in a.values.iter().enumerate() {
                        if v != b {
                            let mut row = vec![None; self.axes.len()];
                            row[k] = Some(i);
                            rows.push(row);
                        }
                    }
                }
                rows
            }
        }
    }

    /// The file's own value of axis `k` (one at a time), or its first value.
    fn held(&self, k: usize) -> &SweepValue {
        match &self.design {
            Design::OneAtATime { base } => &base[k],
            Design::Product => &self.axes[k].values[0],
        }
    }

    /// Make this sweep one-at-a-time around the values of `raw` (a study's `design =
    /// "one_at_a_time"`): every axis's path must have a value in the file.
    pub(crate) fn one_at_a_time(
        &mut self,
        file: &Path,
        raw: &toml::Table,
    ) -> Result<(), ScenarioError> {
        let mut base = Vec::with_capacity(self.axes.len());
        for a in &self.axes {
            let v = get_path(raw, &a.path).ok_or_else(|| {
                ScenarioError::at(
                    file,
                    &format!("study.vary.\"{}\"", a.path),
                    "one at a time needs the base value of every varied field written in the file (it is the set-up the others are varied around)",
                )
            })?;
            base.push(match toml_number(v) {
                Some(x) => SweepValue::Number(x),
                None => SweepValue::Other(v.clone()),
            });
        }
        self.design = Design::OneAtATime { base };
        Ok(())
    }

    /// Whether the sweep has no case (never true for a parsed sweep).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values of the axis with this path, if swept.
    pub fn axis(&self, path: &str) -> Option<&SweepAxis> {
        self.axes.iter().find(|a| a.path == path)
    }

    pub(crate) fn from_value(
        file: &Path,
        raw: &toml::Table,
        v: toml::Value,
    ) -> Result<Self, ScenarioError> {
        let toml::Value::Table(t) = v else {
            return Err(ScenarioError::at(
                file,
                "sweep",
                "must be a table of dotted paths",
            ));
        };
        if t.is_empty() {
            return Err(ScenarioError::at(
                file,
                "sweep",
                "is empty: name at least one field to sweep",
            ));
        }
        let mut axes = Vec::new();
        let mut count: usize = 1;
        for (path, spec) in t {
            let key = format!("sweep.\"{path}\"");
            let values = parse_values(file, &key, &spec)?;
            check_path(file, raw, &path, &values[0])?;
            count = count.saturating_mul(values.len());
            if count > MAX_CASES {
                return Err(ScenarioError::at(
                    file,
                    "sweep",
                    format!("expands to more than {MAX_CASES} cases (the product of the axes' lengths); split it into several sweeps or use fewer steps"),
                ));
            }
            axes.push(SweepAxis { path, values });
        }
        Ok(Self {
            axes,
            design: Design::Product,
        })
    }

    pub(crate) fn cases(&self, file: &Path, raw: &toml::Table) -> Result<Vec<Case>, ScenarioError> {
        let rows = self.index_rows();
        let mut out = Vec::with_capacity(rows.len());
        for idx in rows {
            let mut table = raw.clone();
            let mut values = Vec::with_capacity(self.axes.len());
            for (k, (a, i)) in self.axes.iter().zip(&idx).enumerate() {
                let v = match i {
                    Some(i) => a.values[*i].clone(),
                    None => self.held(k).clone(),
                };
                set_path(&mut table, &a.path, &v)
                    .map_err(|r| ScenarioError::at(file, &a.path, r))?;
                values.push((a.path.clone(), v));
            }
            let scenario = from_table(file, &table).map_err(|e| {
                let at: Vec<String> = values.iter().map(|(p, v)| format!("{p} = {v}")).collect();
                ScenarioError {
                    reason: format!("{} (in the sweep case {})", e.reason, at.join(", ")),
                    ..e
                }
            })?;
            let text = toml::to_string(&table).map_err(|e| {
                ScenarioError::new(file, None, format!("cannot write the case as TOML: {e}"))
            })?;
            out.push(Case {
                values,
                scenario,
                text,
            });
        }
        Ok(out)
    }
}

/// A TOML integer or float as f64 (None for anything else).
pub fn toml_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn parse_values(
    file: &Path,
    key: &str,
    spec: &toml::Value,
) -> Result<Vec<SweepValue>, ScenarioError> {
    let bad = |r: &str| ScenarioError::at(file, key, r.to_string());
    let values = match spec {
        toml::Value::Array(items) => {
            if items.is_empty() {
                return Err(bad("the list of values is empty"));
            }
            let values: Vec<SweepValue> = items
                .iter()
                .map(|v| match toml_number(v) {
                    Some(x) => SweepValue::Number(x),
                    None => SweepValue::Other(v.clone()),
                })
                .collect();
            if values
                .iter()
                .any(|v| v.as_f64().is_some_and(|x| !x.is_finite()))
            {
                return Err(bad("values must be finite"));
            }
            return Ok(values);
        }
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !["from", "to", "steps"].contains(&k.as_str()) {
                    return Err(bad(&format!(
                        "unknown key `{k}` (expected from, to, steps)"
                    )));
                }
            }
            let get = |k: &str| {
                t.get(k)
                    .and_then(toml_number)
                    .ok_or_else(|| bad(&format!("needs a numeric `{k}`")))
            };
            let (from, to) = (get("from")?, get("to")?);
            let steps =
                match t.get("steps") {
                    Some(toml::Value::Integer(s)) if *s >= 1 && *s as u64 <= MAX_CASES as u64 => {
                        *s as usize
                    }
                    Some(toml::Value::Integer(s)) if *s >= 1 => {
                        return Err(bad(&format!(
                            "steps = {s}: a sweep has at most {MAX_CASES} cases"
                        )))
                    }
                    _ => return Err(bad(
                        "needs `steps`, the number of values (an integer >= 1, both ends included)",
                    )),
                };
            if steps == 1 {
                vec![from]
            } else {
                (0..steps)
                    .map(|i| from + (to - from) * i as f64 / (steps - 1) as f64)
                    .collect()
            }
        }
        _ => return Err(bad("must be a list of values or { from, to, steps }")),
    };
    if values.iter().any(|v| !v.is_finite()) {
        return Err(bad("values must be finite"));
    }
    Ok(values.into_iter().map(SweepValue::Number).collect())
}

/// The value at the dotted `path` (e.g. `simulation.kernel.type`), if the table has one.
pub fn get_path<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let mut parts = path.split('.');
    let mut v = table.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// Put `v` at the dotted `path`, creating missing tables on the way; refused where a
/// step of the path is not a table, or a number would replace a field that is not one.
pub fn set_path(table: &mut toml::Table, path: &str, v: &SweepValue) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err("is not a dotted path of field names".into());
    }
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            _ => return Err(format!("`{p}` is not a table, so the path does not exist")),
        };
    }
    let last = parts[parts.len() - 1];
    if let (Some(old), SweepValue::Number(_)) = (t.get(last), v) {
        if toml_number(old).is_none() {
            return Err("is not a numeric field".into());
        }
    }
    t.insert(last.to_string(), v.to_toml());
    Ok(())
}

/// A swept path must name a field of the schema (a numeric one for numbers).
fn check_path(
    file: &Path,
    raw: &toml::Table,
    path: &str,
    v: &SweepValue,
) -> Result<(), ScenarioError> {
    let key = format!("sweep.\"{path}\"");
    let mut table = raw.clone();
    set_path(&mut table, path, v)
        .map_err(|r| ScenarioError::at(file, &key, format!("the path {r}")))?;
    match from_table(file, &table) {
        Err(e)
            if e.reason.starts_with("unknown key")
                && e.key.as_deref().is_some_and(|k| path.starts_with(k)) =>
        {
            Err(ScenarioError::at(
                file,
                &key,
                format!("the path `{path}` does not exist in the scenario schema"),
            ))
        }
        Err(e) if e.key.as_deref() == Some(path) && e.reason.contains("invalid type") => {
            Err(ScenarioError::at(
                file,
                &key,
                format!("`{path}` does not take the value `{v}` ({})", e.reason),
            ))
        }
        // Other errors (e.g. a value out of range) are reported per case.
        _ => Ok(()),
    }
}
