//! What a training writes as it goes: `metrics.jsonl` (one [`IterationMetrics`] per line, the
//! source of truth every reader parses back with the same type), TensorBoard event files, and
//! the same line on stdout, which an orchestrator reads for its progress.

mod jsonl;
mod tensorboard;

use std::path::{Path, PathBuf};

pub use jsonl::JsonlWriter;
pub use tensorboard::{EventWriter, masked_crc};

use crate::train::{IterationMetrics, TrainObserver};

/// The metrics file inside a training's output folder.
pub const METRICS_FILE: &str = "metrics.jsonl";

/// A log file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct LogError {
    /// The file.
    pub path: PathBuf,
    /// What the OS said.
    pub source: std::io::Error,
}

impl LogError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> LogError {
        LogError {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// The logs of one training: `out/metrics.jsonl`, `out/tb/`, and each line echoed on stdout
/// when `echo` is set (a worker's progress channel to its orchestrator).
pub struct TrainLogs {
    /// metrics.jsonl
    pub metrics: JsonlWriter,
    /// TensorBoard events.
    pub tb: EventWriter,
    /// Whether each line is also printed on stdout.
    pub echo: bool,
}

impl TrainLogs {
    /// Opens `out/metrics.jsonl` (appending) and a new event file in `out/tb/`.
    pub fn open(out: &Path, echo: bool) -> Result<TrainLogs, LogError> {
        Ok(TrainLogs {
            metrics: JsonlWriter::append(&out.join(METRICS_FILE))?,
            tb: EventWriter::create(&out.join("tb"))?,
            echo,
        })
    }
}

impl TrainObserver for TrainLogs {
    fn on_iteration(&mut self, m: &IterationMetrics) -> Result<(), String> {
        self.metrics.write(m).map_err(|e| e.to_string())?;
        let step = m.env_steps as i64;
        let f = &m.fitness;
        let u = &m.update;
        let mut scalars = vec![
            ("reward/total", m.reward),
            ("fitness/mean_speed", f.mean_speed),
            ("fitness/success_rate", f.success_rate),
            ("fitness/fall_rate", f.fall_rate),
            ("episode/length_s", f.mean_episode_length_s),
            ("loss/policy", u.loss.policy_loss),
            ("loss/value", u.loss.value_loss),
            ("loss/entropy", u.loss.entropy),
            ("ppo/approx_kl", u.loss.approx_kl),
            ("ppo/kl", u.loss.kl),
            ("ppo/clip_fraction", u.loss.clip_fraction),
            ("ppo/learning_rate", u.learning_rate),
            ("ppo/explained_variance", u.explained_variance),
            ("ppo/action_std", u.action_std),
            ("perf/fps", m.fps),
        ];
        let terms: Vec<(String, f64)> = m
            .reward_terms
            .iter()
            .map(|(k, v)| (format!("reward_terms/{k}"), *v))
            .collect();
        scalars.extend(terms.iter().map(|(k, v)| (k.as_str(), *v)));
        for (tag, v) in scalars {
            self.tb.scalar(tag, step, v).map_err(|e| e.to_string())?;
        }
        self.tb.flush().map_err(|e| e.to_string())?;
        if self.echo {
            println!("{}", serde_json::to_string(m).map_err(|e| e.to_string())?);
        }
        Ok(())
    }
}
