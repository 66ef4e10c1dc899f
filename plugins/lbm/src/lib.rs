//! # capflow-lbm
//!
//! D3Q19 lattice Boltzmann (seed section 2.2.2, Eq. 16-20; Guo forcing, docs/references.md
//! section 3). So far: the uniform single block ([`UniformBlock`]) with BGK and TRT
//! collision, a per-site body force, f64 or f32 storage (f32 holds f_i - w_i), and per
//! axis periodic faces, half-way bounce-back walls that may move, or Zou-He velocity
//! faces driven by a `FlowField` (edges and corners by the imposed state); initialised
//! from a `FlowField` with its non-equilibrium part. Validated against the Taylor-Green
//! vortex (decay rate, second-order convergence, f32 = f64), force-driven Poiseuille
//! flow (exact for TRT with the magic 3/16, the analytic slip otherwise), Couette flow
//! (exact), the imposed planar flow of Eq. (3) with Zou-He faces, and conservation of
//! mass and momentum.
//!
//! Registered as the fluid-solver plugin `lbm_uniform` ([`uniform`]), with the
//! immersed-boundary transfers (spreading Eq. 22, interpolation Eq. 25 with any delta
//! kernel) and bit-exact checkpoints; and the seed's two-level lattice, a fine block
//! around the capsule inside a coarse block of twice the spacing, as `lbm_two_level`
//! ([`twolevel`]).
//!
//! Speed: the fused stream-collide kernel ([`fused`], AVX-512 or AVX2 where the CPU has it) on two
//! arrays for every boundary, and the one-array in-place AA pattern ([`InPlaceBlock`])
//! for periodic boxes and Zou-He faces, both bit-identical to the reference row passes
//! (f64; f32 storage to its round-off); measured against
//! this machine's memory roofline (`capflow bench memory`) in docs/lbm.md.
//!
//! One file per concept, each using only the files below it (docs/design.md has the
//! layers; tests/architecture.rs checks that no file imports one that imports it back):
//! [`d3q19`] and [`storage`] at the bottom; [`collision`], [`init`], [`rows`] (the
//! force and velocity fields), [`isa`]; [`boundary`] and [`fused`] (the portable
//! pull-collide row kernel); the vector builds (`simd`, one core over a lane type, and
//! `vector`, which picks them by storage type); the blocks [`block`] and [`inplace`];
//! [`facemass`] and [`options`]; the plugins [`uniform`] and [`twolevel`] (its
//! interface and mass bookkeeping in their own files).
#![warn(missing_docs)]

mod aligned;
pub mod block;
pub mod boundary;
pub mod collision;
pub mod d3q19;
pub mod facemass;
pub mod fused;
pub mod init;
pub mod inplace;
pub mod isa;
pub mod options;
pub mod rows;
#[cfg(target_arch = "x86_64")]
mod simd;
mod state_io;
pub mod storage;
pub mod twolevel;
pub mod uniform;
mod vector;

pub use block::UniformBlock;
pub use boundary::AxisBoundary;
pub use collision::Collision;
pub use facemass::FaceMass;
pub use fused::Sweep;
pub use inplace::InPlaceBlock;
pub use options::{CollisionChoice, Faces, Precision};
pub use storage::Storage;
pub use twolevel::{TwoLevelLbmSpec, TwoLevelSolver, TwoLevelTimes};
pub use uniform::{UniformLbmSpec, UniformSolver};
