//! `summary.json`: a view of the run store, rebuilt and rewritten after every step so it is
//! always current — per iteration the candidates and the best so far, the baselines, the final
//! stage per terrain, and the scores (Max Success Score, code success rate, human-normalised
//! score, the per-iteration success table).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use stride_reward::FailureClass;

use crate::candidate::{CandidateRecord, Outcome, Status};
use crate::error::{SearchError, io};

mod build;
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
    /// baseline beats the sparse one by `build::HUMAN_MARGIN`; else null and the reason in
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
