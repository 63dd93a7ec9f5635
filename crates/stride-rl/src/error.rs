//! Errors of the RL crate.

/// Why training or evaluation could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RlError {
    /// A hyper-parameter is out of range or not finite.
    #[error("train config: `{field}`: {reason}")]
    Config {
        /// Dotted field name.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The environment could not be built.
    #[error(transparent)]
    Sim(#[from] stride_sim::SimError),
    /// Training produced non-finite losses or parameters.
    #[error("training diverged at iteration {iteration}: {what} became non-finite")]
    Diverged {
        /// Iteration at which it was detected.
        iteration: u64,
        /// What became non-finite.
        what: String,
    },
    /// A checkpoint could not be read or written.
    #[error("{path}: {reason}")]
    Checkpoint {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// An exported model could not be written.
    #[error("{path}: {reason}")]
    Export {
        /// The output file.
        path: std::path::PathBuf,
        /// What went wrong.
        reason: String,
    },
}
