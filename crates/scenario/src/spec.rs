//! The scenario schema. Every field documents its unit, default and valid range.

use crate::error::core_error;
use crate::simulation::SimulationSpec;
use crate::ScenarioError;
use capflow_core::{BendingSpec, FlowSpec, LawSpec};
use serde::Deserialize;
use std::path::Path;

/// A complete scenario (one case).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name of the case, used in output files. Required, non-empty.
    pub name: String,
    /// Free text describing the case. Optional.
    #[serde(default)]
    pub description: Option<String>,
    /// The capsule.
    pub capsule: CapsuleSpec,
    /// The imposed flow: any registered flow plugin, e.g. `type = "planar"`, `xi = 4.0`.
    pub flow: Box<dyn FlowSpec>,
    /// Run length.
    pub run: RunSpec,
    /// Numerics of the reduced-order model. Optional.
    #[serde(default)]
    pub theory: TheorySpec,
    /// What `capflow theory` plots for a sweep. Optional.
    #[serde(default)]
    pub plot: PlotSpec,
    /// Numerics of the full simulation (`capflow run`). Optional: every field has a
    /// default ([`SimulationSpec`]).
    #[serde(default)]
    pub simulation: Option<SimulationSpec>,
}

/// `[capsule]`: shape, stiffness and viscosity of the capsule.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapsuleSpec {
    /// r2 = a2/a1, the axis ratio in the flow plane. Required, > 0; the fixed-shape
    /// theory needs 0 < r2 < 1 (a1 is the major axis; r2 = 1 is a sphere).
    pub r2: f64,
    /// r3 = a3/a1, the axis along the vorticity. Default 1 (the seed's oblate capsule,
    /// a3 = a1), > 0.
    #[serde(default = "one")]
    pub r3: f64,
    /// Initial inclination theta0 of a1 from the x1 axis, radians. Default pi/4.
    #[serde(default = "quarter_pi")]
    pub theta0: f64,
    /// Lambda of Eq. (12), the ratio of elastic to viscous stress. >= 0. Exactly one of
    /// `Lambda` and `capillary` is required.
    #[serde(rename = "Lambda", default)]
    pub lambda: Option<f64>,
    /// Capillary number Ca = mu (2 s) R0 / E (E = E_s = 3 G_s of Eq. 7; the usual Ca
    /// when Xi = 1). > 0. Exactly one of `Lambda` and `capillary` is required.
    #[serde(default)]
    pub capillary: Option<f64>,
    /// Viscosity ratio lambda = mu'/mu. Default 1, > 0.
    #[serde(default = "one")]
    pub viscosity_ratio: f64,
    /// Membrane law, any registered law plugin. Default `{ type = "neo_hookean" }`.
    #[serde(default)]
    pub law: Option<Box<dyn LawSpec>>,
    /// Bending resistance added to the law, any registered bending plugin, e.g.
    /// `{ type = "dihedral", kb = 0.005 }` (k_b in units of E R0^2). Default none: the
    /// seed's capsule has no bending stiffness (seed section 1). Full simulation only.
    #[serde(default)]
    pub bending: Option<Box<dyn BendingSpec>>,
}

impl CapsuleSpec {
    /// The law's tag (`neo_hookean` when none is given).
    pub fn law_tag(&self) -> &'static str {
        self.law
            .as_ref()
            .map_or("neo_hookean", |l| l.typetag_name())
    }
}

/// `[run]`: how long to run.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// End time in the seed's unit 1/(2s). Required, > 0.
    pub t_end: f64,
}

/// The reduced-order model's integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Adaptive Dormand-Prince 5(4).
    Dopri5,
    /// Classical RK4 with fixed step `theory.dt` (the seed's choice).
    Rk4,
}

/// `[theory]`: numerics of `capflow theory`. All times in the unit 1/(2s).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TheorySpec {
    /// `"dopri5"` (default) or `"rk4"`.
    pub integrator: Integrator,
    /// Dopri5 absolute tolerance per step. Default 1e-7, in (0, 1e-2].
    pub tol: f64,
    /// Dopri5 largest step. Default 0.25, > 0.
    pub h_max: f64,
    /// RK4 step. Default 0.01, > 0.
    pub dt: f64,
    /// Transient discarded before the averages. Default 200, >= 0.
    pub t_transient: f64,
    /// Averaging window for the tumbling rate (Eq. 36-37) and period averages.
    /// Default 1000, > 0.
    pub t_average: f64,
    /// Sampling interval of theory.csv and of the averaging window. Default 0.02, > 0.
    pub sample_dt: f64,
    /// Initial phase phi0 (radians). Default 0, the stress-free membrane.
    pub phi0: f64,
    /// Reading of Eq. (34): `"material"` (default) or `"as_printed"`; see capflow-theory.
    pub shape_relaxation: capflow_theory::ShapeRelaxation,
}

impl Default for TheorySpec {
    fn default() -> Self {
        Self {
            integrator: Integrator::Dopri5,
            tol: 1e-7,
            h_max: 0.25,
            dt: 0.01,
            t_transient: 200.0,
            t_average: 1000.0,
            sample_dt: 0.02,
            phi0: 0.0,
            shape_relaxation: capflow_theory::ShapeRelaxation::Material,
        }
    }
}

/// `[plot]`: what the sweep plot of `capflow theory` shows.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlotSpec {
    /// `"regime"` (default): the phase diagram, Xi against Lambda, one panel per r2
    /// (needs a sweep over `flow.xi` and `capsule.Lambda`). Or a column of
    /// phase_diagram.csv (`mean_R`, `mean_D_xy`, `mean_eta`, `T_D`, `tumbling_rate`)
    /// plotted against the sweep axis named by `x`.
    pub y: String,
    /// Sweep path on the horizontal axis for line plots. Default: the first sweep axis
    /// with more than one value; the other axes make one line per value.
    pub x: Option<String>,
}

impl Default for PlotSpec {
    fn default() -> Self {
        Self {
            y: "regime".into(),
            x: None,
        }
    }
}

/// Columns of phase_diagram.csv that a line plot can show.
pub const PLOT_COLUMNS: [&str; 6] = [
    "regime",
    "mean_R",
    "mean_D_xy",
    "mean_eta",
    "T_D",
    "tumbling_rate",
];

fn one() -> f64 {
    1.0
}

fn quarter_pi() -> f64 {
    std::f64::consts::FRAC_PI_4
}

/// Accepted range of the axis ratios r2 and r3.
const AXIS_RATIO: (f64, f64) = (1e-3, 1e3);

/// Deserialise and validate one scenario table.
pub(crate) fn from_table(file: &Path, table: &toml::Table) -> Result<Scenario, ScenarioError> {
    let value = toml::Value::Table(table.clone());
    let sc: Scenario = serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        serde_error(file, &path, &inner)
    })?;
    sc.validate(file)?;
    Ok(sc)
}

/// The name among serde's `expected` list (names in backquotes) closest to `given`,
/// where it is close enough to be a likely typo (Jaro-Winkler similarity above 0.8, as
/// command-line parsers suggest).
fn nearest(given: &str, expected: &str) -> Option<String> {
    let names = expected.split('`').skip(1).step_by(2);
    names
        .map(|n| (strsim::jaro_winkler(given, n), n))
        .filter(|(score, n)| *score > 0.8 && *n != given)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, n)| n.to_string())
}

/// Turn a serde message into `KEY: REASON`, naming the missing or unknown key itself.
fn serde_error(file: &Path, path: &str, msg: &str) -> ScenarioError {
    let msg = msg.lines().next().unwrap_or(msg).trim();
    let prefix = if path == "." || path.is_empty() {
        String::new()
    } else {
        format!("{path}.")
    };
    let quoted = |m: &str| m.split('`').nth(1).map(str::to_string);
    if let Some(rest) = msg.strip_prefix("missing field ") {
        let name = quoted(rest).unwrap_or_else(|| rest.to_string());
        return ScenarioError::at(file, &format!("{prefix}{name}"), "missing required key");
    }
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        let name = quoted(rest).unwrap_or_default();
        let key = if path.ends_with(&name) {
            path.to_string()
        } else {
            format!("{prefix}{name}")
        };
        let expected = rest.split_once(", expected ").map(|(_, e)| e);
        let hint = expected
            .and_then(|e| nearest(&name, e))
            .map(|n| format!(": did you mean `{n}`?"))
            .unwrap_or_default();
        let expected = expected
            .map(|e| format!(" (expected {e})"))
            .unwrap_or_default();
        return ScenarioError::at(file, &key, format!("unknown key{hint}{expected}"));
    }
    if let Some(rest) = msg.strip_prefix("unknown variant ") {
        let key = if path == "." || path.is_empty() {
            "type".to_string()
        } else {
            path.to_string()
        };
        let given = quoted(rest).unwrap_or_default();
        let hint = rest
            .split_once(", expected ")
            .and_then(|(_, e)| nearest(&given, e))
            .map(|n| format!(" (did you mean `{n}`?)"))
            .unwrap_or_default();
        return ScenarioError::at(
            file,
            &key,
            format!("unknown plugin or value {rest}{hint}; `capflow plugins` lists them"),
        );
    }
    let key = if path == "." || path.is_empty() {
        None
    } else {
        Some(path.to_string())
    };
    ScenarioError::new(file, key, msg.to_string())
}

impl Scenario {
    /// Range checks that the types alone do not express.
    fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        let err = |k: &str, r: String| Err(ScenarioError::at(file, k, r));
        if self.name.trim().is_empty() {
            return err("name", "must not be empty".into());
        }
        let c = &self.capsule;
        // axis ratios beyond 1000 either way are no capsule the mesh or the ellipsoid
        // integrals resolve (r3 = 1e308 made the integrals overflow: found by the fuzzer)
        for (key, r) in [("capsule.r2", c.r2), ("capsule.r3", c.r3)] {
            if !(r.is_finite() && (AXIS_RATIO.0..=AXIS_RATIO.1).contains(&r)) {
                return err(
                    key,
                    format!(
                        "must lie in [{}, {}] (got {})",
                        AXIS_RATIO.0,
                        AXIS_RATIO.1,
                        if r == 0.0 || (1e-4..1e6).contains(&r.abs()) {
                            r.to_string()
                        } else {
                            format!("{r:e}")
                        }
                    ),
                );
            }
        }
        if !c.theta0.is_finite() {
            return err("capsule.theta0", "must be a finite angle in radians".into());
        }
        if !(c.viscosity_ratio.is_finite() && c.viscosity_ratio > 0.0) {
            return err(
                "capsule.viscosity_ratio",
                format!("must be > 0 (got {})", c.viscosity_ratio),
            );
        }
        match (c.lambda, c.capillary) {
            (Some(_), Some(_)) => {
                return err(
                    "capsule.Lambda",
                    "give exactly one of `Lambda` and `capillary`, not both".into(),
                )
            }
            (None, None) => {
                return err(
                    "capsule.Lambda",
                    "missing: give exactly one of `Lambda` (Eq. 12) and `capillary`".into(),
                )
            }
            (Some(l), None) if !(l.is_finite() && l >= 0.0) => {
                return err("capsule.Lambda", format!("must be >= 0 (got {l})"))
            }
            (None, Some(ca)) if !(ca.is_finite() && ca > 0.0) => {
                return err("capsule.capillary", format!("must be > 0 (got {ca})"))
            }
            _ => {}
        }
        if !(self.run.t_end.is_finite() && self.run.t_end > 0.0) {
            return err("run.t_end", format!("must be > 0 (got {})", self.run.t_end));
        }
        let t = &self.theory;
        if !(t.tol > 0.0 && t.tol <= 1e-2) {
            return err(
                "theory.tol",
                format!("must be in (0, 1e-2] (got {})", t.tol),
            );
        }
        for (k, v) in [
            ("theory.h_max", t.h_max),
            ("theory.dt", t.dt),
            ("theory.t_average", t.t_average),
            ("theory.sample_dt", t.sample_dt),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(k, format!("must be > 0 (got {v})"));
            }
        }
        if !(t.t_transient.is_finite() && t.t_transient >= 0.0) {
            return err(
                "theory.t_transient",
                format!("must be >= 0 (got {})", t.t_transient),
            );
        }
        if t.sample_dt > 0.1 * t.t_average {
            return err(
                "theory.sample_dt",
                "must be at most a tenth of theory.t_average".into(),
            );
        }
        const MAX_SAMPLES: f64 = 5e6;
        let samples = self.run.t_end.max(t.t_average) / t.sample_dt;
        if samples > MAX_SAMPLES {
            return err(
                "theory.sample_dt",
                format!("{samples:.0} samples (run.t_end or theory.t_average over sample_dt) exceed the limit of 5 million; increase sample_dt"),
            );
        }
        if !PLOT_COLUMNS.contains(&self.plot.y.as_str()) {
            return err(
                "plot.y",
                format!(
                    "unknown column `{}` (expected one of {})",
                    self.plot.y,
                    PLOT_COLUMNS.join(", ")
                ),
            );
        }
        if let Some(sim) = &self.simulation {
            sim.validate(file)?;
        }
        // Build the flow once so that plugin-level checks surface here, naming the key.
        self.flow
            .build(&capflow_core::BuildContext::default())
            .map_err(|e| core_error(file, "flow", e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::nearest;

    /// A likely typo gets the closest known name; an unrelated word gets none (the
    /// corpus's unknown keys and tags: `stiffness`, `threads`, `gauss`, `rubber`).
    #[test]
    fn nearest_names_a_likely_typo_only() {
        let keys = "one of `r0_cells`, `box`, `reynolds`, `tau`, `fluid`, `kernel`";
        assert_eq!(nearest("reynold", keys).as_deref(), Some("reynolds"));
        assert_eq!(nearest("r0_cell", keys).as_deref(), Some("r0_cells"));
        assert_eq!(nearest("kernal", keys).as_deref(), Some("kernel"));
        assert_eq!(nearest("threads", keys), None);
        let kernels = "one of `cosine`, `linear2`, `peskin4`, `roma3`";
        assert_eq!(nearest("peskin", kernels).as_deref(), Some("peskin4"));
        assert_eq!(nearest("gauss", kernels), None);
        let laws = "one of `neo_hookean`, `skalak`";
        assert_eq!(nearest("neohookean", laws).as_deref(), Some("neo_hookean"));
        assert_eq!(nearest("rubber", laws), None);
    }
}
