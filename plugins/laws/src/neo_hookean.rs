//! The neo-Hookean membrane of the seed's Eq. (7), for an infinitely thin sheet of an
//! incompressible neo-Hookean solid (Barthes-Biesel & Rallison 1981):
//!
//! W = (E / 6) (I1 - 1 + 1 / (I2 + 1)),  I1 = l1^2 + l2^2 - 2,  I2 = l1^2 l2^2 - 1,
//!
//! per unit reference area. E is the surface Young's modulus E_s = 3 G_s
//! (docs/references.md section 1); the seed's "E s" in Eq. (8) is this E_s.
//!
//! Tensions per reference length: dW/dl1 = (E / 3) (l1 - 1 / (l1^3 l2^2)), and the same
//! with the stretches swapped. At small strain the law is linear elastic with shear
//! modulus G_s = E / 3, 2-D Poisson ratio 1/2 and area-dilation modulus 3 G_s.

use capflow_core::{BuildContext, ConstitutiveLaw, CoreError, Family, LawSpec, PluginDescriptor};
use serde::{Deserialize, Serialize};

/// Scenario spec: `law = { type = "neo_hookean" }`. No parameters: the modulus comes
/// from the scenario's Lambda or capillary number.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeoHookeanSpec {}

#[typetag::serde(name = "neo_hookean")]
impl LawSpec for NeoHookeanSpec {
    fn build(&self, ctx: &BuildContext) -> Result<Box<dyn ConstitutiveLaw>, CoreError> {
        if !(ctx.modulus.is_finite() && ctx.modulus > 0.0) {
            return Err(CoreError::bad("modulus", "must be positive and finite"));
        }
        Ok(Box::new(NeoHookean { e: ctx.modulus }))
    }
}

capflow_core::inventory::submit! {
    PluginDescriptor {
        family: Family::Law,
        tag: "neo_hookean",
        summary: "neo-Hookean membrane, W = E/6 (I1 - 1 + 1/(I2 + 1)) (seed Eq. 7), E = E_s = 3 G_s",
        docs: "Neo-Hookean membrane law of the seed's Eq. (7), energy per reference area:\n\
               W = (E/6) (I1 - 1 + 1/(I2 + 1)), I1 = l1^2 + l2^2 - 2, I2 = l1^2 l2^2 - 1.\n\
               E is the surface Young's modulus E_s = 3 G_s; the scenario sets it through\n\
               capsule.Lambda (Eq. 12) or capsule.capillary (mu 2s R0 / E). No parameters.\n\
               Strain-softening at large extension; area dilation modulus 3 G_s at small strain.",
        example: "{ type = \"neo_hookean\" }",
    }
}

/// The compute object with modulus `e` (= E_s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeoHookean {
    /// Surface Young's modulus E_s = 3 G_s (force per length).
    pub e: f64,
}

impl ConstitutiveLaw for NeoHookean {
    fn energy(&self, l1: f64, l2: f64) -> f64 {
        let i1 = l1 * l1 + l2 * l2 - 2.0;
        let j2 = (l1 * l2).powi(2); // I2 + 1
        self.e / 6.0 * (i1 - 1.0 + 1.0 / j2)
    }

    fn tensions(&self, l1: f64, l2: f64) -> (f64, f64) {
        let inv = 1.0 / (l1 * l2).powi(2);
        let c = self.e / 3.0;
        (c * (l1 - inv / l1), c * (l2 - inv / l2))
    }

    fn invariant_derivatives(&self, _i1: f64, i2: f64) -> Option<(f64, f64)> {
        let j = i2 + 1.0;
        Some((self.e / 6.0, -self.e / (6.0 * j * j)))
    }

    fn invariant_derivatives_batch(
        &self,
        _i1: &[f64],
        i2: &[f64],
        w1: &mut [f64],
        w2: &mut [f64],
    ) -> bool {
        let c = self.e / 6.0;
        for ((j, a), b) in i2.iter().zip(w1.iter_mut()).zip(w2.iter_mut()) {
            let j = j + 1.0;
            *a = c;
            *b = -c / (j * j);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Isotropic inflation l1 = l2 = l: Cauchy tension (E/3)(1 - l^-6), the textbook
    /// neo-Hookean membrane result (Barthes-Biesel 2002); and W = 0 at rest.
    #[test]
    fn isotropic_tension() {
        let law = NeoHookean { e: 3.0 };
        for l in [0.9, 1.0, 1.1, 1.5] {
            let (t1, t2) = law.tensions(l, l);
            let cauchy = t1 / l;
            assert!((cauchy - (1.0 - l.powi(-6))).abs() < 1e-14);
            assert_eq!(t1, t2);
        }
        assert_eq!(law.energy(1.0, 1.0), 0.0);
    }
}
