//! Errors of a search run. Candidate failures are not errors: they are recorded and reported.

use std::path::PathBuf;

/// What stops a run.
#[derive(Debug, thiserror::Error)]
pub enum SearchError {
    /// A setting is invalid.
    #[error("{field}: {reason}")]
    Config {
        /// The field (or file) at fault.
        field: String,
        /// Why.
        reason: String,
    },
    /// A file of the run could not be read or written.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The run store failed.
    #[error("run store {}: {reason}", path.display())]
    Store {
        /// The database file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The LLM could not be asked at all (every sample of a request failed).
    #[error("LLM: {0}")]
    Llm(String),
    /// Evaluating a trained policy failed.
    #[error("evaluation of {}: {reason}", policy.display())]
    Eval {
        /// The policy.
        policy: PathBuf,
        /// Why.
        reason: String,
    },
    /// A robot, task or training setting failed to load.
    #[error("{0}")]
    Setup(String),
}

/// Attaches a path to an I/O error.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> SearchError + '_ {
    move |e| SearchError::Io {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}
