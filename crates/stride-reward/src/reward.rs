//! The [`Reward`] trait every reward implements, and the built-in reference rewards.

use stride_sim::State;

use crate::progress::Progress;
use crate::terms::Terms;

/// A reward function: a pure function of the state after a control step and the training progress.
pub trait Reward: Send + Sync {
    /// Short name for logs and reports.
    fn name(&self) -> &str;
    /// Total reward of this step; records each component in `terms` (cleared by the caller).
    fn evaluate(&self, state: &State, progress: &Progress, terms: &mut Terms) -> f64;
}

/// The signature reward source files define: `fn compute_reward(s, p, t) -> f64`.
pub type RewardFn = fn(&State, &Progress, &mut Terms) -> f64;

/// A reward compiled into stride from a source file under `rewards/`.
#[derive(Debug, Clone, Copy)]
pub struct BuiltinReward {
    name: &'static str,
    source: &'static str,
    f: RewardFn,
}

impl BuiltinReward {
    /// Its source text.
    pub fn source(&self) -> &'static str {
        self.source
    }
}

impl Reward for BuiltinReward {
    fn name(&self) -> &str {
        self.name
    }
    fn evaluate(&self, state: &State, progress: &Progress, terms: &mut Terms) -> f64 {
        (self.f)(state, progress, terms)
    }
}

/// Everything a reward source file sees, as the LLM's candidates will: `State`, `Progress`,
/// `Terms` and the helpers.
macro_rules! reward_module {
    ($name:ident, $path:literal) => {
        // Reward code writes every weight explicitly, `-1.0 * x` included, so it reads as a table.
        #[allow(clippy::neg_multiply)]
        mod $name {
            #[allow(unused_imports)]
            use crate::helpers::*;
            #[allow(unused_imports)]
            use crate::progress::Progress;
            #[allow(unused_imports)]
            use crate::terms::Terms;
            #[allow(unused_imports)]
            use stride_sim::state::*;
            include!($path);
            pub const SOURCE: &str = include_str!($path);
        }
    };
}

reward_module!(human, "../../../rewards/human.rs");
reward_module!(sparse, "../../../rewards/sparse.rs");

/// The human-written locomotion reward (`rewards/human.rs`).
pub const HUMAN: BuiltinReward = BuiltinReward {
    name: "human",
    source: human::SOURCE,
    f: human::compute_reward,
};
/// The sparse forward-progress reward (`rewards/sparse.rs`).
pub const SPARSE: BuiltinReward = BuiltinReward {
    name: "sparse",
    source: sparse::SOURCE,
    f: sparse::compute_reward,
};

/// A built-in reward by name (`human` or `sparse`).
pub fn builtin(name: &str) -> Option<BuiltinReward> {
    match name {
        "human" => Some(HUMAN),
        "sparse" => Some(SPARSE),
        _ => None,
    }
}
