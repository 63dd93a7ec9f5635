//! The per-iteration report for loggers: built from the iteration's records and the store, so a
//! resumed run reports a finished iteration exactly as the first session did.

use std::collections::BTreeMap;

use super::Runner;
use crate::error::SearchError;
use crate::events::{Event, IterationReport};
use crate::store::{CandidateRecord, Status};

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

impl Runner<'_> {
    /// Sends the report of iteration `it` (-1: the human initialisation) on terrain `t`:
    /// `records` are its candidates, repairs included, `best` the best so far, and `members`
    /// the population members reflected on after it.
    pub(super) fn report(
        &self,
        t: &str,
        it: i64,
        records: &[CandidateRecord],
        best: Option<&CandidateRecord>,
        members: usize,
    ) -> Result<(), SearchError> {
        let trained: Vec<&CandidateRecord> = records
            .iter()
            .filter(|c| c.status == Status::Trained)
            .collect();
        let fitness: Vec<f64> = trained.iter().filter_map(|c| c.fitness).collect();
        let success: Vec<f64> = trained.iter().filter_map(|c| c.success_rate).collect();
        // Per sample: did its first reply train, and did its last attempt?
        let mut samples: BTreeMap<u32, (bool, u32, bool)> = BTreeMap::new();
        let (mut input_tokens, mut output_tokens) = (0, 0);
        for c in records.iter().filter(|c| c.kind == "llm") {
            let ok = c.status == Status::Trained;
            let e = samples.entry(c.sample).or_insert((false, 0, false));
            if c.attempt == 0 {
                e.0 = ok;
            }
            if c.attempt >= e.1 {
                (e.1, e.2) = (c.attempt, ok);
            }
            if let Some(r) = self.store.reply(t, c.iteration, c.sample, c.attempt)? {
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
            if let Some((text, human)) = self.store.feedback(t, it, m)? {
                let msg = ctx.reflection_message(&self.templates, &text, human.as_deref());
                reflections.push(msg.content);
            }
        }
        let report = IterationReport {
            terrain: t.to_string(),
            step: it + 1,
            best_fitness_so_far: best.and_then(|b| b.fitness),
            best_success_so_far: best.and_then(|b| b.success_rate),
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
                    let label = c.id.rsplit('/').next().unwrap_or(&c.id).to_string();
                    (label, c.source.clone().unwrap_or_default())
                })
                .collect(),
            reflections,
        };
        self.observer.event(&Event::Iteration(&report));
        Ok(())
    }
}
