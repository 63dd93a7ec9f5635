//! What a run tells the outside while it goes: the CLI turns these into its live terminal view,
//! and it answers the interactive human-feedback question between iterations.

use crate::summary::Summary;

/// One thing that happened.
#[derive(Debug, Clone)]
pub enum Event<'a> {
    /// A stage began (`baselines`, `iteration 2/3`, `final`, …) on a terrain.
    Stage {
        /// Terrain.
        terrain: &'a str,
        /// What.
        what: String,
    },
    /// A candidate changed state (`asking`, `checking`, `training`, `evaluating`, `trained`,
    /// `failed`, `rejected`).
    Candidate {
        /// Its id.
        id: &'a str,
        /// The new state.
        state: &'a str,
        /// A short detail (fitness, failure class).
        detail: String,
    },
    /// Training progress of a candidate.
    Training {
        /// Its id.
        id: &'a str,
        /// Share of its budget used.
        fraction: f64,
        /// Mean forward speed of the latest training episodes \[m/s\].
        speed: f64,
    },
    /// The run measured this machine and estimated its duration (new runs only).
    Estimate(&'a crate::estimate::Estimate),
    /// The worker sandbox lacks these layers on this machine (said once per start).
    SandboxLayersMissing(&'a [&'static str]),
    /// The summary was rewritten.
    Summary(&'a Summary),
    /// A search iteration (or the human initialisation) finished and its reflection is recorded.
    Iteration(&'a IterationReport),
}

/// What one search iteration gave, for loggers such as TensorBoard. Sent once per iteration; a
/// resumed run sends it again, from the store, for every iteration that had finished.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationReport {
    /// Terrain.
    pub terrain: String,
    /// The iteration counted from 1 (summary.json's `iteration` + 1); 0 is the human
    /// initialisation.
    pub step: i64,
    /// Held fitness of the best candidate so far, this iteration included \[m/s\].
    pub best_fitness_so_far: Option<f64>,
    /// Held success rate of that best candidate.
    pub best_success_so_far: Option<f64>,
    /// Highest held fitness of the iteration's trained candidates \[m/s\].
    pub best_fitness: Option<f64>,
    /// Mean held fitness of the iteration's trained candidates \[m/s\].
    pub mean_fitness: Option<f64>,
    /// Highest held success rate of the iteration's trained candidates.
    pub max_success_rate: Option<f64>,
    /// Mean held success rate of the iteration's trained candidates.
    pub mean_success_rate: Option<f64>,
    /// Share of the iteration's samples whose first reply trained (`None` without LLM samples).
    pub first_attempt_success: Option<f64>,
    /// Share of the iteration's samples that trained after their repairs.
    pub final_success: Option<f64>,
    /// LLM input tokens of the iteration's replies, repairs included.
    pub input_tokens: u64,
    /// LLM output tokens of the iteration's replies, repairs included.
    pub output_tokens: u64,
    /// The reward code of each trained candidate: (`s<sample>a<attempt>` or `init`, source).
    pub rewards: Vec<(String, String)>,
    /// The reflection message written after the iteration, one per population member: what the
    /// next iteration sends the LLM (the last iteration's is written but never sent).
    pub reflections: Vec<String>,
}

/// Receives events (from several threads) and answers questions for the human.
pub trait SearchObserver: Sync {
    /// Something happened.
    fn event(&self, event: &Event<'_>);

    /// With `interactive`: feedback typed between iterations (`None` = none).
    fn human_feedback(&self, terrain: &str, iteration: i64, best: &str) -> Option<String> {
        let _ = (terrain, iteration, best);
        None
    }
}

/// An observer that ignores everything.
pub struct Quiet;

impl SearchObserver for Quiet {
    fn event(&self, _: &Event<'_>) {}
}
