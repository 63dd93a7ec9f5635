//! The per-iteration report for loggers: built from the iteration's records and the store, so a
//! resumed run reports a finished iteration exactly as the first session did.

use std::collections::BTreeMap;

use stride_sim::TerrainKind;

use super::Runner;
use crate::candidate::CandidateRecord;
use crate::error::SearchError;
use crate::events::{Event, IterationReport};

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

impl Runner<'_> {
    /// Sends the report of iteration `it` (-1: the human initialisation) on terrain `t`:
    /// `records` are its candidates, repairs included, `best` the best so far, and `members`
    /// the population members reflected on after it.
    pub(super) fn report(
        &self,
        t: TerrainKind,
        it: i64,
        records: &[CandidateRecord],
        best: Option<&CandidateRecord>,
        members: usize,
    ) -> Result<(), SearchError> {
        let trained: Vec<&CandidateRecord> = records
            .iter()
            .filter(|c| c.evaluation().is_some())
            .collect();
        let fitness: Vec<f64> = trained.iter().filter_map(|c| c.fitness()).collect();
        let success: Vec<f64> = trained.iter().filter_map(|c| c.success_rate()).collect();
        // Per sample: did its first reply train, and did its last attempt?
        let mut samples: BTreeMap<u32, (bool, u32, bool)> = BTreeMap::new();
        let (mut input_tokens, mut output_tokens) = (0, 0);
        for c in records {
            let Some((iteration, sample, attempt)) = c.place() else {
                continue;
            };
            let ok = c.evaluation().is_some();
            let e = samples.entry(sample).or_insert((false, 0, false));
            if attempt == 0 {
                e.0 = ok;
            }
            if attempt >= e.1 {
                (e.1, e.2) = (attempt, ok);
            }
            if let Some(r) = self
                .store
                .reply(t.name(), iteration as i64, sample, attempt)?
            {
                input_tokens += r.reply.usage.input_tokens;
                output_tokens += r.reply.usage.output_tokens;
            }
        }
        let share = |f: fn(&(bool, u32, bool)) -> bool| {
            (!samples.is_empty())
                .then(|| samples.values().filter(|v| f(v)).count() as f64 / samples.len() as f64)
        };
        let ctx = self.context();
        let mut reflections = Vec::new();
        for m in 0..members as u32 {
            if let Some((text, human)) = self.store.feedback(t.name(), it, m)? {
                let msg = ctx.reflection_message(&self.templates, &text, human.as_deref());
                reflections.push(msg.content);
            }
        }
        let report = IterationReport {
            terrain: t.name().to_string(),
            step: it + 1,
            best_fitness_so_far: best.and_then(|b| b.fitness()),
            best_success_so_far: best.and_then(|b| b.success_rate()),
            best_fitness: fitness.iter().copied().reduce(f64::max),
            mean_fitness: mean(&fitness),
            max_success_rate: success.iter().copied().reduce(f64::max),
            mean_success_rate: mean(&success),
            first_attempt_success: share(|v| v.0),
            final_success: share(|v| v.2),
            input_tokens,
            output_tokens,
            rewards: trained
                .iter()
                .map(|c| {
                    (
                        c.id.label().to_string(),
                        c.source.clone().unwrap_or_default(),
                    )
                })
                .collect(),
            reflections,
        };
        self.observer.event(&Event::Iteration(&report));
        Ok(())
    }
}
