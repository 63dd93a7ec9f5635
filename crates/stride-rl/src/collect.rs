//! Rollout collection: act with a policy on normalised observations, step the vectorised
//! environments (rewards evaluated in the environment threads, where they see each terminal
//! state), and fill a [`RolloutBuffer`] with what PPO needs — CleanRL's inner loop.

use std::collections::BTreeMap;

use stride_reward::{Progress, Reward, Terms};
use stride_sim::{EpisodeSummary, VecEnv};

use crate::config::PpoConfig;
use crate::curriculum::Curriculum;
use crate::error::RlError;
use crate::loss::gaussian_log_prob;
use crate::mirror::Mirror;
use crate::mlp::gaussian;
use crate::normalizer::Normalizer;
use crate::policy::PolicyNet;
use crate::ppo::RolloutBuffer;

/// Per-environment scratch the reward writes in the environment threads.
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

/// What one rollout saw besides the buffer itself.
pub(crate) struct RolloutStats {
    /// Episodes that ended during the rollout.
    pub episodes: Vec<EpisodeSummary>,
    /// Mean per-step value of each reward term.
    pub terms: BTreeMap<String, f64>,
    /// Reward evaluations that returned a non-finite value.
    pub nonfinite: u64,
    /// Correlation of the trained reward with the human reference, when it is evaluated.
    pub human_corr: Option<f64>,
    /// The acting critic's values after the last step (GAE's bootstrap).
    pub last_values: Vec<f32>,
    /// Mean per-step reward as stored for PPO (time-outs bootstrapped).
    pub mean_reward: f64,
}

/// The environments, the observation statistics and the curriculum: everything that lives on
/// the collecting side of the loop.
pub(crate) struct Collector<'r> {
    /// The environments.
    pub venv: VecEnv,
    /// The running observation normaliser (updated only here).
    pub norm: Normalizer,
    /// The curriculum, if any.
    pub curriculum: Option<Curriculum>,
    reward: &'r dyn Reward,
    human: Option<&'static dyn Reward>,
    /// The observation mirror, when the learner augments with mirror images.
    mirror: Option<Vec<(usize, f32)>>,
    mirrored: Vec<f32>,
    slots: Vec<Slot>,
    obs: Vec<f32>,
    mean: Vec<f32>,
    value: Vec<f32>,
    actions: Vec<f32>,
    env_actions: Vec<f32>,
}

impl<'r> Collector<'r> {
    /// A collector over `venv` training `reward` (and evaluating the human reward beside it when
    /// `human_reference`).
    pub fn new(
        venv: VecEnv,
        curriculum: Option<Curriculum>,
        reward: &'r dyn Reward,
        human_reference: bool,
        obs_clip: f32,
        mirror: Option<Vec<(usize, f32)>>,
    ) -> Collector<'r> {
        let model = venv.model().clone();
        let (no, na, ne) = (model.num_observations(), model.num_actions(), venv.len());
        Collector {
            norm: Normalizer::new(no, obs_clip),
            curriculum,
            reward,
            human: human_reference.then_some(&stride_reward::HUMAN as &dyn Reward),
            mirror,
            mirrored: Vec::new(),
            slots: vec![Slot::default(); ne],
            obs: vec![0.0; ne * no],
            mean: vec![0.0; ne * na],
            value: vec![0.0; ne],
            actions: vec![0.0; ne * na],
            env_actions: vec![0.0; ne * na],
            venv,
        }
    }

    /// Collects `p.num_steps` steps of every environment into `buf`, acting with `net` (its
    /// action noise drawn from `rng`).
    pub fn collect(
        &mut self,
        p: &PpoConfig,
        net: &mut dyn PolicyNet,
        progress: &Progress,
        buf: &mut RolloutBuffer,
        rng: &mut impl rand::Rng,
    ) -> Result<RolloutStats, RlError> {
        let ne = self.venv.len();
        let na = net.shape().num_actions();
        let [_, std_range, _] = net.shape().ranges();
        let log_std = net.params()[std_range].to_vec();
        let (reward, human) = (self.reward, self.human);
        buf.clear(ne);
        self.slots.iter_mut().for_each(|s| {
            s.sums.clear();
            s.nonfinite = 0;
            s.reference = Correlation::default();
        });
        let mut episodes: Vec<EpisodeSummary> = Vec::new();
        for _ in 0..p.num_steps {
            // ALGO: act with the current policy on normalised observations.
            self.obs.copy_from_slice(self.venv.observations());
            self.norm.update(&self.obs);
            if let Some(map) = &self.mirror {
                self.mirrored.clear();
                Mirror::extend(map, &self.obs, &mut self.mirrored);
                self.norm.update(&self.mirrored);
            }
            self.norm.normalize(&mut self.obs);
            net.act(&self.obs, ne, &mut self.mean, &mut self.value);
            for e in 0..ne {
                let row = e * na..(e + 1) * na;
                for (j, s) in log_std.iter().enumerate() {
                    let a = self.mean[e * na + j] + s.exp() * gaussian(rng) as f32;
                    self.actions[e * na + j] = a;
                    self.env_actions[e * na + j] = a.clamp(-p.clip_actions, p.clip_actions);
                }
                buf.log_probs.push(gaussian_log_prob(
                    &self.actions[row.clone()],
                    &self.mean[row],
                    &log_std,
                ) as f32);
            }
            self.venv.step_with(
                &self.env_actions,
                &mut self.slots,
                |state, _outcome, slot| {
                    slot.terms.clear();
                    let r = reward.evaluate(state, progress, &mut slot.terms);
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
                        let y = h.evaluate(state, progress, &mut scratch);
                        if y.is_finite() {
                            slot.reference.add(slot.reward as f64, y);
                        }
                    }
                },
            )?;
            buf.obs.extend_from_slice(&self.obs);
            buf.actions.extend_from_slice(&self.actions);
            buf.means.extend_from_slice(&self.mean);
            buf.values.extend_from_slice(&self.value);
            for (e, o) in self.venv.outcomes().iter().enumerate() {
                let mut r = self.slots[e].reward;
                if o.truncated {
                    r += p.gamma * self.value[e];
                }
                buf.rewards.push(r);
                buf.dones.push(o.done());
            }
            if let Some(c) = &mut self.curriculum {
                let finished = self.venv.finished().to_vec();
                c.on_step(&finished, &mut self.venv);
            }
            episodes.extend(self.venv.finished().iter().flatten().copied());
        }
        self.obs.copy_from_slice(self.venv.observations());
        self.norm.normalize(&mut self.obs);
        net.act(&self.obs, ne, &mut self.mean, &mut self.value);
        let steps = (ne * p.num_steps) as f64;
        let mut terms: BTreeMap<String, f64> = BTreeMap::new();
        for s in &self.slots {
            for (n, v) in &s.sums {
                *terms.entry(n.clone()).or_default() += v / steps;
            }
        }
        Ok(RolloutStats {
            episodes,
            terms,
            nonfinite: self.slots.iter().map(|s| s.nonfinite).sum(),
            human_corr: human.and_then(|_| {
                let mut all = Correlation::default();
                self.slots.iter().for_each(|s| all.merge(&s.reference));
                all.value()
            }),
            last_values: self.value.clone(),
            mean_reward: buf.rewards.iter().map(|&r| r as f64).sum::<f64>() / steps,
        })
    }
}
