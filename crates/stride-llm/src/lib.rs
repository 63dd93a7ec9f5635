//! LLM backends for stride: one [`ChatBackend`] trait and an HTTP backend for the two wire formats
//! that cover nearly every server — OpenAI-compatible `chat/completions` (OpenAI, DeepSeek, Ollama,
//! vLLM, llama.cpp server, LM Studio) and Anthropic `v1/messages`. K samples are K parallel
//! requests ([`sample`]), because several servers reject `n > 1`.
//!
//! ```no_run
//! use stride_llm::{ChatBackend, ChatRequest, HttpBackend, HttpBackendConfig, Message, Role};
//! let backend = HttpBackend::new(HttpBackendConfig::default()).unwrap();
//! let reply = backend
//!     .complete(&ChatRequest { messages: vec![Message::new(Role::User, "Hello")], temperature: 1.0, max_tokens: 64, turn: None })
//!     .unwrap();
//! println!("{} ({} tokens, ${:.4})", reply.text, reply.usage.output_tokens, reply.cost_usd);
//! ```
#![warn(missing_docs)]

mod chat;
mod error;
mod http;
mod manual;
mod offline;
mod prompt;
mod replay;
mod task;

pub use chat::{ChatBackend, ChatReply, ChatRequest, Message, Role, Turn, Usage, sample};
pub use error::LlmError;
pub use http::{HttpBackend, HttpBackendConfig, Price, WireFormat};
pub use manual::ManualBackend;
pub use offline::{Candidate, ComponentStats, OfflineProposer, parse_feedback};
pub use prompt::{Context, Method, Templates, TrainingFacts, state_fill_source};
pub use replay::{Recorder, ReplayBackend, ReplayMatch, request_key};
pub use task::Task;
