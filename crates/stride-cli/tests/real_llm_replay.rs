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
    samples: u64,
    extra: &[&str],
) -> (serde_json::Value, PathBuf, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let samples = samples.to_string();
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
        &samples,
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

/// The recorded repairs of replies refused only because their code block was never closed, by
/// the repair request's own words: candidate id of the repair → its recorded usage (in, out).
/// Extraction now takes such a reply when its function is whole.
fn repairs_of_unclosed_fences(name: &str) -> BTreeMap<String, (u64, u64)> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(fixture(name).join("transcript")).unwrap() {
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(entry.unwrap().path()).unwrap()).unwrap();
        let asked = r["request"]["messages"].as_array().unwrap().last().unwrap()["content"]
            .as_str()
            .unwrap()
            .to_string();
        if asked.contains("failed (extract): the code block opened on line")
            && asked.contains("is never closed")
        {
            let t = &r["turn"];
            let id = format!(
                "{}/i{}/s{}a{}",
                t["terrain"].as_str().unwrap(),
                t["iteration"],
                t["sample"],
                t["attempt"]
            );
            let usage = &r["reply"]["usage"];
            let n = |f: &str| usage[f].as_u64().unwrap();
            out.insert(id, (n("input_tokens"), n("output_tokens")));
        }
    }
    out
}

/// Replays `name` and checks it against its real run; returns the replay's run folder (alive as
/// long as the returned temporary folder) and how many of its replies were refused only for an
/// unclosed fence.
fn check_against_the_real_run(
    name: &str,
    method: &str,
    extra: &[&str],
) -> (PathBuf, tempfile::TempDir, usize) {
    let mut real: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture(name).join("summary.json")).unwrap())
            .unwrap();
    // The replay asks at the recorded turns, so it runs the recorded K.
    let samples = real["budget"]["samples"].as_u64().unwrap();
    let (got, out, dir) = replay(name, method, samples, extra);
    assert!(got["finished"].as_bool().unwrap(), "{got}");
    let (mut want, have) = (fates(&real), fates(&got));
    assert!(
        want.len() as u64 >= 3 * samples,
        "{name}: the real run has its 3 × {samples} candidates"
    );
    let skipped = repairs_of_unclosed_fences(name);
    for (repair, (tokens_in, tokens_out)) in &skipped {
        // Every such repair sent the refused code again with its fence closed, so the refused
        // reply now meets the repair's fate; a repair still asked for (the code failed later on)
        // is served its recorded reply and fails the same way.
        let first = format!("{}0", repair.trim_end_matches(char::is_numeric));
        assert_eq!(
            want[&first], "extract",
            "{name}: {first} was refused at extraction"
        );
        let fate = want[repair].clone();
        want.insert(first, fate.clone());
        if before_training(&fate) != "trained" {
            continue;
        }
        want.remove(repair);
        for (field, less) in [
            ("replies", 1),
            ("input_tokens", *tokens_in),
            ("output_tokens", *tokens_out),
        ] {
            real["llm"][field] = (real["llm"][field].as_u64().unwrap() - less).into();
        }
    }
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
    // Every recorded reply still asked for was served once, with its recorded usage.
    for field in ["replies", "input_tokens", "output_tokens"] {
        assert_eq!(got["llm"][field], real["llm"][field], "{name}: llm.{field}");
    }
    (out, dir, skipped.len())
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
    // the same forks with the reflection that ships (a replicate of stride-v3's iterations 1 and 2);
    // `stride-t64-s*`: fresh greedy runs with today's default trainer (64 environments × 8
    // minibatches; all the rows above had 128 × 4); `stride-t64r-s*` and `stride-t64v4-s*`: those
    // runs continued from iteration 0 with the reflection that ships and with the small-revision one;
    // `stride-t64v4r-s*`: a replicate of stride-t64v4; `pop-t64-s*`: fresh runs with today's
    // trainer and a population of 2; `stride-t64k-s*`: the stride-t64 runs continued from
    // iteration 0 (rebuilt by a replay, so its first replies were taken without repairs) with the
    // reflection that keeps the terms paying for steps (`bench/prompts/stride-keep-stepping`);
    // `stride-k6-s*`: fresh greedy runs with K = 6 (their replay runs K = 6 too).
    let mut unclosed = 0;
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
        ("stride-t64-s0", &[]),
        ("stride-t64-s1", &[]),
        ("stride-t64-s2", &[]),
        ("stride-t64-s3", &[]),
        ("stride-t64r-s0", &[]),
        ("stride-t64r-s1", &[]),
        ("stride-t64r-s2", &[]),
        ("stride-t64r-s3", &[]),
        ("stride-t64v4-s0", &[]),
        ("stride-t64v4-s1", &[]),
        ("stride-t64v4-s2", &[]),
        ("stride-t64v4-s3", &[]),
        ("stride-t64v4r-s0", &[]),
        ("stride-t64v4r-s1", &[]),
        ("stride-t64v4r-s2", &[]),
        ("stride-t64v4r-s3", &[]),
        ("pop-t64-s0", &["--population", "2"]),
        ("pop-t64-s1", &["--population", "2"]),
        ("stride-t64k-s0", &[]),
        ("stride-t64k-s1", &[]),
        ("stride-t64k-s2", &[]),
        ("stride-t64k-s3", &[]),
        ("stride-k6-s0", &[]),
        ("stride-k6-s1", &[]),
        ("stride-k6-s2", &[]),
        ("stride-k6-s3", &[]),
    ] {
        let (out, _dir, skipped) = check_against_the_real_run(name, "stride", extra);
        unclosed += skipped;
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
    // One reply of stride-v3r-s1 and the three first replies of stride-t64-s0 (kept in its three
    // forks) ended their whole function without the closing fence.
    assert_eq!(
        unclosed, 13,
        "the recorded STRIDE replies missing only their closing fence"
    );
}

#[test]
fn eureka_real_replies_replay_with_their_repairs_on_any_budget() {
    let mut unclosed = 0;
    for name in [
        "eureka-s0",
        "eureka-s1",
        "eureka-v2-s0",
        "eureka-v2-s1",
        "eureka-v2-s2",
        "eureka-v2-s3",
        "eureka-t64-s0",
        "eureka-t64-s1",
        "eureka-k6-s0",
        "eureka-k6-s1",
    ] {
        let (out, _dir, skipped) = check_against_the_real_run(name, "eureka", &[]);
        unclosed += skipped;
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
    // All three first replies of eureka-s1 and of eureka-v2-s1 ended without the closing fence.
    assert_eq!(
        unclosed, 6,
        "the recorded Eureka replies missing only their closing fence"
    );
}
