//! The default executor: each job is a child process on this machine (`stride worker job`), at
//! most `slots` at a time. The job runner inside sandboxes the training as it does everywhere;
//! it leads its own process group and dies with the orchestrator, so neither a cancel nor a
//! `kill -9` of `stride run` leaves a training behind.

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use stride_reward::child::{run_child, stderr_tail};
use stride_reward::sandbox::tie_to_parent;

use super::{Executor, JobEnd, JobHandle, JobState};
use crate::error::SearchError;
use crate::job::{JobSpec, SPEC_FILE};

/// Child processes on this machine, `slots` at a time.
pub struct LocalExecutor {
    exe: PathBuf,
    slots: Arc<(Mutex<usize>, Condvar)>,
    jobs: Arc<Mutex<HashMap<JobHandle, Slot>>>,
    next: AtomicU64,
}

struct Slot {
    state: JobState,
    cancel: Arc<AtomicBool>,
}

impl LocalExecutor {
    /// Runs jobs with `exe worker job --spec FILE`, `slots` at a time.
    pub fn new(exe: PathBuf, slots: usize) -> LocalExecutor {
        LocalExecutor {
            exe,
            slots: Arc::new((Mutex::new(slots.max(1)), Condvar::new())),
            jobs: Arc::new(Mutex::new(HashMap::new())),
            next: AtomicU64::new(0),
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Executor for LocalExecutor {
    fn name(&self) -> &'static str {
        "local"
    }

    fn prepare(&self) -> Result<(), SearchError> {
        // The run checks this machine's sandbox itself (it runs here).
        Ok(())
    }

    fn submit(&self, jobs: &[&JobSpec]) -> Result<Vec<JobHandle>, SearchError> {
        let mut handles = Vec::new();
        for job in jobs {
            let h = JobHandle(format!(
                "local-{}",
                self.next.fetch_add(1, Ordering::Relaxed)
            ));
            let cancel = Arc::new(AtomicBool::new(false));
            lock(&self.jobs).insert(
                h.clone(),
                Slot {
                    state: JobState::Queued,
                    cancel: cancel.clone(),
                },
            );
            let (exe, spec) = (self.exe.clone(), job.dir.join(SPEC_FILE));
            let (slots, table, handle) = (self.slots.clone(), self.jobs.clone(), h.clone());
            // The thread owns the child for its whole life: a child tied to its parent dies
            // with the thread that started it.
            std::thread::spawn(move || {
                let end = run_local(&exe, &spec, &slots, &table, &handle, &cancel);
                if let Some(s) = lock(&table).get_mut(&handle) {
                    s.state = JobState::Ended(end);
                }
            });
            handles.push(h);
        }
        Ok(handles)
    }

    fn state(&self, job: &JobHandle) -> Result<JobState, SearchError> {
        Ok(lock(&self.jobs).get(job).map_or(
            JobState::Ended(JobEnd::Died(
                "not a job of this run's local executor".into(),
            )),
            |s| s.state.clone(),
        ))
    }

    fn cancel(&self, job: &JobHandle) -> Result<(), SearchError> {
        if let Some(s) = lock(&self.jobs).get(job) {
            s.cancel.store(true, Ordering::Relaxed);
        }
        Ok(())
    }

    fn poll_interval(&self) -> Duration {
        Duration::from_millis(100)
    }

    fn runs_here(&self) -> bool {
        true
    }
}

/// Waits for a free slot, runs the job runner in it, and says how it ended.
fn run_local(
    exe: &std::path::Path,
    spec: &std::path::Path,
    slots: &(Mutex<usize>, Condvar),
    table: &Mutex<HashMap<JobHandle, Slot>>,
    handle: &JobHandle,
    cancel: &AtomicBool,
) -> JobEnd {
    {
        let (free, freed) = slots;
        let mut n = lock(free);
        while *n == 0 && !cancel.load(Ordering::Relaxed) {
            n = freed
                .wait_timeout(n, Duration::from_millis(100))
                .map_or_else(|e| e.into_inner().0, |r| r.0);
        }
        if cancel.load(Ordering::Relaxed) {
            return JobEnd::Cancelled("cancelled before it started".into());
        }
        *n -= 1;
    }
    if let Some(s) = lock(table).get_mut(handle) {
        s.state = JobState::Running;
    }
    let mut cmd = Command::new(exe);
    cmd.args(["worker", "job", "--spec"])
        .arg(spec)
        .arg("--worker")
        .arg(exe)
        .stdin(Stdio::null());
    tie_to_parent(&mut cmd);
    let end = run_child(
        &mut cmd,
        Duration::from_secs(365 * 24 * 3600),
        &mut |_| {},
        &|| cancel.load(Ordering::Relaxed),
    );
    {
        let (free, freed) = slots;
        *lock(free) += 1;
        freed.notify_one();
    }
    match end {
        Err(e) => JobEnd::Died(format!("cannot start {}: {e}", exe.display())),
        Ok(e) if e.cancelled => JobEnd::Cancelled("cancelled while it ran".into()),
        Ok(e) => match e.status {
            Some(st) if st.success() => JobEnd::Completed,
            Some(st) => JobEnd::Died(format!("{st}: {}", stderr_tail(&e.stderr, 3))),
            None => JobEnd::Died("killed".into()),
        },
    }
}
