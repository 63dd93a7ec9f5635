//! The training loop's schedules and hooks on the real humanoid: the overlapped pipeline is as
//! deterministic as the sequential one (the same result on any thread count, and not the same
//! result as sequential, since it learns from one update older data); a checkpoint hook can end
//! training; the walk benchmark stops at the first checkpoint that walks; mirror augmentation
//! makes the policy act alike on both sides; the linear learning-rate schedule sets each update's
//! rate from the share of the budget spent when its rollout began, in either pipeline.

mod common;

use std::path::Path;

use stride_rl::{
    Checkpoint, CpuPolicy, Flow, IterationMetrics, LrSchedule, Mirror, Pipeline, PolicyNet,
    TrainObserver, TrainSetup, WalkCriterion,
};

#[derive(Default)]
struct Log {
    iterations: Vec<IterationMetrics>,
    stop_at: Option<u64>,
    checkpoints: Vec<u64>,
}

impl TrainObserver for Log {
    fn on_iteration(&mut self, m: &IterationMetrics) -> Result<(), String> {
        self.iterations.push(m.clone());
        Ok(())
    }
    fn on_checkpoint(&mut self, iteration: u64, path: &Path) -> Result<Flow, String> {
        assert!(
            path.exists(),
            "the checkpoint is written before the hook sees it"
        );
        self.checkpoints.push(iteration);
        Ok(if self.stop_at == Some(iteration) {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }
}

fn setup(dir: &Path, pipeline: Pipeline, threads: usize, iterations: u64) -> TrainSetup {
    let mut s = common::tiny_setup(dir, threads, iterations);
    s.train.pipeline = pipeline;
    s
}

fn trained(pipeline: Pipeline, threads: usize) -> (Checkpoint, Vec<IterationMetrics>) {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Log::default();
    let s = setup(dir.path(), pipeline, threads, 5);
    let summary = stride_rl::train(&s, &stride_reward::HUMAN, &mut log).unwrap();
    assert_eq!(summary.iterations, 5);
    (Checkpoint::load(dir.path()).unwrap(), log.iterations)
}

#[test]
fn the_overlapped_pipeline_is_deterministic_on_any_thread_count_and_learns_from_every_rollout() {
    let (one, log1) = trained(Pipeline::Overlapped, 1);
    let (two, _) = trained(Pipeline::Overlapped, 2);
    assert_eq!(one.params, two.params, "thread count changed the result");
    assert_eq!(one.normalizer, two.normalizer);
    let (seq, log_seq) = trained(Pipeline::Sequential, 2);
    assert_ne!(
        one.params, seq.params,
        "the overlapped pipeline trained like the sequential one"
    );
    // Its first iteration has nothing to learn from; every later one applies an update, and the
    // last rollout is learned from after the loop (5 updates in all, as sequential).
    assert_eq!(log1[0].update.applied_minibatches, 0);
    assert!(log1[1..].iter().all(|m| m.update.applied_minibatches > 0));
    assert!(log_seq.iter().all(|m| m.update.applied_minibatches > 0));
}

#[test]
fn the_linear_schedule_anneals_by_the_budget_spent_before_each_learned_rollout() {
    let rates = |pipeline| {
        let dir = tempfile::tempdir().unwrap();
        let mut s = setup(dir.path(), pipeline, 2, 5);
        s.train.ppo.schedule = LrSchedule::Linear;
        let mut log = Log::default();
        stride_rl::train(&s, &stride_reward::HUMAN, &mut log).unwrap();
        let lr0 = s.train.ppo.learning_rate as f64;
        log.iterations
            .iter()
            .map(|m| m.update.learning_rate / lr0)
            .collect::<Vec<f64>>()
    };
    let close = |got: Vec<f64>, want: &[f64]| {
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() < 1e-6,
                "learning rates {got:?}, expected {want:?}"
            );
        }
    };
    // Sequentially iteration k learns from its own rollout, begun after k of the 5 rollouts.
    close(rates(Pipeline::Sequential), &[1.0, 0.8, 0.6, 0.4, 0.2]);
    // Overlapped, iteration k learns from rollout k − 1 (the first learns nothing: full rate).
    close(rates(Pipeline::Overlapped), &[1.0, 1.0, 0.8, 0.6, 0.4]);
}

#[test]
fn a_checkpoint_hook_ends_training_there_with_the_policy_written() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = Log {
        stop_at: Some(4),
        ..Log::default()
    };
    let s = setup(dir.path(), Pipeline::Overlapped, 2, 10);
    let summary = stride_rl::train(&s, &stride_reward::HUMAN, &mut log).unwrap();
    assert_eq!(summary.iterations, 4);
    assert_eq!(log.checkpoints, vec![2, 4]);
    assert!(!summary.stopped_by_time);
    assert_eq!(Checkpoint::load(dir.path()).unwrap().iteration, 4);
}

#[test]
fn the_walk_benchmark_stops_at_the_first_check_that_walks_and_runs_on_when_none_does() {
    let dir = tempfile::tempdir().unwrap();
    let s = setup(dir.path(), Pipeline::Sequential, 2, 6);
    let mut criterion = WalkCriterion {
        episodes: 4,
        episode_length_s: 0.2,
        command: 1.0,
        // No policy reaches 100 m/s.
        target_speed: 100.0,
        seed: 7,
    };
    let r = stride_rl::walk_bench(&s, &stride_reward::HUMAN, &criterion).unwrap();
    assert!(r.first_walk.is_none());
    let at: Vec<u64> = r.checks.iter().map(|c| c.iteration).collect();
    assert_eq!(at, vec![2, 4, 6]);
    assert!(r.checks.iter().all(|c| c.fitness.episodes == 4 && !c.walks));
    assert!(
        r.checks
            .windows(2)
            .all(|w| w[1].train_s >= w[0].train_s && w[1].env_steps > w[0].env_steps)
    );
    assert!(r.loop_steps_per_s > 0.0);
    // Any speed counts now, and 0.2-s episodes end before an untrained policy falls.
    criterion.target_speed = -100.0;
    let r = stride_rl::walk_bench(&s, &stride_reward::HUMAN, &criterion).unwrap();
    let first = r.first_walk.expect("the first check walks");
    assert_eq!((first.iteration, r.checks.len()), (2, 1));
    assert_eq!(first.env_steps, 2 * 16 * 8);
}

/// Mean squared difference between the policy's mean on mirrored observations and the mirror of
/// its mean on the observations.
fn asymmetry(ckpt: &Checkpoint, mirror: &Mirror, obs: &[f32]) -> f64 {
    let mut net = CpuPolicy::new(ckpt.shape.clone(), ckpt.params.clone(), 1);
    let (no, na) = (ckpt.shape.num_obs(), ckpt.shape.num_actions());
    let rows = obs.len() / no;
    let mut mirrored_obs = Vec::new();
    Mirror::extend(&mirror.obs, obs, &mut mirrored_obs);
    let (mut a, mut b, mut v) = (vec![0.0; rows * na], vec![0.0; rows * na], vec![0.0; rows]);
    net.act(obs, rows, &mut a, &mut v);
    net.act(&mirrored_obs, rows, &mut b, &mut v);
    let mut mirrored_a = Vec::new();
    Mirror::extend(&mirror.actions, &a, &mut mirrored_a);
    mirrored_a
        .iter()
        .zip(&b)
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        / (rows * na) as f64
}

#[test]
fn mirror_augmentation_makes_the_policy_act_alike_on_both_sides() {
    let spec = stride_robot::RobotSpec::humanoid16();
    let mirror = Mirror::of(&spec).unwrap();
    let run = |augment: bool| {
        let dir = tempfile::tempdir().unwrap();
        let mut s = setup(dir.path(), Pipeline::Sequential, 2, 30);
        s.train.ppo.mirror_augmentation = augment;
        s.train.ppo.learning_rate = 2e-3;
        stride_rl::train(&s, &stride_reward::HUMAN, &mut Log::default()).unwrap();
        Checkpoint::load(dir.path()).unwrap()
    };
    let (plain, augmented) = (run(false), run(true));
    // Normalised observations the policy meets: standing ones from a fresh environment batch.
    let model = stride_sim::SimModel::new(spec, stride_sim::SimConfig::default()).unwrap();
    let venv = stride_sim::VecEnv::new(model, 64, 1, 3).unwrap();
    let mut obs = venv.observations().to_vec();
    augmented.normalizer.normalize(&mut obs);
    let (p, a) = (
        asymmetry(&plain, &mirror, &obs),
        asymmetry(&augmented, &mirror, &obs),
    );
    assert!(
        a < 0.5 * p,
        "asymmetry with augmentation {a} against {p} without"
    );
    // The observation statistics are themselves mirror images.
    let n = &augmented.normalizer;
    for (i, &(k, sign)) in mirror.obs.iter().enumerate() {
        assert!(
            (n.mean[i] - sign as f64 * n.mean[k]).abs() < 1e-9,
            "mean {i}"
        );
        assert!((n.var[i] - n.var[k]).abs() < 1e-9, "var {i}");
    }
}
