//! The manual backend: writes each prompt to a file and waits for a person to paste the model's
//! answer into the reply file, so any chat UI can serve as the LLM.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::chat::{ChatBackend, ChatReply, ChatRequest, Usage};
use crate::error::LlmError;
use crate::replay::request_key;

/// Prompt files in, reply files out, in one folder.
pub struct ManualBackend {
    dir: PathBuf,
    timeout: Duration,
    poll: Duration,
}

impl ManualBackend {
    /// Uses `dir`; gives up on a reply after `timeout`.
    pub fn new(dir: &Path, timeout: Duration) -> Result<ManualBackend, LlmError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| LlmError::Config(format!("{}: {e}", dir.display())))?;
        Ok(ManualBackend {
            dir: dir.to_path_buf(),
            timeout,
            poll: Duration::from_millis(200),
        })
    }

    /// The prompt and reply paths of sample `index` of a request: each of K samples gets its own
    /// pair, so a person can answer each with a different reward.
    pub fn paths(&self, request: &ChatRequest, index: usize) -> (PathBuf, PathBuf) {
        let key = request_key(request, index);
        (
            self.dir.join(format!("{key}-sample{index}.prompt.md")),
            self.dir.join(format!("{key}-sample{index}.reply.md")),
        )
    }
}

impl ChatBackend for ManualBackend {
    fn label(&self) -> String {
        format!("manual:{}", self.dir.display())
    }

    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError> {
        self.complete_sample(request, 0)
    }

    fn complete_sample(&self, request: &ChatRequest, index: usize) -> Result<ChatReply, LlmError> {
        let (prompt, reply) = self.paths(request, index);
        let mut text = String::new();
        for m in &request.messages {
            text.push_str(&format!(
                "=== {} ===\n{}\n\n",
                serde_json::to_value(m.role)
                    .ok()
                    .and_then(|v| v.as_str().map(String::from))
                    .unwrap_or_default(),
                m.content.trim_end()
            ));
        }
        text.push_str(&format!(
            "=== sample {index} of this request: paste the model's full answer into {} ===\n",
            reply.display()
        ));
        std::fs::write(&prompt, text)
            .map_err(|e| LlmError::Config(format!("{}: {e}", prompt.display())))?;
        eprintln!(
            "manual LLM: prompt written to {}; waiting for {}",
            prompt.display(),
            reply.display()
        );
        let start = Instant::now();
        loop {
            if let Ok(answer) = std::fs::read_to_string(&reply) {
                // A reply counts once it ends with a newline, so a half-saved file is not taken.
                if answer.ends_with('\n') && !answer.trim().is_empty() {
                    return Ok(ChatReply {
                        text: answer,
                        truncated: false,
                        usage: Usage::default(),
                        cost_usd: 0.0,
                        backend: self.label(),
                        attempts: 1,
                    });
                }
            }
            if start.elapsed() > self.timeout {
                return Err(LlmError::Timeout(format!(
                    "no reply in {} within {} s",
                    reply.display(),
                    self.timeout.as_secs()
                )));
            }
            std::thread::sleep(self.poll);
        }
    }
}
