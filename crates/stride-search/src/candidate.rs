//! A candidate reward and what became of it, as one typed record: where it came from (its
//! [`CandidateKind`]) and its [`Outcome`] — rejected before training, failed in training, or
//! trained with its held evaluation and training statistics. The store writes and reads these
//! same types; every consumer (loop, summary, report) reads them and nothing else.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use stride_reward::FailureClass;
use stride_rl::fitness::FitnessStats;
use stride_sim::TerrainKind;

/// A candidate's id, also its folder under the run directory: `terrain/i<it>/s<sample>a<attempt>`
/// for an LLM reply, `terrain/<kind>` for a baseline or the initialisation,
/// `terrain/final/seed<r>` for a final training.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct CandidateId(String);

impl CandidateId {
    /// The id of a candidate of `kind` on `terrain`.
    pub fn new(terrain: TerrainKind, kind: &CandidateKind) -> CandidateId {
        CandidateId(match kind {
            CandidateKind::Llm {
                iteration,
                sample,
                attempt,
            } => format!("{terrain}/i{iteration}/s{sample}a{attempt}"),
            CandidateKind::Human => format!("{terrain}/human"),
            CandidateKind::Sparse => format!("{terrain}/sparse"),
            CandidateKind::Init => format!("{terrain}/init"),
            CandidateKind::Final { seed } => format!("{terrain}/final/seed{seed}"),
        })
    }

    /// The id as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Its last part (`s1a0`, `human`, `seed0`).
    pub fn label(&self) -> &str {
        self.0.rsplit('/').next().unwrap_or(&self.0)
    }
}

impl std::fmt::Display for CandidateId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Where a candidate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CandidateKind {
    /// The built-in human-written reward (a baseline).
    Human,
    /// The built-in sparse reward (a baseline).
    Sparse,
    /// A human-written reward the search starts from.
    Init,
    /// An LLM reply: sample `sample` of iteration `iteration`, attempt `attempt` (0 = the first
    /// reply, n = the n-th repair).
    Llm {
        /// Search iteration.
        iteration: u32,
        /// Sample within the iteration.
        sample: u32,
        /// Repair attempt.
        attempt: u32,
    },
    /// A final-stage training of the best reward.
    Final {
        /// Its seed index.
        seed: u32,
    },
}

impl CandidateKind {
    /// Whether the search itself produced it (an LLM reply or the initialisation), so it competes
    /// for the best.
    pub fn is_searched(self) -> bool {
        matches!(self, CandidateKind::Llm { .. } | CandidateKind::Init)
    }
}

/// What became of a candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Outcome {
    /// Passed extract, validate, compile and the smoke test; training pending or interrupted.
    Checked {
        /// The check's verdict.
        message: String,
    },
    /// Rejected before training.
    Rejected {
        /// Where it failed.
        class: FailureClass,
        /// Why, in words fit for the LLM.
        message: String,
    },
    /// Training failed.
    Failed {
        /// Where it failed.
        class: FailureClass,
        /// Why.
        message: String,
        /// Wall time until it failed \[s\].
        train_s: f64,
    },
    /// Trained and scored on held episodes.
    Trained {
        /// The held evaluation on its own terrain: the fitness is its mean speed.
        evaluation: FitnessStats,
        /// What the training did.
        statistics: TrainingSummary,
        /// Held evaluations on the task's other terrains (final trainings).
        terrains: Vec<(TerrainKind, FitnessStats)>,
    },
}

/// What a training did, for the record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Environment steps trained.
    pub env_steps: u64,
    /// PPO iterations.
    pub iterations: u64,
    /// Wall time of the job \[s\].
    pub train_s: f64,
    /// Whether the wall-time guard ended it before its step budget.
    pub stopped_by_time: bool,
    /// Mean per-iteration correlation with the human reward.
    pub human_corr: Option<f64>,
    /// Area under the training curve: the training episodes' mean forward speed averaged over
    /// the iterations \[m/s\]. At small budgets a search selects rewards that learn fast; this
    /// shows how fast.
    pub learning_auc: Option<f64>,
    /// The selected policy file.
    pub policy: PathBuf,
    /// The iteration of the selected checkpoint, when it is not the last weights.
    pub selected_iteration: Option<u64>,
    /// Held evaluation of the last weights, when another checkpoint was selected.
    pub last_policy: FitnessStats,
}

/// Where a candidate is in the pipeline (a view of its [`Outcome`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Checked; training pending.
    Checked,
    /// Rejected before training.
    Rejected,
    /// Trained and evaluated.
    Trained,
    /// Training failed.
    Failed,
}

impl Status {
    /// Whether nothing more will happen to the candidate.
    pub fn is_final(self) -> bool {
        self != Status::Checked
    }
}

/// One candidate reward and what became of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateRecord {
    /// Its id (and folder).
    pub id: CandidateId,
    /// Terrain it was trained on.
    pub terrain: TerrainKind,
    /// Where it came from.
    pub kind: CandidateKind,
    /// Its source, when one was extracted.
    pub source: Option<String>,
    /// Its folder in the run directory.
    pub dir: PathBuf,
    /// What became of it.
    pub outcome: Outcome,
}

impl CandidateRecord {
    /// Its status.
    pub fn status(&self) -> Status {
        match self.outcome {
            Outcome::Checked { .. } => Status::Checked,
            Outcome::Rejected { .. } => Status::Rejected,
            Outcome::Failed { .. } => Status::Failed,
            Outcome::Trained { .. } => Status::Trained,
        }
    }

    /// Its failure class, when it was rejected or failed.
    pub fn failure_class(&self) -> Option<FailureClass> {
        match &self.outcome {
            Outcome::Rejected { class, .. } | Outcome::Failed { class, .. } => Some(*class),
            _ => None,
        }
    }

    /// Its verdict or failure message (empty once trained).
    pub fn message(&self) -> &str {
        match &self.outcome {
            Outcome::Checked { message }
            | Outcome::Rejected { message, .. }
            | Outcome::Failed { message, .. } => message,
            Outcome::Trained { .. } => "",
        }
    }

    /// Its held evaluation, once trained.
    pub fn evaluation(&self) -> Option<&FitnessStats> {
        match &self.outcome {
            Outcome::Trained { evaluation, .. } => Some(evaluation),
            _ => None,
        }
    }

    /// Its training statistics, once trained.
    pub fn statistics(&self) -> Option<&TrainingSummary> {
        match &self.outcome {
            Outcome::Trained { statistics, .. } => Some(statistics),
            _ => None,
        }
    }

    /// Its held evaluations on other terrains (final trainings).
    pub fn terrain_evaluations(&self) -> &[(TerrainKind, FitnessStats)] {
        match &self.outcome {
            Outcome::Trained { terrains, .. } => terrains,
            _ => &[],
        }
    }

    /// Its fitness: the mean forward speed on held episodes \[m/s\], once trained.
    pub fn fitness(&self) -> Option<f64> {
        self.evaluation().map(|e| e.mean_speed)
    }

    /// Its held success rate, once trained.
    pub fn success_rate(&self) -> Option<f64> {
        self.evaluation().map(|e| e.success_rate)
    }

    /// Sample, attempt and iteration of an LLM reply.
    pub fn place(&self) -> Option<(u32, u32, u32)> {
        match self.kind {
            CandidateKind::Llm {
                iteration,
                sample,
                attempt,
            } => Some((iteration, sample, attempt)),
            _ => None,
        }
    }

    /// Its sample index (an LLM reply's sample, a final training's seed, else 0).
    pub fn sample(&self) -> u32 {
        match self.kind {
            CandidateKind::Llm { sample, .. } => sample,
            CandidateKind::Final { seed } => seed,
            _ => 0,
        }
    }
}
