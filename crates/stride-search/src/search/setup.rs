//! Setting a run up: the config's paths made absolute, its TOML files read, the `Runner` built
//! from the config (task, robot, method, prompts, terrains, backend, store), and the check of
//! the worker sandbox before anything runs.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use stride_llm::{Method, Templates};
use stride_reward::{Checker, Compiler, smoke_limits};
use stride_rl::TrainConfig;
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, TerrainKind};

use super::{Runner, Services};
use crate::config::RunConfig;
use crate::error::{SearchError, io};
use crate::events::{Event, SearchObserver};
use crate::exec::local::LocalExecutor;
use crate::exec::ray::RayExecutor;
use crate::exec::slurm::SlurmExecutor;
use crate::exec::{Executor, ExecutorKind};
use crate::store::Store;

/// Makes every path of the config absolute, so `--resume` works from any folder.
pub(super) fn absolutise(cfg: &mut RunConfig) -> Result<(), SearchError> {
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

/// The executor the run's settings name.
fn executor_for(cfg: &RunConfig, dir: &Path, worker_exe: &Path) -> Box<dyn Executor> {
    let exe = worker_exe.to_path_buf();
    let e = &cfg.executor;
    match e.kind {
        ExecutorKind::Local => Box::new(LocalExecutor::new(exe, cfg.jobs as usize)),
        ExecutorKind::Slurm => {
            Box::new(SlurmExecutor::new(e.slurm.clone(), exe, dir.join("slurm")))
        }
        ExecutorKind::Ray => Box::new(RayExecutor::new(
            e.ray.clone(),
            exe,
            &dir.file_name()
                .map_or("run".into(), |n| n.to_string_lossy()),
        )),
    }
}

impl<'a> Runner<'a> {
    pub(super) fn new(
        cfg: RunConfig,
        dir: &Path,
        worker_exe: &Path,
        services: Option<Services>,
        observer: &'a dyn SearchObserver,
    ) -> Result<Runner<'a>, SearchError> {
        let setup = |e: String| SearchError::Setup(e);
        let task = cfg.load_task()?;
        let spec = match &cfg.robot {
            Some(d) => RobotSpec::load(d).map_err(|e| setup(e.to_string()))?,
            None => RobotSpec::humanoid16(),
        };
        let method: Method = cfg
            .method
            .parse()
            .map_err(|e: stride_llm::LlmError| setup(e.to_string()))?;
        let templates = match &cfg.prompts {
            Some(d) => Templates::with_overrides(method, d).map_err(|e| setup(e.to_string()))?,
            None => Templates::builtin(method),
        };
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
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let store = Store::open(dir)?;
        let elapsed_before = store
            .meta("elapsed_s")?
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.0);
        let Services {
            backend,
            checker,
            executor,
        } = match services {
            Some(s) => s,
            None => Services {
                backend: cfg.llm.build(cfg.seed)?,
                executor: executor_for(&cfg, dir, worker_exe),
                checker: Box::new(Checker {
                    compiler: Compiler::default(),
                    worker_exe: worker_exe.to_path_buf(),
                    robot_dir: cfg.robot.clone(),
                    limits: smoke_limits(),
                }),
            },
        };
        Ok(Runner {
            cfg,
            dir: dir.to_path_buf(),
            task,
            spec,
            method,
            templates,
            backend,
            store,
            checker,
            executor,
            worker_exe: worker_exe.to_path_buf(),
            train,
            sim,
            terrains,
            human,
            observer,
            started: Instant::now(),
            elapsed_before,
            summary_lock: Mutex::new("starting".into()),
        })
    }

    /// Asks a worker started as every worker is which sandbox layers it got; says once what is
    /// missing, and stops the run there if the config says to.
    pub(super) fn check_sandbox(&self) -> Result<(), SearchError> {
        let missing = match stride_reward::probe::available_layers(&self.worker_exe) {
            Ok(layers) => layers.missing(),
            Err(e) => {
                tracing::warn!("sandbox check: {e}");
                vec!["every layer (the check itself failed)"]
            }
        };
        if missing.is_empty() {
            return Ok(());
        }
        tracing::warn!("worker sandbox layers missing: {}", missing.join(", "));
        if self.cfg.sandbox.missing_layers == crate::config::MissingLayers::Refuse {
            return Err(SearchError::Config {
                field: "sandbox.missing_layers".into(),
                reason: format!(
                    "the worker sandbox lacks {} on this machine and the config says refuse",
                    missing.join(", ")
                ),
            });
        }
        self.observer.event(&Event::SandboxLayersMissing(&missing));
        Ok(())
    }
}
