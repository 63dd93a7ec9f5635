//! The worker side of `stride worker train --job FILE`: load the library the orchestrator (or a
//! node's job runner) compiled, seal the process, train, and write `result.json`.

use std::path::Path;

use stride_reward::sandbox::{process_cpu_seconds, seal};
use stride_reward::{Failure, FailureClass, GuardedReward, LoadedReward};
use stride_rl::{RlError, TrainLogs, TrainSetup};
use stride_robot::RobotSpec;

use super::{TrainResult, Trained, WorkerLaunch};
use crate::error::{SearchError, io};

/// Runs the training worker for the launch file `job_path`. Candidate failures are written to
/// `result.json`; the error is what keeps the worker from even starting.
pub fn train_worker(job_path: &Path) -> Result<(), SearchError> {
    let bytes = std::fs::read(job_path).map_err(io(job_path))?;
    let launch: WorkerLaunch = serde_json::from_slice(&bytes).map_err(|e| SearchError::Io {
        path: job_path.to_path_buf(),
        reason: format!("not a worker job: {e}"),
    })?;
    let (job, library) = (&launch.job, &launch.library);
    let spec = match &job.robot {
        Some(d) => RobotSpec::load(d).map_err(|e| SearchError::Setup(e.to_string()))?,
        None => RobotSpec::humanoid16(),
    };
    let result_path = job.out.join("result.json");
    let finish = |r: TrainResult| -> Result<(), SearchError> {
        let bytes = serde_json::to_vec_pretty(&r).map_err(|e| SearchError::Io {
            path: result_path.clone(),
            reason: e.to_string(),
        })?;
        std::fs::write(&result_path, bytes).map_err(io(&result_path))
    };
    let mut logs = TrainLogs::open(&job.out, true).map_err(|e| SearchError::Io {
        path: e.path,
        reason: e.source.to_string(),
    })?;
    // Sealed before the candidate's library is loaded: read only the library and the robot's
    // files, write only the job folder (the same policy the mount view was built from).
    seal(&launch.fs_policy()).map_err(SearchError::Setup)?;
    let reward = match LoadedReward::load(library, &job.reward) {
        Ok(r) => GuardedReward::new(r),
        Err(failure) => return finish(TrainResult::Failed { failure }),
    };
    // A hung call cannot be interrupted: the watchdog records the fault and ends the process.
    let watched = result_path.clone();
    reward.watch(move |failure| {
        let failed = TrainResult::Failed { failure };
        if let Ok(bytes) = serde_json::to_vec_pretty(&failed) {
            let _ = std::fs::write(&watched, bytes);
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
    let cpu0 = process_cpu_seconds();
    let trained = stride_rl::train(&setup, &reward, &mut logs);
    if let Some(failure) = reward.finish() {
        return finish(TrainResult::Failed { failure });
    }
    finish(match trained {
        Ok(summary) => TrainResult::Trained {
            summary: Trained::new(summary, process_cpu_seconds() - cpu0),
        },
        Err(RlError::Diverged { iteration, what }) => TrainResult::Failed {
            failure: Failure::new(
                FailureClass::TrainDiverged,
                format!(
                    "training diverged at iteration {iteration}: {what} became non-finite; scale the reward terms down"
                ),
            ),
        },
        Err(e) => TrainResult::Failed {
            failure: Failure::new(FailureClass::TrainCrashed, e.to_string()),
        },
    })
}
