//! The run's settings, resolved once (ripgrep's low-level arguments → high-level arguments): the
//! config's paths made absolute, its task, training and simulation files read, its terrains
//! parsed, its human feedback and initial reward read. The result is saved in the run directory
//! and `--resume` reads only that, so a `train_config` or `sim_config` edited after the start
//! cannot silently mix settings within one run.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use stride_llm::Task;
use stride_rl::TrainConfig;
use stride_sim::{SimConfig, TerrainKind};

use crate::config::RunConfig;
use crate::error::{SearchError, io};

/// Everything a run was started with, resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// The config as given, its paths made absolute.
    pub config: RunConfig,
    /// The task, as read at the start.
    pub task: Task,
    /// Training settings (the `train_config` file's, or the defaults).
    pub train: TrainConfig,
    /// Simulation settings (the `sim_config` file's, or the defaults).
    pub sim: SimConfig,
    /// The terrains searched, in order.
    pub terrains: Vec<TerrainKind>,
    /// Human feedback added to every reflection (`feedback`, or the `feedback_file`'s text).
    pub human: Option<String>,
    /// The initial reward's source (`init_reward`'s text).
    pub init_reward: Option<String>,
}

impl Settings {
    /// Checks `cfg` and reads everything it points at.
    pub fn resolve(mut cfg: RunConfig) -> Result<Settings, SearchError> {
        cfg.validate()?;
        absolutise(&mut cfg)?;
        let setup = |e: String| SearchError::Setup(e);
        let task = cfg.load_task()?;
        let names: Vec<String> = match cfg.terrain.as_deref() {
            None => vec![task.terrains[0].clone()],
            Some("all") => task.terrains.clone(),
            Some(t) => vec![t.to_string()],
        };
        let terrains = names
            .iter()
            .map(|t| {
                t.parse::<TerrainKind>().map_err(|e| SearchError::Config {
                    field: "terrain".into(),
                    reason: e.to_string(),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let train: TrainConfig = read_toml(cfg.train_config.as_ref())?;
        let sim: SimConfig = read_toml(cfg.sim_config.as_ref())?;
        train.validate().map_err(|e| setup(e.to_string()))?;
        sim.validate().map_err(|e| setup(e.to_string()))?;
        let human = match (&cfg.feedback, &cfg.feedback_file) {
            (Some(t), _) => Some(t.clone()),
            (None, Some(p)) => Some(std::fs::read_to_string(p).map_err(io(p))?),
            (None, None) => None,
        };
        let init_reward = match &cfg.init_reward {
            Some(p) => Some(std::fs::read_to_string(p).map_err(io(p))?),
            None => None,
        };
        Ok(Settings {
            config: cfg,
            task,
            train,
            sim,
            terrains,
            human,
            init_reward,
        })
    }

    /// Writes the settings to `path`.
    pub fn save(&self, path: &Path) -> Result<(), SearchError> {
        let text = toml::to_string_pretty(self).map_err(|e| SearchError::Config {
            field: path.display().to_string(),
            reason: e.to_string(),
        })?;
        std::fs::write(path, text).map_err(io(path))
    }

    /// Reads settings saved by [`Settings::save`].
    pub fn load(path: &Path) -> Result<Settings, SearchError> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let s: Settings = toml::from_str(&text).map_err(|e| SearchError::Config {
            field: path.display().to_string(),
            reason: format!("not the settings of a run of this stride version: {e}"),
        })?;
        s.config.validate()?;
        Ok(s)
    }
}

/// Makes every path of the config absolute, so `--resume` works from any folder.
fn absolutise(cfg: &mut RunConfig) -> Result<(), SearchError> {
    let abs = |p: &mut PathBuf, field: &str| -> Result<(), SearchError> {
        *p = std::fs::canonicalize(&*p).map_err(|e| SearchError::Config {
            field: field.into(),
            reason: format!("{}: {e}", p.display()),
        })?;
        Ok(())
    };
    if cfg.llm.backend == "manual"
        && let Some(d) = &cfg.llm.dir
    {
        // The manual backend's folder is where prompts will appear: make it, do not demand it.
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    if cfg.task.exists() || stride_llm::Task::builtin(&cfg.task.to_string_lossy()).is_none() {
        abs(&mut cfg.task, "task")?;
    }
    for (p, f) in [
        (&mut cfg.robot, "robot"),
        (&mut cfg.init_reward, "init_reward"),
        (&mut cfg.feedback_file, "feedback_file"),
        (&mut cfg.prompts, "prompts"),
        (&mut cfg.train_config, "train_config"),
        (&mut cfg.sim_config, "sim_config"),
        (&mut cfg.llm.dir, "llm.dir"),
    ] {
        if let Some(p) = p {
            abs(p, f)?;
        }
    }
    if let Some(r) = &mut cfg.llm.record {
        std::fs::create_dir_all(&*r).map_err(io(r))?;
        abs(r, "llm.record")?;
    }
    Ok(())
}

fn read_toml<T: serde::de::DeserializeOwned + Default>(
    p: Option<&PathBuf>,
) -> Result<T, SearchError> {
    let Some(p) = p else { return Ok(T::default()) };
    let text = std::fs::read_to_string(p).map_err(io(p))?;
    toml::from_str(&text).map_err(|e| SearchError::Config {
        field: p.display().to_string(),
        reason: e.to_string(),
    })
}
