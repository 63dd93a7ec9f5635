//! Training one reward in a sandboxed worker process (`stride worker train --job FILE`), both
//! sides: [`run_training`] starts it and classifies how it ended when it wrote no result, and
//! [`trainer::train_worker`] is the worker itself. The job file goes in, JSON lines of progress
//! come out on stdout, and `result.json` is written at the end.

pub mod trainer;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use stride_reward::child::{Crash, run_child, stderr_tail};
use stride_reward::sandbox::{FsPolicy, Limits, isolate_worker, real_path};
use stride_reward::{Compiler, Failure, FailureClass};
use stride_rl::{TrainConfig, TrainSummary};
use stride_robot::RobotSpec;
use stride_sim::SimConfig;

/// What a training worker is asked to do.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WorkerJob {
    /// Candidate reward source.
    pub source: PathBuf,
    /// Reward name recorded in checkpoints.
    pub reward: String,
    /// Robot folder (`None` = built-in).
    pub robot: Option<PathBuf>,
    /// Simulation settings.
    pub sim: SimConfig,
    /// Training settings.
    pub train: TrainConfig,
    /// Output folder.
    pub out: PathBuf,
}

/// `out/job.json`, what the worker reads: the job and the reward library the orchestrator
/// compiled (or found in its cache, verified) for it. The worker never compiles: its mount view
/// holds neither the toolchain nor the cache, only this library, read-only.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WorkerLaunch {
    /// The job, its paths resolved to real ones.
    pub job: WorkerJob,
    /// The compiled candidate.
    pub library: PathBuf,
}

impl WorkerLaunch {
    /// What the worker may reach: the library and the robot folder read-only, the job folder
    /// read-write. The orchestrator builds the worker's mount view from it, and the worker its
    /// Landlock fence, so the two layers cannot disagree.
    pub fn fs_policy(&self) -> FsPolicy {
        FsPolicy {
            read: std::iter::once(self.library.clone())
                .chain(self.job.robot.clone())
                .collect(),
            write: vec![self.job.out.clone()],
        }
    }
}

/// `out/result.json`, written by the worker (or by the orchestrator when the worker died).
#[derive(Debug, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum TrainResult {
    /// Training finished.
    Trained {
        /// Its summary.
        summary: Trained,
    },
    /// Training failed.
    Failed {
        /// Why.
        failure: Failure,
    },
}

/// The parts of a [`TrainSummary`] the orchestrator needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trained {
    /// Iterations run.
    pub iterations: u64,
    /// Environment steps.
    pub env_steps: u64,
    /// Wall time \[s\].
    pub elapsed_s: f64,
    /// Average number of cores the worker kept busy (CPU time ÷ wall time).
    pub cores_busy: f64,
    /// The final policy.
    pub policy: PathBuf,
    /// Whether the wall-time guard ended training before its step budget.
    pub stopped_by_time: bool,
}

impl Trained {
    /// From a training summary and the CPU seconds the training used.
    pub fn new(s: TrainSummary, cpu_seconds: f64) -> Trained {
        Trained {
            iterations: s.iterations,
            env_steps: s.env_steps,
            elapsed_s: s.elapsed_s,
            cores_busy: cpu_seconds / s.elapsed_s.max(1e-9),
            policy: s.policy,
            stopped_by_time: s.stopped_by_time,
        }
    }
}

/// Extra wall time a worker gets beyond its training budget (start-up, compile from cache,
/// the final checkpoint) before it is killed as timed out.
pub const GRACE: Duration = Duration::from_secs(120);

/// Limits of a training worker: the wall clock is the time budget plus [`GRACE`].
pub fn train_limits(train: &TrainConfig) -> Limits {
    let budget = train.max_minutes.map_or(24.0 * 3600.0, |m| m * 60.0);
    let wall = Duration::from_secs_f64(budget) + GRACE;
    Limits {
        cpu_seconds: (wall.as_secs_f64() * train.threads as f64) as u64 + 60,
        memory_bytes: 8 << 30,
        wall,
        max_file_bytes: 8 << 30,
        max_files: 1024,
    }
}

/// Runs `job` in a worker (`worker_exe worker train --job out/job.json`), calling `on_line` with
/// each progress line (one JSON object per training iteration). The candidate is compiled here
/// (from `compiler`'s cache when it was checked before). Returns how training ended; the outer
/// error is an I/O failure of the orchestrator itself. `result.json` always exists after.
pub fn run_training(
    worker_exe: &Path,
    compiler: &Compiler,
    spec: &RobotSpec,
    job: &WorkerJob,
    on_line: &mut dyn FnMut(&str),
    cancelled: &dyn Fn() -> bool,
) -> std::io::Result<Result<Trained, Failure>> {
    std::fs::create_dir_all(&job.out)?;
    let result_path = job.out.join("result.json");
    let _ = std::fs::remove_file(&result_path);
    let library = match std::fs::read_to_string(&job.source)
        .map_err(|e| {
            Failure::new(
                FailureClass::Compile,
                format!("{}: {e}", job.source.display()),
            )
        })
        .and_then(|source| compiler.compile(&source, spec))
    {
        Ok(c) => real_path(&c.library),
        Err(failure) => return record_failure(&result_path, failure),
    };
    // The worker sees only real paths (its mount view is built of them).
    let mut job = job.clone();
    job.out = real_path(&job.out);
    job.source = real_path(&job.source);
    job.robot = job.robot.as_deref().map(real_path);
    let job_path = job.out.join("job.json");
    let launch = WorkerLaunch {
        job: job.clone(),
        library,
    };
    std::fs::write(&job_path, serde_json::to_vec_pretty(&launch)?)?;
    let limits = train_limits(&job.train);
    let mut cmd = Command::new(worker_exe);
    cmd.args(["worker", "train", "--job"])
        .arg(&job_path)
        .stdin(Stdio::null());
    isolate_worker(&mut cmd, limits.clone(), worker_exe, &launch.fs_policy());
    let end = run_child(&mut cmd, limits.wall, on_line, cancelled)?;
    let result = std::fs::read(&result_path)
        .ok()
        .and_then(|b| serde_json::from_slice::<TrainResult>(&b).ok());
    let failure = match (end.status, result) {
        (Some(_), Some(TrainResult::Trained { summary })) => return Ok(Ok(summary)),
        (Some(_), Some(TrainResult::Failed { failure })) => failure,
        (None, _) if end.cancelled => Failure::new(
            FailureClass::TrainCancelled,
            "training was cancelled before it finished",
        ),
        (None, _) => Failure::new(
            FailureClass::TrainTimedOut,
            format!(
                "training ran past its {} s limit and was killed",
                limits.wall.as_secs()
            ),
        ),
        (Some(st), None) => match Crash::of(&st, &end.stderr) {
            Crash::OutOfMemory => {
                Failure::new(FailureClass::TrainOutOfMemory, "training ran out of memory")
            }
            _ => Failure::new(
                FailureClass::TrainCrashed,
                format!(
                    "the training worker crashed ({st}): {}",
                    stderr_tail(&end.stderr, 3)
                ),
            ),
        },
    };
    record_failure(&result_path, failure)
}

/// Writes `failure` as the job's `result.json` and returns it.
fn record_failure(
    result_path: &Path,
    failure: Failure,
) -> std::io::Result<Result<Trained, Failure>> {
    let failed = TrainResult::Failed {
        failure: failure.clone(),
    };
    std::fs::write(result_path, serde_json::to_vec_pretty(&failed)?)?;
    Ok(Err(failure))
}
