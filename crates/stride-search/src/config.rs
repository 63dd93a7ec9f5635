//! `stride run` settings: one TOML file (`--config`) whose every field the command line can also
//! set. Defaults are the default run: the sprint task on flat ground with the offline proposer,
//! sized to finish in about 15 minutes on a 2-core machine.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::SearchError;

mod llm;

use crate::exec::ExecutorConfig;
pub use llm::LlmConfig;

/// Everything a run needs, as written in its config file and saved in the run directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Task file, or the name of a shipped task (`sprint`, `walk`). Default `sprint`.
    pub task: PathBuf,
    /// Terrain to search on: one of the task's terrains, or `all` for each in turn. Default: the
    /// task's first terrain.
    pub terrain: Option<String>,
    /// `stride` or `eureka`. Default `stride`.
    pub method: stride_llm::Method,
    /// Search iterations. Default 3.
    pub iterations: u32,
    /// Reward candidates sampled per iteration (K). Default 4.
    pub samples: u32,
    /// Rewards the next iteration revises: 1 keeps each method's own selection (STRIDE the
    /// global best, Eureka the iteration's best); P > 1 keeps the P best so far, sample s of the
    /// next iteration revising number s mod P with its own reflection (REvolve's population, at
    /// the same training budget). Default 1.
    pub population: u32,
    /// Independent final trainings (seeds) of the best reward (R). Default 1.
    pub runs: u32,
    /// Candidates trained at the same time (J). Default 2.
    pub jobs: u32,
    /// Seed of the proposer, the trainings and the evaluations. Default 0.
    pub seed: u64,
    /// A human-written reward to start from (the paper's human initialisation).
    pub init_reward: Option<PathBuf>,
    /// Human feedback added to every reflection.
    pub feedback: Option<String>,
    /// A file whose text is added to every reflection.
    pub feedback_file: Option<PathBuf>,
    /// Ask for feedback on the terminal between iterations.
    pub interactive: bool,
    /// Robot folder (default: the built-in humanoid16).
    pub robot: Option<PathBuf>,
    /// Folder of prompt templates overriding the method's built-in ones.
    pub prompts: Option<PathBuf>,
    /// Training settings file (TOML, as `stride train --config`) for every training of the run.
    pub train_config: Option<PathBuf>,
    /// Simulation settings file (TOML, as `stride train --sim-config`).
    pub sim_config: Option<PathBuf>,
    /// The LLM.
    pub llm: LlmConfig,
    /// Budgets.
    pub budget: BudgetConfig,
    /// What to do where the kernel lacks a sandbox layer.
    pub sandbox: SandboxConfig,
    /// Where trainings run.
    pub executor: ExecutorConfig,
}

/// `[sandbox]`: the worker sandbox's settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SandboxConfig {
    /// Where a layer is unavailable (no unprivileged user namespaces, no Landlock): `warn` says
    /// so once, loudly, and goes on with the layers left; `refuse` stops the run before any
    /// candidate code runs. Default `warn`.
    pub missing_layers: MissingLayers,
}

/// What a run does about a missing sandbox layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingLayers {
    /// Say which layers are missing and go on with the others.
    #[default]
    Warn,
    /// Stop the run.
    Refuse,
}

impl std::str::FromStr for MissingLayers {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "warn" => Ok(MissingLayers::Warn),
            "refuse" => Ok(MissingLayers::Refuse),
            _ => Err(format!("`{s}`: expected warn or refuse")),
        }
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            task: PathBuf::from("sprint"),
            terrain: None,
            method: stride_llm::Method::Stride,
            iterations: 3,
            samples: 4,
            population: 1,
            runs: 1,
            jobs: 2,
            seed: 0,
            init_reward: None,
            feedback: None,
            feedback_file: None,
            interactive: false,
            robot: None,
            prompts: None,
            train_config: None,
            sim_config: None,
            llm: LlmConfig::default(),
            budget: BudgetConfig::default(),
            sandbox: SandboxConfig::default(),
            executor: ExecutorConfig::default(),
        }
    }
}

/// How much each stage may spend. Budgets are environment steps, so a seed gives the same search
/// on any machine; the minutes are guards that stop a training which would otherwise overrun (the
/// candidate and the summary then say so, because its result depends on the machine's speed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BudgetConfig {
    /// Environment steps of one candidate's training. Default 600 000 (391 PPO iterations of
    /// 64 environments × 24 steps; about two minutes on one core of the README's machine): the
    /// default run's four best rewards, trained again from their own jobs, ran 1.21 m/s held
    /// with 1 % success on 400 k steps and 1.47 m/s with 66 % on 600 k (800 k: 1.58 m/s, 70 %;
    /// README, "Training: the rollout and minibatch sweep"). 1.2 M was measured with the previous
    /// PPO default (128 × 4) and not taken.
    pub candidate_steps: u64,
    /// Wall-time guard of one candidate's training \[min\]. Default 10.
    pub candidate_minutes: f64,
    /// Environment steps of each final training. Default 4 000 000.
    pub final_steps: u64,
    /// Wall-time guard of each final training \[min\]. Default 60.
    pub final_minutes: f64,
    /// Train the final policy on all the task's terrains at once, one block of lanes per kind
    /// with the level curriculum (legged_gym's terrain types), so one policy serves them all;
    /// false: on the searched terrain only. Default true.
    pub final_terrain_mix: bool,
    /// The final stage's forward command starts low and rises as its training episodes keep up
    /// (legged_gym's command curriculum); false: it is the task's command from the start and only
    /// the terrain levels move (where the run's training settings bring no `[curriculum]`).
    /// Default false: on the default run's best reward (seed 1, README "The search", step 4;
    /// measured before the terrain had a border, so the falls include robots leaving the edge),
    /// the kept checkpoint ran 0.91 / 0.98 / 1.05 m/s with 0 / 31 / 19 % falls on flat /
    /// wave / random-uniform without it, 0.47 / 0.64 / 0.62 m/s with 0 / 47 / 44 % with it, whose
    /// command never rose past 0.83 m/s of the task's 2.5.
    pub final_command_curriculum: bool,
    /// Held evaluation episodes per policy and terrain. Default 32.
    pub eval_episodes: usize,
    /// The reflection lists each statistic every this many training iterations. Default 10.
    pub epoch_freq: u64,
    /// Repair requests for a candidate that failed to extract, compile or run. Default 1.
    pub repair_retries: u32,
    /// Train the human and sparse rewards on the candidate budget for the human-normalised
    /// score. Default true.
    pub baselines: bool,
    /// Threads per training worker (0: the machine's cores divided by `jobs`). Results do not
    /// depend on it. Default 0.
    pub threads: usize,
}

impl Default for BudgetConfig {
    fn default() -> Self {
        BudgetConfig {
            candidate_steps: 600_000,
            candidate_minutes: 10.0,
            final_steps: 4_000_000,
            final_minutes: 60.0,
            final_terrain_mix: true,
            final_command_curriculum: false,
            eval_episodes: 32,
            epoch_freq: 10,
            repair_retries: 1,
            baselines: true,
            threads: 0,
        }
    }
}

impl RunConfig {
    /// The task: a shipped one by name, else the file.
    pub fn load_task(&self) -> Result<stride_llm::Task, SearchError> {
        let name = self.task.to_string_lossy();
        if !self.task.exists()
            && let Some(t) = stride_llm::Task::builtin(&name)
        {
            return Ok(t);
        }
        stride_llm::Task::load(&self.task).map_err(|e| SearchError::Setup(e.to_string()))
    }

    /// Reads a config file.
    pub fn load(path: &Path) -> Result<RunConfig, SearchError> {
        let text = std::fs::read_to_string(path).map_err(|e| SearchError::Io {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        toml::from_str(&text).map_err(|e| SearchError::Config {
            field: path.display().to_string(),
            reason: e.to_string(),
        })
    }

    /// Checks every field that does not need a file read.
    pub fn validate(&self) -> Result<(), SearchError> {
        let bad = |field: &str, reason: String| {
            Err(SearchError::Config {
                field: field.into(),
                reason,
            })
        };
        for (f, v, lo, hi) in [
            ("iterations", self.iterations as f64, 0.0, 1000.0),
            ("samples", self.samples as f64, 1.0, 256.0),
            (
                "population",
                self.population as f64,
                1.0,
                self.samples as f64,
            ),
            ("runs", self.runs as f64, 0.0, 100.0),
            ("jobs", self.jobs as f64, 1.0, 256.0),
            (
                "budget.candidate_minutes",
                self.budget.candidate_minutes,
                1e-3,
                1e5,
            ),
            (
                "budget.candidate_steps",
                self.budget.candidate_steps as f64,
                1.0,
                1e13,
            ),
            ("budget.final_minutes", self.budget.final_minutes, 1e-3, 1e6),
            (
                "budget.final_steps",
                self.budget.final_steps as f64,
                1.0,
                1e14,
            ),
            (
                "budget.eval_episodes",
                self.budget.eval_episodes as f64,
                1.0,
                4096.0,
            ),
            ("budget.epoch_freq", self.budget.epoch_freq as f64, 1.0, 1e9),
            (
                "budget.repair_retries",
                self.budget.repair_retries as f64,
                0.0,
                10.0,
            ),
            ("budget.threads", self.budget.threads as f64, 0.0, 1024.0),
            ("llm.temperature", self.llm.temperature, 0.0, 5.0),
            ("llm.max_tokens", self.llm.max_tokens as f64, 1.0, 1e7),
            ("llm.concurrency", self.llm.concurrency as f64, 1.0, 256.0),
            ("llm.timeout_s", self.llm.timeout_s, 0.1, 1e6),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return bad(f, format!("{v} is outside [{lo}, {hi}]"));
            }
        }
        if self.feedback.is_some() && self.feedback_file.is_some() {
            return bad(
                "feedback",
                "give either feedback or feedback_file, not both".into(),
            );
        }
        Ok(())
    }

    /// Threads per candidate training worker (`jobs` run at once).
    pub fn worker_threads(&self) -> usize {
        self.threads_for(self.jobs)
    }

    /// Threads per worker when `concurrent` workers share the machine.
    pub fn threads_for(&self, concurrent: u32) -> usize {
        if self.budget.threads > 0 {
            return self.budget.threads;
        }
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        (cores / concurrent.clamp(1, self.jobs.max(1)) as usize).max(1)
    }
}
