//! `[llm]` of a run config: which LLM answers, and how; and the backend built from it.

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use stride_llm::{
    ChatBackend, HttpBackend, HttpBackendConfig, ManualBackend, OfflineProposer, Price, Recorder,
    ReplayBackend, ReplayMatch, WireFormat,
};

use crate::error::SearchError;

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
