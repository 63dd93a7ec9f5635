//! The failure taxonomy used everywhere a candidate reward can fail, each with a short message fit
//! to send back to an LLM.

use serde::{Deserialize, Serialize};

/// Where in the pipeline a candidate failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureClass {
    /// No reward function could be extracted from the reply.
    Extract,
    /// The static validator rejected the source.
    Validate,
    /// rustc rejected it (or ran out of time or memory).
    Compile,
    /// The compiled library could not be loaded or lacks the entry point.
    Load,
    /// The reward returned NaN, ±∞ or absurdly large values on real states.
    SmokeNonFinite,
    /// The reward panicked on real states.
    SmokePanic,
    /// The reward took too long on real states (or crashed the evaluating process).
    SmokeTimeout,
    /// Training diverged (non-finite losses or parameters).
    TrainDiverged,
    /// The training process crashed.
    TrainCrashed,
    /// Training ran past its wall-clock limit.
    TrainTimedOut,
    /// Training ran out of memory.
    TrainOutOfMemory,
    /// The reward returned NaN or ±∞ (in its total or one term) on a state reached in training.
    TrainNonFinite,
    /// The reward panicked on a state reached in training.
    TrainPanic,
    /// A reward call hung, or calls took far too long on average, in training.
    TrainRewardSlow,
    /// The training job was cancelled or pre-empted before it finished (by a person or by the
    /// cluster's scheduler).
    TrainCancelled,
    /// The LLM gave no reply for this sample (every retry failed).
    Llm,
}

impl FailureClass {
    /// The stable name used in JSON and the run store.
    pub fn name(self) -> &'static str {
        match self {
            FailureClass::Extract => "extract",
            FailureClass::Validate => "validate",
            FailureClass::Compile => "compile",
            FailureClass::Load => "load",
            FailureClass::SmokeNonFinite => "smoke_non_finite",
            FailureClass::SmokePanic => "smoke_panic",
            FailureClass::SmokeTimeout => "smoke_timeout",
            FailureClass::TrainDiverged => "train_diverged",
            FailureClass::TrainCrashed => "train_crashed",
            FailureClass::TrainTimedOut => "train_timed_out",
            FailureClass::TrainOutOfMemory => "train_out_of_memory",
            FailureClass::TrainNonFinite => "train_non_finite",
            FailureClass::TrainPanic => "train_panic",
            FailureClass::TrainRewardSlow => "train_reward_slow",
            FailureClass::TrainCancelled => "train_cancelled",
            FailureClass::Llm => "llm",
        }
    }
}

impl std::fmt::Display for FailureClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A failed candidate: the class and a message an LLM can act on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("{} error: {message}", class.name())]
pub struct Failure {
    /// Where it failed.
    pub class: FailureClass,
    /// What went wrong, trimmed to what the LLM needs.
    pub message: String,
}

impl Failure {
    /// A failure of `class` with `message`.
    pub fn new(class: FailureClass, message: impl Into<String>) -> Failure {
        Failure {
            class,
            message: message.into(),
        }
    }
}
