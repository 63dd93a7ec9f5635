//! Helpers shared by the training tests.

use std::path::Path;

use stride_rl::{TrainConfig, TrainSetup};

/// A tiny humanoid training: 16 environments × 8 steps per iteration, one hidden layer of 32,
/// `iterations` iterations on `threads` threads, a checkpoint every 2, written to `dir`.
pub fn tiny_setup(dir: &Path, threads: usize, iterations: u64) -> TrainSetup {
    let mut train = TrainConfig {
        total_steps: iterations * 16 * 8,
        threads,
        checkpoint_every: 2,
        ..TrainConfig::default()
    };
    train.ppo.num_envs = 16;
    train.ppo.num_steps = 8;
    train.ppo.actor_hidden = vec![32];
    train.ppo.critic_hidden = vec![32];
    TrainSetup {
        spec: stride_robot::RobotSpec::humanoid16(),
        robot_dir: None,
        sim: stride_sim::SimConfig::default(),
        train,
        out: dir.to_path_buf(),
    }
}
