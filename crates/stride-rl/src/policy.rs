//! The actor-critic: a Gaussian actor MLP with a state-independent log-std and a separate critic
//! MLP, over one flat parameter vector `[actor | log_std | critic]`.
//!
//! [`PolicyNet`] is the small trait a GPU backend would implement; [`CpuPolicy`] is the CPU one,
//! which splits every minibatch gradient into a fixed number of shards computed on a thread pool
//! (data parallel: the per-shard gradients are summed in a fixed order, so the result is the same
//! for any thread count) because intra-GEMM threading does not pay at these sizes.

use serde::{Deserialize, Serialize};

use crate::loss::{LossConfig, LossStats, Minibatch, loss_gradients};
use crate::mlp::{Mlp, MlpWorkspace};

/// Network shapes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActorCritic {
    /// Actor: observation → action mean.
    pub actor: Mlp,
    /// Critic: observation → value.
    pub critic: Mlp,
}

impl ActorCritic {
    /// Actor and critic with the given hidden sizes.
    pub fn new(
        obs: usize,
        act: usize,
        actor_hidden: &[usize],
        critic_hidden: &[usize],
    ) -> ActorCritic {
        let sizes = |hidden: &[usize], out: usize| [&[obs][..], hidden, &[out]].concat();
        ActorCritic {
            actor: Mlp::new(sizes(actor_hidden, act)),
            critic: Mlp::new(sizes(critic_hidden, 1)),
        }
    }

    /// Observation size.
    pub fn num_obs(&self) -> usize {
        self.actor.input()
    }

    /// Action size.
    pub fn num_actions(&self) -> usize {
        self.actor.output()
    }

    /// Total parameters.
    pub fn num_params(&self) -> usize {
        self.actor.num_params() + self.num_actions() + self.critic.num_params()
    }

    /// Parameter ranges of actor, log-std and critic.
    pub fn ranges(&self) -> [std::ops::Range<usize>; 3] {
        let a = self.actor.num_params();
        let s = a + self.num_actions();
        [0..a, a..s, s..s + self.critic.num_params()]
    }

    /// Fresh parameters: orthogonal init (actor head gain 0.01, critic head 1.0), log-std = ln(init_std).
    pub fn init(&self, init_std: f32, rng: &mut impl rand::Rng) -> Vec<f32> {
        let mut p = vec![0.0; self.num_params()];
        let [a, s, c] = self.ranges();
        self.actor.init(&mut p[a], 0.01, rng);
        p[s].fill(init_std.ln());
        self.critic.init(&mut p[c], 1.0, rng);
        p
    }
}

/// What the trainer needs from a network backend.
pub trait PolicyNet: Send {
    /// The shapes.
    fn shape(&self) -> &ActorCritic;
    /// All parameters.
    fn params(&self) -> &[f32];
    /// All parameters, mutable (for the optimiser).
    fn params_mut(&mut self) -> &mut [f32];
    /// Action means `[batch × act]` and values `[batch]` for normalised observations.
    fn act(&mut self, obs: &[f32], batch: usize, mean: &mut [f32], value: &mut [f32]);
    /// Loss and its gradient (minibatch mean) for `mb`, written into `grads`.
    fn gradient(
        &mut self,
        cfg: &LossConfig,
        mb: &Minibatch,
        old_log_std: &[f32],
        grads: &mut [f32],
    ) -> LossStats;
}

/// CPU backend: hand-written MLPs, gradients data-parallel over `threads`.
pub struct CpuPolicy {
    shape: ActorCritic,
    params: Vec<f32>,
    act_ws: (MlpWorkspace, MlpWorkspace),
    shards: Vec<Shard>,
    pool: Option<rayon::ThreadPool>,
}

#[derive(Default)]
struct Shard {
    actor_ws: MlpWorkspace,
    critic_ws: MlpWorkspace,
    grads: Vec<f32>,
    d_mean: Vec<f32>,
    d_value: Vec<f32>,
}

/// Every minibatch gradient is summed from this many shards, in shard order, whatever the thread
/// count: float addition is not associative, so a shard per thread would make training depend on
/// the machine's cores. Four shards keep up to four threads busy.
pub const GRADIENT_SHARDS: usize = 4;

impl CpuPolicy {
    /// A policy over `params`, computing gradients on `threads` threads (the result does not
    /// depend on `threads`).
    pub fn new(shape: ActorCritic, params: Vec<f32>, threads: usize) -> CpuPolicy {
        assert_eq!(params.len(), shape.num_params(), "parameter count");
        let threads = threads.clamp(1, GRADIENT_SHARDS);
        let pool = (threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool")
        });
        CpuPolicy {
            shape,
            params,
            act_ws: Default::default(),
            shards: (0..GRADIENT_SHARDS).map(|_| Shard::default()).collect(),
            pool,
        }
    }

    /// Consumes the policy, returning its parameters.
    pub fn into_params(self) -> Vec<f32> {
        self.params
    }
}

impl Shard {
    fn run(
        &mut self,
        shape: &ActorCritic,
        params: &[f32],
        cfg: &LossConfig,
        mb: &Minibatch,
        rows: std::ops::Range<usize>,
        old_log_std: &[f32],
    ) -> LossStats {
        let [ar, sr, cr] = shape.ranges();
        let (na, no) = (shape.num_actions(), shape.num_obs());
        let n = rows.len();
        self.grads.clear();
        self.grads.resize(params.len(), 0.0);
        if n == 0 {
            return LossStats::default();
        }
        let obs = &mb.obs[rows.start * no..rows.end * no];
        let mean = shape
            .actor
            .forward(&params[ar.clone()], obs, n, &mut self.actor_ws)
            .to_vec();
        let value = shape
            .critic
            .forward(&params[cr.clone()], obs, n, &mut self.critic_ws)
            .to_vec();
        self.d_mean.resize(n * na, 0.0);
        self.d_value.resize(n, 0.0);
        let (ga, rest) = self.grads.split_at_mut(sr.start);
        let (gs, gc) = rest.split_at_mut(na);
        let st = loss_gradients(
            cfg,
            mb,
            rows,
            mb.len(),
            &mean,
            &params[sr],
            old_log_std,
            &value,
            &mut self.d_mean,
            gs,
            &mut self.d_value,
        );
        shape
            .actor
            .backward(&params[ar], obs, &self.d_mean, ga, &mut self.actor_ws);
        shape
            .critic
            .backward(&params[cr], obs, &self.d_value, gc, &mut self.critic_ws);
        st
    }
}

impl PolicyNet for CpuPolicy {
    fn shape(&self) -> &ActorCritic {
        &self.shape
    }

    fn params(&self) -> &[f32] {
        &self.params
    }

    fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    fn act(&mut self, obs: &[f32], batch: usize, mean: &mut [f32], value: &mut [f32]) {
        let [ar, _, cr] = self.shape.ranges();
        mean[..batch * self.shape.num_actions()].copy_from_slice(self.shape.actor.forward(
            &self.params[ar],
            obs,
            batch,
            &mut self.act_ws.0,
        ));
        value[..batch].copy_from_slice(self.shape.critic.forward(
            &self.params[cr],
            obs,
            batch,
            &mut self.act_ws.1,
        ));
    }

    fn gradient(
        &mut self,
        cfg: &LossConfig,
        mb: &Minibatch,
        old_log_std: &[f32],
        grads: &mut [f32],
    ) -> LossStats {
        let rows = mb.len();
        let k = self.shards.len();
        let chunk = rows.div_ceil(k);
        let shape = &self.shape;
        let params = &self.params;
        let ranges: Vec<_> = (0..k)
            .map(|i| (i * chunk).min(rows)..((i + 1) * chunk).min(rows))
            .collect();
        let stats: Vec<LossStats> = match &self.pool {
            Some(pool) => pool.install(|| {
                use rayon::prelude::*;
                self.shards
                    .par_iter_mut()
                    .zip(ranges)
                    .map(|(s, r)| s.run(shape, params, cfg, mb, r, old_log_std))
                    .collect()
            }),
            None => self
                .shards
                .iter_mut()
                .zip(ranges)
                .map(|(s, r)| s.run(shape, params, cfg, mb, r, old_log_std))
                .collect(),
        };
        grads.fill(0.0);
        for s in &self.shards {
            for (g, x) in grads.iter_mut().zip(&s.grads) {
                *g += x;
            }
        }
        let mut total = LossStats::default();
        for s in &stats {
            // Each shard's statistics are already divided by the minibatch size.
            total.accumulate(s, 1.0);
        }
        // Entropy and the total were split across shards as shares; recombine exactly.
        total.loss = total.policy_loss + cfg.value_coef as f64 * total.value_loss
            - cfg.entropy_coef as f64 * total.entropy;
        total
    }
}
