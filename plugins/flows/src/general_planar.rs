//! The seed's general planar linear flow, Eq. (3):
//! u1 = (s + w) x2, u2 = (s - w) x1, u3 = 0, with Xi = w / s (Eq. 2).
//!
//! Xi = 1 is simple shear u1 = 2 s x2 (shear rate 2 s), Xi = 0 is planar extension
//! along the diagonal, Xi > 1 adds rotation beyond shear (closed elliptic streamlines),
//! They are one plugin, not separate code.

use capflow_core::glam::{DMat3, DVec3};
use capflow_core::{
    BuildContext, CoreError, Family, FlowField, FlowSpec, PlanarRates, PluginDescriptor,
};
use serde::{Deserialize, Serialize};

/// Scenario spec: `[flow] type = "planar"`, `xi = ...`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarFlowSpec {
    /// Xi = w / s, the ratio of vorticity to strain rate (Eq. 2). Dimensionless,
    /// required, finite and >= 0 (the seed's figures use 1 to 10). A negative Xi is the
    /// mirror image (x2 -> -x2) of a positive one, so it is refused rather than
    /// silently flipping the sign conventions of theta and phi.
    pub xi: f64,
}

#[typetag::serde(name = "planar")]
impl FlowSpec for PlanarFlowSpec {
    fn build(&self, ctx: &BuildContext) -> Result<Box<dyn FlowField>, CoreError> {
        if !(self.xi.is_finite() && self.xi >= 0.0) {
            return Err(CoreError::bad(
                "xi",
                format!("must be a finite number >= 0 (got {}); mirror the flow (x2 -> -x2) for the opposite rotation", self.xi),
            ));
        }
        if !(ctx.strain_rate.is_finite() && ctx.strain_rate > 0.0) {
            return Err(CoreError::bad("strain_rate", "must be positive"));
        }
        Ok(Box::new(GeneralPlanarFlow::new(
            ctx.strain_rate,
            self.xi * ctx.strain_rate,
        )))
    }
}

capflow_core::inventory::submit! {
    PluginDescriptor {
        family: Family::Flow,
        tag: "planar",
        summary: "general planar linear flow u1 = (s+w) y, u2 = (s-w) x (seed Eq. 3); Xi = w/s",
        docs: "The seed's general planar linear flow, Eq. (3): u1 = (s + w) x2, u2 = (s - w) x1, u3 = 0.\n\
               Parameters:\n  xi  (required, dimensionless, >= 0): Xi = w / s, Eq. (2).\n\
               Xi = 1 is simple shear with shear rate 2 s; Xi = 0 is planar extension with the\n\
               extensional axis at 45 degrees; |Xi| > 1 has closed elliptic streamlines.\n\
               The strain rate s is set by the run (the seed's time unit is 1/(2 s)).",
        example: "{ type = \"planar\", xi = 4.0 }",
    }
}

/// The compute object: a steady linear field with strain rate `s` and vorticity `w`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeneralPlanarFlow {
    rates: PlanarRates,
}

impl GeneralPlanarFlow {
    /// The flow with strain rate `s` and vorticity `w` (Eq. 1 convention).
    pub fn new(s: f64, w: f64) -> Self {
        Self {
            rates: PlanarRates { s, w },
        }
    }
}

impl FlowField for GeneralPlanarFlow {
    fn velocity(&self, x: DVec3, _t: f64) -> DVec3 {
        let PlanarRates { s, w } = self.rates;
        DVec3::new((s + w) * x.y, (s - w) * x.x, 0.0)
    }

    fn gradient(&self, _x: DVec3, _t: f64) -> DMat3 {
        let PlanarRates { s, w } = self.rates;
        // col(j)[i] = d u_i / d x_j
        DMat3::from_cols(
            DVec3::new(0.0, s - w, 0.0),
            DVec3::new(s + w, 0.0, 0.0),
            DVec3::ZERO,
        )
    }

    fn steady(&self) -> bool {
        true
    }

    fn planar(&self) -> bool {
        true
    }

    fn planar_rates(&self, _t: f64) -> Result<PlanarRates, CoreError> {
        Ok(self.rates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_cases_of_eq3() {
        // Simple shear, Xi = 1: u1 = 2 s y, u2 = 0.
        let f = PlanarFlowSpec { xi: 1.0 }
            .build(&BuildContext {
                strain_rate: 0.25,
                modulus: 1.0,
            })
            .unwrap();
        let u = f.velocity(DVec3::new(3.0, 2.0, 1.0), 0.0);
        assert_eq!(u, DVec3::new(1.0, 0.0, 0.0));
        // Planar extension, Xi = 0: stretching along (1, 1), compression along (1, -1).
        let f = PlanarFlowSpec { xi: 0.0 }
            .build(&BuildContext::default())
            .unwrap();
        let d = DVec3::new(1.0, 1.0, 0.0);
        assert!((f.velocity(d, 0.0) - 0.5 * d).length() < 1e-15);
        let r = f.planar_rates(0.0).unwrap();
        assert_eq!((r.s, r.xi()), (0.5, 0.0));
    }

    #[test]
    fn rates_from_gradient_match() {
        let f = GeneralPlanarFlow::new(0.7, -2.1);
        let r = PlanarRates::from_gradient(f.gradient(DVec3::ZERO, 0.0)).unwrap();
        assert!((r.s - 0.7).abs() < 1e-15 && (r.w + 2.1).abs() < 1e-15);
    }
}
