//! The scenario options common to the lattice Boltzmann plugins (collision, precision,
//! faces: serde enums, so that a typo is one line listing the allowed values) and their
//! checked form (`Choices`).

use crate::boundary::AxisBoundary;
use crate::collision::Collision;
use capflow_core::{CoreError, GridSetup};
use serde::{Deserialize, Serialize};

/// A scenario's collision operator: `"trt"` (default) or `"bgk"`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionChoice {
    /// Two-relaxation-time, with the spec's magic parameter.
    #[default]
    Trt,
    /// Single relaxation time.
    Bgk,
}

/// A scenario's population storage: `"f64"` (default) or `"f32"` (f_i - w_i in single
/// precision).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// Double precision.
    #[default]
    F64,
    /// Single precision, f_i - w_i stored.
    F32,
}

/// A scenario's box faces: `"zou_he"` (default: the imposed flow on all six faces, the
/// seed's set-up) or `"periodic"`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Faces {
    /// Zou-He velocity faces carrying the imposed flow.
    #[default]
    ZouHe,
    /// Periodic in every direction.
    Periodic,
}

pub(crate) fn default_face_mass_correction() -> bool {
    true
}

pub(crate) fn default_magic() -> f64 {
    3.0 / 16.0
}

/// The scenario's choices common to the lattice Boltzmann plugins, checked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Choices {
    pub collision: Collision,
    pub boundary: AxisBoundary,
    /// f32 storage (else f64).
    pub single: bool,
}

impl Choices {
    pub(crate) fn parse(
        collision: CollisionChoice,
        magic: f64,
        precision: Precision,
        boundary: Faces,
        grid: &GridSetup,
    ) -> Result<Self, CoreError> {
        let collision = match collision {
            CollisionChoice::Bgk => Collision::Bgk,
            CollisionChoice::Trt if magic > 0.0 && magic.is_finite() => Collision::Trt { magic },
            CollisionChoice::Trt => {
                return Err(CoreError::bad(
                    "magic",
                    format!("must be > 0 (got {magic})"),
                ))
            }
        };
        if !(grid.tau > 0.5 && grid.tau.is_finite()) {
            return Err(CoreError::bad(
                "tau",
                format!("must exceed 1/2 (got {})", grid.tau),
            ));
        }
        let boundary = match boundary {
            Faces::ZouHe => {
                if grid.dims.iter().any(|&n| n < 3) {
                    return Err(CoreError::bad(
                        "boundary",
                        "Zou-He faces need at least 3 sites per axis",
                    ));
                }
                AxisBoundary::Velocity
            }
            Faces::Periodic => AxisBoundary::Periodic,
        };
        Ok(Self {
            collision,
            boundary,
            single: precision == Precision::F32,
        })
    }

    /// Bytes per site: two population arrays, the velocity and the force field.
    pub(crate) fn bytes_per_site(&self) -> usize {
        2 * 19 * if self.single { 4 } else { 8 } + 48
    }

    /// The in-place block (where the CPU runs the vector kernel: the portable kernel
    /// is slower than the two-array block's row passes).
    pub(crate) fn in_place(&self) -> bool {
        crate::isa::has_avx2()
    }

    /// Bytes per site of `lbm_uniform` and of the two-level lattice's blocks: one
    /// population array less in place.
    pub(crate) fn uniform_bytes_per_site(&self) -> usize {
        let one = 19 * if self.single { 4 } else { 8 };
        self.bytes_per_site() - if self.in_place() { one } else { 0 }
    }
}
