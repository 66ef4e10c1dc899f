//! Plugin descriptors, collected across crates with `inventory`.
//!
//! Descriptors are small `const` data: `&'static str` fields only. They let
//! `capflow plugins` list and document every plugin, and let the conformance tests
//! iterate over every registered plugin of a family, so a new plugin in its own file
//! is tested without editing any list.

use std::fmt;

/// The five plugin families.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Family {
    /// Imposed flows: [`crate::FlowSpec`] / [`crate::FlowField`].
    Flow,
    /// Membrane constitutive laws: [`crate::LawSpec`] / [`crate::ConstitutiveLaw`].
    Law,
    /// Bending resistance of the membrane: [`crate::BendingSpec`] / [`crate::BendingModel`].
    Bending,
    /// Immersed-boundary delta kernels: [`crate::KernelSpec`] / [`crate::DeltaKernel`].
    Kernel,
    /// Fluid solvers: [`crate::FluidSpec`] / [`crate::FluidSolver`].
    Fluid,
}

impl Family {
    /// The family's name as printed by the CLI.
    pub fn name(self) -> &'static str {
        match self {
            Family::Flow => "flow",
            Family::Law => "law",
            Family::Bending => "bending",
            Family::Kernel => "kernel",
            Family::Fluid => "fluid",
        }
    }
}

impl fmt::Display for Family {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What a plugin tells the registry about itself.
#[derive(Debug)]
pub struct PluginDescriptor {
    /// The family the plugin belongs to.
    pub family: Family,
    /// The pinned typetag name, written as `type = "<tag>"` in scenario files.
    pub tag: &'static str,
    /// One line for `capflow plugins`.
    pub summary: &'static str,
    /// Longer documentation (maths, parameters with units, defaults and ranges).
    pub docs: &'static str,
    /// A complete, valid spec as an inline TOML table, e.g. `{ type = "planar", xi = 1.0 }`.
    /// Tests deserialise it, so it cannot go stale.
    pub example: &'static str,
}

inventory::collect!(PluginDescriptor);

/// Every registered plugin, sorted by family then tag (inventory's order is unspecified).
pub fn registry() -> Vec<&'static PluginDescriptor> {
    let mut all: Vec<&'static PluginDescriptor> =
        inventory::iter::<PluginDescriptor>.into_iter().collect();
    all.sort_by_key(|d| (d.family, d.tag));
    all
}

/// The registered plugin with this tag, if any.
pub fn find(tag: &str) -> Option<&'static PluginDescriptor> {
    registry().into_iter().find(|d| d.tag == tag)
}
