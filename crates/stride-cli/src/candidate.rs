//! Training an LLM-written reward (`stride train --reward FILE.rs`): the candidate is checked, then
//! trained in a sandboxed child (`stride worker train`, whose body is
//! `stride_search::worker::trainer`), and how that ended is reported.

use anyhow::{Context, Result, bail};
use stride_reward::{Checker, Compiler, smoke_limits};
use stride_rl::IterationMetrics;
use stride_robot::RobotSpec;
use stride_search::{WorkerJob, run_training};

use crate::train_cmd::progress_bar;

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
            verdict.class.map_or("?", |c| c.name()),
            verdict.message
        );
    }
    let bar = (!quiet).then(progress_bar);
    let mut on_line = |line: &str| {
        // The worker's own type; a line that is not one (the worker ran candidate code) moves
        // nothing.
        if let (Some(b), Ok(m)) = (&bar, serde_json::from_str::<IterationMetrics>(line)) {
            b.set_position((m.progress.clamp(0.0, 1.0) * 1000.0) as u64);
            b.set_message(format!(
                "it {} | {:.0} steps/s | speed {:.2} m/s | success {:.0}%",
                m.iteration,
                m.fps,
                m.fitness.mean_speed,
                100.0 * m.fitness.success_rate
            ));
        }
    };
    let result = run_training(&exe, &checker.compiler, spec, job, &mut on_line, &|| false)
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
