//! `scripts/fork-run.py`, the tool the README's forked real-LLM rows were made with: a run cut after
//! its first iteration and resumed with other prompt templates keeps that iteration's candidates to
//! the last digit, asks the later iterations again with the new templates, and records a whole
//! transcript.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{assert_success, repo_path, search, stride};

fn run_json(args: &[&str]) -> serde_json::Value {
    let o = stride(args);
    assert_success(&o);
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Candidate id → held fitness of one iteration of a summary.
fn fitness(summary: &serde_json::Value, iteration: usize) -> Vec<(String, f64)> {
    summary["iterations"][iteration]["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["id"].as_str().unwrap().to_string(),
                c["fitness"].as_f64().unwrap(),
            )
        })
        .collect()
}

fn transcript_turns(dir: &Path) -> Vec<u64> {
    let mut turns: Vec<u64> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let r: serde_json::Value =
                serde_json::from_slice(&std::fs::read(e.unwrap().path()).unwrap()).unwrap();
            r["turn"]["iteration"].as_u64().unwrap()
        })
        .collect();
    turns.sort();
    turns
}

/// A tiny three-iteration run recorded into `DIR/rec`: its folder, its recordings, its summary.
fn recorded_tiny_run(dir: &Path) -> (PathBuf, PathBuf, serde_json::Value) {
    let (src, rec) = (dir.join("run"), dir.join("rec"));
    let mut args = search::tiny_three_iterations(dir, 256, &src);
    args.extend(["--record".to_string(), rec.display().to_string()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let summary = run_json(&args);
    (src, rec, summary)
}

/// `scripts/fork-run.py SRC DEST --keep 1 ARGS…`, which must succeed.
fn fork_after_iteration_0(src: &Path, dest: &Path, args: &[&str]) {
    let o = Command::new("python3")
        .arg(repo_path("scripts/fork-run.py"))
        .args([src.to_str().unwrap(), dest.to_str().unwrap(), "--keep", "1"])
        .args(args)
        .output()
        .expect("python3 runs scripts/fork-run.py");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `stride run --resume RUN`, finished.
fn resume(run: &Path) -> serde_json::Value {
    let summary = run_json(&[
        "run",
        "--resume",
        run.to_str().unwrap(),
        "--quiet",
        "--json",
    ]);
    assert!(summary["finished"].as_bool().unwrap(), "{summary}");
    summary
}

#[test]
fn a_forked_run_keeps_its_first_iteration_and_asks_the_rest_with_the_new_templates() {
    let dir = tempfile::tempdir().unwrap();
    let (src, rec, original) = recorded_tiny_run(dir.path());
    assert_eq!(transcript_turns(&rec), [0, 0, 1, 1, 2, 2]);

    let (fork, fork_rec) = (dir.path().join("fork"), dir.path().join("fork-rec"));
    let prompts = repo_path("bench/prompts/stride-small-revisions");
    fork_after_iteration_0(
        &src,
        &fork,
        &[
            "--record",
            fork_rec.to_str().unwrap(),
            "--transcript",
            rec.to_str().unwrap(),
            "--prompts",
            &prompts,
        ],
    );
    assert!(!fork.join("flat/i1").exists() && !fork.join("summary.json").exists());
    assert_eq!(transcript_turns(&fork_rec), [0, 0]);

    let forked = resume(&fork);
    // Iteration 0 is the original's, not trained again: the same fitness to the last bit.
    assert_eq!(fitness(&forked, 0), fitness(&original, 0));
    assert_eq!(fitness(&forked, 1).len(), 2);
    assert_eq!(fitness(&forked, 2).len(), 2);
    assert_eq!(transcript_turns(&fork_rec), [0, 0, 1, 1, 2, 2]);
    // The later iterations were asked with the fork's templates, the original's with the built-in.
    let asked = |run: &Path| std::fs::read_to_string(run.join("flat/i1/s0a0/prompt.json")).unwrap();
    assert!(asked(&fork).contains("make at most three changes"));
    assert!(!asked(&src).contains("make at most three changes"));
    // The copy leaves the source alone.
    let again: serde_json::Value =
        serde_json::from_slice(&std::fs::read(src.join("summary.json")).unwrap()).unwrap();
    assert_eq!(fitness(&again, 1), fitness(&original, 1));
}

#[test]
fn a_fork_of_a_run_no_server_answered_is_answered_by_the_server_it_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let (src, rec, original) = recorded_tiny_run(dir.path());
    assert_eq!(original["backend"], "offline-proposer", "{original}");

    let (url, log) = search::server(vec![]);
    let (fork, fork_rec) = (dir.path().join("fork"), dir.path().join("fork-rec"));
    fork_after_iteration_0(
        &src,
        &fork,
        &[
            "--llm-openai",
            &url,
            "--record",
            fork_rec.to_str().unwrap(),
            "--transcript",
            rec.to_str().unwrap(),
        ],
    );

    let forked = resume(&fork);
    assert_eq!(forked["backend"], "openai:file", "{forked}");
    assert_eq!(fitness(&forked, 0), fitness(&original, 0));
    // Iterations 1 and 2 were asked of the server, one reflection request per sample, and trained
    // what it answered; the offline proposer wrote none of them.
    let requests = log.lock().unwrap().requests.len();
    assert_eq!(requests, 4, "{forked}");
    for id in ["flat/i1/s0a0", "flat/i2/s1a0"] {
        let source = std::fs::read_to_string(fork.join(id).join("reward.rs")).unwrap();
        assert_eq!(source.trim(), search::GOOD.trim(), "{id}");
    }
    assert_eq!(transcript_turns(&fork_rec), [0, 0, 1, 1, 2, 2]);
}
