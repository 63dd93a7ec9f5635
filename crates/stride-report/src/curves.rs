//! The series a report plots, read from a training's `metrics.jsonl`: the learning curve, every
//! reward component and the curriculum (command range and terrain level), each against
//! environment steps.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use stride_search::feedback::MAX_METRICS_BYTES;

use crate::RunReportError;

/// The fields of one metrics.jsonl line (`stride_rl::IterationMetrics`) the report plots. Every one
/// is required: a field the trainer renamed is an error naming the line, never a silent 0. A term
/// may be `null` (serde_json's spelling of a non-finite mean), which plots no point.
#[derive(Debug, Deserialize)]
struct Line {
    env_steps: u64,
    reward_terms: BTreeMap<String, Option<f64>>,
    episodes: usize,
    mean_speed: f64,
    command_max: f64,
    terrain_level: f64,
}

/// A training's series against environment steps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Curves {
    /// Learning curve: mean forward speed of the episodes that ended in an iteration \[m/s\];
    /// iterations in which no episode ended have no point.
    pub fitness: Vec<(f64, f64)>,
    /// Mean per-step value of each reward component.
    pub terms: BTreeMap<String, Vec<(f64, f64)>>,
    /// Upper end of the forward command range \[m/s\].
    pub command_max: Vec<(f64, f64)>,
    /// Mean terrain level of the environments.
    pub terrain_level: Vec<(f64, f64)>,
}

impl Curves {
    /// Reads `path`; a missing file is an empty set of curves (a candidate that never trained).
    /// The file was written by a worker that ran candidate code: its size is bounded and only
    /// finite numbers are kept.
    pub fn load(path: &Path) -> Result<Curves, RunReportError> {
        let meta = match std::fs::metadata(path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Curves::default()),
            Err(e) => return Err(RunReportError::io(path, e)),
        };
        if meta.len() > MAX_METRICS_BYTES {
            return Err(RunReportError::Run {
                path: path.to_path_buf(),
                reason: format!("{} bytes, more than a training log may have", meta.len()),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|e| RunReportError::io(path, e))?;
        let mut c = Curves::default();
        for (n, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let l: Line = serde_json::from_str(line).map_err(|e| RunReportError::Run {
                path: path.to_path_buf(),
                reason: format!("line {}: {e}", n + 1),
            })?;
            let x = l.env_steps as f64;
            let push = |series: &mut Vec<(f64, f64)>, y: f64| {
                if y.is_finite() {
                    series.push((x, y));
                }
            };
            if l.episodes > 0 {
                push(&mut c.fitness, l.mean_speed);
            }
            for (name, v) in l.reward_terms {
                let series = c.terms.entry(name).or_default();
                if let Some(v) = v {
                    push(series, v);
                }
            }
            push(&mut c.command_max, l.command_max);
            push(&mut c.terrain_level, l.terrain_level);
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_follow_the_lines_and_skip_iterations_without_episodes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("metrics.jsonl");
        std::fs::write(
            &p,
            concat!(
                r#"{"env_steps":64,"reward_terms":{"a":1.5,"b":-2},"episodes":0,"mean_speed":0,"command_max":1,"terrain_level":0}"#,
                "\n",
                r#"{"env_steps":128,"reward_terms":{"a":2.5},"episodes":3,"mean_speed":0.75,"command_max":1.5,"terrain_level":0.25}"#,
                "\n"
            ),
        )
        .unwrap();
        let c = Curves::load(&p).unwrap();
        assert_eq!(c.fitness, vec![(128.0, 0.75)]);
        assert_eq!(c.terms["a"], vec![(64.0, 1.5), (128.0, 2.5)]);
        assert_eq!(c.terms["b"], vec![(64.0, -2.0)]);
        assert_eq!(c.command_max, vec![(64.0, 1.0), (128.0, 1.5)]);
        assert_eq!(c.terrain_level, vec![(64.0, 0.0), (128.0, 0.25)]);
        assert_eq!(
            Curves::load(&dir.path().join("none.jsonl")).unwrap(),
            Curves::default()
        );
        std::fs::write(&p, "{\"env_steps\": \"many\"}\n").unwrap();
        let e = Curves::load(&p).unwrap_err().to_string();
        assert!(e.contains("metrics.jsonl") && e.contains("line 1"), "{e}");
        // A renamed field is an error, not a curve of zeros.
        std::fs::write(
            &p,
            r#"{"env_steps":64,"reward_terms":{},"episodes":1,"speed":0.5,"command_max":1,"terrain_level":0}"#,
        )
        .unwrap();
        let e = Curves::load(&p).unwrap_err().to_string();
        assert!(e.contains("mean_speed"), "{e}");
    }
}
