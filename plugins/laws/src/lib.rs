//! Built-in membrane plugins, one file each: in-plane laws (neo-Hookean, Skalak) and
//! bending models (dihedral). A new law copies a file, registers itself, and is tested
//! by the conformance suite of its family through the registry.
#![warn(missing_docs)]

pub mod dihedral;
pub mod neo_hookean;
pub mod skalak;

pub use dihedral::{Dihedral, DihedralSpec, Spontaneous};
pub use neo_hookean::{NeoHookean, NeoHookeanSpec};
pub use skalak::{Skalak, SkalakSpec};
