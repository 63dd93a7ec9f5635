//! The PPO update: advantages → the rows to learn from → epochs of shuffled minibatches → clipped
//! loss → global gradient clipping → Adam → KL-adaptive learning rate. Reads top to bottom like
//! CleanRL's loop.
//!
//! In CleanRL's loop the policy that acted is the learner at the start of the update, so the
//! ratio's π_old is both. Two kinds of rows break that: rollouts collected one update behind (the
//! overlapped pipeline) and mirror images, which no policy acted on. [`ClipAnchor`] decides which
//! π_old they get:
//! - `Acting` (default, rsl_rl): their stored log-probability (a mirror image reuses its
//!   source's). The overlapped pipeline then clipped 64–79 % of its rows (32–40 % sequentially)
//!   and its KL per update climbed from 0.1 to 0.36 within 100 iterations, and it still learned to
//!   walk sooner.
//! - `Learner`: the learner at the start of the update, each row's surrogate weighted by
//!   π_old(a|s) / π_acting(a|s) truncated at [`MAX_IMPORTANCE_WEIGHT`]: decoupled PPO (Hilton,
//!   Cobbe & Schulman 2021, "Batch size-invariance for policy optimization"). KL per update
//!   0.02–0.035, clipped rows 27–44 %, and slower to walk (README, "Training: time to walk").

use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::adam::{Adam, clip_grad_norm};
use crate::config::{ClipAnchor, LrSchedule, PpoConfig};
use crate::gae::compute_gae;
use crate::loss::{LossConfig, LossStats, Minibatch, gaussian_log_prob};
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

/// Upper bound of the importance weight π_old / π_acting of a row (V-trace's ρ̄ plays the same
/// part): a mirror image the acting policy was unlikely to take, or a lagged action the learner
/// has since made much likelier, cannot dominate a minibatch.
pub const MAX_IMPORTANCE_WEIGHT: f64 = 2.0;

/// Which policy collected the rollouts [`Ppo::update`] learns from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Behaviour {
    /// The learner's own parameters at the start of the update (sequential loop).
    Current,
    /// The parameters of one update before (overlapped pipeline).
    OneUpdateBehind,
}

/// The rows one update learns from: the rollout's samples, then their mirror images if any, each
/// with the clip's anchor π_old and its importance weight.
#[derive(Debug, Clone, Default)]
struct Rows {
    obs: Vec<f32>,
    actions: Vec<f32>,
    old_mean: Vec<f32>,
    old_log_prob: Vec<f32>,
    weights: Vec<f32>,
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
    rows: Rows,
    mirror: Option<Mirror>,
    behaviour: Behaviour,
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
            rows: Rows::default(),
            mirror: None,
            behaviour: Behaviour::Current,
            cfg,
            net,
        }
    }

    /// A learner whose minibatches also hold each sample's mirror image.
    pub fn with_mirror(mut self, mirror: Mirror) -> Ppo {
        self.mirror = Some(mirror);
        self
    }

    /// A learner fed rollouts collected by `behaviour`.
    pub fn with_behaviour(mut self, behaviour: Behaviour) -> Ppo {
        self.behaviour = behaviour;
        self
    }

    /// Current learning rate.
    pub fn learning_rate(&self) -> f32 {
        self.lr
    }

    /// Tells the learner how much of the training's budget was spent when the rollout it learns
    /// from next began; the linear schedule sets its rate from it, the others ignore it.
    pub fn set_progress(&mut self, fraction: f64) {
        if self.cfg.schedule == LrSchedule::Linear {
            self.lr = self.cfg.learning_rate * (1.0 - fraction.clamp(0.0, 1.0)) as f32;
        }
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
        self.fill_rows(buf);
        // The KL's old spread is the learner's at the start of the update (a lagged acting
        // policy's, one update older, is not kept: the KL is a diagnostic and the adaptive
        // schedule's input, never part of the gradient).
        let old_log_std = self.log_std().to_vec();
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
                gather(&mut self.mb, &self.rows, buf, &advantages, chunk, no, na);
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

impl Ppo {
    /// The rows of this update: the rollout's samples, then (with a mirror) their mirror images,
    /// each with the clip's anchor π_old (mean, log-probability) and the importance weight
    /// π_old / π_acting. Rows whose anchor is the policy that acted keep the rollout's own values,
    /// weight 1, without a pass through the network.
    fn fill_rows(&mut self, buf: &RolloutBuffer) {
        let (no, na) = (self.net.shape().num_obs(), self.net.shape().num_actions());
        let n = buf.len();
        let r = &mut self.rows;
        r.obs.clear();
        r.actions.clear();
        r.obs.extend_from_slice(&buf.obs);
        r.actions.extend_from_slice(&buf.actions);
        if let Some(m) = &self.mirror {
            Mirror::extend(&m.obs, &buf.obs, &mut r.obs);
            Mirror::extend(&m.actions, &buf.actions, &mut r.actions);
        }
        let total = r.obs.len() / no;
        if self.cfg.clip_anchor == ClipAnchor::Acting {
            r.old_mean.clear();
            r.old_mean.extend_from_slice(&buf.means);
            if let Some(m) = &self.mirror {
                Mirror::extend(&m.actions, &buf.means, &mut r.old_mean);
            }
            r.old_log_prob.clear();
            r.weights.clear();
            for row in 0..total {
                r.old_log_prob.push(buf.log_probs[row % n]);
                r.weights.push(1.0);
            }
            return;
        }
        // Rows from `first` on were not acted on by π_old: pass them through the network.
        let first = match self.behaviour {
            Behaviour::Current => n,
            Behaviour::OneUpdateBehind => 0,
        };
        r.old_mean.clear();
        r.old_mean.extend_from_slice(&buf.means[..first * na]);
        r.old_log_prob.clear();
        r.old_log_prob.extend_from_slice(&buf.log_probs[..first]);
        r.weights.clear();
        r.weights.resize(first, 1.0);
        if first == total {
            return;
        }
        let rest = total - first;
        r.old_mean.resize(total * na, 0.0);
        let mut values = vec![0.0; rest];
        self.net.act(
            &r.obs[first * no..],
            rest,
            &mut r.old_mean[first * na..],
            &mut values,
        );
        let [_, s, _] = self.net.shape().ranges();
        let log_std = &self.net.params()[s];
        for row in first..total {
            let a = &r.actions[row * na..(row + 1) * na];
            let logp = gaussian_log_prob(a, &r.old_mean[row * na..(row + 1) * na], log_std);
            // A mirror image's acting density is its source's: mirroring is a signed permutation.
            let acting = buf.log_probs[row % n] as f64;
            r.old_log_prob.push(logp as f32);
            r.weights
                .push((logp - acting).exp().min(MAX_IMPORTANCE_WEIGHT) as f32);
        }
    }
}

/// Fills `mb` with the rollout rows `chunk` and, after them, their mirror images if `rows` has
/// them (a mirror image shares its source's advantage, return and old value).
fn gather(
    mb: &mut Minibatch,
    rows: &Rows,
    buf: &RolloutBuffer,
    adv: &[f32],
    chunk: &[usize],
    no: usize,
    na: usize,
) {
    mb.obs.clear();
    mb.actions.clear();
    mb.old_mean.clear();
    mb.old_log_prob.clear();
    mb.weights.clear();
    mb.advantages.clear();
    mb.returns.clear();
    mb.old_values.clear();
    let n = buf.len();
    let copies = rows.obs.len() / no / n.max(1);
    for copy in 0..copies {
        for &c in chunk {
            let r = copy * n + c;
            mb.obs.extend_from_slice(&rows.obs[r * no..(r + 1) * no]);
            mb.actions
                .extend_from_slice(&rows.actions[r * na..(r + 1) * na]);
            mb.old_mean
                .extend_from_slice(&rows.old_mean[r * na..(r + 1) * na]);
            mb.old_log_prob.push(rows.old_log_prob[r]);
            mb.weights.push(rows.weights[r]);
            mb.advantages.push(adv[c]);
            mb.returns.push(buf.returns[c]);
            mb.old_values.push(buf.values[c]);
        }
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

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::*;
    use crate::mlp::gaussian;
    use crate::policy::{ActorCritic, CpuPolicy};

    const OBS: usize = 6;
    const ACT: usize = 4;

    /// A rollout of 2 envs × 32 steps acted by `params`, with random advantages' worth of rewards.
    fn rollout(shape: &ActorCritic, params: &[f32], rng: &mut impl Rng) -> RolloutBuffer {
        let mut net = CpuPolicy::new(shape.clone(), params.to_vec(), 1);
        let [_, s, _] = shape.ranges();
        let log_std = params[s].to_vec();
        let n = 64;
        let mut buf = RolloutBuffer {
            num_envs: 2,
            obs: (0..n * OBS).map(|_| rng.random_range(-1.5..1.5)).collect(),
            ..RolloutBuffer::default()
        };
        buf.means = vec![0.0; n * ACT];
        buf.values = vec![0.0; n];
        net.act(&buf.obs, n, &mut buf.means, &mut buf.values);
        for r in 0..n {
            let mean = &buf.means[r * ACT..(r + 1) * ACT];
            let a: Vec<f32> = mean
                .iter()
                .zip(&log_std)
                .map(|(m, s)| m + s.exp() * gaussian(rng) as f32)
                .collect();
            buf.log_probs
                .push(gaussian_log_prob(&a, mean, &log_std) as f32);
            buf.actions.extend(a);
            buf.rewards.push(rng.random_range(-1.0..1.0));
            buf.dones.push(r % 17 == 16);
        }
        buf
    }

    /// A mirror that swaps the two halves of the observation and of the action.
    fn swap_halves() -> Mirror {
        let swap = |n: usize| (0..n).map(|i| ((i + n / 2) % n, 1.0)).collect();
        Mirror {
            obs: swap(OBS),
            actions: swap(ACT),
        }
    }

    fn learner(params: &[f32], shape: &ActorCritic, behaviour: Behaviour) -> Ppo {
        let cfg = PpoConfig {
            learning_rate: 0.0,
            update_epochs: 2,
            clip_anchor: ClipAnchor::Learner,
            ..PpoConfig::default()
        };
        Ppo::new(
            cfg,
            Box::new(CpuPolicy::new(shape.clone(), params.to_vec(), 1)),
        )
        .with_behaviour(behaviour)
    }

    #[test]
    fn a_lagged_rollout_is_clipped_around_the_learner_and_weighted_by_the_actor() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let shape = ActorCritic::new(OBS, ACT, &[8], &[8]);
        let acting = shape.init(0.6, &mut rng);
        let mut learning = acting.clone();
        learning
            .iter_mut()
            .for_each(|p| *p += 0.05 * gaussian(&mut rng) as f32);
        let mut buf = rollout(&shape, &acting, &mut rng);
        let last = [0.0, 0.0];

        // The learner has moved since the rollout was acted. Clipped around the policy that acted,
        // as plain PPO would, rows start clipped although the learner has not taken a step (the
        // rate is 0); clipped around the learner, none are and its KL to itself is 0.
        let mut plain = learner(&learning, &shape, Behaviour::Current);
        let stats = plain.update(&mut buf, &last, &mut rng);
        assert!(stats.loss.clip_fraction > 0.05, "{stats:?}");
        assert!(stats.loss.kl > 1e-3, "{stats:?}");
        let mut decoupled = learner(&learning, &shape, Behaviour::OneUpdateBehind);
        let stats = decoupled.update(&mut buf, &last, &mut rng);
        assert_eq!(stats.loss.clip_fraction, 0.0, "{stats:?}");
        assert!(stats.loss.kl.abs() < 1e-9, "{stats:?}");

        // The rows' anchors and weights, recomputed here from the learner's own outputs.
        let mut net = CpuPolicy::new(shape.clone(), learning.clone(), 1);
        let n = buf.len();
        let (mut mean, mut value) = (vec![0.0; n * ACT], vec![0.0; n]);
        net.act(&buf.obs, n, &mut mean, &mut value);
        let [_, s, _] = shape.ranges();
        let rows = &decoupled.rows;
        let mut capped = 0;
        for r in 0..n {
            let a = &buf.actions[r * ACT..(r + 1) * ACT];
            let logp = gaussian_log_prob(a, &mean[r * ACT..(r + 1) * ACT], &learning[s.clone()]);
            let weight = (logp - buf.log_probs[r] as f64)
                .exp()
                .min(MAX_IMPORTANCE_WEIGHT);
            assert!((rows.old_log_prob[r] as f64 - logp).abs() < 1e-4, "row {r}");
            assert!((rows.weights[r] as f64 - weight).abs() < 1e-4, "row {r}");
            capped += usize::from(weight == MAX_IMPORTANCE_WEIGHT);
        }
        assert!(rows.weights.iter().any(|&w| w < 0.9) && rows.weights.iter().any(|&w| w > 1.1));
        assert!(capped < n, "the cap is a bound, not the rule");

        // Acted by the learner itself, the rows are the rollout's own: no pass, weight 1.
        let mut own = learner(&learning, &shape, Behaviour::Current);
        own.update(&mut buf, &last, &mut rng);
        assert_eq!(own.rows.old_log_prob, buf.log_probs);
        assert_eq!(own.rows.old_mean, buf.means);
        assert!(own.rows.weights.iter().all(|&w| w == 1.0));
    }

    #[test]
    fn a_mirror_image_is_anchored_on_the_learner_and_weighted_by_its_source() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
        let shape = ActorCritic::new(OBS, ACT, &[8], &[8]);
        // Far from symmetric: the initial head's small gain would make every mean near 0.
        let mut params = shape.init(0.6, &mut rng);
        params
            .iter_mut()
            .for_each(|p| *p += 0.3 * gaussian(&mut rng) as f32);
        let mut buf = rollout(&shape, &params, &mut rng);
        let mut ppo = learner(&params, &shape, Behaviour::Current).with_mirror(swap_halves());
        let stats = ppo.update(&mut buf, &[0.0, 0.0], &mut rng);
        let n = buf.len();
        // No policy acted on a mirror image; the learner's own density of it is the anchor, so
        // with the learner unmoved nothing is clipped even though the policy is not symmetric.
        assert_eq!(stats.loss.clip_fraction, 0.0, "{stats:?}");
        // rsl_rl's anchor, the source's log-probability, clips images of an asymmetric policy.
        let mut acting = learner(&params, &shape, Behaviour::Current).with_mirror(swap_halves());
        acting.cfg.clip_anchor = ClipAnchor::Acting;
        let acting_stats = acting.update(&mut buf, &[0.0, 0.0], &mut rng);
        assert!(acting_stats.loss.clip_fraction > 0.05, "{acting_stats:?}");
        assert_eq!(acting.rows.old_log_prob[n..], buf.log_probs[..]);
        assert!(acting.rows.weights.iter().all(|&w| w == 1.0));
        let rows = &ppo.rows;
        assert_eq!(rows.weights.len(), 2 * n);
        let mut net = CpuPolicy::new(shape.clone(), params.clone(), 1);
        let (mut mean, mut value) = (vec![0.0; n * ACT], vec![0.0; n]);
        let mirrored_obs = &rows.obs[n * OBS..];
        net.act(mirrored_obs, n, &mut mean, &mut value);
        let [_, s, _] = shape.ranges();
        for r in 0..n {
            let source = &buf.actions[r * ACT..(r + 1) * ACT];
            let image = &rows.actions[(n + r) * ACT..(n + r + 1) * ACT];
            assert_eq!(image, [source[2], source[3], source[0], source[1]]);
            let logp = gaussian_log_prob(image, &mean[r * ACT..(r + 1) * ACT], &params[s.clone()]);
            let weight = (logp - buf.log_probs[r] as f64)
                .exp()
                .min(MAX_IMPORTANCE_WEIGHT);
            assert!(
                (rows.old_log_prob[n + r] as f64 - logp).abs() < 1e-4,
                "row {r}"
            );
            assert!(
                (rows.weights[n + r] as f64 - weight).abs() < 1e-4,
                "row {r}"
            );
        }
    }
}
