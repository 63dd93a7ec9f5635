//! `summary.json`: a view of the run store, rebuilt and rewritten after every step so it is
//! always current — per iteration the candidates and the best so far, the baselines, the final
//! stage per terrain, and the scores (Max Success Score, code success rate, human-normalised
//! score, the per-iteration success table).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use stride_reward::FailureClass;
use stride_rl::fitness::FitnessStats;

use crate::candidate::{CandidateKind, CandidateRecord, Outcome, Status};
use crate::error::{SearchError, io};
use crate::store::Store;

mod table;

/// One candidate as the summary shows it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CandidateSummary {
    /// Id (also its folder under the run directory).
    pub id: String,
    /// Where it is: checked (training pending), rejected, failed or trained.
    pub status: Status,
    /// Failure class when rejected or failed.
    pub failure_class: Option<FailureClass>,
    /// Sample index.
    pub sample: u32,
    /// Repair attempt (0 = first reply).
    pub attempt: u32,
    /// Fitness: mean forward speed on held episodes \[m/s\].
    pub fitness: Option<f64>,
    /// Held success rate.
    pub success_rate: Option<f64>,
    /// Held fall rate.
    pub fall_rate: Option<f64>,
    /// Mean correlation with the human reward over training.
    pub human_corr: Option<f64>,
    /// Training wall time \[s\].
    pub train_s: Option<f64>,
    /// Environment steps trained.
    pub env_steps: Option<u64>,
    /// Whether the wall-time guard cut the training short of its step budget.
    pub stopped_by_time: bool,
    /// Mean training forward speed over the training (area under the learning curve) \[m/s\].
    pub learning_auc: Option<f64>,
}

impl CandidateSummary {
    fn of(c: &CandidateRecord) -> CandidateSummary {
        let e = c.evaluation();
        let st = c.statistics();
        let (sample, attempt) = c.place().map_or((c.sample(), 0), |(_, s, a)| (s, a));
        CandidateSummary {
            id: c.id.to_string(),
            status: c.status(),
            failure_class: c.failure_class(),
            sample,
            attempt,
            fitness: e.map(|e| e.mean_speed),
            success_rate: e.map(|e| e.success_rate),
            fall_rate: e.map(|e| e.fall_rate),
            human_corr: st.and_then(|s| s.human_corr),
            train_s: match &c.outcome {
                Outcome::Failed { train_s, .. } => Some(*train_s),
                _ => st.map(|s| s.train_s),
            },
            env_steps: st.map(|s| s.env_steps),
            stopped_by_time: st.is_some_and(|s| s.stopped_by_time),
            learning_auc: st.and_then(|s| s.learning_auc),
        }
    }
}

/// The best candidate so far.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Best {
    /// Its id.
    pub id: String,
    /// Its fitness \[m/s\].
    pub fitness: f64,
    /// Its held success rate.
    pub success_rate: f64,
}

/// One search iteration.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IterationSummary {
    /// Terrain.
    pub terrain: String,
    /// Iteration.
    pub iteration: i64,
    /// Its candidates, repairs included.
    pub candidates: Vec<CandidateSummary>,
    /// The best candidate up to and including this iteration.
    pub best_so_far: Option<Best>,
}

/// The final stage on one terrain.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinalSummary {
    /// The reward that was trained.
    pub reward: Option<String>,
    /// One entry per seed.
    pub seeds: Vec<CandidateSummary>,
    /// Mean fitness over the seeds that trained \[m/s\].
    pub mean_fitness: Option<f64>,
    /// Mean success rate over the seeds that trained.
    pub mean_success_rate: Option<f64>,
    /// Best success rate over the seeds.
    pub max_success_rate: Option<f64>,
    /// The final policies on every terrain of the task, averaged over the seeds.
    pub per_terrain: BTreeMap<String, TerrainResult>,
}

/// Final policies evaluated on one terrain, over the seeds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TerrainResult {
    /// Seeds evaluated.
    pub seeds: usize,
    /// Mean fitness \[m/s\].
    pub mean_fitness: f64,
    /// Mean success rate.
    pub mean_success_rate: f64,
    /// Best success rate of a seed.
    pub max_success_rate: f64,
    /// Mean fall rate.
    pub mean_fall_rate: f64,
}

/// Scores of one terrain.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Scores {
    /// Highest held success rate of any searched reward (the paper's Max Success Score).
    pub max_success_score: Option<f64>,
    /// Highest fitness of any searched reward \[m/s\].
    pub best_fitness: Option<f64>,
    /// Share of LLM replies (repairs included) that trained.
    pub code_success_rate: Option<f64>,
    /// (best − sparse) / (human − sparse) fitness on the same budget, only where the human
    /// baseline beats the sparse one by [`HUMAN_MARGIN`]; else null and the reason in
    /// `human_normalised_note`.
    pub human_normalised_score: Option<f64>,
    /// Why the human-normalised score is null, when it is.
    pub human_normalised_note: Option<String>,
    /// Environment steps each searched candidate trained (the budget the success rates are at).
    pub candidate_steps: Option<u64>,
    /// Trainings of this terrain the wall-time guard cut short (their results depend on the
    /// machine).
    pub stopped_by_time: usize,
    /// Rows = iterations, columns = samples: held success rate of the sample's last attempt
    /// (null = failed).
    pub success_table: Vec<Vec<Option<f64>>>,
    /// Mean correlation of the trained rewards with the human reward.
    pub mean_human_corr: Option<f64>,
}

/// LLM use.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LlmUse {
    /// Replies recorded.
    pub replies: u64,
    /// Input tokens.
    pub input_tokens: u64,
    /// Output tokens.
    pub output_tokens: u64,
    /// Cost \[USD\].
    pub cost_usd: f64,
}

/// The whole summary.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// The run directory.
    pub run_dir: PathBuf,
    /// `stride` or `eureka`.
    pub method: String,
    /// The LLM backend's label.
    pub backend: String,
    /// Task name.
    pub task: String,
    /// Terrains searched.
    pub terrains: Vec<String>,
    /// The budget: iterations, samples, runs, jobs and the time/step budgets.
    pub budget: serde_json::Value,
    /// Wall time so far, summed over resumed sessions \[s\].
    pub elapsed_s: f64,
    /// What the run is doing.
    pub stage: String,
    /// Whether the run finished.
    pub finished: bool,
    /// LLM use.
    pub llm: LlmUse,
    /// Per terrain and iteration.
    pub iterations: Vec<IterationSummary>,
    /// Human and sparse baselines per terrain.
    pub baselines: BTreeMap<String, BTreeMap<String, CandidateSummary>>,
    /// Final stage per terrain.
    #[serde(rename = "final")]
    pub final_stage: BTreeMap<String, FinalSummary>,
    /// Scores per terrain.
    pub scores: BTreeMap<String, Scores>,
    /// What a reader must know before comparing these figures with others.
    pub caveats: Vec<String>,
}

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

/// The better of two trained candidates: higher fitness, then higher success rate, then the
/// earlier one.
pub fn better(a: &CandidateRecord, b: &CandidateRecord) -> bool {
    let key = |c: &CandidateRecord| {
        c.evaluation()
            .map_or((f64::MIN, 0.0), |e| (e.mean_speed, e.success_rate))
    };
    let (ka, kb) = (key(a), key(b));
    ka.0 > kb.0 || (ka.0 == kb.0 && ka.1 > kb.1)
}

/// The best trained candidate of `cands`.
pub fn best_of<'a>(
    cands: impl IntoIterator<Item = &'a CandidateRecord>,
) -> Option<&'a CandidateRecord> {
    let mut best: Option<&CandidateRecord> = None;
    for c in cands {
        if c.evaluation().is_some() && best.is_none_or(|b| better(c, b)) {
            best = Some(c);
        }
    }
    best
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// What the summary needs besides the store.
pub struct SummaryHead<'a> {
    /// Run directory.
    pub run_dir: &'a Path,
    /// Method.
    pub method: &'a str,
    /// Backend label.
    pub backend: &'a str,
    /// Task name.
    pub task: &'a str,
    /// Terrains.
    pub terrains: &'a [String],
    /// Iterations planned.
    pub iterations: u32,
    /// Samples per iteration.
    pub samples: u32,
    /// The budget, as configured.
    pub budget: serde_json::Value,
    /// Caveats known before the run starts (see [`Summary::caveats`]).
    pub caveats: Vec<String>,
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

    /// Writes `dir/summary.json` atomically (a reader never sees half a file).
    pub fn write(&self, dir: &Path) -> Result<(), SearchError> {
        let tmp = dir.join(".summary.json.tmp");
        let path = dir.join("summary.json");
        let text = serde_json::to_vec_pretty(self).map_err(|e| SearchError::Io {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        std::fs::write(&tmp, text).map_err(io(&tmp))?;
        std::fs::rename(&tmp, &path).map_err(io(&path))
    }

    /// Reads `dir/summary.json`, as [`Summary::write`] wrote it.
    pub fn read(dir: &Path) -> Result<Summary, SearchError> {
        let path = dir.join("summary.json");
        let text = std::fs::read(&path).map_err(io(&path))?;
        serde_json::from_slice(&text).map_err(|e| SearchError::Io {
            path,
            reason: format!("not a stride summary: {e}"),
        })
    }
}
