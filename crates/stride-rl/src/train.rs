//! The training loop: collect a rollout on the vectorised environments, update with PPO —
//! one after the other, or the update of the last rollout overlapped with the collection of the
//! next ([`Pipeline`]) — report, checkpoint.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use stride_reward::{Progress, Reward};
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, SimModel, VecEnv};

use crate::checkpoint::{Checkpoint, POLICY_FILE, checkpoint_path};
use crate::collect::Collector;
use crate::config::{Pipeline, TrainConfig};
use crate::curriculum::Curriculum;
use crate::error::RlError;
use crate::fitness::FitnessStats;
use crate::mirror::Mirror;
use crate::normalizer::Normalizer;
use crate::policy::{ActorCritic, CpuPolicy, PolicyNet};
use crate::ppo::{Behaviour, Ppo, RolloutBuffer, UpdateStats};

/// What one iteration did, as logged to metrics.jsonl and TensorBoard, and read back from them
/// with this same type (every field required: a renamed field is an error, never a silent 0).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct IterationMetrics {
    /// Iteration (0-based).
    pub iteration: u64,
    /// Environment steps so far.
    pub env_steps: u64,
    /// Wall time since the start \[s\].
    pub elapsed_s: f64,
    /// Environment steps per second of this iteration (collection + update).
    pub fps: f64,
    /// Share of this iteration spent collecting the rollout.
    pub collect_share: f64,
    /// Mean per-step value of each reward term (a non-finite mean is written as `null` and read
    /// back as NaN).
    #[serde(deserialize_with = "terms_with_nan")]
    pub reward_terms: BTreeMap<String, f64>,
    /// Mean per-step total reward.
    pub reward: f64,
    /// Reward evaluations that returned a non-finite value (replaced by 0).
    pub nonfinite_rewards: u64,
    /// Episodes that ended in this iteration, with their fitness.
    #[serde(flatten)]
    pub fitness: FitnessStats,
    /// PPO diagnostics.
    #[serde(flatten)]
    pub update: UpdateStats,
    /// Fraction of the budget used.
    pub progress: f64,
    /// Upper end of the forward command range this iteration \[m/s\].
    pub command_max: f64,
    /// Mean terrain level of the environments.
    pub terrain_level: f64,
    /// Pearson correlation between the trained reward and the built-in human reward over this
    /// iteration's steps (only with `human_reference`).
    pub human_corr: Option<f64>,
}

/// Reads reward terms whose non-finite values serde_json wrote as `null`.
fn terms_with_nan<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<String, f64>, D::Error> {
    let m: BTreeMap<String, Option<f64>> = Deserialize::deserialize(d)?;
    Ok(m.into_iter()
        .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
        .collect())
}

/// Receives every iteration's metrics (the CLI writes JSONL, TensorBoard and a progress bar).
pub trait TrainObserver {
    /// Called after each iteration; an error stops training.
    fn on_iteration(&mut self, m: &IterationMetrics) -> Result<(), String>;

    /// Called after each periodic checkpoint is written to `path` (after `iteration`
    /// iterations); [`Flow::Stop`] ends training there, as if its budget were spent. An error
    /// stops training. By default, training goes on.
    fn on_checkpoint(&mut self, iteration: u64, path: &std::path::Path) -> Result<Flow, String> {
        let _ = (iteration, path);
        Ok(Flow::Continue)
    }
}

/// Whether training goes on after a checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep training.
    Continue,
    /// Stop here (the final policy is written as usual).
    Stop,
}

/// Where to write checkpoints and what the robot is.
#[derive(Debug, Clone)]
pub struct TrainSetup {
    /// The robot.
    pub spec: RobotSpec,
    /// Its folder (recorded in checkpoints; `None` = built-in).
    pub robot_dir: Option<PathBuf>,
    /// Simulation settings.
    pub sim: SimConfig,
    /// Training settings.
    pub train: TrainConfig,
    /// Output folder: `policy.json` and `checkpoints/`.
    pub out: PathBuf,
}

/// The result of a finished training.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    /// Iterations run.
    pub iterations: u64,
    /// Environment steps.
    pub env_steps: u64,
    /// Wall time \[s\].
    pub elapsed_s: f64,
    /// Metrics of the last iteration.
    pub last: Option<IterationMetrics>,
    /// Path of the final policy.
    pub policy: PathBuf,
    /// Whether the wall-time guard (`max_minutes`) ended training before `total_steps`.
    pub stopped_by_time: bool,
}

/// Trains a policy on `reward` until the step or time budget is spent.
pub fn train(
    setup: &TrainSetup,
    reward: &dyn Reward,
    observer: &mut dyn TrainObserver,
) -> Result<TrainSummary, RlError> {
    let cfg = &setup.train;
    cfg.validate()?;
    let p = &cfg.ppo;
    let model: Arc<SimModel> = SimModel::new(setup.spec.clone(), setup.sim.clone())?;
    let mut venv = VecEnv::new(model.clone(), p.num_envs, cfg.threads, cfg.seed)?;
    let (no, na, ne) = (model.num_observations(), model.num_actions(), p.num_envs);
    let batch = (ne * p.num_steps) as u64;
    let shape = ActorCritic::new(no, na, &p.actor_hidden, &p.critic_hidden);
    let mut rng = Pcg64::seed_from_u64(cfg.seed ^ 0x5EED_0FAC_7000);
    let params = shape.init(p.init_noise_std, &mut rng);
    // Overlapped: the acting copy of the network holds the parameters of the previous update
    // while the learner computes the next ones, and the learner shuffles from its own stream so
    // the result does not depend on which side finishes first.
    let mut actor = (cfg.pipeline == Pipeline::Overlapped)
        .then(|| CpuPolicy::new(shape.clone(), params.clone(), 1));
    let mut learner_rng = Pcg64::seed_from_u64(cfg.seed ^ 0x5EED_0FAC_7001);
    let mut ppo = Ppo::new(
        p.clone(),
        Box::new(CpuPolicy::new(shape.clone(), params, cfg.threads)),
    )
    .with_behaviour(match cfg.pipeline {
        Pipeline::Sequential => Behaviour::Current,
        Pipeline::Overlapped => Behaviour::OneUpdateBehind,
    });
    let mirror = if p.mirror_augmentation {
        let m = Mirror::of(&setup.spec)?;
        ppo = ppo.with_mirror(m.clone());
        Some(m.obs)
    } else {
        None
    };
    let curriculum = cfg
        .curriculum
        .clone()
        .map(|c| Curriculum::new(c, &mut venv));
    let mut col = Collector::new(
        venv,
        curriculum,
        reward,
        cfg.human_reference,
        p.obs_clip,
        mirror,
    );
    // `pending`: the overlapped pipeline's last rollout, learned from during the next collection.
    let (mut buf, mut pending) = (RolloutBuffer::default(), RolloutBuffer::default());
    let mut pending_values: Option<Vec<f32>> = None;
    let start = Instant::now();
    let (mut env_steps, mut iteration) = (0u64, 0u64);
    let mut success_rate = 0.0;
    let mut last: Option<IterationMetrics> = None;
    let episode_length = model.sim.episode_length;
    let save = |ppo: &Ppo, norm: &Normalizer, iteration: u64, env_steps: u64, path: PathBuf| {
        Checkpoint {
            version: 1,
            shape: shape.clone(),
            params: ppo.net.params().to_vec(),
            normalizer: norm.clone(),
            iteration,
            env_steps,
            robot: setup.robot_dir.clone(),
            sim: setup.sim.clone(),
            train: cfg.clone(),
            reward: reward.name().to_string(),
        }
        .save(&path)
    };
    // Progress is counted in steps only, so what the reward sees (`p.fraction`) and when training
    // ends are the same on any machine; the wall-time guard only stops a training that would
    // otherwise overrun, and says so (`stopped_by_time`).
    let progress_of = |steps: u64| (steps as f64 / cfg.total_steps as f64).min(1.0);
    let mut stopped_by_time = false;
    loop {
        let fraction = progress_of(env_steps);
        if fraction >= 1.0 {
            break;
        }
        if cfg
            .max_minutes
            .is_some_and(|m| start.elapsed().as_secs_f64() >= m * 60.0)
        {
            stopped_by_time = true;
            break;
        }
        let t_iter = Instant::now();
        if let (Some(c), Some(l)) = (&mut col.curriculum, &last) {
            c.advance(&l.fitness, &mut col.venv);
        }
        let progress = Progress {
            fraction,
            success_rate,
            iteration: iteration as u32,
        };
        let (rollout, update, t_collect) = match &mut actor {
            None => {
                let rollout = col.collect(p, ppo.net.as_mut(), &progress, &mut buf, &mut rng)?;
                let t_collect = t_iter.elapsed().as_secs_f64();
                ppo.set_progress(fraction);
                let update = ppo.update(&mut buf, &rollout.last_values, &mut rng);
                (rollout, Some(update), t_collect)
            }
            Some(actor) => {
                actor.params_mut().copy_from_slice(ppo.net.params());
                // The pending rollout began one rollout before this one.
                ppo.set_progress(progress_of(env_steps.saturating_sub(batch)));
                let learn = pending_values.take();
                let (rollout, update, t_collect) = std::thread::scope(|s| {
                    let learner = learn.map(|values| {
                        let (ppo, pending, rng) = (&mut ppo, &mut pending, &mut learner_rng);
                        s.spawn(move || ppo.update(pending, &values, rng))
                    });
                    let rollout = col.collect(p, actor, &progress, &mut buf, &mut rng);
                    let t_collect = t_iter.elapsed().as_secs_f64();
                    let update =
                        learner.map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
                    (rollout, update, t_collect)
                });
                let rollout = rollout?;
                std::mem::swap(&mut buf, &mut pending);
                pending_values = Some(rollout.last_values.clone());
                (rollout, update, t_collect)
            }
        };
        if let Some(u) = &update {
            check_finite(u, &ppo, iteration)?;
        }
        env_steps += batch;
        let elapsed = t_iter.elapsed().as_secs_f64();
        let fitness = FitnessStats::of(&rollout.episodes, episode_length, cfg.target_speed);
        if fitness.episodes > 0 {
            success_rate = fitness.success_rate;
        }
        let m = IterationMetrics {
            iteration,
            env_steps,
            elapsed_s: start.elapsed().as_secs_f64(),
            fps: batch as f64 / elapsed,
            collect_share: t_collect / elapsed,
            reward: rollout.mean_reward,
            reward_terms: rollout.terms,
            nonfinite_rewards: rollout.nonfinite,
            fitness,
            // The overlapped pipeline's first iteration has nothing to learn from yet.
            update: update.unwrap_or(UpdateStats {
                learning_rate: ppo.learning_rate() as f64,
                ..UpdateStats::default()
            }),
            progress: progress_of(env_steps),
            command_max: match &col.curriculum {
                Some(c) => c.range()[1],
                None => model.sim.command.lin_vel_x[1],
            },
            terrain_level: Curriculum::mean_level(&col.venv),
            human_corr: rollout.human_corr,
        };
        observer.on_iteration(&m).map_err(|e| RlError::Checkpoint {
            path: setup.out.clone(),
            reason: e,
        })?;
        iteration += 1;
        last = Some(m);
        if iteration % cfg.checkpoint_every == 0 {
            let path = checkpoint_path(&setup.out, iteration);
            save(&ppo, &col.norm, iteration, env_steps, path.clone())?;
            let flow =
                observer
                    .on_checkpoint(iteration, &path)
                    .map_err(|e| RlError::Checkpoint {
                        path: path.clone(),
                        reason: e,
                    })?;
            if flow == Flow::Stop {
                break;
            }
        }
    }
    if let Some(values) = pending_values.take() {
        // The overlapped pipeline's last rollout has not been learned from yet.
        ppo.set_progress(progress_of(env_steps.saturating_sub(batch)));
        let update = ppo.update(&mut pending, &values, &mut learner_rng);
        check_finite(&update, &ppo, iteration)?;
    }
    let policy = setup.out.join(POLICY_FILE);
    save(&ppo, &col.norm, iteration, env_steps, policy.clone())?;
    Ok(TrainSummary {
        iterations: iteration,
        env_steps,
        elapsed_s: start.elapsed().as_secs_f64(),
        last,
        policy,
        stopped_by_time,
    })
}

/// Stops a training whose update produced a non-finite loss or parameters, naming what.
fn check_finite(update: &UpdateStats, ppo: &Ppo, iteration: u64) -> Result<(), RlError> {
    let no_finite_gradient = update.applied_minibatches == 0 && update.skipped_minibatches > 0;
    if no_finite_gradient
        || !update.loss.loss.is_finite()
        || ppo.net.params().iter().any(|p| !p.is_finite())
    {
        let what = if no_finite_gradient {
            "every gradient (the rewards overflow 32-bit floats)"
        } else if update.loss.loss.is_finite() {
            "the network parameters"
        } else {
            "the loss"
        };
        return Err(RlError::Diverged {
            iteration,
            what: what.into(),
        });
    }
    Ok(())
}
