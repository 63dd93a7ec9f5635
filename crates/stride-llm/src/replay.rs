//! Recorded transcripts: any backend can record its replies into a folder keyed by a hash of the
//! request, and the replay backend answers from that folder, so a run can be repeated exactly and
//! tests can drive the pipeline with real replies and no server.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use serde::{Deserialize, Serialize};

use crate::chat::{ChatBackend, ChatReply, ChatRequest, Turn};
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
        self.write(request, 0, &reply)?;
        Ok(reply)
    }

    // Without this the inner backend saw every sample as sample 0: the offline proposer, whose
    // answer depends on the sample, gave all K samples of a recorded run the same reward.
    fn complete_sample(&self, request: &ChatRequest, index: usize) -> Result<ChatReply, LlmError> {
        let reply = self.inner.complete_sample(request, index)?;
        self.write(request, index, &reply)?;
        Ok(reply)
    }
}

impl<B> Recorder<B> {
    /// Records `reply` in slot `index` of `request`, where an exact replay of sample `index`
    /// looks for it; a slot already taken (the same request asked again) moves it to the first
    /// free one, so no reply is overwritten.
    fn write(
        &self,
        request: &ChatRequest,
        index: usize,
        reply: &ChatReply,
    ) -> Result<(), LlmError> {
        let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        let mut k = index;
        if path(&self.dir, request, k).exists() {
            k = 0;
            while path(&self.dir, request, k).exists() {
                k += 1;
            }
        }
        let record =
            serde_json::json!({ "request": request, "turn": request.turn, "reply": reply });
        let p = path(&self.dir, request, k);
        std::fs::write(&p, serde_json::to_vec_pretty(&record).expect("serialise"))
            .map_err(|e| LlmError::Config(format!("{}: {e}", p.display())))
    }
}

/// How a replay finds the recorded reply of a request.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReplayMatch {
    /// The request must be the recorded one, byte for byte (a run repeated exactly).
    #[default]
    Exact,
    /// The reply recorded at the same turn of the search (terrain, iteration, sample, attempt),
    /// whatever the request says: real replies driving a search on another budget, whose
    /// feedback numbers differ from the recorded run's.
    Turn,
}

/// Answers from a recorded transcript folder; the n-th identical request gets the n-th recording.
pub struct ReplayBackend {
    dir: PathBuf,
    served: std::sync::Mutex<std::collections::HashMap<String, usize>>,
    by_turn: Option<std::collections::HashMap<Turn, ChatReply>>,
}

impl ReplayBackend {
    /// Replays from `dir`, matching requests exactly.
    pub fn new(dir: &Path) -> Result<ReplayBackend, LlmError> {
        ReplayBackend::with_match(dir, ReplayMatch::Exact)
    }

    /// Replays from `dir`, matching requests as `how` says; [`ReplayMatch::Turn`] reads every
    /// recording up front and refuses a folder whose recordings lack their turn or repeat one.
    pub fn with_match(dir: &Path, how: ReplayMatch) -> Result<ReplayBackend, LlmError> {
        if !dir.is_dir() {
            return Err(LlmError::Config(format!(
                "{}: no such transcript folder",
                dir.display()
            )));
        }
        let by_turn = match how {
            ReplayMatch::Exact => None,
            ReplayMatch::Turn => Some(read_turns(dir)?),
        };
        Ok(ReplayBackend {
            dir: dir.to_path_buf(),
            served: Default::default(),
            by_turn,
        })
    }
}

/// One recording as the recorder writes it.
#[derive(Deserialize)]
struct Recording {
    turn: Option<Turn>,
    reply: ChatReply,
}

fn read_recording(p: &Path) -> Result<Recording, LlmError> {
    let text = std::fs::read(p).map_err(|e| LlmError::Config(format!("{}: {e}", p.display())))?;
    serde_json::from_slice(&text).map_err(|e| LlmError::Malformed(format!("{}: {e}", p.display())))
}

fn read_turns(dir: &Path) -> Result<std::collections::HashMap<Turn, ChatReply>, LlmError> {
    let mut out = std::collections::HashMap::new();
    let entries =
        std::fs::read_dir(dir).map_err(|e| LlmError::Config(format!("{}: {e}", dir.display())))?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    for p in paths {
        let r = read_recording(&p)?;
        let Some(turn) = r.turn else {
            return Err(LlmError::Malformed(format!(
                "{}: turn: missing (recorded before turns were kept; replay it exactly)",
                p.display()
            )));
        };
        if out.insert(turn.clone(), r.reply).is_some() {
            return Err(LlmError::Malformed(format!(
                "{}: turn: {turn:?} is recorded twice in {}",
                p.display(),
                dir.display()
            )));
        }
    }
    Ok(out)
}

impl ChatBackend for ReplayBackend {
    fn label(&self) -> String {
        format!("replay:{}", self.dir.display())
    }

    fn complete_sample(&self, request: &ChatRequest, index: usize) -> Result<ChatReply, LlmError> {
        // A turn says its sample; an exact replay serves sample 0 in arrival order.
        if self.by_turn.is_some() || index == 0 {
            return self.complete(request);
        }
        self.read(request, index)
    }

    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError> {
        if let Some(turns) = &self.by_turn {
            let turn = request.turn.as_ref().ok_or_else(|| {
                LlmError::Config("a turn replay needs requests that say their turn".into())
            })?;
            let mut reply = turns.get(turn).cloned().ok_or_else(|| {
                LlmError::Config(format!(
                    "{}: no recorded reply for {turn:?}",
                    self.dir.display()
                ))
            })?;
            reply.backend = format!("replay({})", reply.backend);
            return Ok(reply);
        }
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
        if !p.exists() {
            return Err(LlmError::Config(format!(
                "no recorded reply {} for this request (sample {k})",
                p.display()
            )));
        }
        let mut reply = read_recording(&p)?.reply;
        reply.backend = format!("replay({})", reply.backend);
        Ok(reply)
    }
}
