//! `stride run` end to end with tiny budgets: replies served by a real HTTP server on 127.0.0.1
//! (good ones and ones that fail to extract, compile and train, plus their repairs), a run killed
//! with SIGKILL mid-iteration and resumed, the Eureka baseline, human initialisation and
//! interactive feedback.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use stride_search::{JobOutcome, JobSpec, Store};

use common::search::{COMPILE_ERROR, DIVERGES, GOOD, TRUNCATED, fenced, http_args, server, tiny};

fn stride(args: &[String]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(args)
        .output()
        .expect("run stride")
}

fn summary(dir: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

fn candidates(s: &Value, iteration: i64) -> Vec<Value> {
    s["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["iteration"] == iteration)
        .map(|i| i["candidates"].as_array().unwrap().clone())
        .unwrap_or_default()
}

/// The messages a candidate was asked with.
fn prompt(run: &Path, id: &str) -> Vec<Value> {
    let p = run.join(id).join("prompt.json");
    serde_json::from_slice::<Value>(&std::fs::read(p).unwrap())
        .unwrap()
        .as_array()
        .unwrap()
        .clone()
}

/// The last message a candidate was asked with.
fn last_message(run: &Path, id: &str) -> String {
    prompt(run, id).last().unwrap()["content"]
        .as_str()
        .unwrap()
        .to_string()
}

/// `tiny` settings for one iteration of one sample, no baselines or final stage, plus `extra`.
fn one_candidate(dir: &Path, out: &Path, steps: u64, extra: &[&str]) -> Vec<String> {
    let mut args = tiny(dir, steps);
    args.extend(
        [
            "--iterations",
            "1",
            "--samples",
            "1",
            "--runs",
            "0",
            "--no-baselines",
            "--out",
            out.to_str().unwrap(),
        ]
        .iter()
        .chain(extra)
        .map(|s| s.to_string()),
    );
    args
}

/// `tiny` settings plus `extra`, for a run into `out` with the offline proposer.
fn offline(dir: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args = tiny(dir, 512);
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(["--out".to_string(), out.to_str().unwrap().to_string()]);
    args
}

fn ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "stride run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn recorded_replies_with_failures_repairs_reflection_and_final_stage() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let (base, log) = server(vec![
        fenced(GOOD),
        "I would reward forward speed and penalise falls, weighting speed most.".into(),
        fenced(COMPILE_ERROR),
        fenced(DIVERGES),
    ]);
    let mut args = tiny(dir.path(), 512);
    args.extend(http_args(&base));
    args.extend(
        [
            "--iterations",
            "2",
            "--samples",
            "4",
            "--runs",
            "1",
            "--out",
            run.to_str().unwrap(),
        ]
        .map(String::from),
    );
    let out = stride(&args);
    ok(&out);
    let s = summary(&run);
    assert_eq!(s["finished"], true);
    assert_eq!(s["method"], "stride");
    assert!(
        s["backend"].as_str().unwrap().contains("test-model"),
        "{}",
        s["backend"]
    );

    // Iteration 0: one good reply, three failures of different kinds, each repaired once.
    let it0 = candidates(&s, 0);
    let first: Vec<&Value> = it0.iter().filter(|c| c["attempt"] == 0).collect();
    let class = |k: u64| first.iter().find(|c| c["sample"] == k).unwrap()["failure_class"].clone();
    assert_eq!(first.len(), 4);
    assert_eq!(first[0]["status"], "trained");
    assert_eq!(class(1), "extract");
    assert_eq!(class(2), "compile");
    assert_eq!(class(3), "train_diverged");
    let repairs: Vec<&Value> = it0.iter().filter(|c| c["attempt"] == 1).collect();
    assert_eq!(repairs.len(), 3);
    assert!(
        repairs.iter().all(|c| c["status"] == "trained"),
        "{repairs:?}"
    );
    for c in it0.iter().filter(|c| c["status"] == "trained") {
        assert!(c["fitness"].as_f64().unwrap().is_finite());
        assert!(c["human_corr"].is_number(), "{c}");
    }
    assert_eq!(candidates(&s, 1).len(), 4);
    let best = &s["iterations"][1]["best_so_far"];
    assert!(best["id"].as_str().unwrap().starts_with("flat/i"), "{best}");
    let sc = &s["scores"]["flat"];
    assert!(
        (sc["code_success_rate"].as_f64().unwrap() - 8.0 / 11.0).abs() < 1e-9,
        "{sc}"
    );
    assert_eq!(sc["success_table"].as_array().unwrap().len(), 2);
    assert!(sc["human_normalised_score"].is_number() || sc["human_normalised_score"].is_null());
    assert!(s["baselines"]["flat"]["human"]["fitness"].is_number());
    assert!(s["baselines"]["flat"]["sparse"]["fitness"].is_number());
    let fin = &s["final"]["flat"];
    assert_eq!(fin["seeds"][0]["status"], "trained", "{fin}");
    assert_eq!(fin["reward"], best["id"]);
    // The final policy is scored on every terrain of the sprint task.
    for t in ["flat", "wave", "random-uniform"] {
        assert_eq!(fin["per_terrain"][t]["seeds"], 1, "{fin}");
    }
    // The job runner's outcome, read with the type that wrote it, agrees with the store.
    let outcome: JobOutcome =
        serde_json::from_slice(&std::fs::read(run.join("flat/final/seed0/outcome.json")).unwrap())
            .unwrap();
    let JobOutcome::Trained(job) = outcome else {
        panic!("the final training failed: {outcome:?}")
    };
    let seed0 = Store::open(&run)
        .unwrap()
        .candidate("flat/final/seed0")
        .unwrap()
        .unwrap();
    assert_eq!(seed0.evaluation(), Some(&job.evaluation));
    assert_eq!(seed0.terrain_evaluations(), job.terrains.as_slice());
    let names: Vec<&str> = job.terrains.iter().map(|(t, _)| t.name()).collect();
    assert_eq!(names, ["flat", "wave", "random-uniform"]);

    // 4 first replies + 3 repairs + 4 in iteration 1, each asked exactly once.
    let reqs = log.lock().unwrap().requests.clone();
    assert_eq!(reqs.len(), 11);
    assert_eq!(s["llm"]["replies"], 11);
    assert_eq!(s["llm"]["input_tokens"], 11_000);
    assert!(reqs.iter().all(|r| r["model"] == "test-model"));
    let repair = reqs
        .iter()
        .map(|r| {
            r["messages"].as_array().unwrap().last().unwrap()["content"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .find(|c| c.contains("(compile)"))
        .expect("a repair request for the compile error");
    assert!(repair.contains("undefined_speed"), "{repair}");
    // Iteration 1 reflects on the best of iteration 0, with statistics and the failures.
    let reflection = reqs[7]["messages"].as_array().unwrap();
    assert_eq!(reflection.len(), 4);
    let text = reflection[3]["content"].as_str().unwrap();
    for needle in [
        "component forward:",
        "corr",
        "success_rate",
        "fall_rate",
        "train_diverged",
        "(extract)",
    ] {
        assert!(
            text.contains(needle),
            "reflection lacks `{needle}`:\n{text}"
        );
    }
    // The run directory keeps every artefact, and the store agrees with the summary.
    for f in [
        "prompt.json",
        "reply.md",
        "reward.rs",
        "verdict.json",
        "job.json",
        "outcome.json",
        "train/metrics.jsonl",
        "train/policy.json",
    ] {
        assert!(run.join("flat/i0/s0a0").join(f).exists(), "missing {f}");
    }
    assert!(run.join("flat/i0/feedback.md").exists());
    let store = Store::open(&run).unwrap();
    assert_eq!(store.reply_count().unwrap(), 11);
    assert_eq!(store.training_starts("flat/i0/s3a0").unwrap(), 1);
    assert_eq!(store.training_starts("flat/i0/s1a0").unwrap(), 0);
    // The table names the run directory.
    let out = stride(&[
        "run".into(),
        "--media-seconds".into(),
        "0".into(),
        "--resume".into(),
        run.to_str().unwrap().into(),
        "--quiet".into(),
    ]);
    ok(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("max success score") && table.contains(run.to_str().unwrap()),
        "{table}"
    );
    // Resuming a finished run asks nothing and trains nothing.
    assert_eq!(log.lock().unwrap().requests.len(), 11);
    assert_eq!(store.training_starts("flat/i0/s0a0").unwrap(), 1);
}

#[test]
fn the_final_stage_keeps_the_checkpoint_validation_scores_best() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let args = offline(
        dir.path(),
        &run,
        &[
            "--iterations",
            "1",
            "--samples",
            "1",
            "--runs",
            "1",
            "--no-baselines",
        ],
    );
    // 256 final steps of 8 × 8: 4 iterations, a checkpoint after each.
    let train = common::tiny_train_config(dir.path());
    let tiny = std::fs::read_to_string(&train).unwrap();
    std::fs::write(&train, format!("checkpoint_every = 1\n{tiny}")).unwrap();
    ok(&stride(&args));
    let job_dir = run.join("flat/final/seed0");
    let outcome: JobOutcome =
        serde_json::from_slice(&std::fs::read(job_dir.join("outcome.json")).unwrap()).unwrap();
    let JobOutcome::Trained(job) = outcome else {
        panic!("the final training failed: {outcome:?}")
    };
    let spec: JobSpec =
        serde_json::from_slice(&std::fs::read(job_dir.join("job.json")).unwrap()).unwrap();
    let v = job
        .validation
        .expect("the final stage validates its checkpoints");
    assert_ne!(
        v.seed, spec.eval.seed,
        "validation must not replay the held episodes"
    );
    let iterations: Vec<u64> = v.scores.iter().map(|s| s.iteration).collect();
    assert_eq!(iterations, [1, 2, 3, 4]);
    assert_eq!(v.scores[3].policy, job_dir.join("train/policy.json"));
    // Each recorded score is what `stride eval` measures on the validation episodes.
    for s in &v.scores {
        let names: Vec<&str> = s.no_fall_speed.iter().map(|(t, _)| t.name()).collect();
        assert_eq!(names, ["flat", "wave", "random-uniform"]);
        let success_names: Vec<&str> = s.success_rate.iter().map(|(t, _)| t.name()).collect();
        assert_eq!(success_names, names);
        for ((t, recorded), (_, success)) in s.no_fall_speed.iter().zip(&s.success_rate) {
            let out = stride(
                &[
                    "eval",
                    "--policy",
                    s.policy.to_str().unwrap(),
                    "--terrain",
                    t.name(),
                    "--episodes",
                    "4",
                    "--seconds",
                    "10",
                    "--command",
                    "2.5",
                    "--seed",
                    &v.seed.to_string(),
                    "--target-speed",
                    &spec.eval.target_speed.to_string(),
                    "--json",
                ]
                .map(String::from),
            );
            ok(&out);
            let e: Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(e["no_fall_speed"].as_f64(), Some(*recorded), "{e}");
            assert_eq!(e["success_rate"].as_f64(), Some(*success), "{e}");
        }
    }
    // The kept policy is the one with the most validation success over the terrains, then the
    // best worst terrain (the later one of a tie), and the held figures are that policy's.
    let key = |s: &stride_search::job::ValidationScore| {
        let success = s.success_rate.iter().map(|(_, x)| *x).sum::<f64>() / 3.0;
        let worst = s
            .no_fall_speed
            .iter()
            .map(|(_, x)| *x)
            .fold(f64::INFINITY, f64::min);
        (success, worst)
    };
    let top = v
        .scores
        .iter()
        .map(key)
        .fold((f64::NEG_INFINITY, f64::NEG_INFINITY), |a, b| {
            if b >= a { b } else { a }
        });
    let kept = v.scores.iter().rposition(|s| key(s) == top).unwrap();
    assert_eq!(job.policy, v.scores[kept].policy);
    let expected_iteration = (kept < 3).then_some(v.scores[kept].iteration);
    assert_eq!(job.selected_iteration, expected_iteration);
    let flat = stride(
        &[
            "eval",
            "--policy",
            job.policy.to_str().unwrap(),
            "--episodes",
            "4",
            "--command",
            "2.5",
            "--seed",
            &spec.eval.seed.to_string(),
            "--json",
        ]
        .map(String::from),
    );
    let e: Value = serde_json::from_slice(&flat.stdout).unwrap();
    assert_eq!(
        e["mean_speed"].as_f64(),
        Some(job.evaluation.mean_speed),
        "{e}"
    );
}

#[test]
fn a_run_killed_mid_iteration_resumes_without_retraining_or_reasking() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let (base, log) = server(Vec::new());
    let mut args = tiny(dir.path(), 6144);
    args.extend(http_args(&base));
    args.extend(
        [
            "--iterations",
            "2",
            "--samples",
            "3",
            "--runs",
            "0",
            "--no-baselines",
            "--out",
            run.to_str().unwrap(),
        ]
        .map(String::from),
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill as soon as the first candidate has trained, while the others are in flight.
    let t0 = Instant::now();
    let trained_before: Vec<String> = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no candidate trained"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        if let Ok(b) = std::fs::read(run.join("summary.json"))
            && let Ok(s) = serde_json::from_slice::<Value>(&b)
        {
            let done: Vec<String> = s["iterations"]
                .as_array()
                .into_iter()
                .flatten()
                .flat_map(|i| i["candidates"].as_array().unwrap().clone())
                .filter(|c| c["status"] == "trained")
                .map(|c| c["id"].as_str().unwrap().to_string())
                .collect();
            if !done.is_empty() {
                child.kill().unwrap(); // SIGKILL
                child.wait().unwrap();
                break done;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(summary(&run)["finished"], false);
    let asked_before = log.lock().unwrap().requests.len();
    assert!(asked_before >= 1);

    let out = stride(&[
        "run".into(),
        "--media-seconds".into(),
        "0".into(),
        "--resume".into(),
        run.to_str().unwrap().into(),
        "--quiet".into(),
        "--json".into(),
    ]);
    ok(&out);
    let s = summary(&run);
    assert_eq!(s["finished"], true);
    assert_eq!(candidates(&s, 0).len(), 3);
    assert_eq!(candidates(&s, 1).len(), 3);
    let store = Store::open(&run).unwrap();
    for id in &trained_before {
        assert_eq!(
            store.training_starts(id).unwrap(),
            1,
            "{id} was trained again"
        );
    }
    // Every reply was asked once: what the server saw is what the store holds.
    let asked = log.lock().unwrap().requests.len() as u64;
    assert_eq!(asked, store.reply_count().unwrap());
    assert_eq!(asked, 6);
    // Nothing of the killed process is left writing: a second resume changes nothing.
    let before = std::fs::read(run.join("summary.json")).unwrap();
    ok(&stride(&[
        "run".into(),
        "--media-seconds".into(),
        "0".into(),
        "--resume".into(),
        run.to_str().unwrap().into(),
        "--quiet".into(),
    ]));
    let after: Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    let before: Value = serde_json::from_slice(&before).unwrap();
    assert_eq!(after["iterations"], before["iterations"]);
}

#[test]
fn eureka_baseline_runs_the_same_pipeline_with_its_own_prompts_and_feedback() {
    let dir = tempfile::tempdir().unwrap();
    let small = [
        "--iterations",
        "2",
        "--samples",
        "2",
        "--runs",
        "0",
        "--no-baselines",
    ];
    let run = dir.path().join("run");
    let mut eureka = small.to_vec();
    eureka.extend(["--method", "eureka", "--feedback", "keep the arms low"]);
    // Long enough for training episodes to end (falls), so forward progress is measured.
    let mut args = tiny(dir.path(), 6144);
    args.extend(eureka.iter().map(|s| s.to_string()));
    args.extend(["--out".to_string(), run.to_str().unwrap().to_string()]);
    ok(&stride(&args));
    let s = summary(&run);
    assert_eq!(s["method"], "eureka");
    assert_eq!(s["backend"], "offline-proposer");
    assert!(
        s["caveats"][0]
            .as_str()
            .unwrap()
            .contains("not the methods"),
        "{}",
        s["caveats"]
    );
    assert_eq!(candidates(&s, 1).len(), 2);
    let reflection = last_message(&run, "flat/i1/s0a0");
    assert!(
        reflection.contains("Study the policy feedback"),
        "{reflection}"
    );
    assert!(
        reflection.contains("task_score") && !reflection.contains("corr"),
        "{reflection}"
    );
    // Eureka's reflection has a slot for the human's words.
    assert!(
        reflection.contains("A human watching the robot adds: keep the arms low"),
        "{reflection}"
    );
    // Its task score is forward progress: the basis's training mean speed, not its success rate.
    let basis = reflection
        .split('`')
        .find(|p| p.starts_with("flat/i0/"))
        .unwrap()
        .to_string();
    let speeds: Vec<f64> = std::fs::read_to_string(run.join(&basis).join("train/metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["mean_speed"]
                .as_f64()
                .unwrap()
        })
        .collect();
    assert!(speeds.iter().any(|v| *v != 0.0), "{speeds:?}");
    let line = reflection
        .lines()
        .find(|l| l.starts_with("task_score (forward progress"))
        .unwrap();
    assert!(
        line.contains(&format!("[{:.3e},", speeds[0])),
        "{line} vs {speeds:?}"
    );
    // The same iteration-1 conversation under STRIDE carries its own guidelines and correlations.
    let stride_run = dir.path().join("stride");
    ok(&stride(&offline(dir.path(), &stride_run, &small)));
    let reflection = last_message(&stride_run, "flat/i1/s0a0");
    assert!(reflection.contains("corr") && !reflection.contains("Study the policy feedback"));
}

#[test]
fn the_same_seed_gives_the_same_search_whatever_the_threads_and_jobs() {
    // One run on one thread and one job at a time (a slower machine), one on two of each: budgets
    // are steps, so every candidate, reflection and score must be identical.
    let dir = tempfile::tempdir().unwrap();
    let run_with = |name: &str, threads: &str, jobs: &str| {
        let run = dir.path().join(name);
        let mut args = tiny(dir.path(), 3072);
        args.extend(
            [
                "--iterations",
                "2",
                "--samples",
                "2",
                "--runs",
                "1",
                "--threads",
                threads,
                "--jobs",
                jobs,
                "--out",
                run.to_str().unwrap(),
            ]
            .map(String::from),
        );
        ok(&stride(&args));
        summary(&run)
    };
    let slow = run_with("slow", "1", "1");
    let fast = run_with("fast", "2", "2");
    let table = |s: &Value| -> Vec<(String, Value, Value, Value)> {
        let mut rows: Vec<(String, Value, Value, Value)> = s["iterations"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|i| i["candidates"].as_array().unwrap().clone())
            .chain(
                s["baselines"]["flat"]
                    .as_object()
                    .unwrap()
                    .values()
                    .cloned(),
            )
            .chain(s["final"]["flat"]["seeds"].as_array().unwrap().clone())
            .map(|c| {
                (
                    c["id"].as_str().unwrap().to_string(),
                    c["fitness"].clone(),
                    c["env_steps"].clone(),
                    c["learning_auc"].clone(),
                )
            })
            .collect();
        rows.sort_by(|a, b| a.0.cmp(&b.0));
        rows
    };
    assert_eq!(table(&slow).len(), 2 * 2 + 2 + 1);
    assert_eq!(table(&slow), table(&fast));
    assert_eq!(slow["scores"], fast["scores"]);
    for id in ["flat/i0/feedback.md", "flat/i1/feedback.md"] {
        assert_eq!(
            std::fs::read_to_string(dir.path().join("slow").join(id)).unwrap(),
            std::fs::read_to_string(dir.path().join("fast").join(id)).unwrap(),
            "{id}"
        );
    }
}

#[test]
fn human_initialisation_and_interactive_feedback_reach_the_llm() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let init: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "..",
        "..",
        "rewards",
        "human.rs",
    ]
    .iter()
    .collect();
    let args = offline(
        dir.path(),
        &run,
        &[
            "--iterations",
            "2",
            "--samples",
            "1",
            "--runs",
            "0",
            "--no-baselines",
            "--interactive",
            "--init-reward",
            init.to_str().unwrap(),
        ],
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(&args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"keep the torso upright\nswing the arms more\nthanks\n")
        .unwrap();
    ok(&child.wait_with_output().unwrap());
    assert_eq!(summary(&run)["finished"], true);
    // Iteration 0 revises the human reward with the first remark...
    let m0 = prompt(&run, "flat/i0/s0a0");
    assert_eq!(m0.len(), 4);
    assert!(
        m0[2]["content"]
            .as_str()
            .unwrap()
            .contains("fn compute_reward")
    );
    assert!(
        m0[3]["content"]
            .as_str()
            .unwrap()
            .contains("keep the torso upright")
    );
    // ...and iteration 1 carries the second.
    let last = last_message(&run, "flat/i1/s0a0");
    assert!(
        last.contains("swing the arms more") && !last.contains("keep the torso upright"),
        "{last}"
    );
}

#[test]
fn terrain_all_searches_each_terrain_of_the_task_in_turn() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let args = offline(
        dir.path(),
        &run,
        &[
            "--terrain",
            "all",
            "--iterations",
            "1",
            "--samples",
            "1",
            "--runs",
            "1",
            "--no-baselines",
        ],
    );
    ok(&stride(&args));
    let s = summary(&run);
    let terrains = ["flat", "wave", "random-uniform"];
    assert_eq!(s["terrains"], serde_json::json!(terrains));
    for t in terrains {
        assert!(
            run.join(t).join("i0/s0a0/train/policy.json").exists(),
            "{t}"
        );
        let job: Value = serde_json::from_slice(
            &std::fs::read(run.join(t).join("i0/s0a0/train/job.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(
            job["job"]["sim"]["terrain"]["kind"], t,
            "{t} trained on the wrong terrain"
        );
        assert_eq!(
            s["final"][t]["per_terrain"].as_object().unwrap().len(),
            3,
            "{t}"
        );
    }
}

#[test]
fn run_errors_name_the_setting() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    common::fails_with(&["run", "--method", "greedy", "--out", o], "method");
    common::fails_with(&["run", "--samples", "0", "--out", o], "samples");
    common::fails_with(
        &["run", "--task", "no/such/task.toml", "--out", o],
        "no/such/task.toml",
    );
    common::fails_with(&["run", "--terrain", "lava", "--out", o], "terrain");
    common::fails_with(&["run", "--llm", "telepathy", "--out", o], "telepathy");
    common::fails_with(
        &["run", "--llm", "replay:/no/such/dir", "--out", o],
        "/no/such/dir",
    );
    common::fails_with(
        &["run", "--resume", dir.path().to_str().unwrap()],
        "no run here",
    );
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "iterations = \"many\"\n").unwrap();
    common::fails_with(
        &["run", "--config", cfg.to_str().unwrap(), "--out", o],
        "bad.toml",
    );
}

#[test]
fn manual_backend_makes_its_folder_and_asks_each_sample_in_its_own_file() {
    let dir = tempfile::tempdir().unwrap();
    let manual = dir.path().join("not/yet/there");
    let cfg = dir.path().join("manual.toml");
    // Nobody answers: each request gives up after 2 s and the run stops, resumable.
    std::fs::write(&cfg, "[llm]\ntimeout_s = 2.0\n").unwrap();
    let out = stride(
        &[
            "run",
            "--config",
            cfg.to_str().unwrap(),
            "--llm",
            &format!("manual:{}", manual.display()),
            "--samples",
            "3",
            "--iterations",
            "1",
            "--no-baselines",
            "--candidate-steps",
            "512",
            "--quiet",
            "--out",
            dir.path().join("run").to_str().unwrap(),
        ]
        .map(String::from),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("No such file"), "{err}");
    assert!(err.contains("every request"), "{err}");
    let prompts: Vec<String> = std::fs::read_dir(&manual)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".prompt.md"))
        .collect();
    assert_eq!(prompts.len(), 3, "{prompts:?}");
    for i in 0..3 {
        let name = format!("-sample{i}.prompt.md");
        assert!(prompts.iter().any(|p| p.ends_with(&name)), "{prompts:?}");
    }
}

#[test]
fn the_time_guard_says_when_it_cut_a_training_short() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let args = one_candidate(
        dir.path(),
        &run,
        10_000_000,
        &["--candidate-minutes", "0.002"],
    );
    ok(&stride(&args));
    let s = summary(&run);
    let c = &candidates(&s, 0)[0];
    assert_eq!(c["status"], "trained");
    assert_eq!(c["stopped_by_time"], true, "{c}");
    assert!(c["env_steps"].as_u64().unwrap() < 10_000_000);
    assert_eq!(s["scores"]["flat"]["stopped_by_time"], 1);
    assert!(
        s["caveats"].as_array().unwrap().iter().any(|n| n
            .as_str()
            .unwrap()
            .contains("depend on the machine's speed")),
        "{}",
        s["caveats"]
    );
    let rec = Store::open(&run)
        .unwrap()
        .candidate("flat/i0/s0a0")
        .unwrap()
        .unwrap();
    assert!(rec.statistics().unwrap().stopped_by_time, "{rec:?}");
}

#[test]
fn a_reply_cut_off_at_the_token_limit_is_repaired_not_replaced_by_the_block_it_quoted() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // The model quotes a complete reward, then the server cuts its new one off: closed fences
    // throughout, so only the finish reason tells.
    let cut = format!(
        "{TRUNCATED}The reward so far:\n{}\nThe improved one:\n```rust\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {{\n    let v = 1.0;\n```\n",
        fenced(GOOD)
    );
    let (base, log) = server(vec![cut]);
    let mut args = one_candidate(dir.path(), &run, 512, &[]);
    args.extend(http_args(&base));
    ok(&stride(&args));
    let s = summary(&run);
    let it0 = candidates(&s, 0);
    assert_eq!(it0.len(), 2, "{it0:?}");
    assert_eq!(it0[0]["failure_class"], "extract");
    assert!(
        !run.join("flat/i0/s0a0/reward.rs").exists(),
        "the quoted block was not trained"
    );
    assert_eq!(it0[1]["status"], "trained");
    let store = Store::open(&run).unwrap();
    let c = store.candidate("flat/i0/s0a0").unwrap().unwrap();
    assert!(c.message().contains("token limit"), "{}", c.message());
    let reqs = log.lock().unwrap().requests.clone();
    let repair = reqs[1]["messages"].as_array().unwrap().last().unwrap()["content"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(repair.contains("cut off at the token limit"), "{repair}");
    assert!(
        store
            .candidate("flat/i0/s0a1")
            .unwrap()
            .unwrap()
            .source
            .unwrap()
            .contains("1.5 * s.base_lin_vel_world")
    );
}

#[test]
fn without_user_namespaces_a_run_warns_or_refuses_as_configured() {
    // Inside a user namespace whose limit of nested ones is 0, the workers cannot make theirs:
    // the machine of a container without unprivileged user namespaces.
    let probe = Command::new("unshare")
        .args(["--user", "--map-root-user", "sh", "-c"])
        .arg("echo 0 > /proc/sys/user/max_user_namespaces")
        .status();
    if !probe.is_ok_and(|s| s.success()) {
        eprintln!("WARNING: cannot make a user namespace here; not checked");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let without_namespaces = |args: &[String]| {
        Command::new("unshare")
            .args(["--user", "--map-root-user", "sh", "-c"])
            .arg("echo 0 > /proc/sys/user/max_user_namespaces && exec \"$0\" \"$@\"")
            .arg(env!("CARGO_BIN_EXE_stride"))
            .args(args)
            .output()
            .unwrap()
    };
    let refused = dir.path().join("refused");
    let out = without_namespaces(&one_candidate(
        dir.path(),
        &refused,
        512,
        &["--missing-sandbox-layers", "refuse"],
    ));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("sandbox.missing_layers") && err.contains("user namespace"),
        "{err}"
    );
    assert!(
        !refused.join("flat/i0/s0a0/train").exists(),
        "no candidate ran"
    );
    // Warned, the run goes on with Landlock, seccomp and the limits, and trains.
    let warned = dir.path().join("warned");
    let out = without_namespaces(&one_candidate(dir.path(), &warned, 512, &[]));
    ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("sandbox layers missing: user namespace"),
        "{err}"
    );
    assert!(warned.join("flat/i0/s0a0/train/policy.json").exists());
}

#[test]
fn a_reply_nested_20000_deep_fails_its_candidate_and_the_run_and_its_resume_finish() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let deep = format!(
        "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {{\n    let _ = (p, t);\n    s.base_height * {}1.0{}\n}}",
        "(".repeat(20_000),
        ")".repeat(20_000)
    );
    let (base, _log) = server(vec![fenced(&deep)]);
    let mut args = one_candidate(dir.path(), &run, 512, &[]);
    args.extend(http_args(&base));
    ok(&stride(&args));
    let s = summary(&run);
    let it0 = candidates(&s, 0);
    let c = it0.iter().find(|c| c["attempt"] == 0).unwrap();
    assert_eq!(c["failure_class"], "validate", "{c}");
    let stored = Store::open(&run)
        .unwrap()
        .candidate("flat/i0/s0a0")
        .unwrap()
        .unwrap();
    assert!(
        stored.message().contains("nested deeper"),
        "{}",
        stored.message()
    );
    // The stored reply is read again on resume: it must not crash the run either.
    let resumed = stride(&[
        "run".into(),
        "--media-seconds".into(),
        "0".into(),
        "--resume".into(),
        run.to_str().unwrap().into(),
        "--quiet".into(),
    ]);
    ok(&resumed);
}

#[test]
fn a_population_spreads_the_next_iteration_over_the_best_rewards_so_far() {
    // Offline proposer, 3 samples, population 2: after iteration 0 the two best rewards each get a
    // reflection, and samples 0 and 2 of iteration 1 revise the best, sample 1 the second.
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut args = offline(
        dir.path(),
        &run,
        &[
            "--iterations",
            "2",
            "--samples",
            "3",
            "--population",
            "2",
            "--runs",
            "0",
            "--no-baselines",
        ],
    );
    args.extend(["--seed".to_string(), "3".to_string()]);
    ok(&stride(&args));
    let s = summary(&run);
    let mut ranked: Vec<(f64, String)> = candidates(&s, 0)
        .iter()
        .filter(|c| c["status"] == "trained")
        .map(|c| {
            (
                c["fitness"].as_f64().unwrap(),
                c["id"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert!(ranked.len() >= 2, "{s}");
    // Best first; ties keep the earlier sample first, as the search ranks them.
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    let revises = |id: &str| -> String {
        let m = prompt(&run, id);
        assert_eq!(
            m.len(),
            4,
            "{id}: system, task, the reward revised, its reflection"
        );
        let reflection = m[3]["content"].as_str().unwrap();
        let start = reflection.find("the reward below is `").unwrap() + 21;
        reflection[start..start + reflection[start..].find('`').unwrap()].to_string()
    };
    assert_eq!(revises("flat/i1/s0a0"), ranked[0].1);
    assert_eq!(revises("flat/i1/s1a0"), ranked[1].1);
    assert_eq!(revises("flat/i1/s2a0"), ranked[0].1);
    let second = last_message(&run, "flat/i1/s1a0");
    assert!(
        second.contains("number 2 of the 2 best rewards so far"),
        "{second}"
    );
    assert!(run.join("flat/i0/feedback-1.md").exists());
    // A population larger than the samples that would revise it is refused, naming the field.
    let out = stride(&offline(
        dir.path(),
        &dir.path().join("bad"),
        &["--samples", "2", "--population", "3"],
    ));
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("population"));
}
