//! Tests of the reflection's statistics and texts.

use std::path::{Path, PathBuf};

use stride_reward::FailureClass;
use stride_rl::IterationMetrics;
use stride_rl::fitness::FitnessStats;

use super::*;

/// A metrics line as a training writes it.
pub(crate) fn line(
    i: u64,
    speed: f64,
    terms: &[(&str, f64)],
    human_corr: Option<f64>,
) -> IterationMetrics {
    IterationMetrics {
        iteration: i,
        env_steps: 100 * (i + 1),
        reward_terms: terms.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
        fitness: FitnessStats {
            episodes: 4,
            mean_speed: speed,
            success_rate: 0.0,
            fall_rate: 0.5,
            mean_episode_length_s: 2.0 + i as f64,
        },
        human_corr,
        ..IterationMetrics::default()
    }
}

fn metrics(dir: &Path) -> PathBuf {
    let p = dir.join("metrics.jsonl");
    let mut text = String::new();
    for i in 0..5 {
        let speed = 0.1 * i as f64;
        let noise = [0.3, -0.1, 0.2, 0.0, 0.1][i];
        // The last one as the human reward correlates with itself, rounding included.
        let corr = if i == 4 { 1.0000000000000004 } else { 0.5 };
        let m = line(
            i as u64,
            speed,
            &[("speed", speed * 2.0), ("alive", 1.0), ("noise", noise)],
            Some(corr),
        );
        text.push_str(&serde_json::to_string(&m).unwrap());
        text.push('\n');
    }
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn reflection_reads_back_through_the_proposer_parser() {
    let dir = tempfile::tempdir().unwrap();
    let s = TrainingStats::load(&metrics(dir.path())).unwrap();
    assert_eq!(s.iterations.len(), 5);
    assert!((s.mean_human_corr().unwrap() - 0.6).abs() < 1e-9);
    // Task score 0, 0.1, …, 0.4 over five equal iterations: mean 0.2.
    assert!((s.learning_auc().unwrap() - 0.2).abs() < 1e-12);
    // Success is constant, so the correlation falls back to the task score.
    assert!((s.corr_with_success(&s.components["speed"]).unwrap() - 1.0).abs() < 1e-9);
    assert_eq!(s.corr_with_success(&s.components["alive"]), None);
    let eval = FitnessStats {
        episodes: 8,
        mean_speed: 0.4,
        success_rate: 0.125,
        fall_rate: 0.25,
        mean_episode_length_s: 6.0,
    };
    let failed = [FailedCandidate {
        id: "flat/i0/s1a0".into(),
        class: FailureClass::Compile,
        message: "error[E0425]: cannot find value `x`".into(),
    }];
    let text = stride_feedback(&s, &eval, 2, (1.5, 10.0), &[], &failed);
    let (comps, scalars) = stride_llm::parse_feedback(&text);
    assert_eq!(comps.len(), 3);
    let speed = comps.iter().find(|c| c.name == "speed").unwrap();
    assert!((speed.max - 0.8).abs() < 1e-6 && (speed.min - 0.0).abs() < 1e-9);
    assert!((speed.corr.unwrap() - 1.0).abs() < 0.01);
    assert!(
        comps
            .iter()
            .find(|c| c.name == "alive")
            .unwrap()
            .corr
            .is_none()
    );
    assert_eq!(scalars["success_rate"], 0.125);
    assert_eq!(scalars["fall_rate"], 0.25);
    assert!(text.contains("E0425"));
    // Sampled every 2 iterations: 0, 2, 4.
    assert!(
        text.contains("series [0.000e0, 4.000e-1, 8.000e-1]"),
        "{text}"
    );
    let e = eureka_feedback(&s, &eval, 2);
    assert!(!e.contains("corr") && !e.contains("E0425") && !e.contains("fall_rate"));
    assert_eq!(stride_llm::parse_feedback(&e).0.len(), 3);
    // Eureka's task score is forward progress (0, 0.2, 0.4 sampled every 2), not the success
    // rate (all zeros here), and the held score closes the feedback.
    assert!(
        e.contains(
            "task_score (forward progress: mean forward speed, m/s): [0.000e0, 2.000e-1, 4.000e-1]"
        ),
        "{e}"
    );
    assert!(
        e.contains("task_score of the trained policy: 0.4000"),
        "{e}"
    );
}

#[test]
fn the_reflection_says_how_the_reward_was_split_and_what_the_policy_does() {
    let dir = tempfile::tempdir().unwrap();
    let s = TrainingStats::load(&metrics(dir.path())).unwrap();
    // The last tenth of 5 iterations is the last one: speed 0.8, alive 1.0, noise 0.1.
    let b = balance(&s);
    let names: Vec<&str> = b.iter().map(|(k, _, _)| *k).collect();
    assert_eq!(names, ["alive", "speed", "noise"]);
    assert!((b[0].2 - 1.0 / 1.9).abs() < 1e-12 && (b[2].2 - 0.1 / 1.9).abs() < 1e-12);
    let eval = |v: f64, success: f64, falls: f64| FitnessStats {
        episodes: 32,
        mean_speed: v,
        success_rate: success,
        fall_rate: falls,
        mean_episode_length_s: 10.0 * (1.0 - falls),
    };
    for (e, what) in [
        (eval(0.01, 0.0, 0.0), "stands or shuffles in place"),
        (eval(0.05, 0.0, 0.9), "falls before it gets going"),
        (eval(0.6, 0.0, 0.97), "moves forward but falls"),
        (eval(0.9, 0.0, 0.1), "moves forward and mostly stays up"),
        (eval(1.6, 0.25, 0.0), "reaches the target in 25 %"),
    ] {
        let r = reading(&e, 1.5, 10.0);
        assert!(
            r.starts_with("reading: the policy ") && r.contains(what),
            "{r}"
        );
    }
    let r = reading(&eval(0.6, 0.0, 0.97), 1.5, 10.0);
    assert!(
        r.contains("0.600 m/s (40 % of the 1.5 m/s target), falls 97 %"),
        "{r}"
    );
    let tried = [TriedCandidate {
        id: "flat/i1/s0a0".into(),
        revised: Some("flat/i0/s2a0".into()),
        eval: eval(0.684, 0.0, 0.03),
        analysis: analysis_excerpt(
            "The robot   stands.\nI double the speed term.\n\n```rust\nfn compute_reward() {}\n```",
        ),
    }];
    let text = stride_feedback(&s, &eval(0.01, 0.0, 0.0), 2, (1.5, 10.0), &tried, &[]);
    assert!(
        text.contains("- flat/i1/s0a0, a revision of flat/i0/s2a0: mean speed 0.684 m/s, falls 3 %, success 0 %. Its analysis: The robot stands. I double the speed term.\n"),
        "{text}"
    );
    let long = analysis_excerpt(&"é".repeat(1000));
    assert_eq!(long.chars().count(), TRIED_ANALYSIS_CHARS + 1);
    assert!(
        text.contains("alive 53 % (1.00e0), speed 42 % (8.00e-1), noise 5 % (1.00e-1)"),
        "{text}"
    );
    assert!(text.contains("reading: the policy stands"), "{text}");
    // Eureka's feedback stays as Eureka's is.
    let e = eureka_feedback(&s, &eval(0.01, 0.0, 0.0), 2);
    assert!(
        !e.contains("reading:") && !e.contains("reward split"),
        "{e}"
    );
}

#[test]
fn implausible_training_logs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("metrics.jsonl");
    for (field, value) in [
        ("mean_speed", 99.0),
        ("success_rate", 1.5),
        ("human_corr", 1.01),
    ] {
        let mut line = serde_json::to_value(line(0, 0.5, &[("a", 1.0)], None)).unwrap();
        line[field] = serde_json::json!(value);
        std::fs::write(&p, format!("{line}\n")).unwrap();
        let e = TrainingStats::load(&p).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("not plausible"), "{e}");
    }
    // A line without a field the trainer writes is refused, not read as 0.
    let mut short = serde_json::to_value(line(0, 0.5, &[("a", 1.0)], None)).unwrap();
    short.as_object_mut().unwrap().remove("fall_rate");
    std::fs::write(&p, format!("{short}\n")).unwrap();
    let e = TrainingStats::load(&p).unwrap_err().to_string();
    assert!(e.contains("fall_rate") && e.contains("line 1"), "{e}");
}

#[test]
fn pearson_is_exact_on_lines_and_undefined_on_constants() {
    assert!((pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).unwrap() - 1.0).abs() < 1e-12);
    assert!((pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
    assert_eq!(pearson(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
    assert_eq!(pearson(&[1.0, 2.0], &[1.0, 2.0]), None);
}
