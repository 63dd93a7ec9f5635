//! Candidate source → a cdylib, with rustc under rlimits and a timeout, a content-hash cache so
//! identical source never compiles twice, and rustc's diagnostics trimmed to the candidate's own
//! lines for the LLM.
//!
//! The generated crate: `lib.rs` declares the ABI modules (the host's own `state.rs`, `terms.rs`,
//! `progress.rs`, `helpers.rs`), the robot's constants, and `#[forbid(unsafe_code)] mod candidate`
//! holding the reward, plus one `extern "C"` entry point that catches panics.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sha2::{Digest, Sha256};
use stride_robot::RobotSpec;

use crate::failure::{Failure, FailureClass};
use crate::prelude::{HELPERS_RS, PROGRESS_RS, STATE_RS, TERMS_RS, robot_constants};
use crate::sandbox::{Limits, apply_limits};

/// Name of the exported entry point.
pub const ENTRY_SYMBOL: &str = "stride_reward_v1";
/// Name of the exported layout check.
pub const LAYOUT_SYMBOL: &str = "stride_reward_layout_v1";

const LIB_RS: &str = r#"#![allow(dead_code, unused_imports, unused_variables, unused_mut)]
pub mod state;
pub mod terms;
pub mod progress;
pub mod helpers;
pub mod robot;
pub mod prelude {
    pub use crate::helpers::*;
    pub use crate::progress::Progress;
    pub use crate::robot::*;
    pub use crate::state::*;
    pub use crate::terms::Terms;
}
#[forbid(unsafe_code)]
mod candidate;

use prelude::*;

/// Sizes of the ABI structs, checked by the host before the first call.
#[no_mangle]
pub extern "C" fn stride_reward_layout_v1() -> u64 {
    ((core::mem::size_of::<State>() as u64) << 32) | ((core::mem::size_of::<Terms>() as u64) << 16) | core::mem::size_of::<Progress>() as u64
}

/// Evaluates the reward; returns 0 and writes `out`, or 1 if the reward panicked.
#[no_mangle]
pub extern "C" fn stride_reward_v1(s: *const State, p: *const Progress, t: *mut Terms, out: *mut f64) -> i32 {
    // SAFETY: the host passes valid, aligned, exclusive pointers for the duration of the call.
    let (s, p, t) = unsafe { (&*s, &*p, &mut *t) };
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| candidate::stride_entry(s, p, t))) {
        Ok(v) => {
            // SAFETY: as above.
            unsafe { *out = v };
            0
        }
        Err(_) => 1,
    }
}
"#;

/// What follows the candidate's own text in `candidate.rs`. Nothing comes before it, so rustc's
/// line numbers are the candidate's and a leading `//!` comment or `#![allow(…)]` stays valid;
/// the shim lets `compute_reward` be written with or without `pub`.
const CANDIDATE_FOOTER: &str = "
use crate::prelude::*;
pub(crate) fn stride_entry(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    compute_reward(s, p, t)
}
";

/// How to compile candidates.
#[derive(Debug, Clone)]
pub struct Compiler {
    /// The rustc binary (default: `rustc` on PATH, or `$RUSTC`).
    pub rustc: PathBuf,
    /// Where compiled libraries are cached by content hash.
    pub cache_dir: PathBuf,
    /// Limits for rustc.
    pub limits: Limits,
}

/// A compiled reward library.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompiledReward {
    /// Path of the shared library.
    pub library: PathBuf,
    /// Content hash of everything that went into it.
    pub hash: String,
    /// Whether it came from the cache.
    pub cached: bool,
}

impl Default for Compiler {
    fn default() -> Self {
        Compiler {
            rustc: std::env::var_os("RUSTC")
                .map(PathBuf::from)
                .unwrap_or_else(|| "rustc".into()),
            cache_dir: default_cache_dir(),
            // The CPU seconds bound the work; the wall clock is only a guard against a stuck
            // rustc, generous because a loaded machine (several searches at once) stretches a
            // 5-s compile past a minute, which must not turn a good reward into a failure.
            limits: Limits {
                cpu_seconds: 60,
                memory_bytes: 2 << 30,
                wall: Duration::from_secs(600),
                max_file_bytes: 256 << 20,
                max_files: 256,
            },
        }
    }
}

/// `$STRIDE_CACHE/rewards`, else `$XDG_CACHE_HOME/stride/rewards`, else `~/.cache/stride/rewards`.
pub fn default_cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("STRIDE_CACHE") {
        return PathBuf::from(d).join("rewards");
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("stride").join("rewards")
}

impl Compiler {
    /// Compiles `source` (an already validated candidate) for `spec`'s prelude.
    pub fn compile(&self, source: &str, spec: &RobotSpec) -> Result<CompiledReward, Failure> {
        let robot = robot_constants(spec);
        let candidate = format!("{source}\n{CANDIDATE_FOOTER}");
        let mut h = Sha256::new();
        for part in [
            LIB_RS,
            STATE_RS,
            TERMS_RS,
            PROGRESS_RS,
            HELPERS_RS,
            &robot,
            &candidate,
            env!("CARGO_PKG_VERSION"),
        ] {
            h.update((part.len() as u64).to_le_bytes());
            h.update(part.as_bytes());
        }
        let hash = format!("{:x}", h.finalize());
        let library = self.cache_dir.join(format!("{}.so", &hash[..32]));
        // A cached library is used only if its bytes still hash to what was recorded when it was
        // built; anything else (a truncated write, a file changed behind our back) is rebuilt.
        if library.exists() {
            if digest_file(&library).is_some_and(|d| Some(d) == recorded_digest(&library)) {
                return Ok(CompiledReward {
                    library,
                    hash,
                    cached: true,
                });
            }
            tracing::warn!(
                "{}: cached reward library has no recorded digest (built by an older stride) or does not match it; rebuilding",
                library.display()
            );
            let _ = std::fs::remove_file(&library);
        }
        let io = |what: &str, e: std::io::Error| {
            Failure::new(
                FailureClass::Compile,
                format!("internal: cannot {what}: {e}"),
            )
        };
        std::fs::create_dir_all(&self.cache_dir).map_err(|e| io("create the reward cache", e))?;
        // Unique per process and call: threads of one search may compile the same source at once
        // (the final rename into the cache is atomic, so either result wins).
        static BUILDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = BUILDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let work = self
            .cache_dir
            .join(format!("build-{}-{}-{n}", &hash[..16], std::process::id()));
        std::fs::create_dir_all(&work).map_err(|e| io("create a build folder", e))?;
        let result = self.build(&work, &robot, &candidate, &library);
        let _ = std::fs::remove_dir_all(&work);
        result.map(|()| CompiledReward {
            library,
            hash,
            cached: false,
        })
    }

    fn build(
        &self,
        work: &Path,
        robot: &str,
        candidate: &str,
        library: &Path,
    ) -> Result<(), Failure> {
        let io = |e: std::io::Error| {
            Failure::new(
                FailureClass::Compile,
                format!("internal: cannot write the build folder: {e}"),
            )
        };
        for (name, text) in [
            ("lib.rs", LIB_RS),
            ("state.rs", STATE_RS),
            ("terms.rs", TERMS_RS),
            ("progress.rs", PROGRESS_RS),
            ("helpers.rs", HELPERS_RS),
            ("robot.rs", robot),
            ("candidate.rs", candidate),
        ] {
            std::fs::write(work.join(name), text).map_err(io)?;
        }
        let out = work.join("reward.so");
        let mut cmd = Command::new(&self.rustc);
        cmd.current_dir(work)
            .args([
                "--edition",
                "2021",
                "--crate-type",
                "cdylib",
                "--crate-name",
                "stride_candidate",
            ])
            .args([
                "-C",
                "opt-level=2",
                "-C",
                "panic=unwind",
                "-C",
                "debuginfo=0",
                "-A",
                "warnings",
            ])
            .args(["--error-format=json", "-o"])
            .arg(&out)
            .arg("lib.rs")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        apply_limits(&mut cmd, self.limits.clone());
        let started = Instant::now();
        let mut child = cmd.spawn().map_err(|e| {
            Failure::new(
                FailureClass::Compile,
                format!("cannot run rustc ({}): {e}", self.rustc.display()),
            )
        })?;
        let mut stderr = child.stderr.take().expect("piped stderr");
        let reader = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        });
        let status = crate::sandbox::wait_with_deadline(&mut child, self.limits.wall);
        let diagnostics = reader.join().unwrap_or_default();
        match status {
            None => Err(Failure::new(
                FailureClass::Compile,
                format!(
                    "rustc took longer than {} s: make the code simpler (no huge constant arrays)",
                    self.limits.wall.as_secs()
                ),
            )),
            Some(st) if st.success() => {
                // The digest goes in first: a library is never in the cache without one.
                let digest = digest_file(&out).ok_or_else(|| {
                    Failure::new(
                        FailureClass::Compile,
                        "internal: cannot read the built library".to_string(),
                    )
                })?;
                std::fs::write(digest_path(library), digest).map_err(io)?;
                std::fs::rename(&out, library).map_err(io)
            }
            Some(st) => {
                let msg = candidate_diagnostics(&diagnostics);
                if msg.is_empty() {
                    let why = if crate::sandbox::killed_by_limit(&st)
                        || started.elapsed() >= self.limits.wall
                    {
                        "rustc ran out of time or memory: make the code simpler (no huge constant arrays)".to_string()
                    } else {
                        format!("rustc failed ({st}) without a diagnostic for the candidate")
                    };
                    Err(Failure::new(FailureClass::Compile, why))
                } else {
                    Err(Failure::new(FailureClass::Compile, msg))
                }
            }
        }
    }
}

/// SHA-256 of a file's bytes, hex.
fn digest_file(path: &Path) -> Option<String> {
    let bytes = std::fs::read(path).ok()?;
    Some(format!("{:x}", Sha256::digest(&bytes)))
}

/// Where the digest of a cached library is recorded (`<name>.so.sha256`).
fn digest_path(library: &Path) -> PathBuf {
    let mut p = library.as_os_str().to_owned();
    p.push(".sha256");
    PathBuf::from(p)
}

fn recorded_digest(library: &Path) -> Option<String> {
    std::fs::read_to_string(digest_path(library))
        .ok()
        .map(|s| s.trim().to_string())
}

/// rustc's JSON diagnostics → one line per error located in the candidate, with its own line numbers.
pub fn candidate_diagnostics(json_lines: &str) -> String {
    let mut out = Vec::new();
    // An error located outside the candidate (in the generated wrapper) still names the cause.
    let mut elsewhere: Option<String> = None;
    for line in json_lines.lines() {
        let Ok(d) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        if d["level"] != "error" {
            continue;
        }
        let message = d["message"].as_str().unwrap_or("");
        let spans = d["spans"].as_array().cloned().unwrap_or_default();
        let primary = spans
            .iter()
            .find(|s| s["is_primary"] == true && s["file_name"] == "candidate.rs");
        let Some(span) = primary else {
            if !message.starts_with("aborting") {
                elsewhere.get_or_insert_with(|| message.to_string());
            }
            continue;
        };
        let line_no = span["line_start"].as_u64().unwrap_or(1) as usize;
        let line_no = line_no.max(1);
        let col = span["column_start"].as_u64().unwrap_or(1);
        let mut text = format!("line {line_no}, column {col}: error: {message}");
        if let Some(label) = span["label"].as_str() {
            text.push_str(&format!(" ({label})"));
        }
        for c in d["children"].as_array().into_iter().flatten() {
            if let Some(m) = c["message"].as_str()
                && matches!(c["level"].as_str(), Some("help") | Some("note"))
                && !m.is_empty()
            {
                text.push_str(&format!("; {}: {m}", c["level"].as_str().unwrap_or("")));
            }
        }
        out.push(text);
        if out.len() == 8 {
            break;
        }
    }
    if out.is_empty()
        && let Some(m) = elsewhere
    {
        return format!("error in the code that calls the reward: {m}");
    }
    out.join("\n")
}
