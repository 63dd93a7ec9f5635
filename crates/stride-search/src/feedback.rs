//! The reflection: what training with a reward did, read from its `metrics.jsonl` (the source
//! of truth of every training), and the texts STRIDE and Eureka send back to the LLM.

mod stats;
mod text;

pub use stats::{MAX_METRICS_BYTES, MAX_PLAUSIBLE_SPEED, TrainingStats, pearson};
pub use text::{
    FailedCandidate, TRIED_ANALYSIS_CHARS, TriedCandidate, analysis_excerpt, balance,
    eureka_feedback, reading, stride_feedback,
};

#[cfg(test)]
mod tests;
