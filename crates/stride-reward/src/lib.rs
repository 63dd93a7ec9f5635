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

pub mod helpers;
mod progress;
mod reward;
mod terms;

pub use progress::Progress;
pub use reward::{BuiltinReward, HUMAN, Reward, RewardFn, SPARSE, builtin};
pub use terms::{MAX_TERM_NAME, MAX_TERMS, Terms};
