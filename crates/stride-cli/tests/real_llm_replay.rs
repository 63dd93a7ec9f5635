//! The real-LLM measurements (`bench/real-llm/`, recorded with the protocol in the README's
//! "Real LLM" section) replayed turn by turn through the whole loop on a tiny budget: real model
//! output, deterministic and fast. Every reply must meet the same fate as in the real run —
//! refused at the same stage with the same class and repaired by the recorded repair, or trained
//! — so a change to extraction, validation, the compiler or the smoke test that would treat real
//! replies differently fails here, and so does a loop that asks at other turns.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{assert_success, stride, tiny_train_config};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../bench/real-llm")
        .join(name)
}

/// Candidate id → failure class ("trained" when it trained), of every LLM candidate in a summary.
fn fates(summary: &serde_json::Value) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for it in summary["iterations"].as_array().unwrap() {
        for c in it["candidates"].as_array().unwrap() {
            let fate = c["failure_class"].as_str().unwrap_or("trained");
            out.insert(c["id"].as_str().unwrap().to_string(), fate.to_string());
        }
    }
    out
}

/// Training failures depend on the budget; everything before training does not.
fn before_training(fate: &str) -> &str {
    if fate.starts_with("train_") {
        "trained"
    } else {
        fate
    }
}

fn replay(
    name: &str,
    method: &str,
    extra: &[&str],
) -> (serde_json::Value, PathBuf, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let train = tiny_train_config(dir.path());
    let llm = format!(
        "replay-turns:{}",
        fixture(name).join("transcript").display()
    );
    let mut args = vec![
        "run",
        "--media-seconds",
        "0",
        "--method",
        method,
        "--samples",
        "3",
        "--iterations",
        "3",
        "--candidate-steps",
        "256",
        "--runs",
        "0",
        "--no-baselines",
        "--eval-episodes",
        "2",
        "--train-config",
        train.to_str().unwrap(),
        "--llm",
        &llm,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--json",
    ];
    args.extend(extra);
    let o = stride(&args);
    assert_success(&o);
    (serde_json::from_slice(&o.stdout).unwrap(), out, dir)
}

/// Replays `name` and checks it against its real run; returns the replay's run folder (alive as
/// long as the returned temporary folder).
fn check_against_the_real_run(
    name: &str,
    method: &str,
    extra: &[&str],
) -> (PathBuf, tempfile::TempDir) {
    let real: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture(name).join("summary.json")).unwrap())
            .unwrap();
    let (got, out, dir) = replay(name, method, extra);
    assert!(got["finished"].as_bool().unwrap(), "{got}");
    let (want, have) = (fates(&real), fates(&got));
    assert!(want.len() >= 9, "{name}: the real run has its 9 candidates");
    assert_eq!(
        want.keys().collect::<Vec<_>>(),
        have.keys().collect::<Vec<_>>(),
        "{name}: the same replies were asked for, repairs included"
    );
    for (id, fate) in &want {
        assert_eq!(
            before_training(fate),
            before_training(&have[id]),
            "{name}: {id} met another fate before training"
        );
    }
    // Every recorded reply was served once, with its recorded usage.
    for field in ["replies", "input_tokens", "output_tokens"] {
        assert_eq!(got["llm"][field], real["llm"][field], "{name}: llm.{field}");
    }
    (out, dir)
}

#[test]
fn stride_real_replies_replay_with_their_repairs_on_any_budget() {
    // `stride-s*`: the STRIDE runs; `tried-s*`: the same runs continued from iteration 1 with the
    // list of what an iteration tried in the reflection; `pop-s*`: continued from iteration 0
    // with a population of 2; `ship-s*`: fresh runs of this version with a population of 2;
    // `stride-v2-s*` and `pop-v2-s*`: fresh runs with the overlapped, mirrored trainer, greedy and
    // with a population of 2; `stride-v3-s*`: fresh greedy runs with the fall penalty sized in
    // seconds of progress pay by the system prompt; `stride-v4-s*` and `stride-v5-s*`: the
    // stride-v3 runs continued from iteration 0 with two reflections measured and not taken
    // (`bench/prompts/stride-small-revisions`, `bench/prompts/stride-speed-fall`); `stride-v3r-s*`:
    // the same forks with the reflection that ships (a replicate of stride-v3's iterations 1 and 2).
    for (name, extra) in [
        ("stride-s0", &[][..]),
        ("stride-s1", &[]),
        ("tried-s0", &[]),
        ("tried-s1", &[]),
        ("pop-s0", &["--population", "2"]),
        ("pop-s1", &["--population", "2"]),
        ("ship-s0", &["--population", "2"]),
        ("ship-s1", &["--population", "2"]),
        ("stride-v2-s0", &[]),
        ("stride-v2-s1", &[]),
        ("stride-v2-s2", &[]),
        ("pop-v2-s0", &["--population", "2"]),
        ("pop-v2-s1", &["--population", "2"]),
        ("stride-v3-s0", &[]),
        ("stride-v3-s1", &[]),
        ("stride-v3-s2", &[]),
        ("stride-v3-s3", &[]),
        ("stride-v4-s0", &[]),
        ("stride-v4-s1", &[]),
        ("stride-v4-s2", &[]),
        ("stride-v4-s3", &[]),
        ("stride-v5-s0", &[]),
        ("stride-v5-s1", &[]),
        ("stride-v5-s2", &[]),
        ("stride-v5-s3", &[]),
        ("stride-v3r-s0", &[]),
        ("stride-v3r-s1", &[]),
        ("stride-v3r-s2", &[]),
        ("stride-v3r-s3", &[]),
    ] {
        let (out, _dir) = check_against_the_real_run(name, "stride", extra);
        // The context states the replay's own budget, not the recorded one, and the reflection
        // reads the held policy against the target.
        let prompt = std::fs::read_to_string(out.join("flat/i1/s0a0/prompt.json")).unwrap();
        assert!(
            prompt.contains("8 environments in parallel, 8 control steps per environment between updates) for 256 environment steps"),
            "{name}"
        );
        assert!(prompt.contains("reading: the policy"), "{name}");
        assert!(
            prompt.contains("reward split over the last tenth"),
            "{name}"
        );
    }
}

#[test]
fn eureka_real_replies_replay_with_their_repairs_on_any_budget() {
    for name in [
        "eureka-s0",
        "eureka-s1",
        "eureka-v2-s0",
        "eureka-v2-s1",
        "eureka-v2-s2",
        "eureka-v2-s3",
    ] {
        let (out, _dir) = check_against_the_real_run(name, "eureka", &[]);
        let prompt = std::fs::read_to_string(out.join("flat/i1/s0a0/prompt.json")).unwrap();
        assert!(
            prompt.contains("task_score (forward progress: mean forward speed, m/s)"),
            "{name}"
        );
        assert!(
            !prompt.contains("reading: the policy") && !prompt.contains("environment steps:"),
            "{name}: Eureka gets Eureka's prompts"
        );
    }
}
