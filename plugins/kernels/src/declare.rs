//! How a kernel of this crate is declared in one file: `kernel_plugin!` writes its
//! spec type, its registration and its compute object from a weight function.

/// Declares a parameterless kernel: its spec type (tag pinned), its registration, and
/// its compute object from a weight function (optionally a fast form of the weights
/// at a cell's nodes, and one for many points at once, which must give the same bits).
macro_rules! kernel_plugin {
    ($spec:ident, $compute:ident, $tag:literal, $summary:literal, $docs:literal, $half:expr, $props:expr, $phi:expr $(, $weights:expr $(, $many:expr)?)?) => {
        /// Scenario spec (no parameters).
        #[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $spec {}

        #[typetag::serde(name = $tag)]
        impl capflow_core::KernelSpec for $spec {
            fn build(
                &self,
                _ctx: &capflow_core::BuildContext,
            ) -> Result<Box<dyn capflow_core::DeltaKernel>, capflow_core::CoreError> {
                Ok(Box::new($compute))
            }
        }

        capflow_core::inventory::submit! {
            capflow_core::PluginDescriptor {
                family: capflow_core::Family::Kernel,
                tag: $tag,
                summary: $summary,
                docs: $docs,
                example: concat!("{ type = \"", $tag, "\" }"),
            }
        }

        /// The compute object.
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct $compute;

        impl capflow_core::DeltaKernel for $compute {
            fn half_width(&self) -> usize {
                $half
            }
            #[inline]
            fn weight(&self, r: f64) -> f64 {
                let phi: fn(f64) -> f64 = $phi;
                phi(r.abs())
            }
            fn properties(&self) -> capflow_core::KernelProperties {
                $props
            }
            // the fast forms where given; the trait's defaults (from `weight`) otherwise
            $(
                #[inline]
                fn weights(&self, frac: f64, out: &mut [f64]) {
                    let weights: fn(&$compute, f64, &mut [f64]) = $weights;
                    weights(self, frac, out)
                }
                $(
                    #[inline]
                    fn weights_many(&self, frac: &[f64], out: &mut [f64]) {
                        let many: fn(&$compute, &[f64], &mut [f64]) = $many;
                        many(self, frac, out)
                    }
                )?
            )?
        }
    };
}

pub(crate) use kernel_plugin;

/// A kernel's own `weights` (a fast form) against `weight` (phi) at the offsets of
/// 1,001 points across a cell, to within `tol` (round-off: the two forms round
/// differently).
#[cfg(test)]
pub(crate) fn assert_weights_are_phi(k: &dyn capflow_core::DeltaKernel, tol: f64) {
    let h = k.half_width();
    let mut w = vec![0.0; 2 * h];
    for j in 0..=1000 {
        let frac = (j as f64 / 1000.0).min(1.0 - 1e-12);
        k.weights(frac, &mut w);
        for (i, wi) in w.iter().enumerate() {
            let want = k.weight(h as f64 - 1.0 + frac - i as f64);
            assert!(
                (wi - want).abs() < tol,
                "frac {frac}, node {i}: {wi} vs {want}"
            );
        }
    }
}
