//! The candidate pipeline: a reply's reward extracted, validated, compiled and smoke-tested, its
//! verdict recorded, a checked candidate sent to training, and the outcome announced.

use stride_llm::ChatReply;
use stride_reward::extract_reward;

use super::{Runner, write};
use crate::error::SearchError;
use crate::events::Event;
use crate::store::{CandidateRecord, Status};

impl Runner<'_> {
    pub(super) fn record(
        &self,
        t: &str,
        id: String,
        kind: &str,
        it: i64,
        sample: u32,
        attempt: u32,
    ) -> CandidateRecord {
        CandidateRecord {
            dir: self.dir.join(&id),
            id,
            terrain: t.into(),
            iteration: it,
            sample,
            attempt,
            kind: kind.into(),
            status: Status::Rejected,
            failure_class: None,
            message: String::new(),
            source: None,
            fitness: None,
            success_rate: None,
            fall_rate: None,
            episode_length_s: None,
            human_corr: None,
            train_s: None,
            env_steps: None,
            stopped_by_time: false,
            learning_auc: None,
        }
    }

    /// Extract → validate → compile → smoke test; records the verdict.
    pub(super) fn check(&self, rec: &mut CandidateRecord, source: &str) -> Result<(), SearchError> {
        self.observer.event(&Event::Candidate {
            id: &rec.id,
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
        rec.message = verdict.message.clone();
        if verdict.accepted {
            rec.status = Status::Checked;
        } else {
            rec.status = Status::Rejected;
            rec.failure_class = verdict.class.map(str::to_string);
        }
        self.store.put_candidate(rec)
    }

    pub(super) fn llm_candidate(
        &self,
        t: &str,
        it: i64,
        sample: u32,
        attempt: u32,
        reply: &Result<ChatReply, String>,
    ) -> Result<CandidateRecord, SearchError> {
        let id = candidate_id(t, it, sample, attempt);
        let rec = match self.store.candidate(&id)? {
            Some(r) if r.status.is_final() => return Ok(r),
            Some(r) => r,
            None => {
                let mut rec = self.record(t, id, "llm", it, sample, attempt);
                match reply {
                    Err(e) => {
                        rec.failure_class = Some("llm".into());
                        rec.message = e.clone();
                        self.store.put_candidate(&rec)?;
                    }
                    Ok(r) => match extract_reward(&r.text, r.truncated) {
                        Err(f) => {
                            rec.failure_class = Some(f.class.name().into());
                            rec.message = f.message;
                            self.store.put_candidate(&rec)?;
                        }
                        Ok(src) => self.check(&mut rec, &src)?,
                    },
                }
                rec
            }
        };
        self.settle(rec)
    }

    /// Trains a checked candidate; reports one that is already decided.
    pub(super) fn settle(&self, mut rec: CandidateRecord) -> Result<CandidateRecord, SearchError> {
        if rec.status == Status::Checked {
            self.train_and_evaluate(&mut rec, None)?;
        } else {
            self.finished(&rec)?;
        }
        Ok(rec)
    }

    pub(super) fn finished(&self, rec: &CandidateRecord) -> Result<(), SearchError> {
        let detail = match rec.status {
            Status::Trained => format!(
                "fitness {:.3} m/s, success {:.0}%",
                rec.fitness.unwrap_or(0.0),
                100.0 * rec.success_rate.unwrap_or(0.0)
            ),
            _ => rec.failure_class.clone().unwrap_or_default(),
        };
        let state = match rec.status {
            Status::Trained => "trained",
            Status::Failed => "failed",
            Status::Rejected => "rejected",
            Status::Checked => "checked",
        };
        self.observer.event(&Event::Candidate {
            id: &rec.id,
            state,
            detail,
        });
        self.write_summary(None, false).map(|_| ())
    }
}

/// The id (and folder) of sample `sample`, attempt `attempt` of iteration `it` on terrain `t`.
pub(super) fn candidate_id(t: &str, it: i64, sample: u32, attempt: u32) -> String {
    format!("{t}/i{it}/s{sample}a{attempt}")
}
