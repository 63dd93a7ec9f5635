//! Finite-difference checks of the PPO loss gradient through both MLPs, for every loss term:
//! surrogate (clipped and unclipped rows), value (clipped and unclipped) and entropy.

use rand::{Rng, SeedableRng};
use stride_rl::loss::{LossConfig, Minibatch, gaussian_log_prob};
use stride_rl::{ActorCritic, CpuPolicy, PolicyNet};

fn minibatch(
    shape: &ActorCritic,
    params: &[f32],
    rows: usize,
    rng: &mut impl Rng,
) -> (Minibatch, Vec<f32>) {
    let (no, na) = (shape.num_obs(), shape.num_actions());
    let mut mb = Minibatch {
        obs: (0..rows * no)
            .map(|_| rng.random_range(-1.5..1.5))
            .collect(),
        ..Minibatch::default()
    };
    // Old policy = current policy with perturbed means, so ratios spread on both sides of the clip.
    let mut net = CpuPolicy::new(shape.clone(), params.to_vec(), 1);
    let mut mean = vec![0.0; rows * na];
    let mut value = vec![0.0; rows];
    net.act(&mb.obs, rows, &mut mean, &mut value);
    let [_, s, _] = shape.ranges();
    let old_log_std: Vec<f32> = params[s]
        .iter()
        .map(|x| x + rng.random_range(-0.1..0.1))
        .collect();
    mb.old_mean = mean
        .iter()
        .map(|m| m + rng.random_range(-0.3..0.3))
        .collect();
    mb.actions = mb
        .old_mean
        .iter()
        .zip(old_log_std.iter().cycle())
        .map(|(m, s)| m + s.exp() * rng.random_range(-1.5..1.5))
        .collect();
    mb.old_log_prob = (0..rows)
        .map(|r| {
            gaussian_log_prob(
                &mb.actions[r * na..(r + 1) * na],
                &mb.old_mean[r * na..(r + 1) * na],
                &old_log_std,
            ) as f32
        })
        .collect();
    mb.advantages = (0..rows).map(|_| rng.random_range(-2.0..2.0)).collect();
    // Importance weights on both sides of 1, as lagged rows and mirror images carry.
    mb.weights = (0..rows).map(|_| rng.random_range(0.0..2.0)).collect();
    mb.old_values = value
        .iter()
        .map(|v| v + rng.random_range(-0.5..0.5))
        .collect();
    mb.returns = value
        .iter()
        .map(|v| v + rng.random_range(-1.0..1.0))
        .collect();
    (mb, old_log_std)
}

fn check(cfg: LossConfig, threads: usize) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let shape = ActorCritic::new(7, 3, &[9, 5], &[8]);
    let mut params = shape.init(0.6, &mut rng);
    // Larger actor-head weights than the 0.01 init, so the actor gradient is not tiny.
    let [a, _, _] = shape.ranges();
    for p in &mut params[a] {
        *p += rng.random_range(-0.3..0.3);
    }
    let (mb, old_log_std) = minibatch(&shape, &params, 16, &mut rng);
    let mut net = CpuPolicy::new(shape.clone(), params.clone(), threads);
    let mut grads = vec![0.0; params.len()];
    let st = net.gradient(&cfg, &mb, &old_log_std, &mut grads);
    assert!(
        st.clip_fraction > 0.0 && st.clip_fraction < 1.0,
        "both clipped and unclipped rows: {st:?}"
    );
    let loss_at = |p: &[f32]| {
        let mut n = CpuPolicy::new(shape.clone(), p.to_vec(), 1);
        let mut g = vec![0.0; p.len()];
        n.gradient(&cfg, &mb, &old_log_std, &mut g).loss
    };
    let h = 1e-3f32;
    let mut errors = Vec::new();
    for i in 0..params.len() {
        let mut p = params.clone();
        p[i] += h;
        let up = loss_at(&p);
        p[i] -= 2.0 * h;
        let down = loss_at(&p);
        let fd = (up - down) / (2.0 * h as f64);
        let g = grads[i] as f64;
        let scale = fd.abs().max(g.abs());
        if scale > 1e-3 {
            errors.push((fd - g).abs() / scale);
        } else {
            assert!((fd - g).abs() < 2e-4, "param {i}: fd {fd} vs analytic {g}");
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let p95 = errors[errors.len() * 95 / 100];
    assert!(
        errors.len() > params.len() / 3,
        "most parameters should have a visible gradient"
    );
    assert!(
        median < 2e-3 && p95 < 3e-2,
        "relative errors: median {median}, p95 {p95}, max {}",
        errors.last().unwrap()
    );
}

#[test]
fn ppo_gradient_matches_finite_differences() {
    check(
        LossConfig {
            clip: 0.2,
            value_coef: 1.0,
            entropy_coef: 0.01,
            clip_value: true,
        },
        1,
    );
}

#[test]
fn unclipped_value_loss_and_strong_entropy_match_finite_differences() {
    check(
        LossConfig {
            clip: 0.2,
            value_coef: 0.5,
            entropy_coef: 0.5,
            clip_value: false,
        },
        1,
    );
}

#[test]
fn data_parallel_gradient_equals_single_threaded() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let shape = ActorCritic::new(7, 3, &[9, 5], &[8]);
    let params = shape.init(0.6, &mut rng);
    let (mb, old) = minibatch(&shape, &params, 33, &mut rng);
    let cfg = LossConfig {
        clip: 0.2,
        value_coef: 1.0,
        entropy_coef: 0.01,
        clip_value: true,
    };
    let mut g1 = vec![0.0; params.len()];
    let mut g2 = vec![0.0; params.len()];
    let s1 = CpuPolicy::new(shape.clone(), params.clone(), 1).gradient(&cfg, &mb, &old, &mut g1);
    let s2 = CpuPolicy::new(shape.clone(), params.clone(), 2).gradient(&cfg, &mb, &old, &mut g2);
    for (a, b) in g1.iter().zip(&g2) {
        assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0), "{a} vs {b}");
    }
    assert!((s1.loss - s2.loss).abs() < 1e-9 && (s1.entropy - s2.entropy).abs() < 1e-9);
}
