//! Training: the checked candidates of a step become jobs, run as one batch on the run's
//! executor, and their outcomes — trained with a held evaluation, or failed with a class and a
//! reason — are recorded. A job that finished while no orchestrator watched is collected, not
//! run again; on a cluster, a job still running from before is re-attached.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Duration;

use stride_rl::IterationMetrics;
use stride_sim::TerrainKind;

use super::Runner;
use crate::candidate::{CandidateKind, CandidateRecord, Outcome, Status, TrainingSummary};
use crate::error::SearchError;
use crate::events::Event;
use crate::exec::{JobHandle, JobObserver, run_jobs};
use crate::job::{EvalPlan, JobOutcome, JobSpec, PolicyChoice, SPEC_FILE, read_outcome};

/// Seed offset of the held evaluation episodes, so they never replay a training episode.
const EVAL_SEED: u64 = 0x5EED_E7A1;

/// The store key of a candidate's job handle on the run's executor.
fn handle_key(id: &str) -> String {
    format!("job:{id}")
}

impl Runner<'_> {
    /// The job that trains and scores a checked candidate: a search candidate on its step
    /// budget, or a final training (longer, curriculum, its own seed, the validated checkpoint,
    /// every terrain of the task).
    pub(super) fn job_spec(&self, rec: &CandidateRecord) -> Result<JobSpec, SearchError> {
        let b = &self.cfg.budget;
        let mut sim = self.sim.clone();
        sim.terrain.kind = rec.terrain;
        sim.command.lin_vel_x = [self.task.command_speed; 2];
        let mut train = self.train.clone();
        train.threads = self.cfg.worker_threads();
        train.target_speed = self.task.target_speed;
        let final_seed = match rec.kind {
            CandidateKind::Final { seed } => Some(seed),
            _ => None,
        };
        let terrains = match final_seed {
            None => {
                train.max_minutes = Some(b.candidate_minutes);
                train.total_steps = b.candidate_steps;
                train.seed = self.cfg.seed;
                train.human_reference = true;
                Vec::new()
            }
            Some(r) => {
                // The R final trainings share the machine, not J candidates.
                train.threads = self.cfg.threads_for(self.cfg.runs);
                train.max_minutes = Some(b.final_minutes);
                train.total_steps = b.final_steps;
                train.seed = self.cfg.seed + 1 + r as u64;
                train.curriculum = Some(train.curriculum.clone().unwrap_or_else(|| {
                    let mut c = stride_rl::CurriculumConfig::default();
                    if !b.final_command_curriculum {
                        c.command_start = sim.command.lin_vel_x[1];
                    }
                    c
                }));
                let terrains: Vec<TerrainKind> = self
                    .task
                    .terrains
                    .iter()
                    .map(|n| {
                        n.parse::<TerrainKind>()
                            .map_err(|e| SearchError::Setup(e.to_string()))
                    })
                    .collect::<Result<_, _>>()?;
                if b.final_terrain_mix && terrains.len() > 1 {
                    sim.terrain.mix = terrains.clone();
                }
                terrains
            }
        };
        // The held and validation episodes run on the training's threads, which are free by then.
        let eval_threads = train.threads;
        Ok(JobSpec {
            id: rec.id.to_string(),
            source: rec.source.clone().unwrap_or_default(),
            robot: self.cfg.robot.clone(),
            sim,
            train,
            eval: EvalPlan {
                episodes: b.eval_episodes,
                episode_length_s: self.task.episode_length_s,
                seed: EVAL_SEED ^ self.cfg.seed.wrapping_add(final_seed.unwrap_or(0) as u64),
                target_speed: self.task.target_speed,
                command: self.task.command_speed,
                threads: eval_threads,
                choice: if final_seed.is_some() {
                    PolicyChoice::Validated
                } else {
                    PolicyChoice::Last
                },
                terrains,
            },
            dir: rec.dir.clone(),
        })
    }

    /// Trains every checked record of `recs` as one batch; each outcome is recorded and
    /// announced as its job ends. Every record is announced; they come back in order.
    pub(super) fn train_all(
        &self,
        mut recs: Vec<CandidateRecord>,
    ) -> Result<Vec<CandidateRecord>, SearchError> {
        let (mut batch, mut at, mut resume) = (Vec::new(), Vec::new(), BTreeMap::new());
        for (i, rec) in recs.iter_mut().enumerate() {
            if rec.status() != Status::Checked {
                self.finished(rec)?;
                continue;
            }
            let spec = self.job_spec(rec)?;
            if let Some(o) = finished_before(&spec) {
                // It ended while no orchestrator watched: collected, not run again.
                rec.outcome = outcome_of(o, 0.0);
                self.store.put_candidate(rec)?;
                self.finished(rec)?;
                continue;
            }
            if !self.executor.runs_here()
                && let Some(h) = self.store.meta(&handle_key(&spec.id))?
            {
                resume.insert(batch.len(), JobHandle(h));
            }
            at.push(i);
            batch.push(spec);
        }
        if batch.is_empty() {
            return Ok(recs);
        }
        let observer = BatchObserver {
            runner: self,
            recs: Mutex::new(at.iter().map(|&i| recs[i].clone()).collect()),
            resumed: &resume,
            error: Mutex::new(None),
        };
        run_jobs(&*self.executor, &batch, &resume, &observer)?;
        if let Some(e) = lock(&observer.error).take() {
            return Err(e);
        }
        for (i, r) in at.into_iter().zip(lock(&observer.recs).drain(..)) {
            recs[i] = r;
        }
        Ok(recs)
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The outcome a job's runner wrote before this session, for exactly this job.
fn finished_before(spec: &JobSpec) -> Option<JobOutcome> {
    let written: JobSpec =
        serde_json::from_slice(&std::fs::read(spec.dir.join(SPEC_FILE)).ok()?).ok()?;
    if &written != spec {
        return None;
    }
    read_outcome(&spec.dir)?.ok()
}

/// A candidate's outcome from its job's.
fn outcome_of(o: JobOutcome, took_s: f64) -> Outcome {
    match o {
        JobOutcome::Failed { failure } => Outcome::Failed {
            class: failure.class,
            message: failure.message,
            train_s: took_s,
        },
        JobOutcome::Trained(t) => {
            let t = *t;
            Outcome::Trained {
                evaluation: t.evaluation,
                statistics: TrainingSummary {
                    env_steps: t.trained.env_steps,
                    iterations: t.trained.iterations,
                    train_s: t.trained.elapsed_s,
                    stopped_by_time: t.trained.stopped_by_time,
                    human_corr: t.human_corr,
                    learning_auc: t.learning_auc,
                    policy: t.policy,
                    selected_iteration: t.selected_iteration,
                    last_policy: t.last_policy,
                },
                terrains: t.terrains,
            }
        }
    }
}

/// Tells the run's observer and store what the jobs of a batch do, as they do it.
struct BatchObserver<'r, 'a> {
    runner: &'r Runner<'a>,
    /// The batch's records, by job index.
    recs: Mutex<Vec<CandidateRecord>>,
    resumed: &'r BTreeMap<usize, JobHandle>,
    /// The first error of the store, returned once the batch is over.
    error: Mutex<Option<SearchError>>,
}

impl BatchObserver<'_, '_> {
    fn id(&self, index: usize) -> String {
        lock(&self.recs)[index].id.to_string()
    }

    fn keep(&self, r: Result<(), SearchError>) {
        if let Err(e) = r {
            lock(&self.error).get_or_insert(e);
        }
    }
}

impl JobObserver for BatchObserver<'_, '_> {
    fn submitted(&self, index: usize, handle: &JobHandle) {
        let r = self.runner;
        let id = self.id(index);
        if !self.resumed.contains_key(&index) {
            self.keep(
                r.store
                    .training_started(&id)
                    .and_then(|_| r.store.set_meta(&handle_key(&id), &handle.0)),
            );
        }
        r.observer.event(&Event::Candidate {
            id: &id,
            state: "training",
            detail: format!("{} job {handle}", r.executor.name()),
        });
    }

    fn progress(&self, index: usize, m: &IterationMetrics) {
        self.runner.observer.event(&Event::Training {
            id: &self.id(index),
            fraction: m.progress,
            speed: m.fitness.mean_speed,
        });
    }

    fn ended(&self, index: usize, outcome: &JobOutcome, took: Duration) {
        let rec = {
            let mut recs = lock(&self.recs);
            recs[index].outcome = outcome_of(outcome.clone(), took.as_secs_f64());
            recs[index].clone()
        };
        self.keep(
            self.runner
                .store
                .put_candidate(&rec)
                .and_then(|_| self.runner.finished(&rec)),
        );
    }
}
