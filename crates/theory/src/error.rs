//! The errors of the reduced-order model.

use crate::ode::OdeError;

/// Errors of the reduced-order model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TheoryError {
    /// A parameter is outside the model's range.
    #[error("{field}: {reason}")]
    BadParameter {
        /// Dotted scenario path of the parameter.
        field: String,
        /// Why.
        reason: String,
    },
    /// The integration failed.
    #[error(transparent)]
    Ode(#[from] OdeError),
}

impl TheoryError {
    /// Shorthand for [`TheoryError::BadParameter`].
    pub fn bad(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::BadParameter {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
