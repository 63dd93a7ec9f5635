//! `stride prompt`: the exact messages a method sends for a task.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use clap::Args;
use stride_llm::{Context, Method, Task, Templates, TrainingFacts};
use stride_robot::RobotSpec;
use stride_sim::SimConfig;

/// `stride prompt`
#[derive(Debug, Args)]
pub struct PromptArgs {
    /// Task file (tasks/*.toml).
    #[arg(long, value_name = "FILE")]
    task: PathBuf,
    /// Prompt method: stride or eureka.
    #[arg(long, default_value = "stride")]
    method: Method,
    /// Training statistics text: print the reflection message built from it as well.
    #[arg(long, value_name = "FILE")]
    feedback: Option<PathBuf>,
    /// Human feedback added to the reflection (STRIDE method).
    #[arg(long)]
    human: Option<String>,
    /// Robot folder (default: the built-in humanoid16).
    #[arg(long, value_name = "DIR")]
    robot: Option<PathBuf>,
    /// Folder with template overrides (system.md, initial_user.md, reflection.md, code_tip.md).
    #[arg(long, value_name = "DIR")]
    prompts: Option<PathBuf>,
    /// Print the messages as JSON.
    #[arg(long)]
    json: bool,
}

pub fn prompt(a: PromptArgs) -> Result<()> {
    let method = a.method;
    let task = match Task::builtin(&a.task.to_string_lossy()) {
        Some(t) if !a.task.exists() => t,
        _ => Task::load(&a.task)?,
    };
    let spec = match &a.robot {
        Some(d) => RobotSpec::load(d)?,
        None => RobotSpec::humanoid16(),
    };
    let templates = match &a.prompts {
        Some(dir) => Templates::with_overrides(method, dir)?,
        None => Templates::builtin(method),
    };
    let sim = SimConfig::default();
    let ppo = stride_rl::PpoConfig::default();
    let ctx = Context {
        task: &task,
        spec: &spec,
        control_hz: 1.0 / sim.control_dt(),
        training: TrainingFacts {
            env_steps: stride_search::RunConfig::default().budget.candidate_steps,
            num_envs: ppo.num_envs,
            rollout_steps: ppo.num_steps,
            episode_s: sim.episode_length,
            gait_period: sim.gait_period,
        },
    };
    let mut messages = ctx.initial_messages(&templates);
    if let Some(f) = &a.feedback {
        let text =
            std::fs::read_to_string(f).with_context(|| format!("{}: cannot read", f.display()))?;
        messages.push(ctx.reflection_message(&templates, &text, a.human.as_deref()));
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&messages)?);
    } else {
        for m in &messages {
            println!(
                "=== {} ===\n{}\n",
                serde_json::to_value(m.role)?.as_str().unwrap_or("?"),
                m.content.trim_end()
            );
        }
    }
    Ok(())
}
