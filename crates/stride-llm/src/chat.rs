//! The chat types every backend speaks, and the [`ChatBackend`] trait.

use serde::{Deserialize, Serialize};

use crate::error::LlmError;

/// Who wrote a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Instructions for the model.
    System,
    /// The user's turn.
    User,
    /// The model's turn.
    Assistant,
}

/// One message of a conversation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Message {
    /// Author.
    pub role: Role,
    /// Text.
    pub content: String,
}

impl Message {
    /// A message of `role` with `content`.
    pub fn new(role: Role, content: impl Into<String>) -> Message {
        Message {
            role,
            content: content.into(),
        }
    }
}

/// A request for one completion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChatRequest {
    /// The conversation so far.
    pub messages: Vec<Message>,
    /// Sampling temperature.
    pub temperature: f64,
    /// Most tokens to generate.
    pub max_tokens: u32,
    /// Where in a search the request was made. Never sent and not part of the request's key:
    /// the recorder keeps it beside the reply so a transcript can be replayed turn by turn.
    #[serde(skip)]
    pub turn: Option<Turn>,
}

/// A request's place in a search: terrain, iteration (−1 before the first), sample, repair
/// attempt.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Turn {
    /// Terrain searched on.
    pub terrain: String,
    /// Search iteration.
    pub iteration: i64,
    /// Sample within the iteration.
    pub sample: u32,
    /// Repair attempt (0 = the first reply).
    pub attempt: u32,
}

/// Tokens used by one call.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Usage {
    /// Prompt (input) tokens.
    pub input_tokens: u64,
    /// Completion (output) tokens.
    pub output_tokens: u64,
}

/// One completion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChatReply {
    /// The generated text.
    pub text: String,
    /// Whether generation stopped at the token limit (the text may be cut off).
    pub truncated: bool,
    /// Token usage.
    pub usage: Usage,
    /// Cost of the call in US dollars (0 when the price is unknown).
    pub cost_usd: f64,
    /// Backend label, e.g. `openai:gpt-4o` (the offline proposer labels itself as such).
    pub backend: String,
    /// Attempts it took (1 = no retry).
    pub attempts: u32,
}

/// Anything that answers chat requests.
pub trait ChatBackend: Send + Sync {
    /// A label for logs and reports.
    fn label(&self) -> String;
    /// One completion.
    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError>;

    /// Completion number `index` of K samples of one request. Backends whose answers depend on
    /// the sample (the offline proposer, replay) override it so K samples stay deterministic
    /// whatever the thread scheduling; others sample anew.
    fn complete_sample(&self, request: &ChatRequest, index: usize) -> Result<ChatReply, LlmError> {
        let _ = index;
        self.complete(request)
    }
}

/// A boxed backend is a backend (so wrappers such as the recorder take any configured one).
impl<B: ChatBackend + ?Sized> ChatBackend for Box<B> {
    fn label(&self) -> String {
        (**self).label()
    }

    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError> {
        (**self).complete(request)
    }

    fn complete_sample(&self, request: &ChatRequest, index: usize) -> Result<ChatReply, LlmError> {
        (**self).complete_sample(request, index)
    }
}

/// `k` completions as `k` parallel requests, at most `concurrency` in flight (several servers reject
/// `n > 1`). Results are in request order; each is its own success or failure.
pub fn sample(
    backend: &dyn ChatBackend,
    request: &ChatRequest,
    k: usize,
    concurrency: usize,
) -> Vec<Result<ChatReply, LlmError>> {
    let concurrency = concurrency.max(1);
    let mut out: Vec<Option<Result<ChatReply, LlmError>>> = (0..k).map(|_| None).collect();
    for (c, chunk) in out.chunks_mut(concurrency).enumerate() {
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..chunk.len())
                .map(|i| s.spawn(move || backend.complete_sample(request, c * concurrency + i)))
                .collect();
            for (slot, h) in chunk.iter_mut().zip(handles) {
                *slot = Some(h.join().unwrap_or_else(|_| {
                    Err(LlmError::Transport("the request thread panicked".into()))
                }));
            }
        });
    }
    out.into_iter()
        .map(|r| r.expect("every slot is filled"))
        .collect()
}
