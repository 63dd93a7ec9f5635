//! A training's statistics, read from its `metrics.jsonl` with the trainer's own
//! [`IterationMetrics`] (a renamed field is an error, never a silent 0), bounded and checked for
//! plausibility because a worker that ran candidate code wrote it.

use std::collections::BTreeMap;
use std::path::Path;

use stride_rl::IterationMetrics;

use crate::error::{SearchError, io};

/// Largest `metrics.jsonl` the orchestrator reads (a 4 M-step training writes about 2 MB).
pub const MAX_METRICS_BYTES: u64 = 256 << 20;

/// Why a metrics line cannot come from a real training, if it cannot: the worker that wrote it
/// ran candidate code, so every number is checked for finiteness and range.
fn implausible(m: &IterationMetrics) -> Option<String> {
    let bad = |what: &str, v: f64| Some(format!("{what} = {v} is not plausible"));
    let f = &m.fitness;
    if !(f.mean_speed.is_finite() && f.mean_speed.abs() <= MAX_PLAUSIBLE_SPEED) {
        return bad("mean_speed", f.mean_speed);
    }
    for (what, v) in [("success_rate", f.success_rate), ("fall_rate", f.fall_rate)] {
        if !(0.0..=1.0).contains(&v) {
            return bad(what, v);
        }
    }
    if !(f.mean_episode_length_s.is_finite() && f.mean_episode_length_s >= 0.0) {
        return bad("mean_episode_length_s", f.mean_episode_length_s);
    }
    // A correlation is within [-1, 1] up to rounding (the human reward against itself gives
    // 1.0000000000000004).
    if let Some(c) = m.human_corr
        && !(c.is_finite() && c.abs() <= 1.0 + 1e-9)
    {
        return bad("human_corr", c);
    }
    m.reward_terms
        .iter()
        .find(|(_, v)| !v.is_finite())
        .map(|(k, v)| format!("reward term {k} = {v} is not finite"))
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
            let l: IterationMetrics = serde_json::from_str(line).map_err(|e| SearchError::Io {
                path: path.to_path_buf(),
                reason: format!("line {}: {e}", n + 1),
            })?;
            if let Some(why) = implausible(&l) {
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
            s.has_episodes.push(l.fitness.episodes > 0);
            s.task_score.push(l.fitness.mean_speed);
            s.success.push(l.fitness.success_rate);
            s.falls.push(l.fitness.fall_rate);
            s.episode_length.push(l.fitness.mean_episode_length_s);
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
