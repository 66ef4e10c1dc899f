//! The driver's error: bad input (exit code 2 in the CLI) or a failure during the
//! computation or while writing results (exit code 1).

use capflow_scenario::ScenarioError;

/// Why a run, a sweep or a command failed. Every message is one line that names the
/// file, the key or the output concerned.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input or usage: the scenario, an option, a directory that is not a run's.
    /// The CLI exits with code 2.
    #[error("{0}")]
    Input(String),
    /// A failure during the computation (an unstable run, a volume drift past its
    /// stop threshold) or while writing results (a full disk). The CLI exits with
    /// code 1.
    #[error("{0}")]
    Failed(String),
}

impl Error {
    /// The process exit code for this error: 2 for input, 1 for a failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Failed(_) => 1,
        }
    }
}

impl From<ScenarioError> for Error {
    fn from(e: ScenarioError) -> Self {
        Error::Input(e.to_string())
    }
}

impl From<crate::output::WriteError> for Error {
    fn from(e: crate::output::WriteError) -> Self {
        Error::Failed(e.to_string())
    }
}
