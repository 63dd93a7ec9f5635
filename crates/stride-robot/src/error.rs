//! The one error type of this crate: every variant names the file and says what is wrong in it.

use std::path::PathBuf;

/// Why a robot could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A file could not be read at all.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The URDF is not well-formed XML.
    #[error("{path}: not well-formed XML: {message}")]
    Xml {
        /// The file.
        path: PathBuf,
        /// The XML parser's message, with line and column.
        message: String,
    },
    /// The URDF is XML but an element is missing, malformed or unsupported.
    #[error("{path}: line {line}: <{element}>: {reason}")]
    Urdf {
        /// The file.
        path: PathBuf,
        /// 1-based line of the offending element.
        line: u32,
        /// The element's tag name.
        element: String,
        /// What is wrong, and what would be accepted.
        reason: String,
    },
    /// `robot.toml` is not valid TOML or has a wrong field.
    #[error("{path}: {message}")]
    Config {
        /// The file.
        path: PathBuf,
        /// Which field and why (TOML parser messages carry line and column).
        message: String,
    },
}
