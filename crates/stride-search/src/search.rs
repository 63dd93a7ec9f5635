//! The loop itself. Every step first looks in the store: a recorded reply is not asked again, a
//! finished candidate is not trained again, a recorded reflection is not rebuilt, so running the
//! same run directory twice (`--resume`) continues where the first stopped.
//!
//! This file holds the entry points and the loop's control (terrains, iterations, repairs,
//! population); its child modules hold one idea each: `setup`, `conversation` with the LLM,
//! the candidate `pipeline` before training, `training` (a step's jobs as one batch on the
//! executor, their outcomes recorded), `reflection`, the `stages` beside
//! the iterations (baselines, initialisation, final), `progress` (stage and summary) and the
//! iteration `report`.

mod conversation;
mod pipeline;
mod progress;
mod reflection;
mod report;
mod setup;
mod stages;
mod training;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use stride_llm::{ChatBackend, Message, Method, Task, Templates};
use stride_reward::{Checker, Verdict};
use stride_rl::TrainConfig;
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, TerrainKind};

use crate::candidate::{CandidateKind, CandidateRecord, Outcome, Status};
use crate::config::RunConfig;
use crate::error::{SearchError, io};
use crate::events::{Event, SearchObserver};
use crate::exec::Executor;
use crate::feedback::FailedCandidate;
use crate::settings::Settings;
use crate::store::Store;
use crate::summary::{Summary, best_of, better};

/// Checks a candidate's source before it is trained: validate, compile, smoke test.
pub trait CheckCandidate: Send + Sync {
    /// The verdict on `source` for `spec`.
    fn check_source(&self, source: &str, spec: &RobotSpec) -> Verdict;
}

impl CheckCandidate for Checker {
    fn check_source(&self, source: &str, spec: &RobotSpec) -> Verdict {
        Checker::check_source(self, source, spec)
    }
}

/// What a run asks, checks and trains with. [`run`] and [`resume`] build them from the run's
/// settings; a test gives its own.
pub struct Services {
    /// The LLM.
    pub backend: Box<dyn ChatBackend>,
    /// How candidates are checked.
    pub checker: Box<dyn CheckCandidate>,
    /// Where trainings run.
    pub executor: Box<dyn Executor>,
}

/// The run's resolved settings ([`Settings`]) inside its directory.
pub const CONFIG_FILE: &str = "run.toml";

/// Starts a new run in `dir` (which must not hold one) and runs it to the end; `worker_exe` is
/// the `stride` binary its workers run.
pub fn run(
    cfg: RunConfig,
    dir: &Path,
    worker_exe: &Path,
    observer: &dyn SearchObserver,
) -> Result<Summary, SearchError> {
    run_with(cfg, dir, worker_exe, None, observer)
}

/// [`run`] with the given services instead of those the settings name.
pub fn run_with(
    cfg: RunConfig,
    dir: &Path,
    worker_exe: &Path,
    services: Option<Services>,
    observer: &dyn SearchObserver,
) -> Result<Summary, SearchError> {
    if dir.join(CONFIG_FILE).exists() {
        return Err(SearchError::Config {
            field: "out".into(),
            reason: format!(
                "{} already holds a run; continue it with --resume {}",
                dir.display(),
                dir.display()
            ),
        });
    }
    let settings = Settings::resolve(cfg)?;
    // Every setting is checked before the run directory is made.
    let runner = Runner::new(settings.clone(), dir, worker_exe, services, observer)?;
    settings.save(&dir.join(CONFIG_FILE))?;
    runner.go()
}

/// Continues the run in `dir` from its store.
pub fn resume(
    dir: &Path,
    worker_exe: &Path,
    observer: &dyn SearchObserver,
) -> Result<Summary, SearchError> {
    resume_with(dir, worker_exe, None, observer)
}

/// [`resume`] with the given services instead of those the settings name.
pub fn resume_with(
    dir: &Path,
    worker_exe: &Path,
    services: Option<Services>,
    observer: &dyn SearchObserver,
) -> Result<Summary, SearchError> {
    let path = dir.join(CONFIG_FILE);
    if !path.exists() {
        return Err(SearchError::Config {
            field: "resume".into(),
            reason: format!("{}: no run here (no {CONFIG_FILE})", dir.display()),
        });
    }
    Runner::new(Settings::load(&path)?, dir, worker_exe, services, observer)?.go()
}

/// Runs `f` on every item, at most `jobs` at a time; results in item order.
fn parallel<T: Sync, R: Send>(jobs: usize, items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= items.len() {
                        break;
                    }
                    let r = f(&items[i]);
                    results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

fn write(path: &Path, text: &[u8]) -> Result<(), SearchError> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    std::fs::write(path, text).map_err(io(path))
}

struct Runner<'a> {
    cfg: RunConfig,
    dir: PathBuf,
    task: Task,
    spec: RobotSpec,
    method: Method,
    templates: Templates,
    backend: Box<dyn ChatBackend>,
    store: Store,
    checker: Box<dyn CheckCandidate>,
    executor: Box<dyn Executor>,
    worker_exe: PathBuf,
    train: TrainConfig,
    sim: SimConfig,
    terrains: Vec<TerrainKind>,
    human: Option<String>,
    init_reward: Option<String>,
    observer: &'a dyn SearchObserver,
    started: Instant,
    elapsed_before: f64,
    summary_lock: Mutex<String>,
}

impl Runner<'_> {
    fn go(self) -> Result<Summary, SearchError> {
        self.executor.prepare()?;
        // The sandbox and the speed are this machine's: measured only where the jobs run here.
        if self.executor.runs_here() {
            self.check_sandbox()?;
            if self.store.meta("estimate_s")?.is_none() {
                let mut sim = self.sim.clone();
                sim.terrain.kind = self.terrains[0];
                let e = crate::estimate::estimate(
                    &self.cfg,
                    &self.spec,
                    &sim,
                    &self.train,
                    self.terrains.len(),
                    &self.dir.join(".probe"),
                )?;
                self.store
                    .set_meta("estimate_s", &format!("{}", e.total_s))?;
                self.observer.event(&Event::Estimate(&e));
            }
        }
        for t in self.terrains.clone() {
            self.terrain(t)?;
        }
        self.write_summary(Some("done"), true)
    }

    fn terrain(&self, t: TerrainKind) -> Result<(), SearchError> {
        if self.cfg.budget.baselines {
            self.stage(t, "baselines (human and sparse rewards)".into())?;
            self.fixed_candidates(
                t,
                &[
                    (CandidateKind::Human, stride_reward::HUMAN.source()),
                    (CandidateKind::Sparse, stride_reward::SPARSE.source()),
                ],
            )?;
        }
        // `best` is the global best (reported, trained in the final stage); `bases` are what the
        // next iteration revises: the global best for STRIDE, the iteration's best for Eureka
        // (its greedy selection), or with `population` P > 1 the P best so far, sample s revising
        // member s mod P.
        let mut best: Option<CandidateRecord> = None;
        let mut trained: Vec<CandidateRecord> = Vec::new();
        if let Some(src) = &self.init_reward {
            self.stage(t, "human initialisation".into())?;
            let rec = self
                .fixed_candidates(t, &[(CandidateKind::Init, src.as_str())])?
                .remove(0);
            if rec.status() == Status::Trained {
                self.reflect(t, -1, 0, &rec, &[], &[])?;
                self.report(t, -1, std::slice::from_ref(&rec), Some(&rec), 1)?;
                best = Some(rec.clone());
                trained.push(rec);
            }
        }
        let mut bases: Vec<CandidateRecord> = best.iter().cloned().collect();
        for it in 0..self.cfg.iterations {
            self.stage(t, format!("iteration {}/{}", it + 1, self.cfg.iterations))?;
            let base = bases
                .iter()
                .enumerate()
                .map(|(m, b)| self.base_messages(t, it as i64, m as u32, b))
                .collect::<Result<Vec<_>, _>>()?;
            let base = if base.is_empty() {
                vec![self.context().initial_messages(&self.templates)]
            } else {
                base
            };
            let records = self.iteration(t, it, &base)?;
            let tried = self.tried(&records, &bases)?;
            let iter_best = best_of(&records).cloned();
            if let Some(b) = &iter_best
                && best.as_ref().is_none_or(|g| better(b, g))
            {
                best = Some(b.clone());
            }
            trained.extend(
                records
                    .iter()
                    .filter(|c| c.status() == Status::Trained)
                    .cloned(),
            );
            bases = match (self.cfg.population, self.method) {
                (p, _) if p > 1 => population(&trained, p as usize),
                (_, Method::Stride) => best.iter().cloned().collect(),
                (_, Method::Eureka) => iter_best.map_or(bases, |b| vec![b]),
            };
            let failed: Vec<FailedCandidate> = records
                .iter()
                .filter_map(|c| match &c.outcome {
                    Outcome::Rejected { class, message }
                    | Outcome::Failed { class, message, .. } => Some(FailedCandidate {
                        id: c.id.to_string(),
                        class: *class,
                        message: message.clone(),
                    }),
                    _ => None,
                })
                .collect();
            for (m, b) in bases.iter().enumerate() {
                self.reflect(t, it as i64, m as u32, b, &tried, &failed)?;
            }
            self.report(t, it as i64, &records, best.as_ref(), bases.len())?;
            self.write_summary(None, false)?;
        }
        if self.cfg.runs > 0
            && let Some(b) = &best
        {
            self.stage(
                t,
                format!(
                    "final: {} training(s) of up to {} min with the curriculum",
                    self.cfg.runs, self.cfg.budget.final_minutes
                ),
            )?;
            self.final_trainings(t, b)?;
        }
        Ok(())
    }

    /// One iteration: K replies, each checked, the checked ones trained as one batch, failures
    /// repaired up to the cap. Sample s continues conversation `bases[s mod len]`.
    fn iteration(
        &self,
        t: TerrainKind,
        it: u32,
        bases: &[Vec<Message>],
    ) -> Result<Vec<CandidateRecord>, SearchError> {
        let mut pending: Vec<u32> = (0..self.cfg.samples).collect();
        let mut all = Vec::new();
        for attempt in 0..=self.cfg.budget.repair_retries {
            if pending.is_empty() {
                break;
            }
            let places = pending
                .iter()
                .map(|&s| {
                    let base = &bases[s as usize % bases.len()];
                    Ok((s, self.messages_for(t, it as i64, s, attempt, base)?))
                })
                .collect::<Result<Vec<_>, SearchError>>()?;
            let replies = self.ask(t, it as i64, attempt, &places)?;
            let checked = parallel(self.cfg.jobs as usize, &replies, |(sample, r)| {
                let kind = CandidateKind::Llm {
                    iteration: it,
                    sample: *sample,
                    attempt,
                };
                self.llm_candidate(t, kind, r)
            });
            let records = self.train_all(checked.into_iter().collect::<Result<Vec<_>, _>>()?)?;
            pending = records
                .iter()
                .filter(|c| c.status() != Status::Trained)
                .map(|c| c.sample())
                .collect();
            all.extend(records);
        }
        Ok(all)
    }
}
/// The `p` best of `trained` by held fitness (ties: the earlier), best first.
fn population(trained: &[CandidateRecord], p: usize) -> Vec<CandidateRecord> {
    let mut ranked: Vec<&CandidateRecord> = trained.iter().collect();
    ranked.sort_by(|a, b| {
        if better(a, b) {
            std::cmp::Ordering::Less
        } else if better(b, a) {
            std::cmp::Ordering::Greater
        } else {
            std::cmp::Ordering::Equal
        }
    });
    ranked.into_iter().take(p).cloned().collect()
}
