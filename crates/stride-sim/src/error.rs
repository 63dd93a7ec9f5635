//! Errors of the simulator crate.

/// Why an environment could not be built or configured.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The robot folder is invalid.
    #[error(transparent)]
    Robot(#[from] stride_robot::RobotError),
    /// A configuration value is out of range.
    #[error("sim config: `{field}`: {reason}")]
    Config {
        /// Dotted field path, e.g. `terrain.wave.amplitude`.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A terrain name that is not flat, wave or random-uniform.
    #[error("unknown terrain `{0}` (expected one of: flat, wave, random-uniform)")]
    UnknownTerrain(String),
    /// MuJoCo rejected the model generated from the URDF.
    #[error("MuJoCo rejected the model built from robot `{robot}`: {message}")]
    Model {
        /// Robot name.
        robot: String,
        /// MuJoCo's compiler message.
        message: String,
    },
    /// An action slice of the wrong length.
    #[error("expected {expected} action values, got {got}")]
    ActionLength {
        /// Joints × environments.
        expected: usize,
        /// What was passed.
        got: usize,
    },
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
}
