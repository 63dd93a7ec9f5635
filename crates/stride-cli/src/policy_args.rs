//! The arguments that pick a saved policy and what it acts on, shared by `eval`, `render` and
//! `play`, resolved once.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use stride_rl::Checkpoint;
use stride_robot::RobotSpec;
use stride_sim::TerrainKind;

/// A policy on a terrain.
#[derive(Debug, Args)]
pub struct PolicyArgs {
    /// Training output folder (or a checkpoint file).
    #[arg(long, value_name = "DIR")]
    policy: PathBuf,
    /// Terrain: flat, wave or random-uniform.
    #[arg(long, default_value = "flat")]
    terrain: String,
    /// Terrain difficulty level (0 = easiest).
    #[arg(long, default_value_t = 0)]
    pub level: u32,
    /// Forward speed command [m/s] (default: the top of the training command range).
    #[arg(long)]
    command: Option<f64>,
    /// Seed of the initial states.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// [`PolicyArgs`] read and checked.
pub struct Policy {
    /// The checkpoint.
    pub ckpt: Checkpoint,
    /// Its robot.
    pub spec: RobotSpec,
    /// The terrain to act on.
    pub terrain: TerrainKind,
    /// The forward command \[m/s\].
    pub command: f64,
}

impl PolicyArgs {
    /// Loads the checkpoint and its robot and parses the terrain.
    pub fn load(&self) -> Result<Policy> {
        let ckpt = Checkpoint::load(&self.policy)?;
        let spec = crate::train_cmd::robot(ckpt.robot.as_ref())?;
        let command = self.command.unwrap_or(ckpt.sim.command.lin_vel_x[1]);
        Ok(Policy {
            terrain: self.terrain.parse()?,
            command,
            spec,
            ckpt,
        })
    }
}
