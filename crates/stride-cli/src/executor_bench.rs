//! `stride bench executor`: what each executor adds to a candidate. N tiny training jobs (the
//! human reward, an 8-environment network whose first PPO iteration takes milliseconds) go to
//! the executor as one batch; per job, the time from submission to its first progress line (the
//! queue, the job runner's start, the compile from the cache, MuJoCo's model build and one
//! iteration) and to its outcome.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use stride_rl::{IterationMetrics, TrainConfig};
use stride_search::exec::{JobObserver, from_config, run_jobs};
use stride_search::job::{EvalPlan, JobOutcome, JobSpec, PolicyChoice};
use stride_search::{ExecutorConfig, ExecutorKind, JobHandle};
use stride_sim::SimConfig;

/// `stride bench executor`
#[derive(Debug, Args)]
pub struct ExecutorBenchArgs {
    /// local, slurm or ray.
    #[arg(long, default_value = "local")]
    executor: ExecutorKind,
    /// Jobs in the batch.
    #[arg(long, default_value_t = 4)]
    jobs: usize,
    /// Jobs running at once (the local executor's slots).
    #[arg(long, default_value_t = 2)]
    slots: usize,
    /// The Ray head's address.
    #[arg(long, default_value = "http://127.0.0.1:8265")]
    ray_address: String,
    /// Work folder (default: a new temporary one; it must be visible to the nodes).
    #[arg(long)]
    dir: Option<std::path::PathBuf>,
}

#[derive(Serialize)]
struct ExecutorBench {
    executor: String,
    jobs: usize,
    to_first_progress_s: Vec<f64>,
    median_to_first_progress_s: f64,
    median_to_outcome_s: f64,
    batch_s: f64,
}

struct FirstLine {
    t0: Instant,
    first: Mutex<BTreeMap<usize, Duration>>,
}

impl JobObserver for FirstLine {
    fn submitted(&self, _index: usize, _handle: &JobHandle) {}
    fn ended(&self, _index: usize, _outcome: &JobOutcome, _took: Duration) {}
    fn progress(&self, index: usize, _m: &IterationMetrics) {
        self.first
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .entry(index)
            .or_insert(self.t0.elapsed());
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

pub fn bench_executor(a: ExecutorBenchArgs) -> Result<()> {
    let exe = std::env::current_exe().context("cannot find the stride executable")?;
    let dir = match &a.dir {
        Some(d) => d.clone(),
        None => tempfile_dir()?,
    };
    let mut cfg = ExecutorConfig {
        kind: a.executor,
        ..ExecutorConfig::default()
    };
    cfg.ray.address = a.ray_address.clone();
    cfg.slurm.poll_s = 0.1;
    cfg.slurm.mem_gb = 2;
    cfg.ray.poll_s = 0.1;
    let exec = from_config(&cfg, a.slots, &exe, &dir);
    exec.prepare()?;
    let mut train = TrainConfig {
        total_steps: 8 * 8 * 4,
        threads: 1,
        ..TrainConfig::default()
    };
    train.ppo.num_envs = 8;
    train.ppo.num_steps = 8;
    train.ppo.actor_hidden = vec![16];
    train.ppo.critic_hidden = vec![16];
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis());
    let jobs: Vec<JobSpec> = (0..a.jobs)
        .map(|i| JobSpec {
            id: format!("bench/job{i}"),
            source: stride_reward::HUMAN.source().to_string(),
            robot: None,
            sim: SimConfig::default(),
            train: train.clone(),
            eval: EvalPlan {
                episodes: 1,
                episode_length_s: 1.0,
                seed: i as u64,
                target_speed: 1.0,
                command: 1.0,
                threads: 1,
                choice: PolicyChoice::Last,
                terrains: Vec::new(),
            },
            dir: dir.join(format!("bench-{stamp}/job{i}")),
        })
        .collect();
    let obs = FirstLine {
        t0: Instant::now(),
        first: Mutex::new(BTreeMap::new()),
    };
    let done = run_jobs(&*exec, &jobs, &BTreeMap::new(), &obs)?;
    let batch_s = obs.t0.elapsed().as_secs_f64();
    for (j, (o, _)) in jobs.iter().zip(&done) {
        if let JobOutcome::Failed { failure } = o {
            bail!("{}: {failure}", j.id);
        }
    }
    let first: Vec<f64> = obs
        .first
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .values()
        .map(|d| d.as_secs_f64())
        .collect();
    let r = ExecutorBench {
        executor: exec.name().into(),
        jobs: a.jobs,
        median_to_first_progress_s: median(first.clone()),
        to_first_progress_s: first,
        median_to_outcome_s: median(done.iter().map(|(_, d)| d.as_secs_f64()).collect()),
        batch_s,
    };
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}

/// A fresh folder under the system's temporary directory (kept: the jobs' logs are in it).
fn tempfile_dir() -> Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("stride-bench-executor-{}", std::process::id()));
    std::fs::create_dir_all(&d).with_context(|| format!("{}: cannot create", d.display()))?;
    Ok(d)
}
