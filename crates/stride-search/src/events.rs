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
