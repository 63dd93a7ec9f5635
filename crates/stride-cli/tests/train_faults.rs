//! Faults the smoke test cannot see (`rewards/training-faults/*.rs`, expected class on the first
//! line): each reward passes `stride reward check`, then hangs, panics, turns one term NaN or
//! costs a millisecond per call only on states reached in training. Training must stop with that
//! class at the fault, long before its step budget, not burn the budget or report success.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::tiny_train_config;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn faults_reached_only_in_training_stop_it_with_their_class() {
    let dir = tempfile::tempdir().unwrap();
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo().join("rewards/training-faults"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 4);
    let steps: u64 = 2_000_000;
    let mut failures = Vec::new();
    for f in &files {
        let name = f.file_stem().unwrap().to_string_lossy().to_string();
        let expected = std::fs::read_to_string(f)
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .trim_start_matches("// expect:")
            .trim()
            .to_string();
        let run = |args: &[&str]| {
            Command::new(env!("CARGO_BIN_EXE_stride"))
                .env("STRIDE_CACHE", dir.path().join("cache"))
                .args(args)
                .output()
                .unwrap()
        };
        let check = run(&["reward", "check", f.to_str().unwrap()]);
        assert!(
            check.status.success(),
            "{name} must pass the smoke test: {}",
            String::from_utf8_lossy(&check.stdout)
        );
        let out = dir.path().join(&name);
        let config = tiny_train_config(dir.path());
        let o = run(&[
            "train",
            "--reward",
            f.to_str().unwrap(),
            "--steps",
            &steps.to_string(),
            "--quiet",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        let result = std::fs::read_to_string(out.join("result.json")).unwrap_or_default();
        let metrics = std::fs::read_to_string(out.join("metrics.jsonl")).unwrap_or_default();
        // The tiny config trains 64 steps per iteration.
        let done = metrics.lines().count() as u64 * 64;
        if o.status.success() || !err.contains(&format!("{expected} error")) {
            failures.push(format!("{name}: expected {expected}; stderr: {err}"));
        } else if !result.contains(&format!("\"{expected}\"")) {
            failures.push(format!("{name}: result.json lacks {expected}: {result}"));
        } else if done * 10 > steps {
            failures.push(format!(
                "{name}: stopped only after {done} of {steps} steps"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
