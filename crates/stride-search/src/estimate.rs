//! How long a run will take on this machine, from a short measured training before it starts.
//! Budgets are steps, so the duration is the one thing that changes from machine to machine; the
//! run says it up front instead of silently running for three times as long somewhere else.

use std::path::Path;
use std::time::Instant;

use stride_rl::{IterationMetrics, TrainConfig, TrainObserver, TrainSetup};
use stride_robot::RobotSpec;
use stride_sim::SimConfig;

use crate::config::RunConfig;
use crate::error::SearchError;

/// PPO iterations of the probe; the first is not timed (allocation, page faults, thread start).
const PROBE_ITERATIONS: u64 = 4;

/// The measured speeds and the estimate built from them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Training loop speed of one candidate worker (its thread count, beside the run's other
    /// workers) \[env steps/s\].
    pub candidate_steps_per_s: f64,
    /// Training loop speed of one final training \[env steps/s\].
    pub final_steps_per_s: f64,
    /// Estimated wall time of the whole run \[s\] (LLM answering time not included).
    pub total_s: f64,
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "estimated duration on this machine: {:.0} min (training measured at {:.1} k env steps/s per candidate worker beside the others, {:.1} k for the final stage; LLM time not included)",
            self.total_s / 60.0,
            self.candidate_steps_per_s / 1e3,
            self.final_steps_per_s / 1e3
        )
    }
}

struct Timer {
    started: Option<(Instant, u64)>,
    last: (Instant, u64),
}

impl TrainObserver for Timer {
    fn on_iteration(&mut self, m: &IterationMetrics) -> Result<(), String> {
        let now = (Instant::now(), m.env_steps);
        if self.started.is_none() {
            self.started = Some(now);
        }
        self.last = now;
        Ok(())
    }
}

/// Env steps/s of each of `copies` short trainings with the human reward on `threads` threads,
/// run at once as the run's jobs will be (a lone probe would overstate the speed of trainings
/// that share the cores, more so with the overlapped pipeline's second thread).
fn probe(
    spec: &RobotSpec,
    sim: &SimConfig,
    train: &TrainConfig,
    threads: usize,
    copies: usize,
    scratch: &Path,
) -> Result<f64, SearchError> {
    let mut train = train.clone();
    train.threads = threads;
    train.total_steps = PROBE_ITERATIONS * (train.ppo.num_envs * train.ppo.num_steps) as u64;
    train.max_minutes = Some(2.0);
    train.curriculum = None;
    train.human_reference = true;
    train.checkpoint_every = 1_000_000_000;
    let one = |k: usize| -> Result<f64, SearchError> {
        let out = scratch.join(format!("probe{k}"));
        std::fs::create_dir_all(&out).map_err(crate::error::io(&out))?;
        let setup = TrainSetup {
            spec: spec.clone(),
            robot_dir: None,
            sim: sim.clone(),
            train: train.clone(),
            out,
        };
        let mut timer = Timer {
            started: None,
            last: (Instant::now(), 0),
        };
        stride_rl::train(&setup, &stride_reward::HUMAN, &mut timer)
            .map_err(|e| SearchError::Setup(format!("measuring this machine's speed: {e}")))?;
        let (t0, s0) = timer.started.unwrap_or(timer.last);
        let (t1, s1) = timer.last;
        let dt = (t1 - t0).as_secs_f64();
        Ok(if dt > 0.0 && s1 > s0 {
            (s1 - s0) as f64 / dt
        } else {
            f64::NAN
        })
    };
    let speeds: Vec<Result<f64, SearchError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..copies.max(1))
            .map(|k| s.spawn(move || one(k)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let _ = std::fs::remove_dir_all(scratch);
    let speeds = speeds.into_iter().collect::<Result<Vec<f64>, _>>()?;
    Ok(speeds.iter().sum::<f64>() / speeds.len() as f64)
}

/// Measures this machine and estimates the run of `cfg` on `terrains` terrains: every training
/// at its probed speed, `jobs` at a time, plus the held evaluations.
pub fn estimate(
    cfg: &RunConfig,
    spec: &RobotSpec,
    sim: &SimConfig,
    train: &TrainConfig,
    terrains: usize,
    scratch: &Path,
) -> Result<Estimate, SearchError> {
    let b = &cfg.budget;
    let jobs = cfg.jobs.max(1) as usize;
    let cand = probe(spec, sim, train, cfg.worker_threads(), jobs, scratch)?;
    let final_threads = cfg.threads_for(cfg.runs);
    let final_copies = (cfg.runs as usize).clamp(1, jobs);
    let fin = if final_threads == cfg.worker_threads() && final_copies == jobs {
        cand
    } else {
        probe(spec, sim, train, final_threads, final_copies, scratch)?
    };
    let jobs = jobs as f64;
    let trainings = (cfg.iterations * cfg.samples) as f64
        + if b.baselines { 2.0 } else { 0.0 }
        + if cfg.init_reward.is_some() { 1.0 } else { 0.0 };
    let round = |n: f64, j: f64| (n / j).ceil();
    let candidate_s = round(trainings, jobs) * b.candidate_steps as f64 / cand;
    let final_s = round(cfg.runs as f64, jobs) * b.final_steps as f64 / fin;
    // Held evaluation: eval_episodes × episode length at 50 Hz control, stepped about as fast as
    // training collects, per candidate; the final policies on every terrain of the task.
    let eval_steps = b.eval_episodes as f64 * 10.0 * 50.0;
    let eval_s = (trainings + 3.0 * cfg.runs as f64) * eval_steps / cand;
    Ok(Estimate {
        candidate_steps_per_s: cand,
        final_steps_per_s: fin,
        total_s: terrains as f64 * (candidate_s + final_s + eval_s),
    })
}
