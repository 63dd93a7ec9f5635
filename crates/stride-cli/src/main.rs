//! The `stride` binary: parses arguments, dispatches each command to one library call, and sets
//! the exit code in one place.

mod candidate;
mod code_bench;
mod env_cmd;
mod executor_bench;
mod export_cmd;
mod policy_args;
mod prompt_cmd;
mod render_cmd;
mod report_cmd;
mod reward_bench;
mod reward_cmd;
mod run_cmd;
mod sandbox_bench;
mod search_board;
mod train_cmd;
mod walk_bench;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// stride: LLM-designed rewards for humanoid locomotion, trained with PPO on MuJoCo.
#[derive(Debug, Parser)]
#[command(name = "stride", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The STRIDE loop: LLM-designed rewards, trained, scored, reflected on; then the best trains
    /// into a sprinting policy. Defaults: sprint task, flat ground, offline proposer, ~20 min.
    Run(Box<run_cmd::RunArgs>),
    /// Inspect and benchmark the simulation environment.
    Env {
        #[command(subcommand)]
        command: env_cmd::EnvCommand,
    },
    /// Train a policy with PPO on a reward.
    Train(train_cmd::TrainArgs),
    /// Evaluate a trained policy: speed, success, falls.
    Eval(train_cmd::EvalArgs),
    /// Draw a trained policy with MuJoCo's renderer (headless): a video or a pose strip.
    Render(render_cmd::RenderArgs),
    /// Watch a trained policy act live in MuJoCo's interactive viewer (needs a display).
    Play(render_cmd::PlayArgs),
    /// Export a trained policy for deployment.
    Export {
        #[command(subcommand)]
        command: export_cmd::ExportCommand,
    },
    /// Write a run's self-contained HTML report (or two runs compared) [default: RUN/report.html].
    Report(report_cmd::ReportArgs),
    /// Print the exact messages sent to the LLM for a task.
    Prompt(prompt_cmd::PromptArgs),
    /// Check LLM-written reward code without training.
    Reward {
        #[command(subcommand)]
        command: reward_cmd::RewardCommand,
    },
    /// Internal: sandboxed worker processes.
    #[command(hide = true)]
    Worker {
        #[command(subcommand)]
        command: reward_cmd::WorkerCommand,
    },
    /// Micro-benchmarks.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Median time of one PPO minibatch update (compare with bench/ppo_update_torch.py).
    Update(train_cmd::UpdateBenchArgs),
    /// Reward evaluation cost against an environment step, and reward compile time.
    Reward(reward_bench::RewardBenchArgs),
    /// First-attempt code success over folders of LLM replies and reward sources.
    Code(code_bench::CodeBenchArgs),
    /// Worker start-up time with the process limits alone and inside the full sandbox.
    Sandbox(sandbox_bench::SandboxBenchArgs),
    /// Per-candidate overhead of an executor: submission to the first progress line.
    Executor(executor_bench::ExecutorBenchArgs),
    /// Time until the human reward's policy first walks, per training variant, terrain and seed.
    Walk(walk_bench::WalkBenchArgs),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("STRIDE_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run_cmd::run(*a),
        Command::Env { command } => env_cmd::run(command),
        Command::Train(a) => train_cmd::train(a),
        Command::Eval(a) => train_cmd::eval(a),
        Command::Render(a) => render_cmd::render(a),
        Command::Play(a) => render_cmd::play(a),
        Command::Export { command } => export_cmd::run(command),
        Command::Bench {
            command: BenchCommand::Update(a),
        } => train_cmd::bench_update(a),
        Command::Bench {
            command: BenchCommand::Reward(a),
        } => reward_bench::bench_reward(a),
        Command::Bench {
            command: BenchCommand::Code(a),
        } => code_bench::bench_code(a),
        Command::Bench {
            command: BenchCommand::Sandbox(a),
        } => sandbox_bench::bench_sandbox(a),
        Command::Bench {
            command: BenchCommand::Executor(a),
        } => executor_bench::bench_executor(a),
        Command::Bench {
            command: BenchCommand::Walk(a),
        } => walk_bench::bench_walk(a),
        Command::Worker { command } => reward_cmd::worker(command),
        Command::Prompt(a) => prompt_cmd::prompt(a),
        Command::Report(a) => report_cmd::report(a),
        Command::Reward {
            command: reward_cmd::RewardCommand::Check(a),
        } => match reward_cmd::check(a) {
            Ok(true) => Ok(()),
            // Rejected: the verdict is printed; exit 1 tells scripts apart from usage errors (2).
            Ok(false) => return ExitCode::from(1),
            Err(e) => Err(e),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
