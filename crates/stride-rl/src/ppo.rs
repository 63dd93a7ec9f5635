//! The PPO update: advantages → epochs of shuffled minibatches → clipped loss → global gradient
//! clipping → Adam → KL-adaptive learning rate. Reads top to bottom like CleanRL's loop.

use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::adam::{Adam, clip_grad_norm};
use crate::config::{LrSchedule, PpoConfig};
use crate::gae::compute_gae;
use crate::loss::{LossConfig, LossStats, Minibatch};
use crate::mirror::Mirror;
use crate::policy::PolicyNet;

/// One iteration's rollout, `(num_steps, num_envs)` row-major (`b_` in CleanRL once flattened).
#[derive(Debug, Clone, Default)]
pub struct RolloutBuffer {
    /// Environments.
    pub num_envs: usize,
    /// Normalised observations.
    pub obs: Vec<f32>,
    /// Sampled actions (unclipped).
    pub actions: Vec<f32>,
    /// Their log-probabilities under the acting policy.
    pub log_probs: Vec<f32>,
    /// The acting policy's means.
    pub means: Vec<f32>,
    /// Value predictions.
    pub values: Vec<f32>,
    /// Rewards (time-outs already bootstrapped).
    pub rewards: Vec<f32>,
    /// Episode ended at this step.
    pub dones: Vec<bool>,
    /// Filled by [`Ppo::update`].
    pub advantages: Vec<f32>,
    /// Filled by [`Ppo::update`].
    pub returns: Vec<f32>,
}

impl RolloutBuffer {
    /// Empties the buffer for a new rollout.
    pub fn clear(&mut self, num_envs: usize) {
        self.num_envs = num_envs;
        for v in [
            &mut self.obs,
            &mut self.actions,
            &mut self.log_probs,
            &mut self.means,
            &mut self.values,
            &mut self.rewards,
        ] {
            v.clear();
        }
        self.dones.clear();
    }

    /// Samples stored.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether no sample is stored.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// Diagnostics of one update (means over its minibatches).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Loss terms and KLs.
    #[serde(flatten)]
    pub loss: LossStats,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
    /// Learning rate after the update.
    pub learning_rate: f64,
    /// 1 − Var(returns − values) / Var(returns).
    pub explained_variance: f64,
    /// Mean action standard deviation after the update.
    pub action_std: f64,
    /// Minibatches skipped because their gradient was non-finite.
    pub skipped_minibatches: u64,
    /// Minibatches applied.
    pub applied_minibatches: u64,
}

/// The learner: network, optimiser, learning rate.
pub struct Ppo {
    /// Settings.
    pub cfg: PpoConfig,
    /// The network.
    pub net: Box<dyn PolicyNet>,
    adam: Adam,
    lr: f32,
    grads: Vec<f32>,
    mb: Minibatch,
    mirror: Option<Mirror>,
}

impl Ppo {
    /// A learner over `net`.
    pub fn new(cfg: PpoConfig, net: Box<dyn PolicyNet>) -> Ppo {
        let n = net.params().len();
        Ppo {
            adam: Adam::new(n, 0.9, 0.999, cfg.adam_eps),
            lr: cfg.learning_rate,
            grads: vec![0.0; n],
            mb: Minibatch::default(),
            mirror: None,
            cfg,
            net,
        }
    }

    /// A learner whose minibatches also hold each sample's mirror image.
    pub fn with_mirror(mut self, mirror: Mirror) -> Ppo {
        self.mirror = Some(mirror);
        self
    }

    /// Current learning rate.
    pub fn learning_rate(&self) -> f32 {
        self.lr
    }

    /// The action log-std parameters.
    pub fn log_std(&self) -> &[f32] {
        let [_, s, _] = self.net.shape().ranges();
        &self.net.params()[s]
    }

    /// GAE on `buf` (needs the values after its last step), then the epochs of minibatch updates.
    pub fn update(
        &mut self,
        buf: &mut RolloutBuffer,
        last_values: &[f32],
        rng: &mut impl rand::Rng,
    ) -> UpdateStats {
        let c = self.cfg.clone();
        let n = buf.len();
        buf.advantages.resize(n, 0.0);
        buf.returns.resize(n, 0.0);
        compute_gae(
            &buf.rewards,
            &buf.values,
            &buf.dones,
            last_values,
            buf.num_envs,
            c.gamma,
            c.gae_lambda,
            &mut buf.advantages,
            &mut buf.returns,
        );
        let explained_variance = explained_variance(&buf.values, &buf.returns);
        let mut advantages = buf.advantages.clone();
        if c.norm_adv && !c.norm_adv_per_minibatch {
            normalize(&mut advantages);
        }
        let loss_cfg = LossConfig {
            clip: c.clip_coef,
            value_coef: c.vf_coef,
            entropy_coef: c.ent_coef,
            clip_value: c.clip_vloss,
        };
        let (no, na) = (self.net.shape().num_obs(), self.net.shape().num_actions());
        let mb_size = (n / c.num_minibatches).max(1);
        let mut order: Vec<usize> = (0..n).collect();
        let mut stats = UpdateStats::default();
        let mut count = 0usize;
        for _epoch in 0..c.update_epochs {
            order.shuffle(rng);
            for chunk in order.chunks(mb_size) {
                if chunk.len() < mb_size / 2 {
                    continue;
                }
                let old_log_std = self.log_std().to_vec();
                gather(&mut self.mb, buf, &advantages, chunk, no, na);
                if let Some(m) = &self.mirror {
                    add_mirror_images(&mut self.mb, m);
                }
                if c.norm_adv && c.norm_adv_per_minibatch {
                    normalize(&mut self.mb.advantages);
                }
                let loss = self
                    .net
                    .gradient(&loss_cfg, &self.mb, &old_log_std, &mut self.grads);
                let grad_norm = clip_grad_norm(&mut self.grads, c.max_grad_norm);
                if !grad_norm.is_finite() {
                    // A non-finite gradient would poison every parameter; skip this minibatch.
                    stats.skipped_minibatches += 1;
                    continue;
                }
                if c.schedule == LrSchedule::Adaptive {
                    // rsl_rl adapts on the KL between the acting policy and the current one.
                    if loss.kl > 2.0 * c.desired_kl as f64 {
                        self.lr = (self.lr / 1.5).max(c.lr_min);
                    } else if loss.kl < c.desired_kl as f64 / 2.0 && loss.kl > 0.0 {
                        self.lr = (self.lr * 1.5).min(c.lr_max);
                    }
                }
                self.adam.step(self.net.params_mut(), &self.grads, self.lr);
                stats.loss.accumulate(&loss, 1.0);
                stats.grad_norm += grad_norm as f64;
                count += 1;
            }
        }
        if count > 0 {
            let w = 1.0 / count as f64;
            let mut l = LossStats::default();
            l.accumulate(&stats.loss, w);
            stats.loss = l;
            stats.grad_norm *= w;
        }
        stats.applied_minibatches = count as u64;
        stats.learning_rate = self.lr as f64;
        stats.explained_variance = explained_variance;
        stats.action_std = self
            .log_std()
            .iter()
            .map(|s| (*s as f64).exp())
            .sum::<f64>()
            / na as f64;
        stats
    }
}

fn gather(
    mb: &mut Minibatch,
    buf: &RolloutBuffer,
    adv: &[f32],
    rows: &[usize],
    no: usize,
    na: usize,
) {
    mb.obs.clear();
    mb.actions.clear();
    mb.old_mean.clear();
    mb.old_log_prob.clear();
    mb.advantages.clear();
    mb.returns.clear();
    mb.old_values.clear();
    for &r in rows {
        mb.obs.extend_from_slice(&buf.obs[r * no..(r + 1) * no]);
        mb.actions
            .extend_from_slice(&buf.actions[r * na..(r + 1) * na]);
        mb.old_mean
            .extend_from_slice(&buf.means[r * na..(r + 1) * na]);
        mb.old_log_prob.push(buf.log_probs[r]);
        mb.advantages.push(adv[r]);
        mb.returns.push(buf.returns[r]);
        mb.old_values.push(buf.values[r]);
    }
}

/// Appends each row's mirror image: mirrored observation, action and old mean; the same old
/// log-probability, advantage, return and old value.
fn add_mirror_images(mb: &mut Minibatch, m: &Mirror) {
    let rows = mb.len();
    let (obs, actions, mean) = (mb.obs.clone(), mb.actions.clone(), mb.old_mean.clone());
    Mirror::extend(&m.obs, &obs, &mut mb.obs);
    Mirror::extend(&m.actions, &actions, &mut mb.actions);
    Mirror::extend(&m.actions, &mean, &mut mb.old_mean);
    for v in [
        &mut mb.old_log_prob,
        &mut mb.advantages,
        &mut mb.returns,
        &mut mb.old_values,
    ] {
        v.extend_from_within(..rows);
    }
}

fn normalize(v: &mut [f32]) {
    let n = v.len().max(1) as f64;
    let mean = v.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let inv = 1.0 / (var.sqrt() + 1e-8);
    v.iter_mut()
        .for_each(|x| *x = ((*x as f64 - mean) * inv) as f32);
}

fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    let n = returns.len().max(1) as f64;
    let var = |it: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = it.collect();
        let m = v.iter().sum::<f64>() / n;
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n
    };
    let vr = var(&mut returns.iter().map(|&x| x as f64));
    let vd = var(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    if vr < 1e-12 { 0.0 } else { 1.0 - vd / vr }
}
