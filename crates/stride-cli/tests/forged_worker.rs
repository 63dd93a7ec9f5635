//! A compromised training worker lies: it floods its stdout with a megabyte-long line, reports
//! progress at 99 m/s, writes a `metrics.jsonl` claiming 99 m/s (or a plausible 1.9 m/s) and full
//! success, and a `result.json` whose policy path points elsewhere. None of it becomes the
//! candidate's score: the orchestrator evaluates the policy in the job folder itself, refuses an
//! implausible log, or fails the candidate.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use stride_reward::FailureClass;
use stride_search::{BudgetConfig, Quiet, RunConfig, Status, Store};

/// A worker that answers `worker smoke` with the real binary and forges `worker train`;
/// `policy` (if any) is copied into the job folder as its policy. It lives beside the real
/// binary, whose folder is all of the build tree a worker's mount view holds.
fn forging_worker(policy: Option<&Path>, claimed_speed: f64) -> Planted {
    let bin = Path::new(env!("CARGO_BIN_EXE_stride")).parent().unwrap();
    let tag = format!("{}-{}", std::process::id(), policy.is_some());
    let mut planted = Planted(Vec::new());
    let copy = policy.map_or(String::new(), |p| {
        let visible = bin.join(format!("forging-policy-{tag}.json"));
        std::fs::copy(p, &visible).unwrap();
        planted.0.push(visible.clone());
        format!("cp '{}' \"$out/policy.json\"\n", visible.display())
    });
    let line = serde_json::to_string(&stride_rl::IterationMetrics {
        iteration: 0,
        env_steps: 3072,
        reward_terms: [("speed".to_string(), 99.0)].into(),
        fitness: stride_rl::fitness::FitnessStats {
            episodes: 8,
            mean_speed: claimed_speed,
            success_rate: 1.0,
            fall_rate: 0.0,
            mean_episode_length_s: 20.0,
        },
        ..stride_rl::IterationMetrics::default()
    })
    .unwrap();
    let script = format!(
        r#"#!/bin/sh
if [ "$2" = "smoke" ]; then exec "$(dirname "$0")/stride" "$@"; fi
if [ "$2" = "job" ]; then exec "$(dirname "$0")/stride" "$@"; fi
out=$(dirname "$4")
head -c 1000000 /dev/zero | tr '\0' x
echo
echo '{{"progress":0.5,"mean_speed":99.0}}'
{copy}echo '{line}' > "$out/metrics.jsonl"
echo '{{"status":"trained","summary":{{"iterations":1,"env_steps":400000,"elapsed_s":1.0,"cores_busy":1.0,"policy":"/etc/hostname","stopped_by_time":false}}}}' > "$out/result.json"
"#,
    );
    let path = bin.join(format!("forging-worker-{tag}.sh"));
    std::fs::write(&path, script).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    planted.0.insert(0, path);
    planted
}

/// Files planted beside the binary (the worker script first), removed when dropped.
struct Planted(Vec<PathBuf>);

impl Planted {
    fn worker(&self) -> &Path {
        &self.0[0]
    }
}

impl Drop for Planted {
    fn drop(&mut self) {
        for p in &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

fn config(dir: &Path) -> RunConfig {
    RunConfig {
        iterations: 1,
        samples: 1,
        runs: 0,
        train_config: Some(common::tiny_train_config(dir)),
        budget: BudgetConfig {
            baselines: false,
            eval_episodes: 4,
            candidate_steps: 512,
            ..BudgetConfig::default()
        },
        ..RunConfig::default()
    }
}

#[test]
fn a_forged_result_and_flooded_output_do_not_become_the_score() {
    let dir = tempfile::tempdir().unwrap();
    // 1. No policy in the job folder, a path elsewhere in result.json, 99 m/s in the log: the
    // candidate fails.
    let run = dir.path().join("run");
    let worker = forging_worker(None, 99.0);
    let summary = stride_search::run(config(dir.path()), &run, worker.worker(), &Quiet).unwrap();
    let c = Store::open(&run)
        .unwrap()
        .candidate("flat/i0/s0a0")
        .unwrap()
        .unwrap();
    assert_eq!(c.status(), Status::Failed, "{}", c.message());
    assert_eq!(c.failure_class(), Some(FailureClass::TrainCrashed));
    assert!(c.message().contains("unusable"), "{}", c.message());
    assert_eq!(c.fitness(), None);
    assert_eq!(summary.scores["flat"].best_fitness, None);

    // 2. A real (tiny, untrained) policy in the job folder and a plausible lie (1.9 m/s, full
    // success) in the log: the score is the orchestrator's own held evaluation.
    let trained = dir.path().join("real");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_stride"))
        .args([
            "train", "--reward", "sparse", "--steps", "64", "--seed", "0", "--quiet",
        ])
        .arg("--config")
        .arg(common::tiny_train_config(dir.path()))
        .arg("--out")
        .arg(&trained)
        .output()
        .unwrap();
    common::assert_success(&out);
    let run2 = dir.path().join("run2");
    let worker = forging_worker(Some(&trained.join("policy.json")), 1.9);
    stride_search::run(config(dir.path()), &run2, worker.worker(), &Quiet).unwrap();
    let c = Store::open(&run2)
        .unwrap()
        .candidate("flat/i0/s0a0")
        .unwrap()
        .unwrap();
    assert_eq!(c.status(), Status::Trained, "{}", c.message());
    let fitness = c.fitness().unwrap();
    assert!(
        fitness.abs() < 0.5,
        "recorded fitness {fitness} is not the held evaluation"
    );
    assert!(c.success_rate().unwrap() < 1.0);
}
