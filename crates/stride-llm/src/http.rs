//! OpenAI-compatible `chat/completions` and Anthropic `v1/messages` over HTTP, with retries and
//! backoff on 429, 5xx and transport errors (honouring `Retry-After`), per-request and total
//! timeouts, and token usage priced from a configurable table.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::chat::{ChatBackend, ChatReply, ChatRequest, Role, Usage};
use crate::error::LlmError;

/// Which API the server speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WireFormat {
    /// `POST {base}/chat/completions` (OpenAI, DeepSeek, Ollama, vLLM, llama.cpp, LM Studio).
    OpenAi,
    /// `POST {base}/v1/messages` (Anthropic).
    Anthropic,
}

/// Dollars per million tokens.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Price {
    /// Input tokens \[USD / 1M\].
    pub input_per_mtok: f64,
    /// Output tokens \[USD / 1M\].
    pub output_per_mtok: f64,
}

/// An HTTP chat backend.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HttpBackendConfig {
    /// Wire format.
    pub format: WireFormat,
    /// Base URL, e.g. `https://api.openai.com/v1` or `http://127.0.0.1:8080/v1` (OpenAI) or
    /// `https://api.anthropic.com` (Anthropic).
    pub base_url: String,
    /// Model name.
    pub model: String,
    /// Environment variable holding the API key (`None`: send no key, as local servers expect).
    pub api_key_env: Option<String>,
    /// Time limit of one HTTP request \[s\]. Default 120.
    pub request_timeout_s: f64,
    /// Time limit of a whole call including retries \[s\]. Default 600.
    pub total_timeout_s: f64,
    /// Retries after the first attempt. Default 4.
    pub max_retries: u32,
    /// First backoff \[s\], doubled after each retry unless the server sends `Retry-After`. Default 1.
    pub backoff_s: f64,
    /// Price of this model (zero = unknown).
    pub price: Price,
}

impl Default for HttpBackendConfig {
    fn default() -> Self {
        HttpBackendConfig {
            format: WireFormat::OpenAi,
            base_url: "https://api.openai.com/v1".into(),
            model: "gpt-4o".into(),
            api_key_env: Some("OPENAI_API_KEY".into()),
            request_timeout_s: 120.0,
            total_timeout_s: 600.0,
            max_retries: 4,
            backoff_s: 1.0,
            price: Price::default(),
        }
    }
}

/// A configured HTTP backend.
pub struct HttpBackend {
    cfg: HttpBackendConfig,
    key: Option<String>,
    agent: ureq::Agent,
}

impl HttpBackend {
    /// Checks the configuration and reads the API key from its environment variable.
    pub fn new(cfg: HttpBackendConfig) -> Result<HttpBackend, LlmError> {
        if !(cfg.base_url.starts_with("http://") || cfg.base_url.starts_with("https://")) {
            return Err(LlmError::Config(format!(
                "base_url `{}` must start with http:// or https://",
                cfg.base_url
            )));
        }
        for (name, v) in [
            ("request_timeout_s", cfg.request_timeout_s),
            ("total_timeout_s", cfg.total_timeout_s),
            ("backoff_s", cfg.backoff_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(LlmError::Config(format!(
                    "{name}: {v} must be a number >= 0"
                )));
            }
        }
        let key = match &cfg.api_key_env {
            None => None,
            Some(var) => Some(std::env::var(var).map_err(|_| {
                LlmError::Config(format!("the API key variable `{var}` is not set"))
            })?),
        };
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .timeout_global(Some(Duration::from_secs_f64(cfg.request_timeout_s)))
            .http_status_as_error(false)
            .build()
            .into();
        Ok(HttpBackend { cfg, key, agent })
    }

    fn url(&self) -> String {
        let base = self.cfg.base_url.trim_end_matches('/');
        match self.cfg.format {
            WireFormat::OpenAi => format!("{base}/chat/completions"),
            WireFormat::Anthropic => format!("{base}/v1/messages"),
        }
    }

    /// The JSON body for `req`.
    pub fn body(&self, req: &ChatRequest) -> Value {
        let role = |r: Role| match r {
            Role::System => "system",
            Role::User => "user",
            Role::Assistant => "assistant",
        };
        match self.cfg.format {
            WireFormat::OpenAi => json!({
                "model": self.cfg.model,
                "messages": req.messages.iter().map(|m| json!({"role": role(m.role), "content": m.content})).collect::<Vec<_>>(),
                "temperature": req.temperature,
                "max_tokens": req.max_tokens,
            }),
            WireFormat::Anthropic => {
                // Anthropic takes the system prompt as a top-level field.
                let system: Vec<&str> = req
                    .messages
                    .iter()
                    .filter(|m| m.role == Role::System)
                    .map(|m| m.content.as_str())
                    .collect();
                let mut body = json!({
                    "model": self.cfg.model,
                    "messages": req.messages.iter().filter(|m| m.role != Role::System).map(|m| json!({"role": role(m.role), "content": m.content})).collect::<Vec<_>>(),
                    "temperature": req.temperature,
                    "max_tokens": req.max_tokens,
                });
                if !system.is_empty() {
                    body["system"] = json!(system.join("\n\n"));
                }
                body
            }
        }
    }

    fn parse(&self, text: &str) -> Result<(String, bool, Usage), LlmError> {
        let v: Value = serde_json::from_str(text)
            .map_err(|e| LlmError::Malformed(format!("{e}: {}", excerpt(text))))?;
        let num = |v: &Value| v.as_u64().unwrap_or(0);
        match self.cfg.format {
            WireFormat::OpenAi => {
                let choice = v["choices"].get(0).ok_or_else(|| {
                    LlmError::Malformed(format!("no `choices[0]`: {}", excerpt(text)))
                })?;
                let content = choice["message"]["content"]
                    .as_str()
                    .unwrap_or("")
                    .to_string();
                let truncated = choice["finish_reason"] == "length";
                let usage = Usage {
                    input_tokens: num(&v["usage"]["prompt_tokens"]),
                    output_tokens: num(&v["usage"]["completion_tokens"]),
                };
                Ok((content, truncated, usage))
            }
            WireFormat::Anthropic => {
                let blocks = v["content"].as_array().ok_or_else(|| {
                    LlmError::Malformed(format!("no `content` array: {}", excerpt(text)))
                })?;
                let content: String = blocks
                    .iter()
                    .filter(|b| b["type"] == "text")
                    .filter_map(|b| b["text"].as_str())
                    .collect::<Vec<_>>()
                    .join("");
                let truncated = v["stop_reason"] == "max_tokens";
                let usage = Usage {
                    input_tokens: num(&v["usage"]["input_tokens"]),
                    output_tokens: num(&v["usage"]["output_tokens"]),
                };
                Ok((content, truncated, usage))
            }
        }
    }
}

fn excerpt(s: &str) -> String {
    s.chars().take(200).collect()
}

impl ChatBackend for HttpBackend {
    fn label(&self) -> String {
        let f = match self.cfg.format {
            WireFormat::OpenAi => "openai",
            WireFormat::Anthropic => "anthropic",
        };
        format!("{f}:{}", self.cfg.model)
    }

    fn complete(&self, req: &ChatRequest) -> Result<ChatReply, LlmError> {
        let start = Instant::now();
        let total = Duration::from_secs_f64(self.cfg.total_timeout_s);
        let body = self.body(req).to_string();
        let mut backoff = self.cfg.backoff_s;
        let mut attempt = 0u32;
        loop {
            attempt += 1;
            let mut r = self
                .agent
                .post(&self.url())
                .header("content-type", "application/json");
            match (self.cfg.format, &self.key) {
                (WireFormat::OpenAi, Some(k)) => {
                    r = r.header("authorization", &format!("Bearer {k}"))
                }
                (WireFormat::Anthropic, Some(k)) => r = r.header("x-api-key", k),
                _ => {}
            }
            if self.cfg.format == WireFormat::Anthropic {
                r = r.header("anthropic-version", "2023-06-01");
            }
            let (retry, err, wait) = match r.send(body.as_bytes()) {
                Ok(mut resp) => {
                    let status = resp.status().as_u16();
                    let retry_after = resp
                        .headers()
                        .get("retry-after")
                        .and_then(|v| v.to_str().ok())
                        .and_then(|s| s.trim().parse::<f64>().ok());
                    let text = match resp.body_mut().read_to_string() {
                        Ok(t) => t,
                        Err(e) => {
                            return Err(LlmError::Transport(format!("reading the reply: {e}")));
                        }
                    };
                    if status == 200 {
                        let (text, truncated, usage) = self.parse(&text)?;
                        if text.trim().is_empty() {
                            return Err(LlmError::Empty);
                        }
                        let p = self.cfg.price;
                        let cost_usd = (usage.input_tokens as f64 * p.input_per_mtok
                            + usage.output_tokens as f64 * p.output_per_mtok)
                            / 1e6;
                        return Ok(ChatReply {
                            text,
                            truncated,
                            usage,
                            cost_usd,
                            backend: self.label(),
                            attempts: attempt,
                        });
                    }
                    let retryable = status == 429 || status >= 500;
                    (
                        retryable,
                        LlmError::Http {
                            status,
                            body: excerpt(&text),
                        },
                        retry_after,
                    )
                }
                Err(ureq::Error::Timeout(t)) => (
                    true,
                    LlmError::Timeout(format!(
                        "no answer within {} s ({t})",
                        self.cfg.request_timeout_s
                    )),
                    None,
                ),
                Err(e) => (true, LlmError::Transport(e.to_string()), None),
            };
            let wait = wait.unwrap_or(backoff).max(0.0);
            if !retry
                || attempt > self.cfg.max_retries
                || start.elapsed() + Duration::from_secs_f64(wait) > total
            {
                return Err(err);
            }
            std::thread::sleep(Duration::from_secs_f64(wait));
            backoff *= 2.0;
        }
    }
}
