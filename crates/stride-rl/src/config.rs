//! PPO and training settings. Names follow CleanRL; defaults are rsl_rl's, except where the
//! walking study on this machine (shared/research/walking.md) measured better values — each such
//! field says so.

use serde::{Deserialize, Serialize};

use crate::curriculum::CurriculumConfig;
use crate::error::RlError;

/// How the learning rate changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LrSchedule {
    /// rsl_rl: divide by 1.5 when KL > 2·desired_kl, multiply by 1.5 when KL < desired_kl/2.
    Adaptive,
    /// Constant.
    Fixed,
    /// From `learning_rate` down to zero over the training's steps, set before each update from
    /// the share of the budget spent when its rollout began (CleanRL's `anneal_lr`).
    Linear,
}

/// What PPO's ratio is clipped around when the samples were not acted by the learner as it
/// stands at the start of the update: lagged rollouts (the overlapped pipeline) and mirror images.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClipAnchor {
    /// The log-probability stored when the sample was acted (a mirror image reuses its source's),
    /// as rsl_rl does: a sample the learner has since moved away from starts clipped, or outside
    /// the clip with its gradient unbounded.
    Acting,
    /// The learner at the start of the update, each sample weighted by π_learner / π_acting
    /// truncated at 2 (decoupled PPO, Hilton, Cobbe & Schulman 2021): the trust region is the
    /// update's own, whatever the lag.
    Learner,
}

/// How collecting a rollout and learning from one share the machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pipeline {
    /// Collect a rollout, then update on it with the policy that collected it (CleanRL, rsl_rl):
    /// the simulator waits during the update.
    Sequential,
    /// Collect the next rollout with the parameters of the previous update while the learner
    /// updates on the last one, as APPO and Sample Factory do: one update of policy lag, which
    /// PPO's ratio to the stored log-probabilities of the acting policy accounts for.
    Overlapped,
}

/// PPO hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Parallel environments. Default 64: with 8 minibatches, twice the updates of 128 per
    /// environment step at the same cost per step, and at a candidate's 400 k steps the policies of
    /// eight reward × seed pairs ran 1.06 m/s mean against 0.50 with 128 × 4 (README, "Training:
    /// the rollout and minibatch sweep"); 256 was slower still.
    pub num_envs: usize,
    /// Steps per environment per iteration. Default 24.
    pub num_steps: usize,
    /// Initial learning rate. Default 5e-4 (walking.md; rsl_rl 1e-3).
    pub learning_rate: f32,
    /// Learning-rate schedule. Default fixed: on this humanoid with 128 × 24 samples per iteration
    /// the adaptive rule's per-minibatch KL stayed near 0.02 even at lr 1e-4, pinning the rate at its
    /// floor; a fixed 5e-4 reached standing in half the steps (README, "Training"; walking.md saw the
    /// same). rsl_rl's default is adaptive. `linear` (CleanRL's default) held 0.82 m/s mean where
    /// fixed held 1.21 on four candidates' 400 k-step jobs (README, "Training: the rollout and
    /// minibatch sweep").
    pub schedule: LrSchedule,
    /// Target KL of the adaptive schedule. Default 0.01.
    pub desired_kl: f32,
    /// Lower bound of the adaptive learning rate. Default 1e-4 (rsl_rl 1e-5, which walking.md saw the
    /// schedule collapse to with small batches).
    pub lr_min: f32,
    /// Upper bound of the adaptive learning rate. Default 1e-2.
    pub lr_max: f32,
    /// Discount γ. Default 0.99.
    pub gamma: f32,
    /// GAE λ. Default 0.95.
    pub gae_lambda: f32,
    /// Epochs over each rollout. Default 5.
    pub update_epochs: usize,
    /// Minibatches per epoch. Default 8 (192 samples, 384 with mirror images): more gradient
    /// steps per rollout for the same work; 16 and 32 learned slower (README, "Training: the
    /// rollout and minibatch sweep").
    pub num_minibatches: usize,
    /// Surrogate (and value) clip ε. Default 0.2.
    pub clip_coef: f32,
    /// Clip the value loss. Default true.
    pub clip_vloss: bool,
    /// Value loss coefficient. Default 1.0.
    pub vf_coef: f32,
    /// Entropy coefficient. Default 0.002 (walking.md: 0.01 made the noise grow and speed collapse).
    pub ent_coef: f32,
    /// Global gradient-norm clip. Default 1.0.
    pub max_grad_norm: f32,
    /// Normalise advantages. Default true.
    pub norm_adv: bool,
    /// Normalise per minibatch (CleanRL) instead of over the whole rollout (rsl_rl). Default false.
    pub norm_adv_per_minibatch: bool,
    /// Initial action standard deviation. Default 0.3: with 0.5 (walking.md) the stiff PD of this
    /// humanoid turned the exploration noise into falls within 1.5 s and learning to stand took
    /// twice as long; rsl_rl uses 1.0.
    pub init_noise_std: f32,
    /// Actor hidden layers. Default [256, 128].
    pub actor_hidden: Vec<usize>,
    /// Critic hidden layers. Default [256, 128].
    pub critic_hidden: Vec<usize>,
    /// Normalised observations are clipped to ±this. Default 10.
    pub obs_clip: f32,
    /// Actions are clipped to ±this when sent to the environment (stored unclipped). Default 10.
    pub clip_actions: f32,
    /// Adam ε. Default 1e-8 (PyTorch, rsl_rl).
    pub adam_eps: f32,
    /// Also learn from every sample's left–right mirror image (rsl_rl's symmetry data
    /// augmentation; the map comes from the robot's joint names and axes, and the reward must
    /// treat both sides alike). Doubles each minibatch. Default true: the human reward's policy
    /// walked in 1.2–2.0 M environment steps with it against 2.0–5.2 M without (3 seeds, README
    /// "Training: time to walk"). A robot without a mirror image needs `false`.
    pub mirror_augmentation: bool,
    /// What the ratio of lagged samples and mirror images is clipped around. Default `acting`:
    /// `learner` kept the KL per update at the sequential loop's 0.02–0.035 (against 0.1–0.36) and
    /// yet the human reward's policy had not walked by 2.0 M steps (0.06 m/s) where `acting`
    /// walked at 1.2 M (seed 0, README "Training: time to walk").
    pub clip_anchor: ClipAnchor,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            num_envs: 64,
            num_steps: 24,
            learning_rate: 5e-4,
            schedule: LrSchedule::Fixed,
            desired_kl: 0.01,
            lr_min: 1e-4,
            lr_max: 1e-2,
            gamma: 0.99,
            gae_lambda: 0.95,
            update_epochs: 5,
            num_minibatches: 8,
            clip_coef: 0.2,
            clip_vloss: true,
            vf_coef: 1.0,
            ent_coef: 0.002,
            max_grad_norm: 1.0,
            norm_adv: true,
            norm_adv_per_minibatch: false,
            init_noise_std: 0.3,
            actor_hidden: vec![256, 128],
            critic_hidden: vec![256, 128],
            obs_clip: 10.0,
            clip_actions: 10.0,
            adam_eps: 1e-8,
            mirror_augmentation: true,
            clip_anchor: ClipAnchor::Acting,
        }
    }
}

pub(crate) fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), RlError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(RlError::Config {
            field: field.into(),
            reason: format!("{v} is outside [{lo}, {hi}]"),
        })
    }
}

impl PpoConfig {
    /// Samples per iteration.
    pub fn batch_size(&self) -> usize {
        self.num_envs * self.num_steps
    }

    /// Samples per minibatch.
    pub fn minibatch_size(&self) -> usize {
        self.batch_size() / self.num_minibatches
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), RlError> {
        check("ppo.num_envs", self.num_envs as f64, 1.0, 65536.0)?;
        check("ppo.num_steps", self.num_steps as f64, 1.0, 10000.0)?;
        check("ppo.learning_rate", self.learning_rate as f64, 1e-8, 1.0)?;
        check("ppo.desired_kl", self.desired_kl as f64, 1e-6, 10.0)?;
        check("ppo.lr_min", self.lr_min as f64, 1e-9, self.lr_max as f64)?;
        check("ppo.lr_max", self.lr_max as f64, self.lr_min as f64, 1.0)?;
        check("ppo.gamma", self.gamma as f64, 0.0, 1.0)?;
        check("ppo.gae_lambda", self.gae_lambda as f64, 0.0, 1.0)?;
        check("ppo.update_epochs", self.update_epochs as f64, 1.0, 1000.0)?;
        check(
            "ppo.num_minibatches",
            self.num_minibatches as f64,
            1.0,
            self.batch_size() as f64,
        )?;
        check("ppo.clip_coef", self.clip_coef as f64, 1e-6, 10.0)?;
        check("ppo.vf_coef", self.vf_coef as f64, 0.0, 100.0)?;
        check("ppo.ent_coef", self.ent_coef as f64, 0.0, 10.0)?;
        check("ppo.max_grad_norm", self.max_grad_norm as f64, 1e-6, 1e6)?;
        check(
            "ppo.init_noise_std",
            self.init_noise_std as f64,
            1e-4,
            100.0,
        )?;
        check("ppo.obs_clip", self.obs_clip as f64, 1e-3, 1e6)?;
        check("ppo.clip_actions", self.clip_actions as f64, 1e-3, 1e6)?;
        check("ppo.adam_eps", self.adam_eps as f64, 1e-12, 1.0)?;
        for (f, h) in [
            ("ppo.actor_hidden", &self.actor_hidden),
            ("ppo.critic_hidden", &self.critic_hidden),
        ] {
            if h.is_empty() || h.iter().any(|&n| n == 0 || n > 8192) {
                return Err(RlError::Config {
                    field: f.into(),
                    reason: format!("{h:?}: needs 1+ layers of 1..8192 units"),
                });
            }
        }
        Ok(())
    }
}

/// A training run's budget and bookkeeping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// PPO settings.
    pub ppo: PpoConfig,
    /// Stop after this many environment steps. Default 20 M.
    pub total_steps: u64,
    /// Wall-time guard: stop after this many minutes even if `total_steps` is not reached (the
    /// summary then says `stopped_by_time`). Progress and the result depend on steps only.
    pub max_minutes: Option<f64>,
    /// Seed of environments, initialisation and sampling. Default 0.
    pub seed: u64,
    /// Threads for environments and gradients. Default 2.
    pub threads: usize,
    /// Collect and update one after the other, or overlapped. Default overlapped: about 1.2× the
    /// environment steps per second of the sequential loop on 2 threads, with no loss in steps to
    /// walk (README, "Training: time to walk").
    pub pipeline: Pipeline,
    /// Forward speed an episode must average to count as a success \[m/s\]. Default 1.0.
    pub target_speed: f64,
    /// Save a checkpoint every this many iterations (and at the end). Default 100: 153 600
    /// environment steps at the default 64 × 24, as 50 iterations were at 128 × 24. The final
    /// stage validates every checkpoint on each terrain, so this sets that stage's cost.
    pub checkpoint_every: u64,
    /// Command and terrain-level curriculum (`None`: fixed command range, level 0). Default none.
    pub curriculum: Option<CurriculumConfig>,
    /// Also evaluate the built-in human reward on every training step and log its per-iteration
    /// correlation with the trained reward (`human_corr`), for the paper's correlation analysis.
    /// Default false.
    pub human_reference: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            ppo: PpoConfig::default(),
            total_steps: 20_000_000,
            max_minutes: None,
            seed: 0,
            threads: 2,
            pipeline: Pipeline::Overlapped,
            target_speed: 1.0,
            checkpoint_every: 100,
            curriculum: None,
            human_reference: false,
        }
    }
}

impl TrainConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), RlError> {
        self.ppo.validate()?;
        check("total_steps", self.total_steps as f64, 1.0, 1e13)?;
        if let Some(m) = self.max_minutes {
            check("max_minutes", m, 1e-4, 1e6)?;
        }
        check("threads", self.threads as f64, 1.0, 1024.0)?;
        check("target_speed", self.target_speed, 0.0, 100.0)?;
        check("checkpoint_every", self.checkpoint_every as f64, 1.0, 1e9)?;
        if let Some(c) = &self.curriculum {
            c.validate()?;
        }
        Ok(())
    }
}
