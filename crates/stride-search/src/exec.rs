//! Where training jobs run. An [`Executor`] submits [`JobSpec`]s, says where each is, and cancels
//! one; [`run_jobs`] drives a batch to its end on any of them: it streams each job's progress by
//! tailing its `metrics.jsonl` on the shared run directory, guards its wall time, and collects
//! the outcome its runner wrote — or, when a job ended without one (it died, was cancelled,
//! pre-empted or ran out of time), a failure of the right class with the executor's reason.
//!
//! Three executors ship: [`local::LocalExecutor`] (child processes on this machine, the default),
//! [`slurm::SlurmExecutor`] (sbatch job arrays through the Slurm CLI) and [`ray::RayExecutor`]
//! (the Jobs REST API of a running Ray cluster). All of them run the same job runner,
//! `stride worker job --spec FILE` ([`crate::job::run_job`]).

pub mod local;
pub mod ray;
pub mod slurm;

use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use stride_reward::{Failure, FailureClass};
use stride_rl::{IterationMetrics, METRICS_FILE};

use crate::error::SearchError;
use crate::job::{JobOutcome, JobSpec, read_outcome};
use crate::worker::train_limits;

/// `[executor]` of a run config: where trainings run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExecutorConfig {
    /// `local` (child processes here, `jobs` at a time), `slurm` or `ray`. Default `local`.
    pub kind: ExecutorKind,
    /// Slurm's settings.
    pub slurm: slurm::SlurmConfig,
    /// Ray's settings.
    pub ray: ray::RayConfig,
}

/// Which executor a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExecutorKind {
    /// Child processes on this machine.
    #[default]
    Local,
    /// Slurm job arrays.
    Slurm,
    /// A Ray cluster's Jobs API.
    Ray,
}

impl std::str::FromStr for ExecutorKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "local" => Ok(ExecutorKind::Local),
            "slurm" => Ok(ExecutorKind::Slurm),
            "ray" => Ok(ExecutorKind::Ray),
            _ => Err(format!("`{s}`: expected local, slurm or ray")),
        }
    }
}

/// The executor `cfg` names: local child processes (`jobs` at a time), Slurm (its batch scripts
/// and logs under `run_dir/slurm`) or Ray; all run `exe` as the job runner.
pub fn from_config(
    cfg: &ExecutorConfig,
    jobs: usize,
    exe: &std::path::Path,
    run_dir: &std::path::Path,
) -> Box<dyn Executor> {
    let exe = exe.to_path_buf();
    match cfg.kind {
        ExecutorKind::Local => Box::new(local::LocalExecutor::new(exe, jobs)),
        ExecutorKind::Slurm => Box::new(slurm::SlurmExecutor::new(
            cfg.slurm.clone(),
            exe,
            run_dir.join("slurm"),
        )),
        ExecutorKind::Ray => Box::new(ray::RayExecutor::new(
            cfg.ray.clone(),
            exe,
            &run_dir
                .file_name()
                .map_or("run".into(), |n| n.to_string_lossy()),
        )),
    }
}

/// An executor's name for a submitted job (a local key, a Slurm job id, a Ray submission id).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct JobHandle(pub String);

impl std::fmt::Display for JobHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Where a submitted job is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JobState {
    /// Waiting for resources.
    Queued,
    /// Running.
    Running,
    /// Over; the outcome file says how, unless the job ended without writing one.
    Ended(JobEnd),
}

/// How a job ended, as its executor saw it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JobEnd {
    /// It exited normally.
    Completed,
    /// It failed or died (the executor's reason).
    Died(String),
    /// It was cancelled or pre-empted.
    Cancelled(String),
    /// It ran out of its time limit.
    TimedOut(String),
}

/// Runs training jobs somewhere.
pub trait Executor: Send + Sync {
    /// Its name in logs and in the run's settings.
    fn name(&self) -> &'static str;
    /// Checks, once before a run, that jobs can run (the sandbox here, the cluster reachable).
    fn prepare(&self) -> Result<(), SearchError>;
    /// Submits jobs (their spec files are written); their handles in order.
    fn submit(&self, jobs: &[&JobSpec]) -> Result<Vec<JobHandle>, SearchError>;
    /// Where a job is.
    fn state(&self, job: &JobHandle) -> Result<JobState, SearchError>;
    /// Asks for a job to stop; it then ends as cancelled.
    fn cancel(&self, job: &JobHandle) -> Result<(), SearchError>;
    /// How often [`run_jobs`] asks.
    fn poll_interval(&self) -> Duration;
    /// Whether jobs run on this machine (so a speed measured here predicts them).
    fn runs_here(&self) -> bool;
    /// How long a job may run before [`run_jobs`] cancels it as timed out.
    fn time_limit(&self, job: &JobSpec) -> Duration {
        job_wall(job)
    }
}

/// Extra wall time a job gets beyond its training's own limit: the compile, the held
/// evaluations, and the queue's start-up.
pub const JOB_GRACE: Duration = Duration::from_secs(30 * 60);

/// The wall-time guard of a job once it runs.
pub fn job_wall(job: &JobSpec) -> Duration {
    train_limits(&job.train).wall + JOB_GRACE
}

/// What [`run_jobs`] reports as jobs move.
pub trait JobObserver: Sync {
    /// Job `index` was submitted as `handle`.
    fn submitted(&self, index: usize, handle: &JobHandle);
    /// Job `index` logged a training iteration.
    fn progress(&self, index: usize, metrics: &IterationMetrics);
    /// Job `index` ended with `outcome`, `took` after its submission.
    fn ended(&self, index: usize, outcome: &JobOutcome, took: Duration);
}

/// Runs `jobs` on `exec` to their ends; each job's outcome and its time from submission to its
/// end, in order. A job that ends without an outcome is a failure with the executor's reason;
/// one that runs past the executor's [`Executor::time_limit`] is cancelled and fails as timed
/// out. `resume` maps a job index to the handle of a submission still
/// running from before (a resumed run re-attaches to it instead of submitting again).
pub fn run_jobs(
    exec: &dyn Executor,
    jobs: &[JobSpec],
    resume: &BTreeMap<usize, JobHandle>,
    observer: &dyn JobObserver,
) -> Result<Vec<(JobOutcome, Duration)>, SearchError> {
    let submitted = Instant::now();
    let mut outcomes: Vec<Option<(JobOutcome, Duration)>> = vec![None; jobs.len()];
    let mut handles: Vec<Option<JobHandle>> = vec![None; jobs.len()];
    let mut fresh = Vec::new();
    for (i, job) in jobs.iter().enumerate() {
        match resume.get(&i) {
            Some(h) => handles[i] = Some(h.clone()),
            None => {
                job.write()?;
                fresh.push(i);
            }
        }
    }
    let specs: Vec<&JobSpec> = fresh.iter().map(|&i| &jobs[i]).collect();
    if !specs.is_empty() {
        let got = exec.submit(&specs)?;
        if got.len() != specs.len() {
            return Err(SearchError::Setup(format!(
                "the {} executor returned {} handles for {} jobs",
                exec.name(),
                got.len(),
                specs.len()
            )));
        }
        for (&i, h) in fresh.iter().zip(got) {
            observer.submitted(i, &h);
            handles[i] = Some(h);
        }
    }
    for (i, h) in handles.iter().enumerate() {
        if let Some(h) = h
            && resume.contains_key(&i)
        {
            observer.submitted(i, h);
        }
    }
    let mut tails: Vec<Tail> = jobs
        .iter()
        .map(|j| Tail::new(j.train_dir().join(METRICS_FILE)))
        .collect();
    let mut running_since: Vec<Option<Instant>> = vec![None; jobs.len()];
    let mut timed_out = vec![false; jobs.len()];
    loop {
        let mut open = 0;
        for i in 0..jobs.len() {
            if outcomes[i].is_some() {
                continue;
            }
            let h = handles[i].as_ref().expect("every job has a handle");
            for m in tails[i].new_lines() {
                observer.progress(i, &m);
            }
            match exec.state(h)? {
                JobState::Queued => open += 1,
                JobState::Running => {
                    open += 1;
                    let since = *running_since[i].get_or_insert_with(Instant::now);
                    if !timed_out[i] && since.elapsed() > exec.time_limit(&jobs[i]) {
                        tracing::warn!("job {h} ({}) ran past its time; cancelling", jobs[i].id);
                        timed_out[i] = true;
                        exec.cancel(h)?;
                    }
                }
                JobState::Ended(end) => {
                    for m in tails[i].new_lines() {
                        observer.progress(i, &m);
                    }
                    let o = collect(&jobs[i], h, end, timed_out[i], exec);
                    let took = submitted.elapsed();
                    observer.ended(i, &o, took);
                    outcomes[i] = Some((o, took));
                }
            }
        }
        if open == 0 {
            break;
        }
        std::thread::sleep(exec.poll_interval());
    }
    Ok(outcomes
        .into_iter()
        .map(|o| o.expect("every job ended"))
        .collect())
}

/// The outcome of an ended job: its runner's file, or a failure built from how it ended.
fn collect(
    job: &JobSpec,
    h: &JobHandle,
    end: JobEnd,
    timed_out: bool,
    exec: &dyn Executor,
) -> JobOutcome {
    // Shared storage may show a file a moment after the job that wrote it has ended.
    let mut waited = Duration::ZERO;
    let found = loop {
        if let Some(o) = read_outcome(&job.dir) {
            break Some(o);
        }
        if end != JobEnd::Completed || waited >= Duration::from_secs(3) {
            break None;
        }
        std::thread::sleep(Duration::from_millis(250));
        waited += Duration::from_millis(250);
    };
    let failed = |class, message: String| JobOutcome::Failed {
        failure: Failure::new(class, message),
    };
    let on = format!("{} job {h}", exec.name());
    match found {
        Some(Ok(o)) => o,
        Some(Err(e)) => failed(FailureClass::TrainCrashed, format!("{on}: {e}")),
        None if timed_out => failed(
            FailureClass::TrainTimedOut,
            format!(
                "{on} ran past its {:.1} s limit and was cancelled",
                exec.time_limit(job).as_secs_f64()
            ),
        ),
        None => match end {
            JobEnd::Completed => failed(
                FailureClass::TrainCrashed,
                format!("{on} ended without writing its outcome"),
            ),
            JobEnd::Died(why) => failed(FailureClass::TrainCrashed, format!("{on} died: {why}")),
            JobEnd::Cancelled(why) => failed(
                FailureClass::TrainCancelled,
                format!("{on} was cancelled: {why}"),
            ),
            JobEnd::TimedOut(why) => failed(
                FailureClass::TrainTimedOut,
                format!("{on} ran out of time: {why}"),
            ),
        },
    }
}

/// The shell quoting of `s` (single quotes, inner ones escaped), for the command lines the
/// cluster executors hand to a shell (a Slurm batch script, a Ray entrypoint).
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Largest progress line taken from a metrics file \[bytes\]; a real one is about 2 KiB.
const MAX_PROGRESS_LINE: usize = 64 * 1024;

/// Follows a metrics file as a training appends to it. The file is written by a worker that ran
/// candidate code, so a line that does not parse is skipped (progress only: the job runner reads
/// the file strictly when it scores the job).
struct Tail {
    path: PathBuf,
    offset: u64,
    partial: Vec<u8>,
}

impl Tail {
    fn new(path: PathBuf) -> Tail {
        Tail {
            path,
            offset: 0,
            partial: Vec::new(),
        }
    }

    fn new_lines(&mut self) -> Vec<IterationMetrics> {
        let Ok(mut f) = std::fs::File::open(&self.path) else {
            return Vec::new();
        };
        let len = f.metadata().map_or(0, |m| m.len());
        if len < self.offset {
            // Truncated: a training started again from nothing.
            self.offset = 0;
            self.partial.clear();
        }
        if f.seek(SeekFrom::Start(self.offset)).is_err() {
            return Vec::new();
        }
        let mut buf = Vec::new();
        let take = (len - self.offset).min(16 << 20);
        if f.take(take).read_to_end(&mut buf).is_err() {
            return Vec::new();
        }
        self.offset += buf.len() as u64;
        self.partial.extend_from_slice(&buf);
        let mut out = Vec::new();
        while let Some(n) = self.partial.iter().position(|&b| b == b'\n') {
            let line: Vec<u8> = self.partial.drain(..=n).collect();
            if line.len() <= MAX_PROGRESS_LINE
                && let Ok(m) = serde_json::from_slice::<IterationMetrics>(&line)
            {
                out.push(m);
            }
        }
        if self.partial.len() > MAX_PROGRESS_LINE {
            self.partial.clear();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn quoting_survives_a_quote() {
        assert_eq!(super::quote("a'b c"), r"'a'\''b c'");
    }
}
