//! Humanoid locomotion environments on MuJoCo: the robot from a URDF, terrains from a seed, PD
//! position control at 50 Hz over 200 Hz physics, and the [`State`] that reward functions read.
//!
//! ```no_run
//! use stride_sim::{SimConfig, SimModel, TerrainKind, VecEnv};
//! let mut sim = SimConfig::default();
//! sim.terrain.kind = TerrainKind::Wave;
//! let model = SimModel::new(stride_robot::RobotSpec::humanoid16(), sim).unwrap();
//! let mut envs = VecEnv::new(model.clone(), 64, 2, 7).unwrap();
//! let actions = vec![0.0; envs.len() * model.num_actions()];
//! envs.step(&actions).unwrap();
//! assert_eq!(envs.observations().len(), 64 * model.num_observations());
//! ```
#![warn(missing_docs)]

pub mod bench;
mod config;
mod env;
mod error;
mod mjcf;
mod model;
pub mod obs;
mod recording;
pub mod state;
mod terrain;
mod vec_env;

pub use config::{CommandConfig, ResetConfig, SimConfig, TerminationConfig};
pub use env::{Env, EpisodeSummary, StepOutcome};
pub use error::SimError;
pub use mjcf::build_mjcf;
pub use model::SimModel;
pub use recording::{Frame, Recording};
pub use state::State;
pub use terrain::{RandomUniformConfig, Terrain, TerrainConfig, TerrainKind, WaveConfig};
pub use vec_env::{VecEnv, env_seed};

/// The source of `state.rs`, verbatim: what the LLM is shown and what reward candidates compile.
pub const STATE_SOURCE: &str = include_str!("state.rs");
