//! Evaluation of a saved policy: deterministic (mean) actions, one episode per environment, the
//! ground-truth fitness of each, optionally a recorded rollout.

use std::sync::Arc;

use serde::Serialize;
use stride_robot::RobotSpec;
use stride_sim::{EpisodeSummary, Recording, SimConfig, SimModel, TerrainKind, VecEnv};

use crate::act::DeterministicPolicy;
use crate::checkpoint::Checkpoint;
use crate::error::RlError;
use crate::fitness::{FitnessStats, no_fall_speed};

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    /// Terrain (the checkpoint's other sim settings are kept).
    pub terrain: TerrainKind,
    /// Terrain difficulty level.
    pub level: u32,
    /// Episodes (run in parallel, one per environment).
    pub episodes: usize,
    /// Episode length \[s\].
    pub episode_length: f64,
    /// Seed of the initial states.
    pub seed: u64,
    /// Threads.
    pub threads: usize,
    /// Success threshold \[m/s\].
    pub target_speed: f64,
    /// Forward speed command given to the policy \[m/s\] (`None`: the checkpoint's range).
    pub command: Option<f64>,
    /// Record the first episode.
    pub record: bool,
}

/// Evaluation result (`stride eval --json`).
#[derive(Debug, Clone, Serialize)]
pub struct EvalResult {
    /// Terrain name.
    pub terrain: String,
    /// Fitness over the episodes.
    #[serde(flatten)]
    pub fitness: FitnessStats,
    /// Mean speed with a fallen episode counting nothing ([`no_fall_speed`]) \[m/s\].
    pub no_fall_speed: f64,
    /// The recorded first episode.
    #[serde(skip)]
    pub recording: Option<Recording>,
}

/// The simulation a checkpoint's policy acts in: its own settings on `terrain`, with episodes of
/// `episode_length` seconds and, if given, a fixed forward `command` \[m/s\]; checked against the
/// policy's input and output sizes.
pub fn policy_model(
    ckpt: &Checkpoint,
    spec: RobotSpec,
    terrain: TerrainKind,
    episode_length: f64,
    command: Option<f64>,
) -> Result<Arc<SimModel>, RlError> {
    let mut sim: SimConfig = ckpt.sim.clone();
    sim.terrain.kind = terrain;
    sim.terrain.mix.clear();
    sim.episode_length = episode_length;
    if let Some(v) = command {
        sim.command.lin_vel_x = [v, v];
    }
    let model: Arc<SimModel> = SimModel::new(spec, sim)?;
    if model.num_observations() != ckpt.shape.num_obs()
        || model.num_actions() != ckpt.shape.num_actions()
    {
        return Err(RlError::Config {
            field: "policy".into(),
            reason: format!(
                "the policy expects {} observations and {} actions, this robot has {} and {}",
                ckpt.shape.num_obs(),
                ckpt.shape.num_actions(),
                model.num_observations(),
                model.num_actions()
            ),
        });
    }
    Ok(model)
}

/// Evaluates the checkpoint `ckpt` of a policy for the robot `spec`.
pub fn evaluate(
    ckpt: &Checkpoint,
    spec: RobotSpec,
    cfg: &EvalConfig,
) -> Result<EvalResult, RlError> {
    if cfg.episodes == 0 {
        return Err(RlError::Config {
            field: "episodes".into(),
            reason: "must be at least 1".into(),
        });
    }
    let model = policy_model(ckpt, spec, cfg.terrain, cfg.episode_length, cfg.command)?;
    let mut venv = VecEnv::new(model.clone(), cfg.episodes, cfg.threads, cfg.seed)?;
    venv.envs_mut()
        .iter_mut()
        .for_each(|e| e.set_level(cfg.level));
    venv.reset_all();
    if cfg.record {
        venv.envs_mut()[0].start_recording();
    }
    let mut policy = DeterministicPolicy::new(ckpt);
    let n = cfg.episodes;
    let mut done: Vec<Option<EpisodeSummary>> = vec![None; n];
    let mut recording = None;
    while done.iter().any(Option::is_none) {
        let actions = policy.act(venv.observations(), n);
        venv.step(actions)?;
        let finished = venv.finished().to_vec();
        for (i, f) in finished.iter().enumerate() {
            if let (Some(ep), None) = (f, &done[i]) {
                done[i] = Some(*ep);
                if i == 0 && cfg.record {
                    // The automatic reset already began the next episode; keep only the first.
                    recording = venv.envs_mut()[0].take_recording().map(|mut r| {
                        r.frames.retain(|f| f.episode == 0);
                        r
                    });
                }
            }
        }
    }
    let episodes: Vec<EpisodeSummary> = done.into_iter().flatten().collect();
    Ok(EvalResult {
        terrain: cfg.terrain.name().to_string(),
        fitness: FitnessStats::of(&episodes, cfg.episode_length, cfg.target_speed),
        no_fall_speed: no_fall_speed(&episodes, cfg.episode_length),
        recording,
    })
}
