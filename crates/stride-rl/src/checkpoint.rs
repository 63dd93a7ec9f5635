//! Checkpoints: everything needed to act again — network shapes and parameters, the observation
//! normaliser, and the robot and simulation settings the policy was trained with.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use stride_sim::SimConfig;

use crate::config::TrainConfig;
use crate::error::RlError;
use crate::normalizer::Normalizer;
use crate::policy::ActorCritic;

/// File name of the policy inside a training output folder.
pub const POLICY_FILE: &str = "policy.json";

/// Folder of the periodic checkpoints inside a training output folder.
pub const CHECKPOINT_DIR: &str = "checkpoints";

/// The checkpoint a training in `out` saved after `iteration` iterations.
pub fn checkpoint_path(out: &std::path::Path, iteration: u64) -> std::path::PathBuf {
    out.join(CHECKPOINT_DIR)
        .join(format!("iter_{iteration:06}.json"))
}

/// The iteration of a checkpoint file name (`iter_NNNNNN.json`), if it is one.
pub fn checkpoint_iteration(path: &std::path::Path) -> Option<u64> {
    path.file_stem()?
        .to_str()?
        .strip_prefix("iter_")?
        .parse()
        .ok()
}

/// A saved policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Format version.
    pub version: u32,
    /// Network shapes.
    pub shape: ActorCritic,
    /// Parameters `[actor | log_std | critic]`.
    pub params: Vec<f32>,
    /// Observation statistics.
    pub normalizer: Normalizer,
    /// Training iteration.
    pub iteration: u64,
    /// Environment steps trained.
    pub env_steps: u64,
    /// Robot folder (`None` = the built-in humanoid16).
    pub robot: Option<PathBuf>,
    /// Simulation settings of training.
    pub sim: SimConfig,
    /// Training settings.
    pub train: TrainConfig,
    /// Name of the reward trained on.
    pub reward: String,
}

/// Largest policy file [`Checkpoint::load`] reads (the default networks take about 1 MB).
pub const MAX_CHECKPOINT_BYTES: u64 = 256 << 20;

impl Checkpoint {
    /// Writes the checkpoint as JSON (atomically: temp file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), RlError> {
        let err = |e: String| RlError::Checkpoint {
            path: path.to_path_buf(),
            reason: e,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        }
        let tmp = path.with_extension("json.tmp");
        let text = serde_json::to_vec(self).map_err(|e| err(e.to_string()))?;
        std::fs::write(&tmp, text).map_err(|e| err(e.to_string()))?;
        std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
    }

    /// Reads a checkpoint file, or `DIR/policy.json` when given a folder, and checks its shapes.
    pub fn load(path: &Path) -> Result<Checkpoint, RlError> {
        let file = if path.is_dir() {
            path.join(POLICY_FILE)
        } else {
            path.to_path_buf()
        };
        let err = |e: String| RlError::Checkpoint {
            path: file.clone(),
            reason: e,
        };
        // A policy is written by a worker that ran candidate code: read it as bounded data.
        let size = std::fs::metadata(&file)
            .map_err(|e| err(format!("cannot read: {e}")))?
            .len();
        if size > MAX_CHECKPOINT_BYTES {
            return Err(err(format!(
                "{size} bytes, more than the {MAX_CHECKPOINT_BYTES} a policy may have"
            )));
        }
        let text = std::fs::read(&file).map_err(|e| err(format!("cannot read: {e}")))?;
        let c: Checkpoint =
            serde_json::from_slice(&text).map_err(|e| err(format!("not a stride policy: {e}")))?;
        if c.params.len() != c.shape.num_params() {
            return Err(err(format!(
                "{} parameters, the shapes need {}",
                c.params.len(),
                c.shape.num_params()
            )));
        }
        if c.params.iter().any(|p| !p.is_finite())
            || c.normalizer
                .mean
                .iter()
                .chain(&c.normalizer.var)
                .any(|v| !v.is_finite())
        {
            return Err(err("non-finite weights or normaliser statistics".into()));
        }
        if c.normalizer.mean.len() != c.shape.num_obs()
            || c.normalizer.var.len() != c.shape.num_obs()
        {
            return Err(err(
                "normaliser size does not match the observation size".into()
            ));
        }
        if c.params.iter().any(|p| !p.is_finite()) {
            return Err(err("contains non-finite parameters".into()));
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_names_round_trip() {
        let p = checkpoint_path(std::path::Path::new("out"), 1300);
        assert_eq!(p, std::path::Path::new("out/checkpoints/iter_001300.json"));
        assert_eq!(checkpoint_iteration(&p), Some(1300));
        assert_eq!(
            checkpoint_iteration(std::path::Path::new("out/policy.json")),
            None
        );
    }
}
