//! The series a report plots, read from a training's `metrics.jsonl`: the learning curve, every
//! reward component and the curriculum (command range and terrain level), each against
//! environment steps.

use std::collections::BTreeMap;
use std::path::Path;

use stride_rl::IterationMetrics;
use stride_search::feedback::MAX_METRICS_BYTES;

use crate::RunReportError;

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
            // The trainer's own type: a field it renamed is an error naming the line, never a
            // silent 0.
            let l: IterationMetrics =
                serde_json::from_str(line).map_err(|e| RunReportError::Run {
                    path: path.to_path_buf(),
                    reason: format!("line {}: {e}", n + 1),
                })?;
            let x = l.env_steps as f64;
            let push = |series: &mut Vec<(f64, f64)>, y: f64| {
                if y.is_finite() {
                    series.push((x, y));
                }
            };
            if l.fitness.episodes > 0 {
                push(&mut c.fitness, l.fitness.mean_speed);
            }
            for (name, v) in l.reward_terms {
                // A non-finite term (read as NaN) plots no point.
                push(c.terms.entry(name).or_default(), v);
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

    fn line(steps: u64, terms: &str, episodes: usize, speed: f64, cmd: f64, level: f64) -> String {
        let m = IterationMetrics {
            env_steps: steps,
            fitness: stride_rl::fitness::FitnessStats {
                episodes,
                mean_speed: speed,
                ..Default::default()
            },
            command_max: cmd,
            terrain_level: level,
            ..IterationMetrics::default()
        };
        let mut v = serde_json::to_value(&m).unwrap();
        v["reward_terms"] = serde_json::from_str(terms).unwrap();
        v.to_string()
    }

    #[test]
    fn series_follow_the_lines_and_skip_iterations_without_episodes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("metrics.jsonl");
        let text = [
            line(64, r#"{"a":1.5,"b":-2,"c":null}"#, 0, 0.0, 1.0, 0.0),
            line(128, r#"{"a":2.5}"#, 3, 0.75, 1.5, 0.25),
        ]
        .join("\n");
        std::fs::write(&p, text).unwrap();
        let c = Curves::load(&p).unwrap();
        assert_eq!(c.fitness, vec![(128.0, 0.75)]);
        assert_eq!(c.terms["a"], vec![(64.0, 1.5), (128.0, 2.5)]);
        assert_eq!(c.terms["b"], vec![(64.0, -2.0)]);
        assert!(c.terms["c"].is_empty());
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
        let renamed = line(64, "{}", 1, 0.5, 1.0, 0.0).replace("mean_speed", "speed");
        std::fs::write(&p, renamed).unwrap();
        let e = Curves::load(&p).unwrap_err().to_string();
        assert!(e.contains("mean_speed"), "{e}");
    }
}
