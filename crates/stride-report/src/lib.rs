//! Outputs of stride runs: JSON-lines metrics (the source of truth) and TensorBoard event files.
#![warn(missing_docs)]

mod jsonl;
mod tensorboard;

pub use jsonl::JsonlWriter;
pub use tensorboard::{EventWriter, masked_crc};

/// An output file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct ReportError {
    /// The file.
    pub path: std::path::PathBuf,
    /// What the OS said.
    pub source: std::io::Error,
}

impl ReportError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> ReportError {
        ReportError {
            path: path.to_path_buf(),
            source,
        }
    }
}
