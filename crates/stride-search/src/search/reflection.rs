//! Reflection: what an iteration's trained candidates tried, and the feedback on the reward the
//! next iteration revises (STRIDE's or Eureka's, with the search's standing and a human's
//! words), written to the run directory and recorded.

use stride_llm::Method;
use stride_rl::METRICS_FILE;
use stride_rl::fitness::FitnessStats;
use stride_sim::TerrainKind;

use super::{Runner, write};
use crate::candidate::CandidateRecord;
use crate::error::SearchError;
use crate::feedback::{
    FailedCandidate, TrainingStats, TriedCandidate, analysis_excerpt, eureka_feedback,
    stride_feedback,
};
use crate::job::TRAIN_DIR;

/// A trained candidate's held evaluation (bases and tried candidates are trained ones).
fn held(c: &CandidateRecord) -> FitnessStats {
    c.evaluation().copied().unwrap_or_default()
}

impl Runner<'_> {
    /// What the trained candidates of an iteration tried: each one's held result, the reward it
    /// revised (`bases[sample mod len]`, the bases the iteration started from) and the start of
    /// its reply's analysis.
    pub(super) fn tried(
        &self,
        records: &[CandidateRecord],
        bases: &[CandidateRecord],
    ) -> Result<Vec<TriedCandidate>, SearchError> {
        let mut out = Vec::new();
        for c in records.iter().filter(|c| c.evaluation().is_some()) {
            let Some((iteration, sample, attempt)) = c.place() else {
                continue;
            };
            let reply = self
                .store
                .reply(c.terrain.name(), iteration as i64, sample, attempt)?;
            out.push(TriedCandidate {
                id: c.id.to_string(),
                revised: (!bases.is_empty())
                    .then(|| bases[sample as usize % bases.len()].id.to_string()),
                eval: held(c),
                analysis: reply.map_or(String::new(), |r| analysis_excerpt(&r.reply.text)),
            });
        }
        Ok(out)
    }

    /// Builds and records the reflection on `basis`, population member `member`, after
    /// iteration `it` (with the human's words); STRIDE's also lists what the iteration `tried`.
    pub(super) fn reflect(
        &self,
        t: TerrainKind,
        it: i64,
        member: u32,
        basis: &CandidateRecord,
        tried: &[TriedCandidate],
        failed: &[FailedCandidate],
    ) -> Result<(), SearchError> {
        if self.store.feedback(t.name(), it, member)?.is_some() {
            return Ok(());
        }
        let stats = TrainingStats::load(&basis.dir.join(TRAIN_DIR).join(METRICS_FILE))?;
        let eval = held(basis);
        let every = self.cfg.budget.epoch_freq;
        // Where the search stands: the LLM learns how much budget is left, and two iterations
        // that reflect on the same reward still ask different questions.
        let when = if it < 0 {
            "before the first iteration".to_string()
        } else {
            format!("after iteration {} of {}", it + 1, self.cfg.iterations)
        };
        let rank = if self.cfg.population > 1 {
            format!(
                ", number {} of the {} best rewards so far",
                member + 1,
                self.cfg.population
            )
        } else {
            String::new()
        };
        let mut text = format!(
            "Search {when} on {t} terrain; the reward below is `{}` (held fitness {:.3} m/s{rank}).\n",
            basis.id, eval.mean_speed
        );
        text.push_str(&match self.method {
            Method::Stride => stride_feedback(
                &stats,
                &eval,
                every,
                (self.task.target_speed, self.task.episode_length_s),
                tried,
                failed,
            ),
            Method::Eureka => eureka_feedback(&stats, &eval, every),
        });
        let human = match &self.human {
            Some(h) => Some(h.clone()),
            None if self.cfg.interactive => {
                let best = format!(
                    "{}: fitness {:.3} m/s, success {:.0}%",
                    basis.id,
                    eval.mean_speed,
                    100.0 * eval.success_rate
                );
                self.observer
                    .human_feedback(t.name(), it, &best)
                    .filter(|s| !s.trim().is_empty())
            }
            None => None,
        };
        let name = if it < 0 {
            "init".to_string()
        } else {
            format!("i{it}")
        };
        let file_name = match member {
            0 => "feedback.md".to_string(),
            m => format!("feedback-{m}.md"),
        };
        let mut file = text.clone();
        if let Some(h) = &human {
            file.push_str(&format!("\nHuman feedback: {h}\n"));
        }
        write(
            &self.dir.join(t.name()).join(name).join(file_name),
            file.as_bytes(),
        )?;
        self.store
            .put_feedback(t.name(), it, member, &text, human.as_deref())
    }
}
