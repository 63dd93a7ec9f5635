//! `stride bench update`: the median wall time of one PPO minibatch update (actor and critic
//! forward and backward, loss, global gradient clipping, Adam) on random data, the same work that
//! `bench/ppo_update_torch.py` times in PyTorch.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::adam::{Adam, clip_grad_norm};
use crate::loss::{LossConfig, Minibatch, gaussian_log_prob};
use crate::policy::{ActorCritic, CpuPolicy, PolicyNet};

/// Result of the update benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct UpdateBench {
    /// Implementation label.
    pub r#impl: &'static str,
    /// Gradient threads.
    pub threads: usize,
    /// Minibatch rows.
    pub batch: usize,
    /// Median time of one update \[ms\].
    pub update_ms: f64,
    /// Updates timed.
    pub updates: usize,
}

/// Times minibatch updates of an `obs → hidden → act` actor-critic for about `seconds`.
pub fn bench_update(
    batch: usize,
    obs: usize,
    act: usize,
    hidden: &[usize],
    threads: usize,
    seconds: f64,
) -> UpdateBench {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
    let shape = ActorCritic::new(obs, act, hidden, hidden);
    let params = shape.init(0.5, &mut rng);
    let mut net = CpuPolicy::new(shape.clone(), params, threads);
    let mut mb = Minibatch {
        obs: (0..batch * obs)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect(),
        ..Minibatch::default()
    };
    let (mut mean, mut value) = (vec![0.0; batch * act], vec![0.0; batch]);
    net.act(&mb.obs, batch, &mut mean, &mut value);
    let log_std = vec![0.5f32.ln(); act];
    mb.old_mean = mean
        .iter()
        .map(|m| m + rng.random_range(-0.1..0.1))
        .collect();
    mb.actions = mb
        .old_mean
        .iter()
        .map(|m| m + rng.random_range(-0.8..0.8))
        .collect();
    mb.old_log_prob = (0..batch)
        .map(|r| {
            gaussian_log_prob(
                &mb.actions[r * act..(r + 1) * act],
                &mb.old_mean[r * act..(r + 1) * act],
                &log_std,
            ) as f32
        })
        .collect();
    mb.advantages = (0..batch).map(|_| rng.random_range(-1.0..1.0)).collect();
    mb.weights = vec![1.0; batch];
    mb.old_values = value.clone();
    mb.returns = value
        .iter()
        .map(|v| v + rng.random_range(-1.0..1.0))
        .collect();
    let cfg = LossConfig {
        clip: 0.2,
        value_coef: 1.0,
        entropy_coef: 0.002,
        clip_value: true,
    };
    let mut grads = vec![0.0; shape.num_params()];
    let mut adam = Adam::new(shape.num_params(), 0.9, 0.999, 1e-8);
    let mut update = |net: &mut CpuPolicy| {
        net.gradient(&cfg, &mb, &log_std, &mut grads);
        clip_grad_norm(&mut grads, 1.0);
        adam.step(net.params_mut(), &grads, 5e-4);
    };
    for _ in 0..5 {
        update(&mut net);
    }
    let mut times = Vec::new();
    let end = Instant::now() + std::time::Duration::from_secs_f64(seconds);
    while Instant::now() < end || times.len() < 20 {
        let t0 = Instant::now();
        update(&mut net);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    UpdateBench {
        r#impl: "stride",
        threads,
        batch,
        update_ms: times[times.len() / 2],
        updates: times.len(),
    }
}
