//! PPO learns: on a contextual bandit (the best action is a known function of the observation),
//! the update must move the policy mean onto it within a small budget; and a real training run on
//! the humanoid writes a policy that loads back and evaluates.

mod common;

use rand::{Rng, SeedableRng};
use stride_rl::TrainObserver;
use stride_rl::loss::gaussian_log_prob;
use stride_rl::mlp::gaussian;
use stride_rl::{
    ActorCritic, Checkpoint, CpuPolicy, EvalConfig, IterationMetrics, Ppo, PpoConfig, RolloutBuffer,
};

fn target(x: &[f32]) -> [f32; 2] {
    [0.8 * x[0] - 0.5 * x[1], 0.3 + 0.6 * x[1]]
}

#[test]
fn ppo_learns_a_contextual_bandit() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    let cfg = PpoConfig {
        num_envs: 256,
        num_steps: 4,
        update_epochs: 4,
        num_minibatches: 4,
        learning_rate: 3e-3,
        actor_hidden: vec![32],
        critic_hidden: vec![32],
        init_noise_std: 0.6,
        ..PpoConfig::default()
    };
    let shape = ActorCritic::new(3, 2, &cfg.actor_hidden, &cfg.critic_hidden);
    let params = shape.init(cfg.init_noise_std, &mut rng);
    let mut ppo = Ppo::new(cfg.clone(), Box::new(CpuPolicy::new(shape, params, 1)));
    let n = cfg.num_envs;
    let mut buf = RolloutBuffer::default();
    let (mut mean, mut value) = (vec![0.0; n * 2], vec![0.0; n]);
    let mut mean_err = Vec::new();
    for _ in 0..60 {
        buf.clear(n);
        let mut err = 0.0;
        for _ in 0..cfg.num_steps {
            let obs: Vec<f32> = (0..n)
                .flat_map(|_| {
                    [
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        1.0,
                    ]
                })
                .collect();
            ppo.net.act(&obs, n, &mut mean, &mut value);
            let log_std = ppo.log_std().to_vec();
            for e in 0..n {
                let t = target(&obs[e * 3..e * 3 + 3]);
                let a: Vec<f32> = (0..2)
                    .map(|j| mean[e * 2 + j] + log_std[j].exp() * gaussian(&mut rng) as f32)
                    .collect();
                buf.log_probs
                    .push(gaussian_log_prob(&a, &mean[e * 2..e * 2 + 2], &log_std) as f32);
                let r = -((a[0] - t[0]).powi(2) + (a[1] - t[1]).powi(2));
                err += ((mean[e * 2] - t[0]).powi(2) + (mean[e * 2 + 1] - t[1]).powi(2)) as f64;
                buf.actions.extend_from_slice(&a);
                buf.rewards.push(r);
                buf.dones.push(true);
            }
            buf.obs.extend_from_slice(&obs);
            buf.means.extend_from_slice(&mean);
            buf.values.extend_from_slice(&value);
        }
        mean_err.push(err / (n * cfg.num_steps) as f64);
        let stats = ppo.update(&mut buf, &vec![0.0; n], &mut rng);
        assert!(stats.loss.loss.is_finite());
    }
    let first = mean_err[0];
    let last = mean_err[mean_err.len() - 1];
    assert!(
        first > 0.3,
        "the untrained mean should be far from the target: {first}"
    );
    assert!(
        last < 0.05 * first,
        "squared error of the mean went {first} → {last}"
    );
}

struct Collect(Vec<IterationMetrics>);
impl TrainObserver for Collect {
    fn on_iteration(&mut self, m: &IterationMetrics) -> Result<(), String> {
        self.0.push(m.clone());
        Ok(())
    }
}

#[test]
fn a_tiny_humanoid_training_writes_metrics_and_a_loadable_policy() {
    let dir = tempfile::tempdir().unwrap();
    let setup = common::tiny_setup(dir.path(), 2, 4);
    let mut obs = Collect(Vec::new());
    let summary = stride_rl::train(&setup, &stride_reward::HUMAN, &mut obs).unwrap();
    assert_eq!(summary.iterations, 4);
    assert_eq!(obs.0.len(), 4);
    let m = obs.0.last().unwrap();
    for term in [
        "track_lin_vel",
        "forward_speed",
        "upright",
        "torque",
        "action_rate",
        "feet_air_time",
        "alive",
    ] {
        assert!(
            m.reward_terms.contains_key(term),
            "missing term {term}: {:?}",
            m.reward_terms.keys()
        );
    }
    assert!(m.reward.is_finite() && m.update.loss.loss.is_finite() && m.fps > 0.0);
    assert!(dir.path().join("checkpoints/iter_000002.json").exists());
    let ckpt = Checkpoint::load(dir.path()).unwrap();
    assert_eq!(ckpt.env_steps, 4 * 16 * 8);
    assert_eq!(ckpt.reward, "human");
    // Round trip: the saved policy acts exactly like the in-memory one did.
    let again = Checkpoint::load(&dir.path().join("policy.json")).unwrap();
    assert_eq!(again, ckpt);
    let cfg = EvalConfig {
        terrain: stride_sim::TerrainKind::Flat,
        level: 0,
        episodes: 3,
        episode_length: 1.0,
        seed: 0,
        threads: 1,
        target_speed: 1.0,
        command: Some(1.0),
        record: true,
    };
    let r = stride_rl::evaluate(&ckpt, stride_robot::RobotSpec::humanoid16(), &cfg).unwrap();
    assert_eq!(r.fitness.episodes, 3);
    assert!(r.fitness.mean_speed.is_finite());
    let rec = r.recording.unwrap();
    assert!(rec.frames.iter().all(|f| f.episode == 0) && rec.frames.len() > 1);

    // Broken inputs are clear errors.
    std::fs::write(dir.path().join("bad.json"), "{}").unwrap();
    let e = Checkpoint::load(&dir.path().join("bad.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.json") && e.contains("not a stride policy"),
        "{e}"
    );
    let e = Checkpoint::load(&dir.path().join("missing"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot read"), "{e}");
    let mut bad = setup.clone();
    bad.train.ppo.learning_rate = f32::NAN;
    let e = stride_rl::train(&bad, &stride_reward::HUMAN, &mut Collect(Vec::new()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ppo.learning_rate"), "{e}");
}
