//! The STRIDE search loop (the paper's Algorithm 1): an LLM writes K reward candidates per
//! iteration; each is extracted, validated, compiled and smoke-tested, then the checked ones are
//! trained with PPO as jobs on an [`Executor`] (local processes J at a time, Slurm, Ray), each in
//! a sandboxed worker process, and scored with the ground-truth fitness on held evaluation
//! episodes by the job runner; the best so far is reflected on — every component's statistics, the task
//! score, success, falls, correlations, the errors of failed candidates, a human's remarks — and
//! the next iteration revises it. Failed candidates get a capped repair retry. A final stage
//! trains the best reward longer with a command and terrain curriculum over R seeds. The Eureka
//! baseline runs on the same budget and backend.
//!
//! Everything is recorded in a SQLite store and a run directory as it happens, so `--resume`
//! after a crash or `kill -9` finishes without retraining finished candidates or asking the LLM
//! again for recorded replies.
#![warn(missing_docs)]

mod candidate;
mod config;
mod error;
mod estimate;
mod events;
pub mod exec;
pub mod feedback;
pub mod job;
mod search;
mod settings;
mod store;
mod summary;
pub mod worker;

pub use candidate::{
    CandidateId, CandidateKind, CandidateRecord, Outcome, Status, TrainingSummary,
};
pub use config::{BudgetConfig, LlmConfig, MissingLayers, RunConfig, SandboxConfig};
pub use error::SearchError;
pub use estimate::{Estimate, estimate};
pub use events::{Event, IterationReport, Quiet, SearchObserver};
pub use exec::{Executor, ExecutorConfig, ExecutorKind, JobEnd, JobHandle, JobState};
pub use job::{JobOutcome, JobSpec, run_job};
pub use search::{CONFIG_FILE, CheckCandidate, Services, resume, resume_with, run, run_with};
pub use settings::Settings;
pub use store::{STORE_FILE, Store};
pub use summary::{
    Best, CandidateSummary, FinalSummary, IterationSummary, LlmUse, Scores, Summary, TerrainResult,
};
pub use worker::{TrainResult, Trained, WorkerJob, WorkerLaunch, run_training};
