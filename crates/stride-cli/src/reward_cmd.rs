//! `stride reward check` and `stride worker smoke`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use stride_reward::{Checker, Compiler, smoke_limits};
use stride_robot::RobotSpec;

/// `stride reward …`
#[derive(Debug, Subcommand)]
pub enum RewardCommand {
    /// Validate, compile and smoke-test a reward without training; exit code 0 only if accepted.
    Check(CheckArgs),
}

/// `stride reward check`
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Reward source file (Rust).
    #[arg(value_name = "FILE.rs", required_unless_present = "reply")]
    file: Option<PathBuf>,
    /// A raw LLM reply instead: the code is extracted first.
    #[arg(long, value_name = "FILE", conflicts_with = "file")]
    reply: Option<PathBuf>,
    /// Robot folder (default: the built-in humanoid16).
    #[arg(long, value_name = "DIR")]
    robot: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `stride worker …` (internal: the sandboxed child processes).
#[derive(Debug, Subcommand)]
pub enum WorkerCommand {
    /// Load a compiled reward and smoke-test it on real states; prints one JSON line.
    Smoke(SmokeArgs),
    /// Train a candidate reward described by a job file; writes result.json in its output folder.
    Train {
        /// The job file written by `stride train --reward FILE.rs`.
        #[arg(long)]
        job: PathBuf,
    },
    /// Run one training job (compile, train in a sandboxed worker, score on held episodes) and
    /// write its outcome next to its spec: what every executor runs on its nodes.
    Job {
        /// The job's spec file (`job.json`, written by `stride run`).
        #[arg(long)]
        spec: PathBuf,
        /// The binary that runs the sandboxed training (default: this one).
        #[arg(long)]
        worker: Option<PathBuf>,
    },
    /// Report, as JSON, the sandbox layers a worker started like this one gets.
    Layers {
        /// The starting process's user namespace (`/proc/self/ns/user`).
        #[arg(long)]
        parent_user_ns: String,
    },
    /// Seal like a training worker, try what a compromised one would, print one JSON report.
    Probe {
        /// The targets (`stride_reward::probe::ProbeTargets` as JSON).
        #[arg(long)]
        targets: PathBuf,
    },
}

/// `stride worker smoke`
#[derive(Debug, Args)]
pub struct SmokeArgs {
    /// The compiled reward library.
    #[arg(long)]
    library: PathBuf,
    /// Robot folder (default: the built-in humanoid16).
    #[arg(long)]
    robot: Option<PathBuf>,
}

fn robot(dir: Option<&PathBuf>) -> Result<RobotSpec> {
    Ok(match dir {
        Some(d) => RobotSpec::load(d)?,
        None => RobotSpec::humanoid16(),
    })
}

/// Runs `stride reward check`; returns whether the candidate was accepted.
pub fn check(a: CheckArgs) -> Result<bool> {
    let spec = robot(a.robot.as_ref())?;
    let checker = Checker {
        compiler: Compiler::default(),
        worker_exe: std::env::current_exe()
            .context("cannot find the stride executable for the worker")?,
        robot_dir: a.robot.clone(),
        limits: smoke_limits(),
    };
    let read = |p: &PathBuf| {
        std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))
    };
    let verdict = match (&a.file, &a.reply) {
        (Some(f), _) => checker.check_source(&read(f)?, &spec),
        (None, Some(r)) => checker.check_reply(&read(r)?, &spec),
        (None, None) => unreachable!("clap requires FILE.rs or --reply"),
    };
    if a.json {
        println!("{}", serde_json::to_string(&verdict)?);
    } else if verdict.accepted {
        println!("{}", verdict.message);
    } else {
        println!(
            "rejected ({}):\n{}",
            verdict.class.map_or("?", |c| c.name()),
            verdict.message
        );
    }
    Ok(verdict.accepted)
}

/// Runs `stride worker smoke`.
pub fn worker(cmd: WorkerCommand) -> Result<()> {
    match cmd {
        WorkerCommand::Smoke(a) => {
            let spec = robot(a.robot.as_ref())?;
            let answer = stride_reward::run_smoke(&a.library, &spec);
            println!("{}", serde_json::to_string(&answer)?);
            Ok(())
        }
        WorkerCommand::Train { job } => Ok(stride_search::worker::trainer::train_worker(&job)?),
        WorkerCommand::Job { spec, worker } => {
            let exe = match worker {
                Some(w) => w,
                None => std::env::current_exe()
                    .context("cannot find the stride executable for the training worker")?,
            };
            stride_search::run_job(&spec, &exe)?;
            Ok(())
        }
        WorkerCommand::Layers { parent_user_ns } => {
            let layers =
                stride_reward::probe::report_layers(&parent_user_ns).map_err(anyhow::Error::msg)?;
            println!("{}", serde_json::to_string(&layers)?);
            Ok(())
        }
        WorkerCommand::Probe { targets } => {
            let t: stride_reward::probe::ProbeTargets = serde_json::from_slice(
                &std::fs::read(&targets)
                    .with_context(|| format!("{}: cannot read", targets.display()))?,
            )
            .with_context(|| format!("{}: not probe targets", targets.display()))?;
            let report = stride_reward::probe::run_probe(&t).map_err(anyhow::Error::msg)?;
            println!("{}", serde_json::to_string(&report)?);
            Ok(())
        }
    }
}
