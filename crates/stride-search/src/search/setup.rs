//! Setting a run up: the `Runner` built from the resolved settings (robot, prompts, services:
//! the LLM, the checker and the executor the settings name; the store), and the check of the
//! worker sandbox before anything runs here.

use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use stride_llm::Templates;
use stride_reward::{Checker, Compiler, smoke_limits};
use stride_robot::RobotSpec;

use super::{Runner, Services};
use crate::error::{SearchError, io};
use crate::events::{Event, SearchObserver};
use crate::settings::Settings;
use crate::store::Store;

impl<'a> Runner<'a> {
    pub(super) fn new(
        settings: Settings,
        dir: &Path,
        worker_exe: &Path,
        services: Option<Services>,
        observer: &'a dyn SearchObserver,
    ) -> Result<Runner<'a>, SearchError> {
        let setup = |e: String| SearchError::Setup(e);
        let Settings {
            config: cfg,
            task,
            train,
            sim,
            terrains,
            human,
            init_reward,
        } = settings;
        let spec = match &cfg.robot {
            Some(d) => RobotSpec::load(d).map_err(|e| setup(e.to_string()))?,
            None => RobotSpec::humanoid16(),
        };
        let method = cfg.method;
        let templates = match &cfg.prompts {
            Some(d) => Templates::with_overrides(method, d).map_err(|e| setup(e.to_string()))?,
            None => Templates::builtin(method),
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
                executor: crate::exec::from_config(
                    &cfg.executor,
                    cfg.jobs as usize,
                    worker_exe,
                    dir,
                ),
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
            init_reward,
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
