//! Task files (`tasks/*.toml`): what the robot should learn and how success is measured.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::LlmError;

/// A task as written in its TOML file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Short name.
    pub name: String,
    /// What to learn, for the LLM.
    pub description: String,
    /// Terrains the task is evaluated on (`flat`, `wave`, `random-uniform`).
    pub terrains: Vec<String>,
    /// Evaluation episode length \[s\].
    pub episode_length_s: f64,
    /// Forward speed command given to the policy \[m/s\].
    pub command_speed: f64,
    /// Success: mean forward speed over an evaluation episode without a fall \[m/s\].
    pub target_speed: f64,
}

impl Task {
    /// Reads and checks a task file.
    pub fn load(path: &Path) -> Result<Task, LlmError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| LlmError::Config(format!("{}: cannot read: {e}", path.display())))?;
        Task::parse(&text, &path.display().to_string())
    }

    /// The shipped tasks by name (`walk`, `sprint`: the files in `tasks/`, built in so a run
    /// works from any folder).
    pub fn builtin(name: &str) -> Option<Task> {
        let text = match name {
            "walk" => include_str!("../../../tasks/walk.toml"),
            "sprint" => include_str!("../../../tasks/sprint.toml"),
            _ => return None,
        };
        Some(Task::parse(text, name).expect("shipped tasks are valid"))
    }

    /// Parses and checks task TOML; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Task, LlmError> {
        let err = |m: String| LlmError::Config(format!("{origin}: {m}"));
        let t: Task = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        if t.description.trim().is_empty() {
            return Err(err("description: must not be empty".into()));
        }
        if t.terrains.is_empty() {
            return Err(err("terrains: needs at least one terrain".into()));
        }
        for (f, v, lo, hi) in [
            ("episode_length_s", t.episode_length_s, 0.1, 3600.0),
            ("command_speed", t.command_speed, 0.0, 20.0),
            ("target_speed", t.target_speed, 0.0, 20.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(err(format!("{f}: {v} is outside [{lo}, {hi}]")));
            }
        }
        Ok(t)
    }

    /// The success criterion in words.
    pub fn success_criterion(&self) -> String {
        format!(
            "an evaluation episode of {} s succeeds when the robot does not fall and its mean forward speed is at least {} m/s (commanded speed {} m/s), on each of: {}.",
            self.episode_length_s,
            self.target_speed,
            self.command_speed,
            self.terrains.join(", ")
        )
    }
}
