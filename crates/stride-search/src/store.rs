//! The run store: one SQLite database per run directory (`stride.db`), written after every step so
//! a run killed at any point resumes where it stopped. Replies are keyed by where they were asked
//! (terrain, iteration, sample, attempt), candidates by their id (each one typed
//! [`CandidateRecord`], stored whole and read back with the same type); a finished candidate is
//! never trained again and a recorded reply is never asked again.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rusqlite::{Connection, OptionalExtension, params};
use stride_llm::ChatReply;

use crate::candidate::{CandidateKind, CandidateRecord};
use crate::error::SearchError;

/// The file name of the store inside a run directory.
pub const STORE_FILE: &str = "stride.db";

const SCHEMA: &str = "
PRAGMA journal_mode = WAL;
PRAGMA synchronous = NORMAL;
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS replies (
    terrain TEXT NOT NULL, iteration INTEGER NOT NULL, sample INTEGER NOT NULL,
    attempt INTEGER NOT NULL, request_key TEXT NOT NULL, messages TEXT NOT NULL,
    text TEXT NOT NULL, backend TEXT NOT NULL, truncated INTEGER NOT NULL,
    input_tokens INTEGER NOT NULL, output_tokens INTEGER NOT NULL, cost_usd REAL NOT NULL,
    tries INTEGER NOT NULL, asked_at REAL NOT NULL,
    PRIMARY KEY (terrain, iteration, sample, attempt));
CREATE TABLE IF NOT EXISTS candidates (
    id TEXT PRIMARY KEY, terrain TEXT NOT NULL, iteration INTEGER NOT NULL,
    sample INTEGER NOT NULL, attempt INTEGER NOT NULL, record TEXT NOT NULL,
    updated_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS training_starts (id TEXT NOT NULL, started_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS feedback (
    terrain TEXT NOT NULL, iteration INTEGER NOT NULL, member INTEGER NOT NULL, text TEXT NOT NULL,
    human TEXT, PRIMARY KEY (terrain, iteration, member));
";

/// Version of [`SCHEMA`]; a store written by another version is refused with a clear error
/// rather than misread.
const SCHEMA_VERSION: &str = "4";

/// A recorded reply.
#[derive(Debug, Clone)]
pub struct StoredReply {
    /// The reply.
    pub reply: ChatReply,
    /// The request key it answered.
    pub request_key: String,
}

/// The run's database.
pub struct Store {
    path: PathBuf,
    db: Mutex<Connection>,
}

fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

impl Store {
    /// Opens (creating if needed) `dir/stride.db`.
    pub fn open(dir: &Path) -> Result<Store, SearchError> {
        let path = dir.join(STORE_FILE);
        let err = |e: rusqlite::Error| SearchError::Store {
            path: path.clone(),
            reason: e.to_string(),
        };
        let db = Connection::open(&path).map_err(err)?;
        db.busy_timeout(std::time::Duration::from_secs(30))
            .map_err(err)?;
        db.execute_batch(SCHEMA).map_err(err)?;
        let store = Store {
            path: path.clone(),
            db: Mutex::new(db),
        };
        match store.meta("schema_version")? {
            None => store.set_meta("schema_version", SCHEMA_VERSION)?,
            Some(v) if v == SCHEMA_VERSION => {}
            Some(v) => {
                return Err(SearchError::Store {
                    path,
                    reason: format!(
                        "written by another stride version (store schema {v}, this one reads {SCHEMA_VERSION}); start a new run"
                    ),
                });
            }
        }
        Ok(store)
    }

    fn with<T>(
        &self,
        f: impl FnOnce(&Connection) -> rusqlite::Result<T>,
    ) -> Result<T, SearchError> {
        let db = self.db.lock().unwrap_or_else(|e| e.into_inner());
        f(&db).map_err(|e| SearchError::Store {
            path: self.path.clone(),
            reason: e.to_string(),
        })
    }

    /// A metadata value.
    pub fn meta(&self, key: &str) -> Result<Option<String>, SearchError> {
        self.with(|db| {
            db.query_row("SELECT value FROM meta WHERE key = ?1", [key], |r| r.get(0))
                .optional()
        })
    }

    /// Sets a metadata value.
    pub fn set_meta(&self, key: &str, value: &str) -> Result<(), SearchError> {
        self.with(|db| {
            db.execute(
                "INSERT INTO meta (key, value) VALUES (?1, ?2)
                 ON CONFLICT(key) DO UPDATE SET value = excluded.value",
                [key, value],
            )
            .map(|_| ())
        })
    }

    /// The recorded reply at this place, if any.
    pub fn reply(
        &self,
        terrain: &str,
        iteration: i64,
        sample: u32,
        attempt: u32,
    ) -> Result<Option<StoredReply>, SearchError> {
        self.with(|db| {
            db.query_row(
                "SELECT text, backend, truncated, input_tokens, output_tokens, cost_usd, tries, request_key
                 FROM replies WHERE terrain = ?1 AND iteration = ?2 AND sample = ?3 AND attempt = ?4",
                params![terrain, iteration, sample, attempt],
                |r| {
                    Ok(StoredReply {
                        reply: ChatReply {
                            text: r.get(0)?,
                            backend: r.get(1)?,
                            truncated: r.get::<_, i64>(2)? != 0,
                            usage: stride_llm::Usage {
                                input_tokens: r.get::<_, i64>(3)? as u64,
                                output_tokens: r.get::<_, i64>(4)? as u64,
                            },
                            cost_usd: r.get(5)?,
                            attempts: r.get::<_, i64>(6)? as u32,
                        },
                        request_key: r.get(7)?,
                    })
                },
            )
            .optional()
        })
    }

    /// Records a reply.
    #[allow(clippy::too_many_arguments)]
    pub fn put_reply(
        &self,
        terrain: &str,
        iteration: i64,
        sample: u32,
        attempt: u32,
        request_key: &str,
        messages: &str,
        reply: &ChatReply,
    ) -> Result<(), SearchError> {
        self.with(|db| {
            db.execute(
                "INSERT OR REPLACE INTO replies VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)",
                params![
                    terrain,
                    iteration,
                    sample,
                    attempt,
                    request_key,
                    messages,
                    reply.text,
                    reply.backend,
                    reply.truncated as i64,
                    reply.usage.input_tokens as i64,
                    reply.usage.output_tokens as i64,
                    reply.cost_usd,
                    reply.attempts as i64,
                    now()
                ],
            )
            .map(|_| ())
        })
    }

    /// Number of replies recorded (all places).
    pub fn reply_count(&self) -> Result<u64, SearchError> {
        self.with(|db| db.query_row("SELECT COUNT(*) FROM replies", [], |r| r.get::<_, i64>(0)))
            .map(|n| n as u64)
    }

    /// Token usage and cost of all recorded replies.
    pub fn usage(&self) -> Result<(u64, u64, f64), SearchError> {
        self.with(|db| {
            db.query_row(
                "SELECT COALESCE(SUM(input_tokens),0), COALESCE(SUM(output_tokens),0), COALESCE(SUM(cost_usd),0.0) FROM replies",
                [],
                |r| Ok((r.get::<_, i64>(0)? as u64, r.get::<_, i64>(1)? as u64, r.get(2)?)),
            )
        })
    }

    /// The candidate with `id`, if recorded.
    pub fn candidate(&self, id: &str) -> Result<Option<CandidateRecord>, SearchError> {
        let text: Option<String> = self.with(|db| {
            db.query_row("SELECT record FROM candidates WHERE id = ?1", [id], |r| {
                r.get(0)
            })
            .optional()
        })?;
        text.map(|t| self.parse_record(&t)).transpose()
    }

    /// All candidates of a terrain: the baselines and the initialisation first, then by
    /// iteration, sample and attempt, the final trainings last.
    pub fn candidates(&self, terrain: &str) -> Result<Vec<CandidateRecord>, SearchError> {
        let texts: Vec<String> = self.with(|db| {
            let mut st = db.prepare(
                "SELECT record FROM candidates WHERE terrain = ?1 \
                     ORDER BY iteration, sample, attempt, id",
            )?;
            let rows = st.query_map([terrain], |r| r.get(0))?;
            rows.collect()
        })?;
        texts.iter().map(|t| self.parse_record(t)).collect()
    }

    fn parse_record(&self, text: &str) -> Result<CandidateRecord, SearchError> {
        serde_json::from_str(text).map_err(|e| SearchError::Store {
            path: self.path.clone(),
            reason: format!("a candidate record does not parse: {e}"),
        })
    }

    /// Records (or updates) a candidate.
    pub fn put_candidate(&self, c: &CandidateRecord) -> Result<(), SearchError> {
        // Columns to order by; the record itself is the one source of every value.
        let (iteration, sample, attempt) = match c.kind {
            CandidateKind::Human | CandidateKind::Sparse | CandidateKind::Init => (-1, 0, 0),
            CandidateKind::Llm {
                iteration,
                sample,
                attempt,
            } => (iteration as i64, sample, attempt),
            CandidateKind::Final { seed } => (i64::MAX, seed, 0),
        };
        let record = serde_json::to_string(c).map_err(|e| SearchError::Store {
            path: self.path.clone(),
            reason: e.to_string(),
        })?;
        self.with(|db| {
            db.execute(
                "INSERT OR REPLACE INTO candidates VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                params![
                    c.id.as_str(),
                    c.terrain.name(),
                    iteration,
                    sample,
                    attempt,
                    record,
                    now()
                ],
            )
            .map(|_| ())
        })
    }

    /// Notes that training of `id` started (the log shows what a resume had to redo).
    pub fn training_started(&self, id: &str) -> Result<(), SearchError> {
        self.with(|db| {
            db.execute(
                "INSERT INTO training_starts VALUES (?1, ?2)",
                params![id, now()],
            )
            .map(|_| ())
        })
    }

    /// How many times training of `id` started.
    pub fn training_starts(&self, id: &str) -> Result<u64, SearchError> {
        self.with(|db| {
            db.query_row(
                "SELECT COUNT(*) FROM training_starts WHERE id = ?1",
                [id],
                |r| r.get::<_, i64>(0),
            )
        })
        .map(|n| n as u64)
    }

    /// The reflection on population member `member` (0: the best) after an iteration, if
    /// recorded, with its human feedback.
    pub fn feedback(
        &self,
        terrain: &str,
        iteration: i64,
        member: u32,
    ) -> Result<Option<(String, Option<String>)>, SearchError> {
        self.with(|db| {
            db.query_row(
                "SELECT text, human FROM feedback WHERE terrain = ?1 AND iteration = ?2 AND member = ?3",
                params![terrain, iteration, member],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()
        })
    }

    /// Records the reflection on population member `member` after an iteration.
    pub fn put_feedback(
        &self,
        terrain: &str,
        iteration: i64,
        member: u32,
        text: &str,
        human: Option<&str>,
    ) -> Result<(), SearchError> {
        self.with(|db| {
            db.execute(
                "INSERT OR REPLACE INTO feedback VALUES (?1, ?2, ?3, ?4, ?5)",
                params![terrain, iteration, member, text, human],
            )
            .map(|_| ())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_survive_reopening() {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(dir.path()).unwrap();
        let reply = ChatReply {
            text: "```rust\nfn f() {}\n```".into(),
            truncated: false,
            usage: stride_llm::Usage {
                input_tokens: 10,
                output_tokens: 5,
            },
            cost_usd: 0.01,
            backend: "test".into(),
            attempts: 2,
        };
        s.put_reply("flat", 0, 1, 0, "k", "[]", &reply).unwrap();
        let kind = CandidateKind::Llm {
            iteration: 0,
            sample: 1,
            attempt: 0,
        };
        let c = CandidateRecord {
            id: crate::candidate::CandidateId::new(stride_sim::TerrainKind::Flat, &kind),
            terrain: stride_sim::TerrainKind::Flat,
            kind,
            source: Some("src".into()),
            dir: "x".into(),
            outcome: crate::candidate::Outcome::Rejected {
                class: stride_reward::FailureClass::Compile,
                message: "error[E0425]".into(),
            },
        };
        s.put_candidate(&c).unwrap();
        drop(s);
        let s = Store::open(dir.path()).unwrap();
        let r = s.reply("flat", 0, 1, 0).unwrap().unwrap();
        assert_eq!(r.reply, reply);
        assert!(s.reply("flat", 0, 2, 0).unwrap().is_none());
        assert_eq!(s.candidate(c.id.as_str()).unwrap().unwrap(), c);
        assert_eq!(s.candidates("flat").unwrap().len(), 1);
        assert_eq!(s.usage().unwrap(), (10, 5, 0.01));
        // A store of another schema is refused, not misread.
        s.set_meta("schema_version", "1").unwrap();
        drop(s);
        let e = Store::open(dir.path()).err().unwrap().to_string();
        assert!(e.contains("another stride version"), "{e}");
    }
}
