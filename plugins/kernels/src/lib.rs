//! Built-in immersed-boundary delta kernels, one file each: the seed's cosine kernel
//! (Eq. 24) and, for comparison, Peskin's 4-point, Roma's 3-point and the linear
//! 2-point kernels. The kernel conformance suite (`tests/conformance.rs`) checks every
//! registered kernel against the moment conditions it claims.
#![warn(missing_docs)]

pub mod cosine;
pub mod declare;
pub mod linear2;
pub mod peskin4;
pub mod roma3;

pub use cosine::CosineSpec;
pub use linear2::Linear2Spec;
pub use peskin4::Peskin4Spec;
pub use roma3::Roma3Spec;
