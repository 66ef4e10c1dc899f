use std::fmt;
use std::path::{Path, PathBuf};

/// A scenario that cannot be used, with the file, the key and the reason.
///
/// Displayed on one line as `FILE: KEY: REASON` (or `FILE: REASON` when no single
/// key is at fault), which is what the CLI prints before exiting with code 2.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The scenario file.
    pub file: PathBuf,
    /// The dotted path of the offending key, if one is.
    pub key: Option<String>,
    /// Why it cannot be used.
    pub reason: String,
}

impl ScenarioError {
    pub(crate) fn new(file: &Path, key: Option<String>, reason: impl Into<String>) -> Self {
        let reason: String = reason.into();
        Self {
            file: file.to_path_buf(),
            key,
            // one line, always
            reason: reason.split_whitespace().collect::<Vec<_>>().join(" "),
        }
    }

    /// An error at the dotted `key` of `file`.
    pub fn new_at(file: &Path, key: &str, reason: impl Into<String>) -> Self {
        Self::at(file, key, reason)
    }

    pub(crate) fn at(file: &Path, key: &str, reason: impl Into<String>) -> Self {
        Self::new(file, Some(key.to_string()), reason)
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.key {
            Some(k) => write!(f, "{}: {}: {}", self.file.display(), k, self.reason),
            None => write!(f, "{}: {}", self.file.display(), self.reason),
        }
    }
}

impl std::error::Error for ScenarioError {}

/// A plugin's error as a scenario error under the table `table`.
pub(crate) fn core_error(file: &Path, table: &str, e: capflow_core::CoreError) -> ScenarioError {
    match e {
        capflow_core::CoreError::BadParameter { field, reason } => {
            ScenarioError::at(file, &format!("{table}.{field}"), reason)
        }
        other => ScenarioError::at(file, table, other.to_string()),
    }
}
