//! The candidate pipeline before training: a reply's reward extracted, validated, compiled and
//! smoke-tested, its verdict recorded; and the outcome of a candidate announced.

use stride_llm::ChatReply;
use stride_reward::{FailureClass, extract_reward};
use stride_sim::TerrainKind;

use super::{Runner, write};
use crate::candidate::{CandidateId, CandidateKind, CandidateRecord, Outcome, Status};
use crate::error::SearchError;
use crate::events::Event;

impl Runner<'_> {
    /// A new record of a candidate of `kind` on `t`, not yet checked.
    pub(super) fn record(&self, t: TerrainKind, kind: CandidateKind) -> CandidateRecord {
        let id = CandidateId::new(t, &kind);
        CandidateRecord {
            dir: self.dir.join(id.as_str()),
            id,
            terrain: t,
            kind,
            source: None,
            outcome: Outcome::Rejected {
                class: FailureClass::Extract,
                message: String::new(),
            },
        }
    }

    /// Validate → compile → smoke test; records the verdict.
    pub(super) fn check(&self, rec: &mut CandidateRecord, source: &str) -> Result<(), SearchError> {
        self.observer.event(&Event::Candidate {
            id: rec.id.as_str(),
            state: "checking",
            detail: String::new(),
        });
        write(&rec.dir.join("reward.rs"), source.as_bytes())?;
        rec.source = Some(source.to_string());
        let verdict = self.checker.check_source(source, &self.spec);
        write(
            &rec.dir.join("verdict.json"),
            &serde_json::to_vec_pretty(&verdict).unwrap_or_default(),
        )?;
        rec.outcome = match verdict.class {
            None => Outcome::Checked {
                message: verdict.message,
            },
            Some(class) => Outcome::Rejected {
                class,
                message: verdict.message,
            },
        };
        self.store.put_candidate(rec)
    }

    /// The candidate of an LLM reply, checked (or decided, when recorded before).
    pub(super) fn llm_candidate(
        &self,
        t: TerrainKind,
        kind: CandidateKind,
        reply: &Result<ChatReply, String>,
    ) -> Result<CandidateRecord, SearchError> {
        let id = CandidateId::new(t, &kind);
        if let Some(r) = self.store.candidate(id.as_str())? {
            return Ok(r);
        }
        let mut rec = self.record(t, kind);
        match reply {
            Err(e) => {
                rec.outcome = Outcome::Rejected {
                    class: FailureClass::Llm,
                    message: e.clone(),
                };
                self.store.put_candidate(&rec)?;
            }
            Ok(r) => match extract_reward(&r.text, r.truncated) {
                Err(f) => {
                    rec.outcome = Outcome::Rejected {
                        class: f.class,
                        message: f.message,
                    };
                    self.store.put_candidate(&rec)?;
                }
                Ok(src) => self.check(&mut rec, &src)?,
            },
        }
        Ok(rec)
    }

    /// Announces what became of a candidate and rewrites the summary.
    pub(super) fn finished(&self, rec: &CandidateRecord) -> Result<(), SearchError> {
        let (state, detail) = match (&rec.outcome, rec.evaluation()) {
            (Outcome::Trained { .. }, Some(e)) => (
                "trained",
                format!(
                    "fitness {:.3} m/s, success {:.0}%",
                    e.mean_speed,
                    100.0 * e.success_rate
                ),
            ),
            (o, _) => (
                match rec.status() {
                    Status::Failed => "failed",
                    Status::Rejected => "rejected",
                    _ => "checked",
                },
                match o {
                    Outcome::Rejected { class, .. } | Outcome::Failed { class, .. } => {
                        class.name().to_string()
                    }
                    _ => String::new(),
                },
            ),
        };
        self.observer.event(&Event::Candidate {
            id: rec.id.as_str(),
            state,
            detail,
        });
        self.write_summary(None, false).map(|_| ())
    }
}
