//! The reward interface of stride. A reward is `fn compute_reward(s: &State, p: &Progress,
//! t: &mut Terms) -> f64`: it reads the robot's [`State`](stride_sim::State) after a control step and
//! the training [`Progress`], records each named component in [`Terms`], and returns the total.
//! The hand-written reference rewards in `rewards/` (human, sparse) use exactly this interface.
//!
//! ```
//! use stride_reward::{Progress, Reward, Terms, HUMAN};
//! let mut t = Terms::EMPTY;
//! let r = HUMAN.evaluate(&stride_sim::State::ZERO, &Progress::START, &mut t);
//! assert!(r.is_finite() && t.len() > 5);
//! ```
#![warn(missing_docs)]

mod check;
pub mod child;
mod compile;
mod extract;
mod failure;
pub mod fsview;
mod guard;
pub mod helpers;
mod loader;
pub mod prelude;
pub mod probe;
mod progress;
mod reward;
pub mod sandbox;
mod smoke;
mod terms;
mod validate;
mod worker;

pub use check::{Checker, Verdict, WorkerAnswer, smoke_limits};
pub use compile::{CompiledReward, Compiler, candidate_diagnostics, default_cache_dir};
pub use extract::extract_reward;
pub use failure::{Failure, FailureClass};
pub use guard::{GuardedReward, HANG_LIMIT, SLOW_LIMIT_US};
pub use loader::{LoadedReward, Panicked};
pub use progress::Progress;
pub use reward::{BuiltinReward, HUMAN, Reward, RewardFn, SPARSE, builtin};
pub use smoke::{SmokeReport, smoke_states, smoke_test};
pub use terms::{MAX_TERM_NAME, MAX_TERMS, Terms};
pub use validate::{
    ALLOWED_ATTRIBUTES, ALLOWED_METHODS, ENTRY_SIGNATURE, MAX_ARRAY_LEN, MAX_NESTING,
    MAX_SOURCE_BYTES, Violation, is_allowed_method, rules_text, validate, violations,
};
pub use worker::run_smoke;
