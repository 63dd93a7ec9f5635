//! How far training has come, passed to every reward call so a reward can weight its terms by
//! learning stage (for example, stress balance first and speed later).
//!
//! Self-contained on purpose: compiled into the trainer and into every reward candidate.

/// Training progress at the moment of the reward call.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Fraction of the training budget used, from 0 (start) to 1 (end).
    pub fraction: f64,
    /// Share of the episodes finished in the last training iteration that succeeded (0 to 1).
    pub success_rate: f64,
    /// Training iteration (0-based).
    pub iteration: u32,
}

impl Progress {
    /// The start of training.
    pub const START: Progress = Progress {
        fraction: 0.0,
        success_rate: 0.0,
        iteration: 0,
    };
}
