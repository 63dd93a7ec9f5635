//! `stride train` and `stride eval` end to end on a tiny budget, and their input errors.

mod common;

use common::{fails_with, stride, tiny_train_config};

/// `stride train ARGS --quiet` with the tiny config into `dir/run`; returns that folder.
fn train_tiny(dir: &std::path::Path, args: &[&str]) -> std::path::PathBuf {
    let cfg = tiny_train_config(dir);
    let out = dir.join("run");
    let mut all = vec!["train"];
    all.extend_from_slice(args);
    all.extend([
        "--quiet",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let o = stride(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

#[test]
fn train_then_eval_a_tiny_policy() {
    let dir = tempfile::tempdir().unwrap();
    let out = train_tiny(
        dir.path(),
        &["--reward", "sparse", "--steps", "192", "--seed", "3"],
    );
    let metrics = std::fs::read_to_string(out.join("metrics.jsonl")).unwrap();
    assert_eq!(
        metrics.lines().count(),
        3,
        "192 steps = 3 iterations of 8 × 8"
    );
    let first: serde_json::Value = serde_json::from_str(metrics.lines().next().unwrap()).unwrap();
    for k in [
        "reward_terms",
        "reward",
        "mean_episode_length_s",
        "mean_speed",
        "success_rate",
        "fps",
        "policy_loss",
        "value_loss",
        "kl",
        "learning_rate",
    ] {
        assert!(first.get(k).is_some(), "metrics.jsonl lacks `{k}`: {first}");
    }
    assert!(first["reward_terms"]["progress"].is_number());
    let tb: Vec<_> = std::fs::read_dir(out.join("tb")).unwrap().collect();
    assert_eq!(tb.len(), 1, "one TensorBoard event file");
    let rec = dir.path().join("rollout.json");
    let o = stride(&[
        "eval",
        "--policy",
        out.to_str().unwrap(),
        "--episodes",
        "2",
        "--seconds",
        "0.5",
        "--json",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "mean_speed",
        "success_rate",
        "fall_rate",
        "mean_episode_length_s",
    ] {
        assert!(v[k].is_number(), "eval JSON lacks `{k}`: {v}");
    }
    assert_eq!(v["episodes"], 2);
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(rec).unwrap()).unwrap();
    assert!(r["frames"].as_array().unwrap().len() >= 25);
}

#[test]
fn bad_training_input_is_one_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    fails_with(
        &["train", "--reward", "fast", "--out", o],
        "unknown reward `fast`",
    );
    fails_with(&["train", "--reward", "mine.rs", "--out", o], "mine.rs");
    fails_with(
        &["train", "--terrain", "lava", "--out", o],
        "unknown terrain `lava`",
    );
    fails_with(
        &["train", "--target-speed", "inf", "--out", o],
        "--target-speed",
    );
    let cfg = dir.path().join("t.toml");
    std::fs::write(&cfg, "[ppo]\nlearning_rate = nan\n").unwrap();
    fails_with(
        &["train", "--config", cfg.to_str().unwrap(), "--out", o],
        "ppo.learning_rate",
    );
    std::fs::write(&cfg, "[ppo]\ngamma = 1.5\n").unwrap();
    fails_with(
        &["train", "--config", cfg.to_str().unwrap(), "--out", o],
        "ppo.gamma",
    );
    std::fs::write(&cfg, "[ppo]\nlearning_rat = 0.1\n").unwrap();
    fails_with(
        &["train", "--config", cfg.to_str().unwrap(), "--out", o],
        "learning_rat",
    );
    fails_with(&["eval", "--policy", "/no/such/dir"], "/no/such/dir");
    fails_with(
        &["eval", "--policy", dir.path().to_str().unwrap()],
        "policy.json: cannot read",
    );
}

/// The trainer's TensorBoard tags and the metrics.jsonl field each one plots.
const TRAIN_TAGS: &[(&str, &str)] = &[
    ("reward/total", "reward"),
    ("fitness/mean_speed", "mean_speed"),
    ("fitness/success_rate", "success_rate"),
    ("fitness/fall_rate", "fall_rate"),
    ("episode/length_s", "mean_episode_length_s"),
    ("loss/policy", "policy_loss"),
    ("loss/value", "value_loss"),
    ("loss/entropy", "entropy"),
    ("ppo/approx_kl", "approx_kl"),
    ("ppo/kl", "kl"),
    ("ppo/clip_fraction", "clip_fraction"),
    ("ppo/learning_rate", "learning_rate"),
    ("ppo/explained_variance", "explained_variance"),
    ("ppo/action_std", "action_std"),
    ("perf/fps", "fps"),
];

#[test]
fn tensorboard_reads_every_training_metric_at_its_step() {
    let dir = tempfile::tempdir().unwrap();
    let out = train_tiny(dir.path(), &["--reward", "human", "--steps", "3072"]);
    let metrics: Vec<serde_json::Value> = std::fs::read_to_string(out.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(metrics.len(), 48, "3072 steps = 48 iterations of 8 × 8");
    // What each tag must hold, from metrics.jsonl: (step, value) per iteration.
    let mut want: std::collections::BTreeMap<String, Vec<(i64, f32)>> = Default::default();
    for m in &metrics {
        let step = m["env_steps"].as_i64().unwrap();
        let mut fields: Vec<(String, f64)> = TRAIN_TAGS
            .iter()
            .map(|(tag, k)| (tag.to_string(), m[*k].as_f64().unwrap()))
            .collect();
        for (k, v) in m["reward_terms"].as_object().unwrap() {
            fields.push((format!("reward_terms/{k}"), v.as_f64().unwrap()));
        }
        for (tag, v) in fields {
            // TensorBoard keeps scalars as f32; serde_json reads the f64 exactly (float_roundtrip).
            want.entry(tag).or_default().push((step, v as f32));
        }
    }
    assert!(
        want.len() > TRAIN_TAGS.len() + 3,
        "the human reward's terms: {want:?}"
    );
    let runs = common::tensorboard_read(&out);
    let tb = &runs["tb"]["scalars"];
    let got: std::collections::BTreeMap<String, Vec<(i64, f32)>> = tb
        .as_object()
        .unwrap_or_else(|| panic!("no run `tb` in {runs}"))
        .iter()
        .map(|(tag, points)| {
            let p = points
                .as_array()
                .unwrap()
                .iter()
                .map(|p| (p[0].as_i64().unwrap(), p[1].as_f64().unwrap() as f32))
                .collect();
            (tag.clone(), p)
        })
        .collect();
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>()
    );
    for (tag, w) in &want {
        assert_eq!(&got[tag], w, "{tag}");
    }
    // Episodes ended, so the fitness curves carry numbers, not only zeros.
    assert!(want["episode/length_s"].iter().any(|(_, v)| *v > 0.0));
}
