//! The candidates the LLM's iterations do not write: the baselines and the human
//! initialisation (fixed rewards through the same pipeline), and the final stage's long
//! trainings of the best reward, one per seed.

use super::{Runner, write};
use crate::error::SearchError;
use crate::store::{CandidateRecord, Status};

impl Runner<'_> {
    /// A reward not written by the LLM: a baseline or the human initialisation.
    pub(super) fn fixed_candidate(
        &self,
        t: &str,
        kind: &str,
        source: &str,
    ) -> Result<CandidateRecord, SearchError> {
        let id = format!("{t}/{kind}");
        let rec = match self.store.candidate(&id)? {
            Some(r) if r.status.is_final() => return Ok(r),
            Some(r) => r,
            None => {
                let mut rec = self.record(t, id, kind, -1, 0, 0);
                self.check(&mut rec, source)?;
                rec
            }
        };
        self.settle(rec)
    }

    pub(super) fn final_training(
        &self,
        t: &str,
        best: &CandidateRecord,
        seed: u32,
    ) -> Result<CandidateRecord, SearchError> {
        let id = format!("{t}/final/seed{seed}");
        if let Some(r) = self.store.candidate(&id)?
            && r.status.is_final()
        {
            return Ok(r);
        }
        let mut rec = self.record(t, id, "final", -1, seed, 0);
        rec.source = best.source.clone();
        rec.status = Status::Checked;
        rec.message = format!("final training of {}", best.id);
        write(
            &rec.dir.join("reward.rs"),
            rec.source.as_deref().unwrap_or("").as_bytes(),
        )?;
        self.store.put_candidate(&rec)?;
        self.train_and_evaluate(&mut rec, Some(seed))?;
        Ok(rec)
    }
}
