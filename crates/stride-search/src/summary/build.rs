//! Building the summary from the store: per terrain the iterations and their best so far, the
//! baselines, the final stage, and the scores.

use std::collections::BTreeMap;

use stride_rl::fitness::FitnessStats;

use super::{
    Best, CandidateSummary, FinalSummary, IterationSummary, LlmUse, Scores, Summary, SummaryHead,
    TerrainResult, best_of, better,
};
use crate::candidate::{CandidateKind, CandidateRecord, Status};
use crate::error::SearchError;
use crate::store::Store;

/// How much faster (m/s of held fitness) the human baseline must be than the sparse one for the
/// human-normalised score to mean anything: a smaller gap is within what one more seed changes at
/// these budgets, and dividing by it rewards a broken baseline (seen: 2.3 with a human baseline
/// below the sparse one).
pub const HUMAN_MARGIN: f64 = 0.1;

/// Human-normalised score, or why there is none.
fn human_normalised(
    best: Option<f64>,
    human: Option<f64>,
    sparse: Option<f64>,
) -> (Option<f64>, Option<String>) {
    match (best, human, sparse) {
        (Some(b), Some(h), Some(sp)) if h - sp >= HUMAN_MARGIN => (Some((b - sp) / (h - sp)), None),
        (Some(_), Some(h), Some(sp)) => (
            None,
            Some(format!(
                "the human baseline ({h:.3} m/s) does not beat the sparse one ({sp:.3} m/s) by {HUMAN_MARGIN} m/s on this budget, so normalising by their gap would mean nothing"
            )),
        ),
        (_, None, _) | (_, _, None) => (None, Some("no baselines were trained".into())),
        (None, _, _) => (None, Some("no searched reward trained".into())),
    }
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

impl Summary {
    /// Builds the summary from the store.
    pub fn build(
        head: &SummaryHead<'_>,
        store: &Store,
        elapsed_s: f64,
        stage: &str,
        finished: bool,
    ) -> Result<Summary, SearchError> {
        let (input_tokens, output_tokens, cost_usd) = store.usage()?;
        let mut s = Summary {
            run_dir: head.run_dir.to_path_buf(),
            method: head.method.into(),
            backend: head.backend.into(),
            task: head.task.into(),
            terrains: head.terrains.to_vec(),
            budget: head.budget.clone(),
            elapsed_s,
            stage: stage.into(),
            finished,
            llm: LlmUse {
                replies: store.reply_count()?,
                input_tokens,
                output_tokens,
                cost_usd,
            },
            iterations: Vec::new(),
            baselines: BTreeMap::new(),
            final_stage: BTreeMap::new(),
            scores: BTreeMap::new(),
            caveats: head.caveats.clone(),
        };
        for t in head.terrains {
            let all = store.candidates(t)?;
            let all = all.as_slice();
            let of_kind = |k: CandidateKind| all.iter().filter(move |c| c.kind == k);
            let llm = || {
                all.iter()
                    .filter(|c| matches!(c.kind, CandidateKind::Llm { .. }))
            };
            let mut base = BTreeMap::new();
            for (name, k) in [
                ("human", CandidateKind::Human),
                ("sparse", CandidateKind::Sparse),
            ] {
                if let Some(c) = of_kind(k).next() {
                    base.insert(name.to_string(), CandidateSummary::of(c));
                }
            }
            let searched: Vec<&CandidateRecord> =
                all.iter().filter(|c| c.kind.is_searched()).collect();
            let mut best: Option<&CandidateRecord> = best_of(of_kind(CandidateKind::Init));
            let mut table = Vec::new();
            for it in 0..head.iterations {
                let cands: Vec<&CandidateRecord> = llm()
                    .filter(|c| c.place().is_some_and(|(i, _, _)| i == it))
                    .collect();
                if cands.is_empty() {
                    continue;
                }
                if let Some(b) = best_of(cands.iter().copied())
                    && best.is_none_or(|g| better(b, g))
                {
                    best = Some(b);
                }
                let row = (0..head.samples)
                    .map(|k| {
                        let last = cands
                            .iter()
                            .filter_map(|c| c.place().map(|p| (p, c)))
                            .filter(|((_, s, _), _)| *s == k)
                            .max_by_key(|((_, _, a), _)| *a)?;
                        last.1.success_rate()
                    })
                    .collect();
                table.push(row);
                s.iterations.push(IterationSummary {
                    terrain: t.clone(),
                    iteration: it as i64,
                    candidates: cands.iter().map(|c| CandidateSummary::of(c)).collect(),
                    best_so_far: best.and_then(|b| {
                        let e = b.evaluation()?;
                        Some(Best {
                            id: b.id.to_string(),
                            fitness: e.mean_speed,
                            success_rate: e.success_rate,
                        })
                    }),
                });
            }
            let finals: Vec<&CandidateRecord> = all
                .iter()
                .filter(|c| matches!(c.kind, CandidateKind::Final { .. }))
                .collect();
            if !finals.is_empty() {
                let evals: Vec<&FitnessStats> =
                    finals.iter().filter_map(|c| c.evaluation()).collect();
                let fit: Vec<f64> = evals.iter().map(|e| e.mean_speed).collect();
                let suc: Vec<f64> = evals.iter().map(|e| e.success_rate).collect();
                let mut per: BTreeMap<String, Vec<FitnessStats>> = BTreeMap::new();
                for c in &finals {
                    for (terrain, e) in c.terrain_evaluations() {
                        per.entry(terrain.name().to_string()).or_default().push(*e);
                    }
                }
                let per_terrain = per
                    .into_iter()
                    .map(|(k, v)| {
                        let n = v.len() as f64;
                        let r = TerrainResult {
                            seeds: v.len(),
                            mean_fitness: v.iter().map(|e| e.mean_speed).sum::<f64>() / n,
                            mean_success_rate: v.iter().map(|e| e.success_rate).sum::<f64>() / n,
                            max_success_rate: v.iter().map(|e| e.success_rate).fold(0.0, f64::max),
                            mean_fall_rate: v.iter().map(|e| e.fall_rate).sum::<f64>() / n,
                        };
                        (k, r)
                    })
                    .collect();
                s.final_stage.insert(
                    t.clone(),
                    FinalSummary {
                        reward: best.map(|b| b.id.to_string()),
                        seeds: finals.iter().map(|c| CandidateSummary::of(c)).collect(),
                        mean_fitness: mean(&fit),
                        mean_success_rate: mean(&suc),
                        max_success_rate: suc.iter().copied().reduce(f64::max),
                        per_terrain,
                    },
                );
            }
            let decided: Vec<&CandidateRecord> = llm().filter(|c| c.status().is_final()).collect();
            let trained_llm = decided
                .iter()
                .filter(|c| c.status() == Status::Trained)
                .count();
            let fitness_of = |k: &str| base.get(k).and_then(|c: &CandidateSummary| c.fitness);
            let best_fitness = best.and_then(|b| b.fitness());
            let (hns, hns_note) =
                human_normalised(best_fitness, fitness_of("human"), fitness_of("sparse"));
            let corrs: Vec<f64> = searched
                .iter()
                .filter_map(|c| c.statistics()?.human_corr)
                .collect();
            let cut = all
                .iter()
                .filter(|c| c.statistics().is_some_and(|s| s.stopped_by_time))
                .count();
            s.scores.insert(
                t.clone(),
                Scores {
                    max_success_score: searched
                        .iter()
                        .filter_map(|c| c.success_rate())
                        .reduce(f64::max),
                    best_fitness,
                    code_success_rate: (!decided.is_empty())
                        .then(|| trained_llm as f64 / decided.len() as f64),
                    human_normalised_score: hns,
                    human_normalised_note: hns_note,
                    candidate_steps: llm().filter_map(|c| Some(c.statistics()?.env_steps)).max(),
                    stopped_by_time: cut,
                    success_table: table,
                    mean_human_corr: mean(&corrs),
                },
            );
            if cut > 0 {
                s.caveats.push(format!(
                    "{t}: {cut} training(s) were stopped by the wall-time guard before their step budget, so this run's results depend on the machine's speed; raise budget.candidate_minutes / budget.final_minutes"
                ));
            }
            if !base.is_empty() {
                s.baselines.insert(t.clone(), base);
            }
        }
        Ok(s)
    }
}
