//! The reflection texts: STRIDE's (component statistics with their correlations, the reward's
//! balance, a reading of the policy's behaviour, what the iteration tried, the errors of failed
//! candidates) and Eureka's (its own feedback format), in the form the reflection prompt and the
//! offline proposer read (`component NAME: max X mean Y min Z corr R`, `success_rate V`).

use std::fmt::Write;

use stride_reward::FailureClass;
use stride_rl::fitness::FitnessStats;

use super::TrainingStats;

/// A candidate of the iteration just done that trained, for the reflection: what was tried and
/// how it did, so a search that revises the same reward again knows which directions failed.
#[derive(Debug, Clone)]
pub struct TriedCandidate {
    /// Its id.
    pub id: String,
    /// The reward it revised, if it revised one.
    pub revised: Option<String>,
    /// Its held evaluation.
    pub eval: FitnessStats,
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
    pub class: FailureClass,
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
pub fn reading(eval: &FitnessStats, target_speed: f64, episode_s: f64) -> String {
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
        eval.mean_episode_length_s
    )
}

/// The STRIDE reflection: every component's series with max/mean/min and correlation with
/// success, the task score, success and fall rates, episode lengths, how the reward was split at
/// the end of training, the held evaluation and its reading against the target speed, and the
/// errors of this iteration's failed candidates.
pub fn stride_feedback(
    stats_: &TrainingStats,
    eval: &FitnessStats,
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
    let _ = writeln!(t, "episode_length_s {:.3}", eval.mean_episode_length_s);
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
            let _ = writeln!(t, "- {} ({}): {}", f.id, f.class.name(), msg.trim());
        }
    }
    t
}

/// Eureka's policy feedback: each component's series with max/mean/min, the task score and the
/// episode lengths, nothing else (no correlation, no fall rate, no errors of other candidates).
/// The task score is the task's fitness, forward progress (mean forward speed), as Eureka's own
/// humanoid task scores forward progress; the policy's held score closes it.
pub fn eureka_feedback(stats_: &TrainingStats, eval: &FitnessStats, epoch_freq: u64) -> String {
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
