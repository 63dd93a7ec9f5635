//! Rollout recording: the world pose of every body at every control step, enough to replay an
//! episode (in the HTML report, or by setting MuJoCo `qpos` is not needed: poses are absolute).

use serde::{Deserialize, Serialize};

use crate::terrain::TerrainConfig;

/// One control step of one environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Episode number within the recording (0-based).
    pub episode: u32,
    /// Episode time \[s\].
    pub time: f64,
    /// World position of every body (MuJoCo order, world body first) \[m\].
    pub pos: Vec<[f32; 3]>,
    /// World orientation of every body, quaternion (w, x, y, z).
    pub quat: Vec<[f32; 4]>,
}

/// A recorded rollout of one environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    /// Robot name.
    pub robot: String,
    /// Body names, in the order of `Frame::pos`.
    pub bodies: Vec<String>,
    /// Time between frames \[s\].
    pub dt: f64,
    /// The terrain the episode ran on (regenerate it with `Terrain::generate`).
    pub terrain: TerrainConfig,
    /// Frames in time order.
    pub frames: Vec<Frame>,
}
