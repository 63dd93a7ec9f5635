//! The training loop: collect a rollout on the vectorised environments (rewards evaluated in the
//! environment threads), update with PPO (gradients on the same threads), report, checkpoint.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use stride_reward::{Progress, Reward, Terms};
use stride_robot::RobotSpec;
use stride_sim::{EpisodeSummary, SimConfig, SimModel, VecEnv};

use crate::checkpoint::{Checkpoint, POLICY_FILE, checkpoint_path};
use crate::config::TrainConfig;
use crate::curriculum::Curriculum;
use crate::error::RlError;
use crate::fitness::FitnessStats;
use crate::loss::gaussian_log_prob;
use crate::mlp::gaussian;
use crate::normalizer::Normalizer;
use crate::policy::{ActorCritic, CpuPolicy};
use crate::ppo::{Ppo, RolloutBuffer, UpdateStats};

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

#[derive(Clone, Default)]
struct Slot {
    reward: f32,
    nonfinite: u64,
    terms: Terms,
    sums: Vec<(String, f64)>,
    reference: Correlation,
}

/// Running sums for a Pearson correlation.
#[derive(Clone, Copy, Default)]
struct Correlation {
    n: f64,
    x: f64,
    y: f64,
    xx: f64,
    yy: f64,
    xy: f64,
}

impl Correlation {
    fn add(&mut self, x: f64, y: f64) {
        self.n += 1.0;
        self.x += x;
        self.y += y;
        self.xx += x * x;
        self.yy += y * y;
        self.xy += x * y;
    }

    fn merge(&mut self, o: &Correlation) {
        self.n += o.n;
        self.x += o.x;
        self.y += o.y;
        self.xx += o.xx;
        self.yy += o.yy;
        self.xy += o.xy;
    }

    fn value(&self) -> Option<f64> {
        let cov = self.xy - self.x * self.y / self.n;
        let vx = self.xx - self.x * self.x / self.n;
        let vy = self.yy - self.y * self.y / self.n;
        let r = cov / (vx * vy).sqrt();
        (self.n > 1.0 && vx > 1e-12 && vy > 1e-12 && r.is_finite()).then_some(r)
    }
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
    let shape = ActorCritic::new(no, na, &p.actor_hidden, &p.critic_hidden);
    let mut rng = Pcg64::seed_from_u64(cfg.seed ^ 0x5EED_0FAC_7000);
    let params = shape.init(p.init_noise_std, &mut rng);
    let mut ppo = Ppo::new(
        p.clone(),
        Box::new(CpuPolicy::new(shape.clone(), params, cfg.threads)),
    );
    let mut norm = Normalizer::new(no, p.obs_clip);
    let mut buf = RolloutBuffer::default();
    let mut slots = vec![Slot::default(); ne];
    let (mut obs, mut mean, mut value) = (
        vec![0.0f32; ne * no],
        vec![0.0f32; ne * na],
        vec![0.0f32; ne],
    );
    let mut actions = vec![0.0f32; ne * na];
    let mut env_actions = vec![0.0f32; ne * na];
    let start = Instant::now();
    let (mut env_steps, mut iteration) = (0u64, 0u64);
    let mut success_rate = 0.0;
    let mut last: Option<IterationMetrics> = None;
    let episode_length = model.sim.episode_length;
    let mut curriculum = cfg
        .curriculum
        .clone()
        .map(|c| Curriculum::new(c, &mut venv));
    let human = cfg.human_reference.then_some(&stride_reward::HUMAN);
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
        if let (Some(c), Some(l)) = (&mut curriculum, &last) {
            c.advance(&l.fitness, &mut venv);
        }
        let progress = Progress {
            fraction,
            success_rate,
            iteration: iteration as u32,
        };
        buf.clear(ne);
        slots.iter_mut().for_each(|s| {
            s.sums.clear();
            s.nonfinite = 0;
            s.reference = Correlation::default();
        });
        let mut episodes: Vec<EpisodeSummary> = Vec::new();
        for _ in 0..p.num_steps {
            // ALGO: act with the current policy on normalised observations.
            obs.copy_from_slice(venv.observations());
            norm.update(&obs);
            norm.normalize(&mut obs);
            ppo.net.act(&obs, ne, &mut mean, &mut value);
            let log_std = ppo.log_std().to_vec();
            for e in 0..ne {
                let row = e * na..(e + 1) * na;
                for j in 0..na {
                    let a = mean[e * na + j] + log_std[j].exp() * gaussian(&mut rng) as f32;
                    actions[e * na + j] = a;
                    env_actions[e * na + j] = a.clamp(-p.clip_actions, p.clip_actions);
                }
                buf.log_probs
                    .push(gaussian_log_prob(&actions[row.clone()], &mean[row], &log_std) as f32);
            }
            venv.step_with(&env_actions, &mut slots, |state, _outcome, slot| {
                slot.terms.clear();
                let r = reward.evaluate(state, &progress, &mut slot.terms);
                slot.reward = if r.is_finite() {
                    r as f32
                } else {
                    slot.nonfinite += 1;
                    0.0
                };
                for i in 0..slot.terms.len() {
                    let (name, v) = (slot.terms.name(i), slot.terms.value(i));
                    match slot.sums.iter_mut().find(|(n, _)| n == name) {
                        Some((_, s)) => *s += v,
                        None => slot.sums.push((name.to_string(), v)),
                    }
                }
                if let Some(h) = human {
                    let mut scratch = Terms::default();
                    let y = h.evaluate(state, &progress, &mut scratch);
                    if y.is_finite() {
                        slot.reference.add(slot.reward as f64, y);
                    }
                }
            })?;
            buf.obs.extend_from_slice(&obs);
            buf.actions.extend_from_slice(&actions);
            buf.means.extend_from_slice(&mean);
            buf.values.extend_from_slice(&value);
            for (e, o) in venv.outcomes().iter().enumerate() {
                let mut r = slots[e].reward;
                if o.truncated {
                    r += p.gamma * value[e];
                }
                buf.rewards.push(r);
                buf.dones.push(o.done());
            }
            if let Some(c) = &mut curriculum {
                let finished = venv.finished().to_vec();
                c.on_step(&finished, &mut venv);
            }
            episodes.extend(venv.finished().iter().flatten().copied());
        }
        let t_collect = t_iter.elapsed().as_secs_f64();
        obs.copy_from_slice(venv.observations());
        norm.normalize(&mut obs);
        ppo.net.act(&obs, ne, &mut mean, &mut value);
        let update = ppo.update(&mut buf, &value, &mut rng);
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
        env_steps += (ne * p.num_steps) as u64;
        let elapsed = t_iter.elapsed().as_secs_f64();

        let steps = (ne * p.num_steps) as f64;
        let mut terms: BTreeMap<String, f64> = BTreeMap::new();
        for s in &slots {
            for (n, v) in &s.sums {
                *terms.entry(n.clone()).or_default() += v / steps;
            }
        }
        let fitness = FitnessStats::of(&episodes, episode_length, cfg.target_speed);
        if fitness.episodes > 0 {
            success_rate = fitness.success_rate;
        }
        let m = IterationMetrics {
            iteration,
            env_steps,
            elapsed_s: start.elapsed().as_secs_f64(),
            fps: steps / elapsed,
            collect_share: t_collect / elapsed,
            reward: buf.rewards.iter().map(|&r| r as f64).sum::<f64>() / steps,
            reward_terms: terms,
            nonfinite_rewards: slots.iter().map(|s| s.nonfinite).sum(),
            fitness,
            update,
            progress: progress_of(env_steps),
            command_max: match &curriculum {
                Some(c) => c.range()[1],
                None => model.sim.command.lin_vel_x[1],
            },
            terrain_level: Curriculum::mean_level(&venv),
            human_corr: human.and_then(|_| {
                let mut all = Correlation::default();
                slots.iter().for_each(|s| all.merge(&s.reference));
                all.value()
            }),
        };
        observer.on_iteration(&m).map_err(|e| RlError::Checkpoint {
            path: setup.out.clone(),
            reason: e,
        })?;
        iteration += 1;
        if iteration % cfg.checkpoint_every == 0 {
            save(
                &ppo,
                &norm,
                iteration,
                env_steps,
                checkpoint_path(&setup.out, iteration),
            )?;
        }
        last = Some(m);
    }
    let policy = setup.out.join(POLICY_FILE);
    save(&ppo, &norm, iteration, env_steps, policy.clone())?;
    Ok(TrainSummary {
        iterations: iteration,
        env_steps,
        elapsed_s: start.elapsed().as_secs_f64(),
        last,
        policy,
        stopped_by_time,
    })
}
