//! Training an LLM-written reward: the orchestrator side (`stride train --reward FILE.rs`) checks
//! the candidate, then runs the training in a sandboxed child (`stride worker train`) and classifies
//! how it ended; the worker side loads the library, seals itself with seccomp and trains.

use std::path::Path;

use anyhow::{Context, Result, bail};
use stride_reward::sandbox::seal;
use stride_reward::{
    Checker, Compiler, Failure, FailureClass, GuardedReward, LoadedReward, smoke_limits,
};
use stride_rl::{RlError, TrainSetup};
use stride_robot::RobotSpec;
use stride_search::{TrainResult, Trained, WorkerJob, WorkerLaunch, run_training};

use crate::train_cmd::{Outputs, progress_bar};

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
    let bar = (!quiet).then(progress_bar);
    let mut on_line = |line: &str| {
        if let (Some(b), Ok(m)) = (&bar, serde_json::from_str::<serde_json::Value>(line)) {
            b.set_position((m["progress"].as_f64().unwrap_or(0.0) * 1000.0) as u64);
            b.set_message(format!(
                "it {} | {:.0} steps/s | speed {:.2} m/s | success {:.0}%",
                m["iteration"],
                m["fps"].as_f64().unwrap_or(0.0),
                m["mean_speed"].as_f64().unwrap_or(0.0),
                100.0 * m["success_rate"].as_f64().unwrap_or(0.0)
            ));
        }
    };
    let result = run_training(&exe, &checker.compiler, spec, job, &mut on_line)
        .with_context(|| format!("{}: cannot run the training worker", job.out.display()))?;
    if let Some(b) = &bar {
        b.finish();
    }
    let failure = match result {
        Ok(summary) => {
            println!(
                "trained {} iterations, {} env steps in {:.1} s ({:.0} steps/s, {:.2} cores busy on average) in a sandboxed worker; policy: {}",
                summary.iterations,
                summary.env_steps,
                summary.elapsed_s,
                summary.env_steps as f64 / summary.elapsed_s.max(1e-9),
                summary.cores_busy,
                summary.policy.display()
            );
            if summary.stopped_by_time {
                println!(
                    "note: stopped by the --max-minutes guard before the {} step budget",
                    job.train.total_steps
                );
            }
            return Ok(());
        }
        Err(f) => f,
    };
    bail!("{}: {}", job.source.display(), failure)
}

/// The worker: load the library the orchestrator compiled, seal, train, write `result.json`.
pub fn worker_train(job_path: &Path) -> Result<()> {
    let launch: WorkerLaunch = serde_json::from_slice(
        &std::fs::read(job_path).with_context(|| format!("{}: cannot read", job_path.display()))?,
    )
    .with_context(|| format!("{}: not a worker job", job_path.display()))?;
    let (job, library) = (&launch.job, &launch.library);
    let spec = match &job.robot {
        Some(d) => RobotSpec::load(d)?,
        None => RobotSpec::humanoid16(),
    };
    let finish = |r: TrainResult| -> Result<()> {
        std::fs::write(job.out.join("result.json"), serde_json::to_vec_pretty(&r)?)?;
        Ok(())
    };
    let mut out = Outputs::open(&job.out)?;
    // Sealed before the candidate's library is loaded: read only the library and the robot's
    // files, write only the job folder (the same policy the mount view was built from).
    seal(&launch.fs_policy()).map_err(anyhow::Error::msg)?;
    let reward = match LoadedReward::load(library, &job.reward) {
        Ok(r) => GuardedReward::new(r),
        Err(failure) => return finish(TrainResult::Failed { failure }),
    };
    // A hung call cannot be interrupted: the watchdog records the fault and ends the process.
    let result_path = job.out.join("result.json");
    reward.watch(move |failure| {
        let failed = TrainResult::Failed { failure };
        if let Ok(bytes) = serde_json::to_vec_pretty(&failed) {
            let _ = std::fs::write(&result_path, bytes);
        }
        std::process::exit(1);
    });
    let setup = TrainSetup {
        spec,
        robot_dir: job.robot.clone(),
        sim: job.sim.clone(),
        train: job.train.clone(),
        out: job.out.clone(),
    };
    let cpu0 = crate::train_cmd::process_cpu_seconds();
    let trained = stride_rl::train(&setup, &reward, &mut out);
    if let Some(failure) = reward.finish() {
        return finish(TrainResult::Failed { failure });
    }
    match trained {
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
