//! From a scenario to one case of the reduced-order model.

use crate::error::core_error;
use crate::spec::Integrator;
use crate::{Scenario, ScenarioError};
use capflow_core::BuildContext;
use capflow_theory::{Coefficients, Model, SolveOptions};
use std::path::Path;

/// Everything `capflow theory` and `capflow check` need for one case.
#[derive(Clone, Copy, Debug)]
pub struct TheoryCase {
    /// The model with its coefficients.
    pub model: Model,
    /// Integration and averaging options.
    pub options: SolveOptions,
    /// Xi, from the flow plugin's gradient (Eq. 1-2).
    pub xi: f64,
    /// Lambda (given, or derived from the capillary number).
    pub lambda: f64,
    /// The modulus group E / (mu s R0).
    pub modulus: f64,
    /// The capillary number mu 2s R0 / E (given or derived).
    pub capillary: f64,
}

impl TheoryCase {
    /// Derive the model of scenario `sc` (read from `file`).
    pub fn new(file: &Path, sc: &Scenario) -> Result<Self, ScenarioError> {
        let c = &sc.capsule;
        if c.law_tag() != "neo_hookean" {
            return Err(ScenarioError::at(
                file,
                "capsule.law",
                format!("the reduced-order model is derived for the neo-Hookean energy of Eq. (8); `{}` has no fixed-shape form here", c.law_tag()),
            ));
        }
        if let Some(b) = &c.bending {
            return Err(ScenarioError::at(
                file,
                "capsule.bending",
                format!("the reduced-order model (Eq. 8) has no bending energy; `{}` applies to `capflow run` only", b.typetag_name()),
            ));
        }
        // The model's units: time 1/(2s), so s = 1/2.
        let ctx = BuildContext::default();
        let flow = sc
            .flow
            .build(&ctx)
            .map_err(|e| core_error(file, "flow", e))?;
        if !flow.steady() || !flow.planar() {
            let what = if flow.steady() {
                "not planar"
            } else {
                "unsteady"
            };
            return Err(ScenarioError::at(
                file,
                "flow",
                format!("`{}` is {what}: the reduced-order model (Eq. 4, 11) needs a steady planar flow of the form of Eq. (3); `capflow run` takes it", sc.flow.typetag_name()),
            ));
        }
        let rates = flow
            .planar_rates(0.0)
            .map_err(|e| core_error(file, "flow", e))?;
        let xi = rates.xi();
        let coeffs =
            Coefficients::new(c.r2, c.r3, c.viscosity_ratio).map_err(|e| theory_error(file, e))?;
        let (lambda, modulus) = match (c.lambda, c.capillary) {
            (Some(l), _) => (l, coeffs.modulus_from_lambda(l)),
            (None, Some(ca)) => (coeffs.lambda_from_capillary(ca), 2.0 / ca),
            (None, None) => unreachable!("validated: exactly one of Lambda and capillary"),
        };
        let t = &sc.theory;
        let integrator = match t.integrator {
            Integrator::Dopri5 => capflow_theory::Integrator::Dopri5 {
                tol: t.tol,
                h_max: t.h_max,
            },
            Integrator::Rk4 => capflow_theory::Integrator::Rk4 { dt: t.dt },
        };
        let model = Model::new(coeffs, xi, lambda).with_relaxation(t.shape_relaxation);
        Ok(Self {
            model,
            options: SolveOptions {
                theta0: c.theta0,
                phi0: t.phi0,
                t_end: sc.run.t_end,
                t_transient: t.t_transient,
                t_average: t.t_average,
                sample_dt: t.sample_dt,
                integrator,
            },
            xi,
            lambda,
            modulus,
            capillary: if modulus > 0.0 {
                2.0 / modulus
            } else {
                f64::INFINITY
            },
        })
    }
}

/// A theory error as a scenario error.
pub fn theory_error(file: &Path, e: capflow_theory::TheoryError) -> ScenarioError {
    match e {
        capflow_theory::TheoryError::BadParameter { field, reason } => {
            ScenarioError::at(file, &field, reason)
        }
        other => ScenarioError::new(file, None, other.to_string()),
    }
}
