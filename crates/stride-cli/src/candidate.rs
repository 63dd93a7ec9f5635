//! Training an LLM-written reward: the orchestrator side (`stride train --reward FILE.rs`) checks
//! the candidate, then runs the training in a sandboxed child (`stride worker train`) and classifies
//! how it ended; the worker side loads the library, seals itself with seccomp and trains.

use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use stride_reward::sandbox::{Limits, apply_limits, deny_exec_and_network, wait_with_deadline};
use stride_reward::{Checker, Compiler, Failure, FailureClass, LoadedReward, smoke_limits};
use stride_rl::{RlError, TrainSetup, TrainSummary};
use stride_robot::RobotSpec;

use crate::train_cmd::{Outputs, WorkerJob, progress_bar};

/// `out/result.json`, written by the worker.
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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Trained {
    /// Iterations run.
    pub iterations: u64,
    /// Environment steps.
    pub env_steps: u64,
    /// Wall time [s].
    pub elapsed_s: f64,
    /// Average number of cores the worker kept busy (CPU time ÷ wall time).
    pub cores_busy: f64,
    /// The final policy.
    pub policy: std::path::PathBuf,
}

impl Trained {
    fn new(s: TrainSummary, cpu_seconds: f64) -> Trained {
        Trained {
            iterations: s.iterations,
            env_steps: s.env_steps,
            elapsed_s: s.elapsed_s,
            cores_busy: cpu_seconds / s.elapsed_s.max(1e-9),
            policy: s.policy,
        }
    }
}

/// Limits of a training worker: the wall clock is the time budget plus a grace period.
fn train_limits(job: &WorkerJob) -> Limits {
    let budget = job.train.max_minutes.map_or(24.0 * 3600.0, |m| m * 60.0);
    let wall = Duration::from_secs_f64(budget + 120.0);
    Limits {
        cpu_seconds: (wall.as_secs_f64() * job.train.threads as f64) as u64 + 60,
        memory_bytes: 8 << 30,
        wall,
        max_file_bytes: 8 << 30,
        max_files: 1024,
    }
}

/// Checks the candidate, trains it in a worker process and reports how that ended.
pub fn train_candidate(job: &WorkerJob, spec: &RobotSpec, quiet: bool) -> Result<()> {
    let source = std::fs::read_to_string(&job.source)
        .with_context(|| format!("{}: cannot read", job.source.display()))?;
    let exe =
        std::env::current_exe().context("cannot find the stride executable for the worker")?;
    let checker = Checker {
        compiler: Compiler::default(),
        worker_exe: exe.clone(),
        robot_dir: job.robot.clone(),
        limits: smoke_limits(),
    };
    let verdict = checker.check_source(&source, spec);
    if !verdict.accepted {
        bail!(
            "{}: rejected ({}):\n{}",
            job.source.display(),
            verdict.class.unwrap_or("?"),
            verdict.message
        );
    }
    let job_path = job.out.join("job.json");
    std::fs::write(&job_path, serde_json::to_vec_pretty(job)?)
        .with_context(|| format!("{}: cannot write", job_path.display()))?;
    let _ = std::fs::remove_file(job.out.join("result.json"));
    let limits = train_limits(job);
    let mut cmd = Command::new(&exe);
    cmd.args(["worker", "train", "--job"])
        .arg(&job_path)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    apply_limits(&mut cmd, limits.clone());
    let mut child = cmd.spawn().context("cannot start the training worker")?;
    let stdout = child.stdout.take().expect("piped");
    let stderr = child.stderr.take().expect("piped");
    let bar = (!quiet).then(progress_bar);
    let bar2 = bar.clone();
    let progress = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let (Some(b), Ok(m)) = (&bar2, serde_json::from_str::<serde_json::Value>(&line)) {
                b.set_position((m["progress"].as_f64().unwrap_or(0.0) * 1000.0) as u64);
                b.set_message(format!(
                    "it {} | {:.0} steps/s | speed {:.2} m/s | success {:.0}%",
                    m["iteration"],
                    m["fps"].as_f64().unwrap_or(0.0),
                    m["mean_speed"].as_f64().unwrap_or(0.0),
                    100.0 * m["success_rate"].as_f64().unwrap_or(0.0)
                ));
            }
        }
    });
    let errors = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut std::io::Read::take(stderr, 64 * 1024), &mut s);
        s
    });
    let status = wait_with_deadline(&mut child, limits.wall);
    let _ = progress.join();
    let stderr = errors.join().unwrap_or_default();
    if let Some(b) = &bar {
        b.finish();
    }
    let result = std::fs::read(job.out.join("result.json"))
        .ok()
        .and_then(|b| serde_json::from_slice::<TrainResult>(&b).ok());
    let failure = match (status, result) {
        (Some(_), Some(TrainResult::Trained { summary })) => {
            println!(
                "trained {} iterations, {} env steps in {:.1} s ({:.0} steps/s, {:.2} cores busy on average) in a sandboxed worker; policy: {}",
                summary.iterations,
                summary.env_steps,
                summary.elapsed_s,
                summary.env_steps as f64 / summary.elapsed_s.max(1e-9),
                summary.cores_busy,
                summary.policy.display()
            );
            return Ok(());
        }
        (Some(_), Some(TrainResult::Failed { failure })) => failure,
        (None, _) => Failure::new(
            FailureClass::TrainTimedOut,
            format!(
                "training ran past its {} s limit and was killed",
                limits.wall.as_secs()
            ),
        ),
        (Some(st), None) => {
            let memory =
                stderr.contains("memory allocation") || stderr.contains("capacity overflow");
            if memory {
                Failure::new(FailureClass::TrainOutOfMemory, "training ran out of memory")
            } else {
                let how = st
                    .signal()
                    .map_or(format!("{st}"), |s| format!("signal {s}"));
                Failure::new(
                    FailureClass::TrainCrashed,
                    format!("the training worker crashed ({how})"),
                )
            }
        }
    };
    let write = serde_json::to_vec_pretty(&TrainResult::Failed {
        failure: failure.clone(),
    })?;
    let _ = std::fs::write(job.out.join("result.json"), write);
    bail!("{}: {}", job.source.display(), failure)
}

/// The worker: compile (from the cache), load, seal, train, write `result.json`.
pub fn worker_train(job_path: &Path) -> Result<()> {
    let job: WorkerJob = serde_json::from_slice(
        &std::fs::read(job_path).with_context(|| format!("{}: cannot read", job_path.display()))?,
    )
    .with_context(|| format!("{}: not a worker job", job_path.display()))?;
    let spec = match &job.robot {
        Some(d) => RobotSpec::load(d)?,
        None => RobotSpec::humanoid16(),
    };
    let finish = |r: TrainResult| -> Result<()> {
        std::fs::write(job.out.join("result.json"), serde_json::to_vec_pretty(&r)?)?;
        Ok(())
    };
    let source = std::fs::read_to_string(&job.source)?;
    let compiled = match Compiler::default().compile(&source, &spec) {
        Ok(c) => c,
        Err(failure) => return finish(TrainResult::Failed { failure }),
    };
    let reward = match LoadedReward::load(&compiled.library, &job.reward) {
        Ok(r) => r,
        Err(failure) => return finish(TrainResult::Failed { failure }),
    };
    let mut out = Outputs::open(&job.out)?;
    deny_exec_and_network().map_err(anyhow::Error::msg)?;
    let setup = TrainSetup {
        spec,
        robot_dir: job.robot.clone(),
        sim: job.sim.clone(),
        train: job.train.clone(),
        out: job.out.clone(),
    };
    let cpu0 = crate::train_cmd::process_cpu_seconds();
    match stride_rl::train(&setup, &reward, &mut out) {
        Ok(summary) => finish(TrainResult::Trained {
            summary: Trained::new(summary, crate::train_cmd::process_cpu_seconds() - cpu0),
        }),
        Err(RlError::Diverged { iteration, what }) => finish(TrainResult::Failed {
            failure: Failure::new(
                FailureClass::TrainDiverged,
                format!(
                    "training diverged at iteration {iteration}: {what} became non-finite; scale the reward terms down"
                ),
            ),
        }),
        Err(e) => finish(TrainResult::Failed {
            failure: Failure::new(FailureClass::TrainCrashed, e.to_string()),
        }),
    }
}
