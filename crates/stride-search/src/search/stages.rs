//! The candidates the LLM's iterations do not write: the baselines and the human
//! initialisation (fixed rewards through the same pipeline), and the final stage's long
//! trainings of the best reward, one per seed.

use stride_sim::TerrainKind;

use super::{Runner, parallel, write};
use crate::candidate::{CandidateId, CandidateKind, CandidateRecord, Outcome};
use crate::error::SearchError;

impl Runner<'_> {
    /// Rewards not written by the LLM (the baselines, the human initialisation), checked as the
    /// LLM's are and trained as one batch.
    pub(super) fn fixed_candidates(
        &self,
        t: TerrainKind,
        rewards: &[(CandidateKind, &str)],
    ) -> Result<Vec<CandidateRecord>, SearchError> {
        let checked = parallel(self.cfg.jobs as usize, rewards, |(kind, source)| {
            let id = CandidateId::new(t, kind);
            if let Some(r) = self.store.candidate(id.as_str())? {
                return Ok(r);
            }
            let mut rec = self.record(t, *kind);
            self.check(&mut rec, source)?;
            Ok(rec)
        });
        self.train_all(
            checked
                .into_iter()
                .collect::<Result<Vec<_>, SearchError>>()?,
        )
    }

    /// The final stage: `runs` trainings of `best`, one per seed, as one batch.
    pub(super) fn final_trainings(
        &self,
        t: TerrainKind,
        best: &CandidateRecord,
    ) -> Result<Vec<CandidateRecord>, SearchError> {
        let mut recs = Vec::new();
        for seed in 0..self.cfg.runs {
            let kind = CandidateKind::Final { seed };
            if let Some(r) = self.store.candidate(CandidateId::new(t, &kind).as_str())? {
                recs.push(r);
                continue;
            }
            let mut rec = self.record(t, kind);
            rec.source = best.source.clone();
            rec.outcome = Outcome::Checked {
                message: format!("final training of {}", best.id),
            };
            write(
                &rec.dir.join("reward.rs"),
                rec.source.as_deref().unwrap_or("").as_bytes(),
            )?;
            self.store.put_candidate(&rec)?;
            recs.push(rec);
        }
        self.train_all(recs)
    }
}
