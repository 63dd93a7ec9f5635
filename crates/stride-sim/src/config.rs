//! Simulation settings, legged_gym-style: one struct per concern, each field with its unit and
//! default, `impl Default` matching the docs. [`SimConfig::validate`] is the only way a config
//! reaches the simulator, so a non-finite or out-of-range value is an error naming the field.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::terrain::TerrainConfig;

/// Everything that shapes an environment except the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Physics time step \[s\]. Default 0.005 (200 Hz), legged_gym's rate: with `implicitfast`
    /// (which integrates the PD damping implicitly) and the Newton solver it was stable on all three
    /// terrains at the default gains (shared/research/physics.md); larger steps are not validated.
    pub physics_dt: f64,
    /// Physics steps per control step. Default 4, so the policy acts at 50 Hz, as in legged_gym.
    pub substeps: u32,
    /// Newton solver iterations per physics step. Default 10 (MuJoCo's is 100): physics.md measured
    /// the same cost and stability with 4 on this robot, so 10 only bounds the worst case.
    pub solver_iterations: u32,
    /// Episode length before a time-out \[s\]. Default 20.
    pub episode_length: f64,
    /// Termination on falls.
    pub termination: TerminationConfig,
    /// Randomisation of the initial state at every reset.
    pub reset: ResetConfig,
    /// Velocity commands, sampled at every reset.
    pub command: CommandConfig,
    /// Gait clock period \[s\]. Default 0.8 (1.25 strides per second, 2.5 steps per second).
    pub gait_period: f64,
    /// Terrain shape.
    pub terrain: TerrainConfig,
    /// Sliding friction coefficient between robot and ground. Default 1.0.
    pub friction: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            physics_dt: 0.005,
            substeps: 4,
            solver_iterations: 10,
            episode_length: 20.0,
            termination: TerminationConfig::default(),
            reset: ResetConfig::default(),
            command: CommandConfig::default(),
            gait_period: 0.8,
            terrain: TerrainConfig::default(),
            friction: 1.0,
        }
    }
}

/// When an episode ends as a fall. The height threshold is per robot (`robot.toml: fall_height`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerminationConfig {
    /// Largest torso tilt from upright before the robot counts as fallen \[rad\]. Default 1.0 (57°).
    pub max_tilt: f64,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        TerminationConfig { max_tilt: 1.0 }
    }
}

/// Initial-state noise, drawn uniformly in ±range at each reset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ResetConfig {
    /// Joint angle offset from the default pose \[rad\]. Default 0.1.
    pub joint_pos: f64,
    /// Joint velocity \[rad/s\]. Default 0.1.
    pub joint_vel: f64,
    /// Base linear velocity, each axis \[m/s\]. Default 0.1.
    pub base_lin_vel: f64,
    /// Base angular velocity, each axis \[rad/s\]. Default 0.1.
    pub base_ang_vel: f64,
    /// Base heading \[rad\]. Default 0.1.
    pub yaw: f64,
    /// Spawn position along y within the terrain lane \[m\]. Default 0.5.
    pub lateral: f64,
}

impl Default for ResetConfig {
    fn default() -> Self {
        ResetConfig {
            joint_pos: 0.1,
            joint_vel: 0.1,
            base_lin_vel: 0.1,
            base_ang_vel: 0.1,
            yaw: 0.1,
            lateral: 0.5,
        }
    }
}

/// Velocity command ranges \[min, max\]; a command is drawn uniformly at each reset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CommandConfig {
    /// Forward speed \[m/s\]. Default \[1.0, 1.0\].
    pub lin_vel_x: [f64; 2],
    /// Lateral speed \[m/s\]. Default \[0, 0\].
    pub lin_vel_y: [f64; 2],
    /// Yaw rate \[rad/s\]. Default \[0, 0\].
    pub yaw_rate: [f64; 2],
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig {
            lin_vel_x: [1.0, 1.0],
            lin_vel_y: [0.0, 0.0],
            yaw_rate: [0.0, 0.0],
        }
    }
}

pub(crate) fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(SimError::Config {
            field: field.to_string(),
            reason: format!("{v} is outside [{lo}, {hi}]"),
        })
    }
}

impl SimConfig {
    /// Control time step \[s\].
    pub fn control_dt(&self) -> f64 {
        self.physics_dt * self.substeps as f64
    }

    /// Control steps per episode before a time-out.
    pub fn max_episode_steps(&self) -> u64 {
        (self.episode_length / self.control_dt()).round() as u64
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), SimError> {
        check("physics_dt", self.physics_dt, 1e-4, 0.05)?;
        check("substeps", self.substeps as f64, 1.0, 100.0)?;
        check(
            "solver_iterations",
            self.solver_iterations as f64,
            1.0,
            1000.0,
        )?;
        check(
            "episode_length",
            self.episode_length,
            self.control_dt(),
            3600.0,
        )?;
        check(
            "termination.max_tilt",
            self.termination.max_tilt,
            0.05,
            std::f64::consts::PI,
        )?;
        let r = &self.reset;
        for (f, v) in [
            ("reset.joint_pos", r.joint_pos),
            ("reset.joint_vel", r.joint_vel),
            ("reset.base_lin_vel", r.base_lin_vel),
            ("reset.base_ang_vel", r.base_ang_vel),
            ("reset.yaw", r.yaw),
            ("reset.lateral", r.lateral),
        ] {
            check(f, v, 0.0, 10.0)?;
        }
        let c = &self.command;
        for (f, [lo, hi]) in [
            ("command.lin_vel_x", c.lin_vel_x),
            ("command.lin_vel_y", c.lin_vel_y),
            ("command.yaw_rate", c.yaw_rate),
        ] {
            check(f, lo, -20.0, 20.0)?;
            check(f, hi, lo, 20.0)?;
        }
        check("gait_period", self.gait_period, 0.05, 10.0)?;
        check("friction", self.friction, 0.01, 10.0)?;
        self.terrain.validate()
    }
}
