//! The adversarial corpus (`rewards/adversarial/*.rs`, expected class on the first line): every case
//! is rejected or contained with the right failure class, in a worker process, while this test
//! process carries on; the good rewards (human, sparse, `rewards/good/`) are accepted.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use stride_reward::sandbox::Limits;
use stride_reward::{Checker, Compiler};
use stride_robot::RobotSpec;

use common::tiny_train_config;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn checker(cache: &Path) -> Checker {
    Checker {
        compiler: Compiler {
            cache_dir: cache.to_path_buf(),
            ..Compiler::default()
        },
        worker_exe: PathBuf::from(env!("CARGO_BIN_EXE_stride")),
        robot_dir: None,
        // Short limits so the endless loops end quickly; real checks use smoke_limits().
        limits: Limits {
            cpu_seconds: 4,
            memory_bytes: 1 << 30,
            wall: Duration::from_secs(4),
            max_file_bytes: 0,
            max_files: 64,
        },
    }
}

#[test]
fn every_adversarial_case_is_rejected_or_contained_with_the_right_class() {
    let cache = tempfile::tempdir().unwrap();
    let c = checker(cache.path());
    let spec = RobotSpec::humanoid16();
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo().join("rewards/adversarial"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 25, "the corpus has {} cases", files.len());
    let mut failures = Vec::new();
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        let expected = src
            .lines()
            .next()
            .unwrap()
            .trim_start_matches("// expect:")
            .trim();
        let v = c.check_source(&src, &spec);
        let name = f.file_name().unwrap().to_string_lossy();
        if v.accepted || v.class.map(|c| c.name()) != Some(expected) {
            failures.push(format!(
                "{name}: expected {expected}, got {:?}: {}",
                v.class, v.message
            ));
        }
        assert!(!v.message.is_empty(), "{name}: empty message");
        if matches!(expected, "validate" | "compile") {
            assert!(
                v.message.contains("line "),
                "{name}: message without a line: {}",
                v.message
            );
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn good_rewards_are_accepted_and_identical_source_compiles_once() {
    let cache = tempfile::tempdir().unwrap();
    let c = checker(cache.path());
    let spec = RobotSpec::humanoid16();
    let mut files = vec![
        repo().join("rewards/human.rs"),
        repo().join("rewards/sparse.rs"),
    ];
    files.extend(
        std::fs::read_dir(repo().join("rewards/good"))
            .unwrap()
            .map(|e| e.unwrap().path()),
    );
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        let v = c.check_source(&src, &spec);
        assert!(v.accepted, "{}: {:?} {}", f.display(), v.class, v.message);
        assert!(!v.cached);
        let again = c.check_source(&src, &spec);
        assert!(
            again.accepted && again.cached,
            "second check of {} should hit the cache",
            f.display()
        );
        assert_eq!(again.library, v.library);
    }
    // A cached library whose bytes changed (as a compromised process would leave it) is not
    // used: it is rebuilt and works again.
    let src = std::fs::read_to_string(&files[0]).unwrap();
    let lib = c.check_source(&src, &spec).library.unwrap();
    std::fs::write(&lib, b"\x7fELF forged").unwrap();
    let rebuilt = c.check_source(&src, &spec);
    assert!(rebuilt.accepted && !rebuilt.cached, "{}", rebuilt.message);
    assert_ne!(std::fs::read(&lib).unwrap(), b"\x7fELF forged");
    let human = c.check_source(&std::fs::read_to_string(&files[0]).unwrap(), &spec);
    let terms = &human.smoke.unwrap().terms;
    assert!(
        terms.iter().any(|t| t == "track_lin_vel") && terms.iter().any(|t| t == "termination"),
        "{terms:?}"
    );
}

#[test]
fn reward_check_cli_reports_json_and_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_stride"))
            .env("STRIDE_CACHE", dir.path())
            .args(args)
            .output()
            .unwrap()
    };
    let good = repo().join("rewards/sparse.rs");
    let o = run(&["reward", "check", good.to_str().unwrap(), "--json"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["accepted"], true);
    assert!(v["class"].is_null());

    let bad = repo().join("rewards/adversarial/file_read.rs");
    let o = run(&["reward", "check", bad.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["accepted"], false);
    assert_eq!(v["class"], "validate");
    assert!(
        v["message"]
            .as_str()
            .unwrap()
            .contains("std::fs::read_to_string")
    );

    let reply = dir.path().join("reply.md");
    std::fs::write(
        &reply,
        format!(
            "Here is my analysis.\n\n```rust\n{}```\nThat should work.",
            std::fs::read_to_string(&good).unwrap()
        ),
    )
    .unwrap();
    let o = run(&[
        "reward",
        "check",
        "--reply",
        reply.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    std::fs::write(&reply, "I would reward speed.\n```rust\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {\n    let v = s.base_lin").unwrap();
    let o = run(&[
        "reward",
        "check",
        "--reply",
        reply.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["class"], "extract", "{v}");
    assert_eq!(o.status.code(), Some(1));
    let o = run(&["reward", "check", "/no/such/reward.rs"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/no/such/reward.rs: cannot read"));
}

#[test]
fn a_candidate_reward_trains_in_a_sandboxed_worker() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_train_config(dir.path());
    let out = dir.path().join("run");
    let src = repo().join("rewards/good/sprint_terms.rs");
    let run = |reward: &Path, out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_stride"))
            .env("STRIDE_CACHE", dir.path().join("cache"))
            .args([
                "train",
                "--quiet",
                "--steps",
                "128",
                "--config",
                cfg.to_str().unwrap(),
                "--reward",
            ])
            .arg(reward)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let o = run(&src, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let result: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["status"], "trained", "{result}");
    let metrics = std::fs::read_to_string(out.join("metrics.jsonl")).unwrap();
    let last: serde_json::Value = serde_json::from_str(metrics.lines().last().unwrap()).unwrap();
    assert!(
        last["reward_terms"]["hip_swing"].is_number(),
        "the candidate's own terms are logged: {last}"
    );
    assert!(out.join("policy.json").exists());

    // A rejected candidate never reaches the worker, and says why.
    let o = run(
        &repo().join("rewards/adversarial/network.rs"),
        &dir.path().join("bad"),
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("rejected (validate)") && err.contains("std::net::TcpStream::connect"),
        "{err}"
    );
}

#[test]
fn offline_proposer_candidates_pass_the_whole_check() {
    use stride_llm::{ChatRequest, Message, OfflineProposer, Role, sample};
    let cache = tempfile::tempdir().unwrap();
    let c = checker(cache.path());
    let spec = RobotSpec::humanoid16();
    let task = std::fs::read_to_string(repo().join("tasks/sprint.toml")).unwrap();
    let req = ChatRequest {
        messages: vec![
            Message::new(Role::System, "sys"),
            Message::new(Role::User, task),
        ],
        temperature: 1.0,
        max_tokens: 4000,
        turn: None,
    };
    for reply in sample(&OfflineProposer::new(0), &req, 3, 3) {
        let v = c.check_reply(&reply.unwrap().text, &spec);
        assert!(v.accepted, "{:?}: {}", v.class, v.message);
        assert!(v.smoke.unwrap().terms.len() >= 7);
    }
}

/// The code-success benchmark as a test: every real LLM reply (`bench/replies/real`, written by
/// a strong model for both methods' prompts, first attempts and repairs) and every reply in other
/// common styles (`bench/replies/styles`) is accepted on the first attempt; the hostile replies
/// (`bench/replies/hostile`) are refused with the class each names.
#[test]
fn code_success_benchmark_accepts_every_harmless_reply_and_refuses_the_hostile_ones() {
    let cache = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_stride"))
        .current_dir(repo())
        .env("STRIDE_CACHE", cache.path())
        .args([
            "bench",
            "code",
            "bench/replies/real",
            "bench/replies/styles",
            "bench/replies/hostile",
            "--json",
        ])
        .output()
        .unwrap();
    common::assert_success(&out);
    let folders: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut files = 0;
    for f in folders.as_array().unwrap() {
        for r in f["results"].as_array().unwrap() {
            files += 1;
            assert_eq!(
                r["as_expected"], true,
                "{}: meant {}, got {} — {}",
                r["file"], r["expected"], r["class"], r["message"]
            );
        }
    }
    assert_eq!(folders[0]["files"], 24, "the 24 real replies");
    assert!(files >= 24 + 10 + 5, "{files} files");
}
