//! Slurm through its command line, as a lab's login node has it: one `sbatch` job array per
//! batch (task i runs the i-th spec of a list file), resources from the job (CPUs per task, memory,
//! time limit), `scontrol show job` to poll, `scancel` to cancel. Results come back through the
//! run directory, which the nodes must see under the same path (a shared file system).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use stride_reward::child::{run_child, stderr_tail};
use stride_reward::sandbox::tie_to_parent;

use super::{Executor, JobEnd, JobHandle, JobState, job_wall, quote};
use crate::error::{SearchError, io};
use crate::job::{JobSpec, SPEC_FILE};

/// `[executor.slurm]` of a run config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlurmConfig {
    /// `--partition` (none: the cluster's default).
    pub partition: Option<String>,
    /// `--account` (none: the user's default).
    pub account: Option<String>,
    /// Memory per job \[GiB\].
    pub mem_gb: u32,
    /// Most array tasks running at once (`--array=…%N`; none: no limit).
    pub max_parallel: Option<u32>,
    /// The `stride` binary on the nodes (none: this one's path, on a shared file system).
    pub stride_bin: Option<PathBuf>,
    /// More `sbatch` arguments, as given (e.g. `["--qos=short", "--gres=gpu:0"]`).
    pub sbatch_args: Vec<String>,
    /// Seconds between polls.
    pub poll_s: f64,
}

impl Default for SlurmConfig {
    fn default() -> Self {
        SlurmConfig {
            partition: None,
            account: None,
            mem_gb: 8,
            max_parallel: None,
            stride_bin: None,
            sbatch_args: Vec::new(),
            poll_s: 2.0,
        }
    }
}

/// Jobs as Slurm array tasks.
pub struct SlurmExecutor {
    cfg: SlurmConfig,
    exe: PathBuf,
    work: PathBuf,
    batch: AtomicU64,
}

/// A Slurm client command that does not answer within this long counts as failed.
const CLI_WALL: Duration = Duration::from_secs(120);

impl SlurmExecutor {
    /// Submits from `work` (batch scripts and Slurm's own logs go there), running `exe` on the
    /// nodes unless the config names another binary.
    pub fn new(cfg: SlurmConfig, exe: PathBuf, work: PathBuf) -> SlurmExecutor {
        let exe = cfg.stride_bin.clone().unwrap_or(exe);
        SlurmExecutor {
            cfg,
            exe,
            work,
            batch: AtomicU64::new(0),
        }
    }

    fn sbatch_args(&self, jobs: &[&JobSpec], list: &Path) -> Vec<String> {
        let cpus = jobs.iter().map(|j| j.train.threads).max().unwrap_or(1);
        let minutes = jobs
            .iter()
            .map(|j| job_wall(j).as_secs().div_ceil(60))
            .max()
            .unwrap_or(60);
        let mut array = format!("0-{}", jobs.len() - 1);
        if let Some(m) = self.cfg.max_parallel {
            array.push_str(&format!("%{m}"));
        }
        let mut a = vec![
            "--parsable".to_string(),
            format!("--array={array}"),
            "--job-name=stride".into(),
            format!("--cpus-per-task={cpus}"),
            format!("--mem={}G", self.cfg.mem_gb),
            format!("--time={minutes}"),
            format!("--output={}/%A_%a.out", self.work.display()),
        ];
        a.extend(
            self.cfg
                .partition
                .iter()
                .map(|p| format!("--partition={p}")),
        );
        a.extend(self.cfg.account.iter().map(|p| format!("--account={p}")));
        a.extend(self.cfg.sbatch_args.iter().cloned());
        a.push(list.with_extension("sh").display().to_string());
        a
    }
}

/// What a Slurm client command printed, and whether it succeeded.
struct CliOut {
    status: std::process::ExitStatus,
    stdout: String,
    stderr: String,
}

/// Runs a Slurm client command to its end; the error is that it could not run or hung.
fn run_cli(program: &str, args: &[String]) -> Result<CliOut, SearchError> {
    let mut cmd = Command::new(program);
    cmd.args(args).stdin(Stdio::null());
    tie_to_parent(&mut cmd);
    let mut stdout = String::new();
    let end = run_child(
        &mut cmd,
        CLI_WALL,
        &mut |l| {
            stdout.push_str(l);
            stdout.push('\n');
        },
        &|| false,
    )
    .map_err(|e| SearchError::Setup(format!("cannot run {program}: {e} (is Slurm installed?)")))?;
    let status = end.status.ok_or_else(|| {
        SearchError::Setup(format!(
            "{program} did not answer within {} s",
            CLI_WALL.as_secs()
        ))
    })?;
    Ok(CliOut {
        status,
        stdout,
        stderr: end.stderr,
    })
}

/// Runs a Slurm client command; its stdout, or an error with what it said.
fn cli(program: &str, args: &[String]) -> Result<String, SearchError> {
    let o = run_cli(program, args)?;
    if o.status.success() {
        return Ok(o.stdout);
    }
    Err(SearchError::Setup(format!(
        "{program} {}: {}: {} {}",
        args.join(" "),
        o.status,
        o.stdout.trim(),
        stderr_tail(&o.stderr, 3)
    )))
}

impl Executor for SlurmExecutor {
    fn name(&self) -> &'static str {
        "slurm"
    }

    fn prepare(&self) -> Result<(), SearchError> {
        std::fs::create_dir_all(&self.work).map_err(io(&self.work))?;
        let nodes = cli("sinfo", &["-h".into(), "-o".into(), "%T".into()])?;
        if nodes.trim().is_empty() {
            return Err(SearchError::Setup(
                "sinfo lists no Slurm node: is the cluster up?".into(),
            ));
        }
        Ok(())
    }

    fn submit(&self, jobs: &[&JobSpec]) -> Result<Vec<JobHandle>, SearchError> {
        if jobs.is_empty() {
            return Ok(Vec::new());
        }
        std::fs::create_dir_all(&self.work).map_err(io(&self.work))?;
        let n = self.batch.fetch_add(1, Ordering::Relaxed);
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis());
        let list = self.work.join(format!("batch-{stamp}-{n}.list"));
        let specs: Vec<String> = jobs
            .iter()
            .map(|j| j.dir.join(SPEC_FILE).display().to_string())
            .collect();
        std::fs::write(&list, specs.join("\n") + "\n").map_err(io(&list))?;
        let script = format!(
            "#!/bin/sh\n# stride: array task i trains the i-th job of {list}\nspec=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {list})\nexec {exe} worker job --spec \"$spec\"\n",
            list = quote(&list.display().to_string()),
            exe = quote(&self.exe.display().to_string()),
        );
        let path = list.with_extension("sh");
        std::fs::write(&path, script).map_err(io(&path))?;
        let out = cli("sbatch", &self.sbatch_args(jobs, &list))?;
        // `--parsable` prints `jobid` or `jobid;cluster`.
        let id = out
            .trim()
            .split(';')
            .next()
            .filter(|s| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit()))
            .ok_or_else(|| SearchError::Setup(format!("sbatch printed no job id: {out:?}")))?
            .to_string();
        tracing::info!("slurm: submitted array {id} of {} job(s)", jobs.len());
        Ok((0..jobs.len())
            .map(|i| JobHandle(format!("{id}_{i}")))
            .collect())
    }

    fn state(&self, job: &JobHandle) -> Result<JobState, SearchError> {
        let o = run_cli(
            "scontrol",
            &["show".into(), "job".into(), "-o".into(), job.0.clone()],
        )?;
        if o.status.success() {
            return Ok(parse_state(&o.stdout));
        }
        let said = format!("{} {}", o.stdout, o.stderr);
        if said.trim().is_empty() || said.contains("not found") || said.contains("Invalid job id") {
            // An array task cancelled while queued vanishes at once (scontrol then prints
            // nothing or "not found"), and a finished job is forgotten after MinJobAge; an
            // outcome file, if any, still decides.
            return Ok(JobState::Ended(JobEnd::Cancelled(format!(
                "Slurm no longer lists job {job} (cancelled while queued, or forgotten after it ended)"
            ))));
        }
        // The controller did not answer (a restart, a timeout): ask again at the next poll; the
        // wall-time guard still ends a job that never comes back.
        tracing::warn!("slurm: scontrol show job {job}: {}", said.trim());
        Ok(JobState::Queued)
    }

    fn cancel(&self, job: &JobHandle) -> Result<(), SearchError> {
        cli("scancel", std::slice::from_ref(&job.0)).map(|_| ())
    }

    fn poll_interval(&self) -> Duration {
        Duration::from_secs_f64(self.cfg.poll_s.clamp(0.1, 600.0))
    }

    fn runs_here(&self) -> bool {
        false
    }
}

/// Reads `JobState=`, `Reason=` and `ExitCode=` from one line of `scontrol show job -o`.
pub fn parse_state(line: &str) -> JobState {
    let field = |k: &str| {
        line.split_whitespace()
            .find_map(|w| w.strip_prefix(k))
            .unwrap_or("")
            .to_string()
    };
    let state = field("JobState=");
    let why = format!(
        "{state} (reason {}, exit code {})",
        field("Reason="),
        field("ExitCode=")
    );
    match state.as_str() {
        "PENDING" | "CONFIGURING" | "REQUEUED" | "REQUEUE_HOLD" | "REQUEUE_FED" | "RESIZING"
        | "SUSPENDED" | "STOPPED" | "SIGNALING" | "STAGE_OUT" | "RESV_DEL_HOLD" => JobState::Queued,
        "RUNNING" | "COMPLETING" => JobState::Running,
        "COMPLETED" => JobState::Ended(JobEnd::Completed),
        "CANCELLED" | "PREEMPTED" | "REVOKED" => JobState::Ended(JobEnd::Cancelled(why)),
        "TIMEOUT" | "DEADLINE" => JobState::Ended(JobEnd::TimedOut(why)),
        _ => JobState::Ended(JobEnd::Died(why)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scontrol_lines_map_to_states() {
        let line = |s: &str| {
            format!(
                "JobId=7 ArrayJobId=7 ArrayTaskId=1 JobName=stride JobState={s} Reason=None Dependency=(null) ExitCode=0:0"
            )
        };
        assert_eq!(parse_state(&line("PENDING")), JobState::Queued);
        assert_eq!(parse_state(&line("RUNNING")), JobState::Running);
        assert_eq!(
            parse_state(&line("COMPLETED")),
            JobState::Ended(JobEnd::Completed)
        );
        assert!(
            matches!(parse_state(&line("CANCELLED")), JobState::Ended(JobEnd::Cancelled(w)) if w.contains("CANCELLED"))
        );
        assert!(matches!(
            parse_state(&line("PREEMPTED")),
            JobState::Ended(JobEnd::Cancelled(_))
        ));
        assert!(matches!(
            parse_state(&line("TIMEOUT")),
            JobState::Ended(JobEnd::TimedOut(_))
        ));
        assert!(
            matches!(parse_state(&line("NODE_FAIL")), JobState::Ended(JobEnd::Died(w)) if w.contains("NODE_FAIL"))
        );
        assert!(matches!(
            parse_state(&line("OUT_OF_MEMORY")),
            JobState::Ended(JobEnd::Died(_))
        ));
    }
}
