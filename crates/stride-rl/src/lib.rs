//! PPO for stride, written to be read: a hand-written MLP with backprop and Adam (fast on CPU at
//! these sizes, see shared/research/nn.md), a Gaussian actor with state-independent log-std and a
//! separate critic, a running observation normaliser, GAE with time-out bootstrapping, the clipped
//! surrogate with value clipping, entropy bonus, global gradient clipping and a KL-adaptive learning
//! rate — every hyper-parameter in [`PpoConfig`] with rsl_rl-like defaults.
//!
//! ```no_run
//! use stride_rl::{train, TrainConfig, TrainObserver, TrainSetup, IterationMetrics};
//! struct Print;
//! impl TrainObserver for Print {
//!     fn on_iteration(&mut self, m: &IterationMetrics) -> Result<(), String> {
//!         println!("{} {:.3}", m.iteration, m.fitness.mean_speed);
//!         Ok(())
//!     }
//! }
//! let setup = TrainSetup {
//!     spec: stride_robot::RobotSpec::humanoid16(),
//!     robot_dir: None,
//!     sim: stride_sim::SimConfig::default(),
//!     train: TrainConfig { total_steps: 100_000, ..TrainConfig::default() },
//!     out: "runs/demo".into(),
//! };
//! train(&setup, &stride_reward::HUMAN, &mut Print).unwrap();
//! ```
#![warn(missing_docs)]

mod act;
pub mod activation;
mod adam;
pub mod bench;
mod checkpoint;
mod collect;
mod config;
mod curriculum;
mod error;
mod eval;
pub mod fitness;
mod gae;
pub mod logs;
pub mod loss;
mod mirror;
pub mod mlp;
mod normalizer;
mod onnx;
mod policy;
mod ppo;
mod train;
mod walk;

pub use act::DeterministicPolicy;
pub use adam::{Adam, clip_grad_norm};
pub use checkpoint::{
    CHECKPOINT_DIR, Checkpoint, POLICY_FILE, checkpoint_iteration, checkpoint_path,
};
pub use config::{ClipAnchor, LrSchedule, Pipeline, PpoConfig, TrainConfig};
pub use curriculum::{Curriculum, CurriculumConfig};
pub use error::RlError;
pub use eval::{EvalConfig, EvalResult, evaluate, policy_model};
pub use gae::compute_gae;
pub use logs::{EventWriter, JsonlWriter, LogError, METRICS_FILE, TrainLogs};
pub use mirror::Mirror;
pub use normalizer::Normalizer;
pub use onnx::{
    ONNX_INPUT, ONNX_IR_VERSION, ONNX_OPSET, ONNX_OUTPUT, export_onnx, onnx_metadata, onnx_model,
};
pub use policy::{ActorCritic, CpuPolicy, PolicyNet};
pub use ppo::{Behaviour, MAX_IMPORTANCE_WEIGHT, Ppo, RolloutBuffer, UpdateStats};
pub use train::{Flow, IterationMetrics, TrainObserver, TrainSetup, TrainSummary, train};
pub use walk::{WalkCheck, WalkCriterion, WalkResult, walk_bench};
