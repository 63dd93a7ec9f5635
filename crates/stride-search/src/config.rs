//! `stride run` settings: one TOML file (`--config`) whose every field the command line can also
//! set. Defaults are the default run: the sprint task on flat ground with the offline proposer,
//! sized to finish in about 15 minutes on a 2-core machine.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use stride_llm::{
    ChatBackend, HttpBackend, HttpBackendConfig, ManualBackend, OfflineProposer, Price, Recorder,
    ReplayBackend, ReplayMatch, WireFormat,
};

use crate::error::SearchError;
use crate::exec::ExecutorConfig;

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
    /// Environment steps of one candidate's training. Default 400 000 (131 PPO iterations of
    /// 128 environments × 24 steps; about a minute on one core of the README's machine).
    pub candidate_steps: u64,
    /// Wall-time guard of one candidate's training \[min\]. Default 10.
    pub candidate_minutes: f64,
    /// Environment steps of each final training. Default 4 000 000.
    pub final_steps: u64,
    /// Wall-time guard of each final training \[min\]. Default 60.
    pub final_minutes: f64,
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
            candidate_steps: 400_000,
            candidate_minutes: 10.0,
            final_steps: 4_000_000,
            final_minutes: 60.0,
            eval_episodes: 32,
            epoch_freq: 10,
            repair_retries: 1,
            baselines: true,
            threads: 0,
        }
    }
}

/// Which LLM answers, and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LlmConfig {
    /// `offline` (the built-in offline proposer), `openai` (any OpenAI-compatible server),
    /// `anthropic`, `replay` (answers from `dir`) or `manual` (prompt files in `dir`). Default
    /// `offline`.
    pub backend: String,
    /// Server base URL (`openai`, `anthropic`). Default: the vendor's.
    pub base_url: Option<String>,
    /// Model name. Default `gpt-4o` / `claude-sonnet-4-5`.
    pub model: Option<String>,
    /// Environment variable holding the API key (`""` sends none, as local servers expect).
    /// Default `OPENAI_API_KEY` / `ANTHROPIC_API_KEY`.
    pub api_key_env: Option<String>,
    /// Sampling temperature. Default 1.0.
    pub temperature: f64,
    /// Most tokens per reply. Default 4096.
    pub max_tokens: u32,
    /// Requests in flight at once. Default 4.
    pub concurrency: usize,
    /// Transcript folder (`replay`) or prompt/reply folder (`manual`).
    pub dir: Option<PathBuf>,
    /// How `replay` finds a request's reply: `exact` (the same request, a run repeated) or
    /// `turn` (the reply recorded at the same terrain, iteration, sample and attempt, for real
    /// replies driving a search on another budget). Default `exact`.
    pub replay_match: ReplayMatch,
    /// Also record every reply into this folder (replayable with `backend = "replay"`).
    pub record: Option<PathBuf>,
    /// Time limit of one request, or of waiting for a manual reply \[s\]. Default 600.
    pub timeout_s: f64,
    /// Price per million tokens, for the cost column.
    pub price: Price,
}

impl Default for LlmConfig {
    fn default() -> Self {
        LlmConfig {
            backend: "offline".into(),
            base_url: None,
            model: None,
            api_key_env: None,
            temperature: 1.0,
            max_tokens: 4096,
            concurrency: 4,
            dir: None,
            replay_match: ReplayMatch::Exact,
            record: None,
            timeout_s: 600.0,
            price: Price::default(),
        }
    }
}

impl LlmConfig {
    /// Reads `--llm` forms: `offline`, `openai`, `anthropic`, `replay:DIR`, `replay-turns:DIR`,
    /// `manual:DIR`.
    pub fn set_backend(&mut self, spec: &str) {
        match spec.split_once(':') {
            Some(("replay-turns", dir)) => {
                self.backend = "replay".into();
                self.replay_match = ReplayMatch::Turn;
                self.dir = Some(PathBuf::from(dir));
            }
            Some((b @ ("replay" | "manual"), dir)) => {
                self.backend = b.into();
                self.dir = Some(PathBuf::from(dir));
            }
            _ => self.backend = spec.into(),
        }
    }

    /// Builds the backend.
    pub fn build(&self, seed: u64) -> Result<Box<dyn ChatBackend>, SearchError> {
        let err = |m: String| SearchError::Config {
            field: "llm".into(),
            reason: m,
        };
        let dir = || {
            self.dir
                .clone()
                .ok_or_else(|| err(format!("backend `{}` needs `llm.dir`", self.backend)))
        };
        let http = |format: WireFormat, url: &str, model: &str, key: &str| {
            let key = self.api_key_env.clone().unwrap_or_else(|| key.into());
            HttpBackend::new(HttpBackendConfig {
                format,
                base_url: self.base_url.clone().unwrap_or_else(|| url.into()),
                model: self.model.clone().unwrap_or_else(|| model.into()),
                api_key_env: (!key.is_empty()).then_some(key),
                request_timeout_s: self.timeout_s,
                total_timeout_s: self.timeout_s * 4.0,
                price: self.price,
                ..HttpBackendConfig::default()
            })
            .map_err(|e| err(e.to_string()))
        };
        let inner: Box<dyn ChatBackend> = match self.backend.as_str() {
            "offline" => Box::new(OfflineProposer::new(seed)),
            "openai" => Box::new(http(
                WireFormat::OpenAi,
                "https://api.openai.com/v1",
                "gpt-4o",
                "OPENAI_API_KEY",
            )?),
            "anthropic" => Box::new(http(
                WireFormat::Anthropic,
                "https://api.anthropic.com",
                "claude-sonnet-4-5",
                "ANTHROPIC_API_KEY",
            )?),
            "replay" => Box::new(
                ReplayBackend::with_match(&dir()?, self.replay_match)
                    .map_err(|e| err(e.to_string()))?,
            ),
            "manual" => Box::new(
                ManualBackend::new(&dir()?, Duration::from_secs_f64(self.timeout_s))
                    .map_err(|e| err(e.to_string()))?,
            ),
            other => {
                return Err(err(format!(
                    "unknown backend `{other}` (expected offline, openai, anthropic, replay:DIR, replay-turns:DIR or manual:DIR)"
                )));
            }
        };
        Ok(match &self.record {
            Some(d) => Box::new(Recorder::new(inner, d).map_err(|e| err(e.to_string()))?),
            None => inner,
        })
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
