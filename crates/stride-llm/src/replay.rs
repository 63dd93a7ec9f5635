//! Recorded transcripts: any backend can record its replies into a folder keyed by a hash of the
//! request, and the replay backend answers from that folder, so a run can be repeated exactly and
//! tests can drive the pipeline with real replies and no server.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::chat::{ChatBackend, ChatReply, ChatRequest};
use crate::error::LlmError;

/// The key of a request: SHA-256 of its JSON, plus the sample index (K samples of one request
/// are K different replies).
pub fn request_key(request: &ChatRequest, sample: usize) -> String {
    let json = serde_json::to_vec(request).expect("requests serialise");
    let mut h = Sha256::new();
    h.update(&json);
    h.update((sample as u64).to_le_bytes());
    format!("{:x}", h.finalize())[..24].to_string()
}

fn path(dir: &Path, request: &ChatRequest, sample: usize) -> PathBuf {
    dir.join(format!("{}.json", request_key(request, sample)))
}

/// Wraps a backend and writes every reply to `dir` (request and reply together, one file each).
pub struct Recorder<B> {
    inner: B,
    dir: PathBuf,
    // K parallel samples of one request must not claim the same slot.
    lock: std::sync::Mutex<()>,
}

impl<B: ChatBackend> Recorder<B> {
    /// Records `inner`'s replies into `dir`.
    pub fn new(inner: B, dir: &Path) -> Result<Recorder<B>, LlmError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| LlmError::Config(format!("{}: {e}", dir.display())))?;
        Ok(Recorder {
            inner,
            dir: dir.to_path_buf(),
            lock: Default::default(),
        })
    }
}

impl<B: ChatBackend> ChatBackend for Recorder<B> {
    fn label(&self) -> String {
        self.inner.label()
    }

    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError> {
        let reply = self.inner.complete(request)?;
        let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        // The first free sample slot for this request.
        let mut k = 0;
        while path(&self.dir, request, k).exists() {
            k += 1;
        }
        let record = serde_json::json!({ "request": request, "reply": reply });
        let p = path(&self.dir, request, k);
        std::fs::write(&p, serde_json::to_vec_pretty(&record).expect("serialise"))
            .map_err(|e| LlmError::Config(format!("{}: {e}", p.display())))?;
        Ok(reply)
    }
}

/// Answers from a recorded transcript folder; the n-th identical request gets the n-th recording.
pub struct ReplayBackend {
    dir: PathBuf,
    served: std::sync::Mutex<std::collections::HashMap<String, usize>>,
}

impl ReplayBackend {
    /// Replays from `dir`.
    pub fn new(dir: &Path) -> Result<ReplayBackend, LlmError> {
        if !dir.is_dir() {
            return Err(LlmError::Config(format!(
                "{}: no such transcript folder",
                dir.display()
            )));
        }
        Ok(ReplayBackend {
            dir: dir.to_path_buf(),
            served: Default::default(),
        })
    }
}

impl ChatBackend for ReplayBackend {
    fn label(&self) -> String {
        format!("replay:{}", self.dir.display())
    }

    fn complete_sample(&self, request: &ChatRequest, index: usize) -> Result<ChatReply, LlmError> {
        if index == 0 {
            return self.complete(request);
        }
        self.read(request, index)
    }

    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError> {
        let base = request_key(request, 0);
        let k = {
            let mut served = self.served.lock().unwrap_or_else(|e| e.into_inner());
            let n = served.entry(base).or_insert(0);
            *n += 1;
            *n - 1
        };
        self.read(request, k)
    }
}

impl ReplayBackend {
    fn read(&self, request: &ChatRequest, k: usize) -> Result<ChatReply, LlmError> {
        let p = path(&self.dir, request, k);
        let text = std::fs::read(&p).map_err(|_| {
            LlmError::Config(format!(
                "no recorded reply {} for this request (sample {k})",
                p.display()
            ))
        })?;
        let v: serde_json::Value = serde_json::from_slice(&text)
            .map_err(|e| LlmError::Malformed(format!("{}: {e}", p.display())))?;
        let mut reply: ChatReply = serde_json::from_value(v["reply"].clone())
            .map_err(|e| LlmError::Malformed(format!("{}: {e}", p.display())))?;
        reply.backend = format!("replay({})", reply.backend);
        Ok(reply)
    }
}
