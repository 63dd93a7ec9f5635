//! Helpers shared by the CLI tests: run the built `stride` binary, check its errors, tiny configs.
#![allow(dead_code)] // each test binary uses a different subset

pub mod search;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `stride ARGS`.
pub fn stride(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(args)
        .output()
        .expect("run stride")
}

/// `path` (relative to the repository root) as an absolute path.
pub fn repo_path(path: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
        .display()
        .to_string()
}

/// Asserts that a command succeeded, showing its stderr if not.
pub fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Asserts that `stride ARGS` fails with exit code 2, mentions `needle`, and does not panic.
pub fn fails_with(args: &[&str], needle: &str) {
    let out = stride(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?} should exit 2, stderr: {err}"
    );
    assert!(
        err.contains(needle),
        "{args:?}: `{err}` should mention `{needle}`"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

/// Writes a training config small enough for tests (8 envs × 8 steps, 16-unit networks) into `dir`.
pub fn tiny_train_config(dir: &Path) -> PathBuf {
    let cfg = dir.join("train.toml");
    std::fs::write(
        &cfg,
        "[ppo]\nnum_envs = 8\nnum_steps = 8\nactor_hidden = [16]\ncritic_hidden = [16]\n",
    )
    .unwrap();
    cfg
}

/// Every TensorBoard run under `logdir` as TensorBoard itself reads it (`tb_read.py`): run →
/// {"scalars": tag → [[step, value]], "texts": tag → [[step, text]]}.
pub fn tensorboard_read(logdir: &Path) -> serde_json::Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let python = root.join("vendor/py/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run scripts/setup-test-tools.sh (it installs tensorboard)",
        python.display()
    );
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/common/tb_read.py");
    let out = Command::new(&python)
        .arg(&script)
        .arg(logdir)
        .output()
        .expect("run the TensorBoard reader");
    assert!(
        out.status.success(),
        "TensorBoard's reader failed (scripts/setup-test-tools.sh installs it): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the reader prints JSON")
}
