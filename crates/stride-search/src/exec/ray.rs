//! A running Ray cluster through its Jobs REST API (what `ray job submit` speaks): one Ray job
//! per training job, `POST /api/jobs/` with the job runner as its entrypoint and the training's
//! threads as its CPUs, `GET /api/jobs/{id}` to poll, `POST /api/jobs/{id}/stop` to cancel.
//! Results come back through the run directory, which the cluster's nodes must see under the
//! same path; the entrypoint's binary must already be on them (no runtime_env upload).

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::{Executor, JobEnd, JobHandle, JobState, quote};
use crate::error::SearchError;
use crate::job::{JobSpec, SPEC_FILE};

/// `[executor.ray]` of a run config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RayConfig {
    /// The dashboard's address, where the Jobs API answers.
    pub address: String,
    /// The `stride` binary on the nodes (none: this one's path, on a shared file system).
    pub stride_bin: Option<PathBuf>,
    /// Seconds between polls.
    pub poll_s: f64,
}

impl Default for RayConfig {
    fn default() -> Self {
        RayConfig {
            address: "http://127.0.0.1:8265".into(),
            stride_bin: None,
            poll_s: 1.0,
        }
    }
}

/// Jobs as Ray jobs.
pub struct RayExecutor {
    cfg: RayConfig,
    exe: PathBuf,
    agent: ureq::Agent,
    run: String,
    next: AtomicU64,
}

impl RayExecutor {
    /// Submits to the cluster at `cfg.address`, running `exe` there unless the config names
    /// another binary; `run` tags the submission ids (unique per run and session).
    pub fn new(cfg: RayConfig, exe: PathBuf, run: &str) -> RayExecutor {
        let exe = cfg.stride_bin.clone().unwrap_or(exe);
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .timeout_global(Some(Duration::from_secs(60)))
            .http_status_as_error(false)
            .build()
            .into();
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis());
        RayExecutor {
            cfg,
            exe,
            agent,
            run: format!("{}-{stamp}", sanitise(run)),
            next: AtomicU64::new(0),
        }
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.cfg.address.trim_end_matches('/'))
    }

    /// One request; the answer's JSON, or an error naming the address and what it said.
    fn call(&self, post: Option<&Value>, path: &str) -> Result<(u16, Value), SearchError> {
        let url = self.url(path);
        let err = |e: String| SearchError::Setup(format!("ray {url}: {e}"));
        let resp = match post {
            Some(body) => self
                .agent
                .post(&url)
                .header("content-type", "application/json")
                .send(body.to_string().as_bytes()),
            None => self.agent.get(&url).call(),
        };
        let mut resp = resp.map_err(|e| err(format!("{e} (is the Ray head running?)")))?;
        let status = resp.status().as_u16();
        let text = resp
            .body_mut()
            .with_config()
            .limit(1 << 20)
            .read_to_string()
            .map_err(|e| err(e.to_string()))?;
        let v = serde_json::from_str(&text).unwrap_or(Value::String(text));
        Ok((status, v))
    }
}

/// Ray submission ids: letters, digits, `-` and `_`.
fn sanitise(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

impl Executor for RayExecutor {
    fn name(&self) -> &'static str {
        "ray"
    }

    fn prepare(&self) -> Result<(), SearchError> {
        match self.call(None, "/api/version")? {
            (200, v) if v.get("ray_version").is_some() => Ok(()),
            (s, v) => Err(SearchError::Setup(format!(
                "ray {}: /api/version answered {s}: {v}",
                self.cfg.address
            ))),
        }
    }

    fn submit(&self, jobs: &[&JobSpec]) -> Result<Vec<JobHandle>, SearchError> {
        let mut out = Vec::new();
        for job in jobs {
            let id = format!(
                "stride-{}-{}-{}",
                self.run,
                self.next.fetch_add(1, Ordering::Relaxed),
                sanitise(&job.id)
            );
            let body = json!({
                "entrypoint": format!(
                    "{} worker job --spec {}",
                    quote(&self.exe.display().to_string()),
                    quote(&job.dir.join(SPEC_FILE).display().to_string())
                ),
                "submission_id": id,
                "entrypoint_num_cpus": job.train.threads,
                "metadata": {"candidate": job.id},
            });
            match self.call(Some(&body), "/api/jobs/")? {
                (200, _) => out.push(JobHandle(id)),
                (s, v) => {
                    return Err(SearchError::Setup(format!(
                        "ray {}: submitting {} answered {s}: {v}",
                        self.cfg.address, job.id
                    )));
                }
            }
        }
        Ok(out)
    }

    fn state(&self, job: &JobHandle) -> Result<JobState, SearchError> {
        let (status, v) = match self.call(None, &format!("/api/jobs/{job}")) {
            Ok(a) => a,
            Err(e) => {
                // The head did not answer (a restart, the network): ask again at the next poll;
                // the time limit still ends a job that never comes back.
                tracing::warn!("{e}");
                return Ok(JobState::Queued);
            }
        };
        if status == 404 {
            return Ok(JobState::Ended(JobEnd::Died(format!(
                "the Ray cluster does not know job {job}"
            ))));
        }
        if status != 200 {
            return Err(SearchError::Setup(format!(
                "ray {}: job {job} answered {status}: {v}",
                self.cfg.address
            )));
        }
        Ok(parse_status(&v))
    }

    fn cancel(&self, job: &JobHandle) -> Result<(), SearchError> {
        self.call(Some(&json!({})), &format!("/api/jobs/{job}/stop"))
            .map(|_| ())
    }

    fn poll_interval(&self) -> Duration {
        Duration::from_secs_f64(self.cfg.poll_s.clamp(0.1, 600.0))
    }

    fn runs_here(&self) -> bool {
        false
    }
}

/// The state in a `GET /api/jobs/{id}` answer.
pub fn parse_status(v: &Value) -> JobState {
    let status = v["status"].as_str().unwrap_or("");
    let why = format!("{status}: {}", v["message"].as_str().unwrap_or(""));
    match status {
        "PENDING" => JobState::Queued,
        "RUNNING" => JobState::Running,
        "SUCCEEDED" => JobState::Ended(JobEnd::Completed),
        "STOPPED" => JobState::Ended(JobEnd::Cancelled(why)),
        _ => JobState::Ended(JobEnd::Died(why)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn job_answers_map_to_states() {
        assert_eq!(
            parse_status(&json!({"status": "PENDING"})),
            JobState::Queued
        );
        assert_eq!(
            parse_status(&json!({"status": "RUNNING"})),
            JobState::Running
        );
        assert_eq!(
            parse_status(&json!({"status": "SUCCEEDED"})),
            JobState::Ended(JobEnd::Completed)
        );
        assert!(matches!(
            parse_status(&json!({"status": "STOPPED", "message": "Job was intentionally stopped."})),
            JobState::Ended(JobEnd::Cancelled(w)) if w.contains("intentionally")
        ));
        assert!(matches!(
            parse_status(&json!({"status": "FAILED", "message": "exit code 1"})),
            JobState::Ended(JobEnd::Died(w)) if w.contains("exit code 1")
        ));
        assert_eq!(sanitise("flat/i0/s1a0"), "flat_i0_s1a0");
    }
}
