//! The reflection text: what training with a reward did, read from its `metrics.jsonl` (the
//! source of truth of every training), in the form the reflection prompt and the offline proposer
//! read (`component NAME: max X mean Y min Z corr R`, `success_rate V`, `fall_rate V`).

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{SearchError, io};

/// Largest `metrics.jsonl` the orchestrator reads (a 4 M-step training writes about 2 MB).
pub const MAX_METRICS_BYTES: u64 = 256 << 20;

/// One line of metrics.jsonl, the fields the reflection uses.
#[derive(Debug, Deserialize)]
struct Line {
    iteration: u64,
    env_steps: u64,
    #[serde(default)]
    reward_terms: BTreeMap<String, f64>,
    #[serde(default)]
    episodes: usize,
    #[serde(default)]
    mean_speed: f64,
    #[serde(default)]
    success_rate: f64,
    #[serde(default)]
    fall_rate: f64,
    #[serde(default)]
    mean_episode_length_s: f64,
    #[serde(default)]
    human_corr: Option<f64>,
}

impl Line {
    /// Why this line cannot come from a real training, if it cannot: the worker that wrote it ran
    /// candidate code, so every number is checked for finiteness and range.
    fn implausible(&self) -> Option<String> {
        let bad = |what: &str, v: f64| Some(format!("{what} = {v} is not plausible"));
        if !(self.mean_speed.is_finite() && self.mean_speed.abs() <= MAX_PLAUSIBLE_SPEED) {
            return bad("mean_speed", self.mean_speed);
        }
        for (what, v) in [
            ("success_rate", self.success_rate),
            ("fall_rate", self.fall_rate),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(what, v);
            }
        }
        if !(self.mean_episode_length_s.is_finite() && self.mean_episode_length_s >= 0.0) {
            return bad("mean_episode_length_s", self.mean_episode_length_s);
        }
        // A correlation is within [-1, 1] up to rounding (the human reward against itself gives
        // 1.0000000000000004).
        if let Some(c) = self.human_corr
            && !(c.is_finite() && c.abs() <= 1.0 + 1e-9)
        {
            return bad("human_corr", c);
        }
        self.reward_terms
            .iter()
            .find(|(_, v)| !v.is_finite())
            .map(|(k, v)| format!("reward term {k} = {v} is not finite"))
    }
}

/// Fastest forward speed a training log may report \[m/s\]: a humanoid of this size does not
/// exceed 12 m/s; anything beyond is a forged or broken log.
pub const MAX_PLAUSIBLE_SPEED: f64 = 12.0;

/// Per-iteration series of one training.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainingStats {
    /// Training iterations.
    pub iterations: Vec<u64>,
    /// Environment steps at the end.
    pub env_steps: u64,
    /// Mean per-step value of each reward component, per iteration.
    pub components: BTreeMap<String, Vec<f64>>,
    /// Whether any episode ended in the iteration (the episode statistics are empty otherwise).
    pub has_episodes: Vec<bool>,
    /// Task score (mean forward speed of the iteration's finished episodes) \[m/s\].
    pub task_score: Vec<f64>,
    /// Success rate of the iteration's finished episodes.
    pub success: Vec<f64>,
    /// Fall rate of the iteration's finished episodes.
    pub falls: Vec<f64>,
    /// Mean length of the iteration's finished episodes \[s\].
    pub episode_length: Vec<f64>,
    /// Correlation with the human reward, per iteration (when it was measured).
    pub human_corr: Vec<f64>,
}

impl TrainingStats {
    /// Reads a training's metrics.jsonl.
    pub fn load(path: &Path) -> Result<TrainingStats, SearchError> {
        // Written by a worker that ran candidate code: bounded before it is read.
        let size = std::fs::metadata(path).map_err(io(path))?.len();
        if size > MAX_METRICS_BYTES {
            return Err(SearchError::Io {
                path: path.to_path_buf(),
                reason: format!(
                    "{size} bytes, more than the {MAX_METRICS_BYTES} a training log may have"
                ),
            });
        }
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let mut s = TrainingStats::default();
        for (n, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let l: Line = serde_json::from_str(line).map_err(|e| SearchError::Io {
                path: path.to_path_buf(),
                reason: format!("line {}: {e}", n + 1),
            })?;
            if let Some(why) = l.implausible() {
                return Err(SearchError::Io {
                    path: path.to_path_buf(),
                    reason: format!("line {}: {why}", n + 1),
                });
            }
            let k = s.iterations.len();
            for (name, v) in &l.reward_terms {
                let series = s.components.entry(name.clone()).or_default();
                series.resize(k, 0.0);
                series.push(*v);
            }
            s.iterations.push(l.iteration);
            s.env_steps = l.env_steps;
            s.has_episodes.push(l.episodes > 0);
            s.task_score.push(l.mean_speed);
            s.success.push(l.success_rate);
            s.falls.push(l.fall_rate);
            s.episode_length.push(l.mean_episode_length_s);
            s.human_corr.extend(l.human_corr);
        }
        let n = s.iterations.len();
        s.components.values_mut().for_each(|v| v.resize(n, 0.0));
        Ok(s)
    }

    /// Area under the learning curve, normalised by its length: the training task score averaged
    /// over iterations (each is the same number of steps), an iteration without finished
    /// episodes counting the last value seen (0 before the first) \[m/s\].
    pub fn learning_auc(&self) -> Option<f64> {
        if self.iterations.is_empty() {
            return None;
        }
        let mut last = 0.0;
        let mut sum = 0.0;
        for (v, has) in self.task_score.iter().zip(&self.has_episodes) {
            if *has {
                last = *v;
            }
            sum += last;
        }
        Some(sum / self.iterations.len() as f64)
    }

    /// Mean correlation with the human reward over training.
    pub fn mean_human_corr(&self) -> Option<f64> {
        (!self.human_corr.is_empty())
            .then(|| self.human_corr.iter().sum::<f64>() / self.human_corr.len() as f64)
    }

    /// Correlation of `series` with success over the iterations that had episodes; with the task
    /// score while the success rate stays constant (tiny budgets rarely see any success).
    pub fn corr_with_success(&self, series: &[f64]) -> Option<f64> {
        let keep = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .zip(&self.has_episodes)
                .filter(|(_, h)| **h)
                .map(|(x, _)| *x)
                .collect()
        };
        let x = keep(series);
        pearson(&x, &keep(&self.success)).or_else(|| pearson(&x, &keep(&self.task_score)))
    }
}

impl TrainingStats {
    /// Of `checkpoints` (iterations done, file), the one whose preceding `window` iterations had
    /// the highest mean task score on their training episodes (later wins ties). Only training
    /// data choose; the held evaluation then scores the choice.
    pub fn best_checkpoint<'c>(
        &self,
        checkpoints: &'c [(u64, PathBuf)],
        window: u64,
    ) -> Option<&'c (u64, PathBuf)> {
        let score = |n: u64| {
            let lo = n.saturating_sub(window);
            let v: Vec<f64> = self
                .iterations
                .iter()
                .zip(&self.has_episodes)
                .zip(&self.task_score)
                .filter(|((i, h), _)| **h && **i >= lo && **i < n)
                .map(|(_, s)| *s)
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let mut best: Option<(&(u64, PathBuf), f64)> = None;
        for c in checkpoints {
            if let Some(s) = score(c.0)
                && best.is_none_or(|(_, b)| s >= b)
            {
                best = Some((c, s));
            }
        }
        best.map(|(c, _)| c).or(checkpoints.last())
    }
}

/// Pearson correlation; `None` when either side is constant or there are fewer than 3 points.
pub fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len().min(y.len());
    if n < 3 {
        return None;
    }
    let (mx, my) = (
        x[..n].iter().sum::<f64>() / n as f64,
        y[..n].iter().sum::<f64>() / n as f64,
    );
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (dx, dy) = (x[i] - mx, y[i] - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    let r = sxy / (sxx * syy).sqrt();
    (sxx > 1e-18 && syy > 1e-18 && r.is_finite()).then_some(r)
}

/// Held-out evaluation of the trained policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// Episodes.
    pub episodes: usize,
    /// Mean forward speed \[m/s\] (the fitness).
    pub mean_speed: f64,
    /// Success rate.
    pub success_rate: f64,
    /// Fall rate.
    pub fall_rate: f64,
    /// Mean episode length \[s\].
    pub episode_length_s: f64,
}

/// A candidate of the iteration just done that trained, for the reflection: what was tried and
/// how it did, so a search that revises the same reward again knows which directions failed.
#[derive(Debug, Clone)]
pub struct TriedCandidate {
    /// Its id.
    pub id: String,
    /// The reward it revised, if it revised one.
    pub revised: Option<String>,
    /// Its held evaluation.
    pub eval: Evaluation,
    /// The start of its reply's analysis (the text before the code).
    pub analysis: String,
}

/// Longest excerpt of a tried candidate's analysis in the reflection \[chars\].
pub const TRIED_ANALYSIS_CHARS: usize = 400;

/// The text of a reply before its first code fence, cut to [`TRIED_ANALYSIS_CHARS`] on one line.
pub fn analysis_excerpt(reply: &str) -> String {
    let before = reply.split("```").next().unwrap_or("");
    let flat: String = before.split_whitespace().collect::<Vec<_>>().join(" ");
    match flat.char_indices().nth(TRIED_ANALYSIS_CHARS) {
        Some((i, _)) => format!("{}…", &flat[..i]),
        None => flat,
    }
}

/// A candidate that failed, for the reflection.
#[derive(Debug, Clone)]
pub struct FailedCandidate {
    /// Its id.
    pub id: String,
    /// Failure class.
    pub class: String,
    /// The message.
    pub message: String,
}

fn sampled(v: &[f64], every: usize) -> Vec<f64> {
    let every = every.max(1);
    let mut out: Vec<f64> = v.iter().step_by(every).copied().collect();
    if !v.is_empty() && !(v.len() - 1).is_multiple_of(every) {
        out.push(v[v.len() - 1]);
    }
    out
}

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.3e}")).collect();
    format!("[{}]", items.join(", "))
}

fn stats(v: &[f64]) -> (f64, f64, f64) {
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    (max, mean, min)
}

/// Each component's mean per step over the last tenth of training and its share of the summed
/// magnitudes, largest share first: how the reward was split once the policy had settled.
pub fn balance(stats_: &TrainingStats) -> Vec<(&str, f64, f64)> {
    let n = stats_.iterations.len();
    if n == 0 {
        return Vec::new();
    }
    let tail = (n / 10).max(1);
    let means: Vec<(&str, f64)> = stats_
        .components
        .iter()
        .map(|(k, v)| (k.as_str(), v[n - tail..].iter().sum::<f64>() / tail as f64))
        .collect();
    let total: f64 = means.iter().map(|(_, m)| m.abs()).sum();
    let mut out: Vec<(&str, f64, f64)> = means
        .into_iter()
        .map(|(k, m)| (k, m, if total > 0.0 { m.abs() / total } else { 0.0 }))
        .collect();
    out.sort_by(|a, b| b.2.total_cmp(&a.2).then(a.0.cmp(b.0)));
    out
}

/// What the held evaluation says the policy does, in one sentence: stands, falls before it
/// moves, moves but falls, or moves without falling; against the task's target speed.
pub fn reading(eval: &Evaluation, target_speed: f64, episode_s: f64) -> String {
    let (v, falls) = (eval.mean_speed, 100.0 * eval.fall_rate);
    let of_target = if target_speed > 0.0 {
        format!(
            " ({:.0} % of the {target_speed} m/s target)",
            100.0 * v / target_speed
        )
    } else {
        String::new()
    };
    let what = if eval.success_rate > 0.0 {
        format!(
            "the policy reaches the target in {:.0} % of the held episodes",
            100.0 * eval.success_rate
        )
    } else if v < 0.15 * target_speed.max(0.5) && falls < 50.0 {
        "the policy stands or shuffles in place: it survives but does not go forward".to_string()
    } else if v < 0.15 * target_speed.max(0.5) {
        "the policy falls before it gets going".to_string()
    } else if falls >= 50.0 {
        "the policy moves forward but falls in most held episodes".to_string()
    } else {
        "the policy moves forward and mostly stays up, below the target speed".to_string()
    };
    format!(
        "reading: {what}; mean forward speed {v:.3} m/s{of_target}, falls {falls:.0} %, episodes last {:.1} s of {episode_s} s.",
        eval.episode_length_s
    )
}

/// The STRIDE reflection: every component's series with max/mean/min and correlation with
/// success, the task score, success and fall rates, episode lengths, how the reward was split at
/// the end of training, the held evaluation and its reading against the target speed, and the
/// errors of this iteration's failed candidates.
pub fn stride_feedback(
    stats_: &TrainingStats,
    eval: &Evaluation,
    epoch_freq: u64,
    target: (f64, f64),
    tried: &[TriedCandidate],
    failed: &[FailedCandidate],
) -> String {
    let mut t = String::new();
    let every = epoch_freq as usize;
    let _ = writeln!(
        t,
        "Training ran {} PPO iterations ({} environment steps). Each series below is sampled every {} iterations; component values are per-step means. `corr` is the component's correlation with the success rate over training (with the task score while the success rate stays constant).",
        stats_.iterations.len(),
        stats_.env_steps,
        every
    );
    for (name, series) in &stats_.components {
        let (max, mean, min) = stats(series);
        let corr = stats_
            .corr_with_success(series)
            .map_or("n/a".to_string(), |r| format!("{r:.2}"));
        let _ = writeln!(
            t,
            "component {name}: max {max:.3e} mean {mean:.3e} min {min:.3e} corr {corr}"
        );
        let _ = writeln!(t, "  series {}", list(&sampled(series, every)));
    }
    let _ = writeln!(
        t,
        "task_score (mean forward speed during training, m/s): {}",
        list(&sampled(&stats_.task_score, every))
    );
    let _ = writeln!(
        t,
        "training success rate: {}",
        list(&sampled(&stats_.success, every))
    );
    let _ = writeln!(
        t,
        "episode length (s): {}",
        list(&sampled(&stats_.episode_length, every))
    );
    let split: Vec<String> = balance(stats_)
        .iter()
        .map(|(k, m, share)| format!("{k} {:.0} % ({m:.2e})", 100.0 * share))
        .collect();
    let _ = writeln!(
        t,
        "reward split over the last tenth of training (share of the summed magnitudes, mean per step): {}",
        split.join(", ")
    );
    let _ = writeln!(
        t,
        "Held evaluation of the final policy on {} episodes:",
        eval.episodes
    );
    let _ = writeln!(t, "mean_speed {:.4}", eval.mean_speed);
    let _ = writeln!(t, "success_rate {:.4}", eval.success_rate);
    let _ = writeln!(t, "fall_rate {:.4}", eval.fall_rate);
    let _ = writeln!(t, "episode_length_s {:.3}", eval.episode_length_s);
    let _ = writeln!(t, "{}", reading(eval, target.0, target.1));
    if !tried.is_empty() {
        let _ = writeln!(
            t,
            "Candidates of this iteration that trained (what was tried, and how it did on the held episodes):"
        );
        for c in tried {
            let revised = c
                .revised
                .as_ref()
                .map_or(String::new(), |r| format!(", a revision of {r}"));
            let _ = writeln!(
                t,
                "- {}{revised}: mean speed {:.3} m/s, falls {:.0} %, success {:.0} %. Its analysis: {}",
                c.id,
                c.eval.mean_speed,
                100.0 * c.eval.fall_rate,
                100.0 * c.eval.success_rate,
                c.analysis
            );
        }
    }
    if !failed.is_empty() {
        let _ = writeln!(
            t,
            "Candidates of this iteration that failed (avoid these mistakes):"
        );
        for f in failed {
            let msg: String = f.message.chars().take(600).collect();
            let _ = writeln!(t, "- {} ({}): {}", f.id, f.class, msg.trim());
        }
    }
    t
}

/// Eureka's policy feedback: each component's series with max/mean/min, the task score and the
/// episode lengths, nothing else (no correlation, no fall rate, no errors of other candidates).
/// The task score is the task's fitness, forward progress (mean forward speed), as Eureka's own
/// humanoid task scores forward progress; the policy's held score closes it.
pub fn eureka_feedback(stats_: &TrainingStats, eval: &Evaluation, epoch_freq: u64) -> String {
    let mut t = String::new();
    let every = epoch_freq as usize;
    let _ = writeln!(
        t,
        "We trained a policy with the reward function above and logged each reward component and the global policy metrics every {every} iterations, with the maximum, mean and minimum seen:"
    );
    for (name, series) in &stats_.components {
        let (max, mean, min) = stats(series);
        let _ = writeln!(
            t,
            "component {name}: max {max:.3e} mean {mean:.3e} min {min:.3e}"
        );
        let _ = writeln!(t, "  series {}", list(&sampled(series, every)));
    }
    let (max, mean, min) = stats(&stats_.task_score);
    let _ = writeln!(
        t,
        "task_score (forward progress: mean forward speed, m/s): {} max {max:.3} mean {mean:.3} min {min:.3}",
        list(&sampled(&stats_.task_score, every))
    );
    let (max, mean, min) = stats(&stats_.episode_length);
    let _ = writeln!(
        t,
        "episode_lengths (s): {} max {max:.3} mean {mean:.3} min {min:.3}",
        list(&sampled(&stats_.episode_length, every))
    );
    let _ = writeln!(
        t,
        "task_score of the trained policy: {:.4}",
        eval.mean_speed
    );
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metrics(dir: &Path) -> std::path::PathBuf {
        let p = dir.join("metrics.jsonl");
        let mut text = String::new();
        for i in 0..5 {
            let speed = 0.1 * i as f64;
            let noise = [0.3, -0.1, 0.2, 0.0, 0.1][i];
            text.push_str(
                &serde_json::json!({
                    "iteration": i, "env_steps": 100 * (i + 1), "episodes": 4,
                    "reward_terms": {"speed": speed * 2.0, "alive": 1.0, "noise": noise},
                    "mean_speed": speed, "success_rate": 0.0, "fall_rate": 0.5,
                    "mean_episode_length_s": 2.0 + i as f64,
                    // The last one as the human reward correlates with itself, rounding included.
                    "human_corr": if i == 4 { 1.0000000000000004 } else { 0.5 }
                })
                .to_string(),
            );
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
        let eval = Evaluation {
            episodes: 8,
            mean_speed: 0.4,
            success_rate: 0.125,
            fall_rate: 0.25,
            episode_length_s: 6.0,
        };
        let failed = [FailedCandidate {
            id: "flat/i0/s1a0".into(),
            class: "compile".into(),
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
            e.contains("task_score (forward progress: mean forward speed, m/s): [0.000e0, 2.000e-1, 4.000e-1]"),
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
        let eval = |v: f64, success: f64, falls: f64| Evaluation {
            episodes: 32,
            mean_speed: v,
            success_rate: success,
            fall_rate: falls,
            episode_length_s: 10.0 * (1.0 - falls),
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
            let mut line = serde_json::json!({
                "iteration": 0, "env_steps": 3072, "episodes": 4, "reward_terms": {"a": 1.0},
                "mean_speed": 0.5, "success_rate": 0.0, "fall_rate": 0.0,
                "mean_episode_length_s": 2.0,
            });
            line[field] = serde_json::json!(value);
            std::fs::write(&p, format!("{line}\n")).unwrap();
            let e = TrainingStats::load(&p).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("not plausible"), "{e}");
        }
    }

    #[test]
    fn checkpoint_choice_uses_the_training_window_before_it() {
        let dir = tempfile::tempdir().unwrap();
        let s = TrainingStats::load(&metrics(dir.path())).unwrap();
        // Task score rises 0.0, 0.1, ..., 0.4: the latest window wins.
        let cps: Vec<(u64, PathBuf)> = [2u64, 4, 5]
            .iter()
            .map(|&n| (n, PathBuf::from(format!("c{n}"))))
            .collect();
        assert_eq!(s.best_checkpoint(&cps, 2).unwrap().0, 5);
        let mut falling = s.clone();
        falling.task_score.reverse();
        assert_eq!(falling.best_checkpoint(&cps, 2).unwrap().0, 2);
        assert!(s.best_checkpoint(&[], 2).is_none());
    }

    #[test]
    fn pearson_is_exact_on_lines_and_undefined_on_constants() {
        assert!((pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(pearson(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
        assert_eq!(pearson(&[1.0, 2.0], &[1.0, 2.0]), None);
    }
}
