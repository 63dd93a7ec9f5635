//! The time-to-walk benchmark (`stride bench walk`): train a reward and, every few iterations,
//! score the checkpoint on held episodes; the first checkpoint whose policy walks — mean forward
//! speed at least the target over every held episode, none of them a fall — ends the training.
//!
//! The wall time reported is the training's own: the time spent scoring checkpoints is measured
//! and taken out, so a benchmark that checks more often does not look slower.

use std::path::Path;
use std::time::{Duration, Instant};

use serde::Serialize;
use stride_reward::Reward;
use stride_reward::sandbox::process_cpu_seconds as cpu_seconds;
use stride_sim::TerrainKind;

use crate::checkpoint::Checkpoint;
use crate::error::RlError;
use crate::eval::{EvalConfig, evaluate};
use crate::fitness::FitnessStats;
use crate::train::{Flow, IterationMetrics, TrainObserver, TrainSetup, train};

/// How checkpoints are scored.
#[derive(Debug, Clone)]
pub struct WalkCriterion {
    /// Held episodes per check (one per environment).
    pub episodes: usize,
    /// Length of each held episode \[s\].
    pub episode_length_s: f64,
    /// Forward command during the held episodes \[m/s\].
    pub command: f64,
    /// Mean forward speed that counts as walking \[m/s\].
    pub target_speed: f64,
    /// Seed of the held episodes' initial states (apart from training's).
    pub seed: u64,
}

impl WalkCriterion {
    /// Whether a checkpoint's held fitness counts as walking.
    pub fn walks(&self, f: &FitnessStats) -> bool {
        f.episodes > 0 && f.mean_speed >= self.target_speed && f.fall_rate == 0.0
    }
}

/// One scored checkpoint.
#[derive(Debug, Clone, Serialize)]
pub struct WalkCheck {
    /// Iterations trained.
    pub iteration: u64,
    /// Environment steps trained.
    pub env_steps: u64,
    /// Training wall time so far, checks excluded \[s\].
    pub train_s: f64,
    /// Held fitness of the checkpoint.
    pub fitness: FitnessStats,
    /// Whether it walks.
    pub walks: bool,
}

/// One training's result.
#[derive(Debug, Clone, Serialize)]
pub struct WalkResult {
    /// Terrain trained and scored on.
    pub terrain: TerrainKind,
    /// Training seed.
    pub seed: u64,
    /// Every check, in order.
    pub checks: Vec<WalkCheck>,
    /// The first check that walks, if any.
    pub first_walk: Option<WalkCheck>,
    /// Environment steps per second of the training loop, checks excluded.
    pub loop_steps_per_s: f64,
    /// Process CPU time ÷ wall time of the training, checks excluded (cores kept busy).
    pub cores_busy: f64,
}

struct Checker<'a> {
    setup: &'a TrainSetup,
    criterion: &'a WalkCriterion,
    checks: Vec<WalkCheck>,
    /// (env steps, elapsed s) of the last iteration.
    last: (u64, f64),
    /// Time spent scoring, to take out of the training's clock.
    checking: Duration,
    checking_cpu: f64,
}

impl TrainObserver for Checker<'_> {
    fn on_iteration(&mut self, m: &IterationMetrics) -> Result<(), String> {
        self.last = (m.env_steps, m.elapsed_s);
        Ok(())
    }

    fn on_checkpoint(&mut self, iteration: u64, path: &Path) -> Result<Flow, String> {
        let (t0, cpu0) = (Instant::now(), cpu_seconds());
        let ckpt = Checkpoint::load(path).map_err(|e| e.to_string())?;
        let c = self.criterion;
        let cfg = EvalConfig {
            terrain: self.setup.sim.terrain.kind,
            level: 0,
            episodes: c.episodes,
            episode_length: c.episode_length_s,
            seed: c.seed,
            threads: self.setup.train.threads,
            target_speed: c.target_speed,
            command: Some(c.command),
            record: false,
        };
        let fitness = evaluate(&ckpt, self.setup.spec.clone(), &cfg)
            .map_err(|e| e.to_string())?
            .fitness;
        let check = WalkCheck {
            iteration,
            env_steps: self.last.0,
            train_s: self.last.1 - self.checking.as_secs_f64(),
            fitness,
            walks: c.walks(&fitness),
        };
        tracing::info!(
            "{} seed {}: {:.1} M steps, {:.0} s: {:.2} m/s, falls {:.0} %",
            cfg.terrain,
            self.setup.train.seed,
            check.env_steps as f64 / 1e6,
            check.train_s,
            fitness.mean_speed,
            fitness.fall_rate * 100.0
        );
        let walks = check.walks;
        self.checks.push(check);
        self.checking += t0.elapsed();
        self.checking_cpu += cpu_seconds() - cpu0;
        Ok(if walks { Flow::Stop } else { Flow::Continue })
    }
}

/// Trains `reward` with `setup` (its `train.checkpoint_every` sets how often checks run), scoring
/// each checkpoint on `setup.sim.terrain.kind` until one walks or the step budget is spent.
pub fn walk_bench(
    setup: &TrainSetup,
    reward: &dyn Reward,
    criterion: &WalkCriterion,
) -> Result<WalkResult, RlError> {
    let mut checker = Checker {
        setup,
        criterion,
        checks: Vec::new(),
        last: (0, 0.0),
        checking: Duration::ZERO,
        checking_cpu: 0.0,
    };
    let cpu0 = cpu_seconds();
    let summary = train(setup, reward, &mut checker)?;
    let train_s = summary.elapsed_s - checker.checking.as_secs_f64();
    let cores_busy = (cpu_seconds() - cpu0 - checker.checking_cpu) / train_s.max(1e-9);
    Ok(WalkResult {
        terrain: setup.sim.terrain.kind,
        seed: setup.train.seed,
        first_walk: checker.checks.iter().find(|c| c.walks).cloned(),
        loop_steps_per_s: summary.env_steps as f64 / train_s.max(1e-9),
        cores_busy,
        checks: checker.checks,
    })
}
