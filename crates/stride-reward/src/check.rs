//! `stride reward check`: extract → validate → compile → smoke test in a sandboxed worker process.
//! The orchestrator never loads the library; whatever the candidate does, it gets a verdict.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use serde::Serialize;
use stride_robot::RobotSpec;

use crate::child::{Crash, run_child};
use crate::compile::Compiler;
use crate::failure::{Failure, FailureClass};
use crate::sandbox::{FsPolicy, Limits, isolate_worker, real_path};
use crate::smoke::SmokeReport;
use crate::validate::validate;

/// How to run checks.
#[derive(Debug, Clone)]
pub struct Checker {
    /// rustc settings and cache.
    pub compiler: Compiler,
    /// The `stride` executable that provides `worker smoke`.
    pub worker_exe: PathBuf,
    /// Robot folder passed to the worker (`None` = built-in humanoid16).
    pub robot_dir: Option<PathBuf>,
    /// Limits of the smoke worker.
    pub limits: Limits,
}

/// The verdict on one candidate.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// Whether the candidate may be trained.
    pub accepted: bool,
    /// The failure class, or null.
    pub class: Option<FailureClass>,
    /// What went wrong (for the LLM), or a summary of the smoke test.
    pub message: String,
    /// The compiled library, when compilation succeeded.
    pub library: Option<PathBuf>,
    /// Whether the library came from the cache.
    pub cached: bool,
    /// Smoke test statistics, when it ran.
    pub smoke: Option<SmokeReport>,
}

impl Verdict {
    fn failed(f: Failure, library: Option<PathBuf>, cached: bool) -> Verdict {
        Verdict {
            accepted: false,
            class: Some(f.class),
            message: f.message,
            library,
            cached,
            smoke: None,
        }
    }
}

/// Default limits of the smoke worker: 20 s CPU and wall, 1 GiB address space, no file writes.
pub fn smoke_limits() -> Limits {
    // As for rustc: CPU seconds bound the work, the wall clock only guards against a worker
    // that blocks, and must not fire on a busy machine.
    Limits {
        cpu_seconds: 20,
        memory_bytes: 1 << 30,
        wall: Duration::from_secs(120),
        max_file_bytes: 0,
        max_files: 64,
    }
}

impl Checker {
    /// Checks reward source.
    pub fn check_source(&self, source: &str, spec: &RobotSpec) -> Verdict {
        if let Err(f) = validate(source) {
            return Verdict::failed(f, None, false);
        }
        let compiled = match self.compiler.compile(source, spec) {
            Ok(c) => c,
            Err(f) => return Verdict::failed(f, None, false),
        };
        match self.smoke(&compiled.library) {
            Ok(report) => Verdict {
                accepted: true,
                class: None,
                message: format!(
                    "accepted: {} states, reward in [{:.4}, {:.4}], mean {:.4}, terms: {}",
                    report.states,
                    report.min,
                    report.max,
                    report.mean,
                    report.terms.join(", ")
                ),
                library: Some(compiled.library),
                cached: compiled.cached,
                smoke: Some(report),
            },
            Err(f) => Verdict::failed(f, Some(compiled.library), compiled.cached),
        }
    }

    /// Checks a raw LLM reply: extraction first.
    pub fn check_reply(&self, reply: &str, spec: &RobotSpec) -> Verdict {
        match crate::extract::extract_reward(reply, false) {
            Ok(code) => self.check_source(&code, spec),
            Err(f) => Verdict::failed(f, None, false),
        }
    }

    fn smoke(&self, library: &std::path::Path) -> Result<SmokeReport, Failure> {
        // Real paths: the worker sees only these, under the same names, in its mount view.
        let library = real_path(library);
        let robot = self.robot_dir.as_deref().map(real_path);
        let mut cmd = Command::new(&self.worker_exe);
        cmd.args(["worker", "smoke", "--library"]).arg(&library);
        if let Some(d) = &robot {
            cmd.arg("--robot").arg(d);
        }
        cmd.stdin(Stdio::null());
        let fs = FsPolicy {
            read: std::iter::once(library).chain(robot).collect(),
            write: Vec::new(),
        };
        isolate_worker(&mut cmd, self.limits.clone(), &self.worker_exe, &fs);
        let mut last_answer = None;
        let end = run_child(
            &mut cmd,
            self.limits.wall,
            &mut |l| {
                if l.starts_with('{') {
                    last_answer = Some(l.to_string());
                }
            },
            &|| false,
        )
        .map_err(|e| {
            Failure::new(
                FailureClass::SmokeTimeout,
                format!("internal: cannot start the worker: {e}"),
            )
        })?;
        let stderr = end.stderr;
        let Some(status) = end.status else {
            return Err(Failure::new(
                FailureClass::SmokeTimeout,
                format!(
                    "the reward did not finish on the test states within {} s: an endless loop or far too much work per step",
                    self.limits.wall.as_secs()
                ),
            ));
        };
        let answer = last_answer.and_then(|l| serde_json::from_str::<WorkerAnswer>(&l).ok());
        match answer {
            Some(WorkerAnswer::Ok(report)) => return Ok(report),
            Some(WorkerAnswer::Failure(mut f)) => {
                if f.class == FailureClass::SmokePanic
                    && let Some(p) = panic_message(&stderr)
                {
                    f.message = format!("{}: {p}", f.message);
                }
                return Err(f);
            }
            None => {}
        }
        Err(crash_failure(&status, &stderr))
    }
}

/// What `stride worker smoke` prints as its last line.
#[derive(Debug, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WorkerAnswer {
    /// The smoke test passed.
    Ok(SmokeReport),
    /// It failed.
    Failure(Failure),
}

fn crash_failure(status: &std::process::ExitStatus, stderr: &str) -> Failure {
    let crash = Crash::of(status, stderr);
    let why = match crash {
        Crash::OutOfMemory => "the reward tried to allocate too much memory".to_string(),
        Crash::StackOverflow => "the reward overflowed the stack: unbounded recursion?".to_string(),
        Crash::Segfault => {
            "the reward crashed the process (stack overflow: unbounded recursion?)".to_string()
        }
        Crash::CpuTime => {
            "the reward used up its CPU time: an endless loop or far too much work per step"
                .to_string()
        }
        Crash::Abort => "the reward aborted the process".to_string(),
        Crash::Signal(sig) => format!("the reward crashed the process (signal {sig})"),
        Crash::Exited => format!("the worker exited with {status} without a verdict"),
    };
    let class = if crash == Crash::CpuTime {
        FailureClass::SmokeTimeout
    } else {
        FailureClass::SmokePanic
    };
    let mut msg = why;
    if let Some(p) = panic_message(stderr) {
        msg.push_str(&format!(": {p}"));
    }
    Failure::new(class, msg)
}

/// The panic message a reward printed, with `candidate.rs:L:C` mapped to the candidate's own line.
fn panic_message(stderr: &str) -> Option<String> {
    let mut lines = stderr.lines();
    while let Some(l) = lines.next() {
        if let Some(pos) = l.find("panicked at ") {
            let loc = l[pos + 12..].trim_end_matches(':');
            let msg = lines.next().unwrap_or("").trim();
            let loc = match loc
                .strip_prefix("candidate.rs:")
                .and_then(|r| r.split(':').next())
                .and_then(|n| n.parse::<usize>().ok())
            {
                Some(line) => format!("line {}", line.max(1)),
                None => loc.to_string(),
            };
            return Some(format!("panicked at {loc}: {msg}"));
        }
    }
    None
}
