//! Errors of the LLM crate.

/// Why a completion could not be obtained.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LlmError {
    /// The configuration is unusable (missing key, bad URL).
    #[error("llm config: {0}")]
    Config(String),
    /// Connection failures that outlasted the retries.
    #[error("llm transport error: {0}")]
    Transport(String),
    /// The request (or the whole call with retries) ran past its time limit.
    #[error("llm timeout: {0}")]
    Timeout(String),
    /// The server answered with an error status that is not retried, or retries ran out.
    #[error("llm HTTP {status}: {body}")]
    Http {
        /// HTTP status.
        status: u16,
        /// The start of the response body.
        body: String,
    },
    /// The server's answer was not the JSON the wire format promises.
    #[error("llm reply is malformed: {0}")]
    Malformed(String),
    /// The server answered, but with no text.
    #[error("llm reply is empty")]
    Empty,
}
