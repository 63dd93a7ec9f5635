//! The loop itself. Every step first looks in the store: a recorded reply is not asked again, a
//! finished candidate is not trained again, a recorded reflection is not rebuilt, so running the
//! same run directory twice (`--resume`) continues where the first stopped.

mod report;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use stride_llm::{
    ChatBackend, ChatReply, ChatRequest, Context, Message, Method, Role, Task, Templates,
    TrainingFacts, Turn,
};
use stride_reward::{Checker, Compiler, extract_reward, smoke_limits};
use stride_rl::{Checkpoint, EvalConfig, TrainConfig};
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, TerrainKind};

use crate::config::RunConfig;
use crate::error::{SearchError, io};
use crate::events::{Event, SearchObserver};
use crate::feedback::{
    Evaluation, FailedCandidate, TrainingStats, TriedCandidate, analysis_excerpt, eureka_feedback,
    stride_feedback,
};
use crate::store::{CandidateRecord, Status, Store};
use crate::summary::{Summary, SummaryHead, best_of, better};
use crate::worker::{WorkerJob, run_training};

/// A sample's reply, or why the LLM gave none.
type Answer = (u32, Result<ChatReply, String>);

/// The run's resolved settings inside its directory.
pub const CONFIG_FILE: &str = "run.toml";

/// Seed offset of the held evaluation episodes, so they never replay a training episode.
const EVAL_SEED: u64 = 0x5EED_E7A1;

/// Starts a new run in `dir` (which must not hold one) and runs it to the end.
pub fn run(
    mut cfg: RunConfig,
    dir: &Path,
    worker_exe: &Path,
    observer: &dyn SearchObserver,
) -> Result<Summary, SearchError> {
    cfg.validate()?;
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
    absolutise(&mut cfg)?;
    let text = toml::to_string_pretty(&cfg).map_err(|e| SearchError::Config {
        field: "config".into(),
        reason: e.to_string(),
    })?;
    // Every setting is checked before the run directory is made.
    let runner = Runner::new(cfg, dir, worker_exe, observer)?;
    let path = dir.join(CONFIG_FILE);
    std::fs::write(&path, text).map_err(io(&path))?;
    runner.go()
}

/// Continues the run in `dir` from its store.
pub fn resume(
    dir: &Path,
    worker_exe: &Path,
    observer: &dyn SearchObserver,
) -> Result<Summary, SearchError> {
    let path = dir.join(CONFIG_FILE);
    if !path.exists() {
        return Err(SearchError::Config {
            field: "resume".into(),
            reason: format!("{}: no run here (no {CONFIG_FILE})", dir.display()),
        });
    }
    let cfg = RunConfig::load(&path)?;
    cfg.validate()?;
    Runner::new(cfg, dir, worker_exe, observer)?.go()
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

fn fenced(source: &str) -> String {
    format!("```rust\n{}\n```\n", source.trim_end())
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
    checker: Checker,
    worker_exe: PathBuf,
    train: TrainConfig,
    sim: SimConfig,
    terrains: Vec<String>,
    human: Option<String>,
    observer: &'a dyn SearchObserver,
    started: Instant,
    elapsed_before: f64,
    summary_lock: Mutex<String>,
}

impl<'a> Runner<'a> {
    fn new(
        cfg: RunConfig,
        dir: &Path,
        worker_exe: &Path,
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
        let terrains: Vec<String> = match cfg.terrain.as_deref() {
            None => vec![task.terrains[0].clone()],
            Some("all") => task.terrains.clone(),
            Some(t) => vec![t.to_string()],
        };
        for t in &terrains {
            t.parse::<TerrainKind>().map_err(|e| SearchError::Config {
                field: "terrain".into(),
                reason: e.to_string(),
            })?;
        }
        let train: TrainConfig = read_toml(cfg.train_config.as_ref())?;
        let sim: SimConfig = read_toml(cfg.sim_config.as_ref())?;
        train.validate().map_err(|e| setup(e.to_string()))?;
        sim.validate().map_err(|e| setup(e.to_string()))?;
        let human = match (&cfg.feedback, &cfg.feedback_file) {
            (Some(t), _) => Some(t.clone()),
            (None, Some(p)) => Some(std::fs::read_to_string(p).map_err(io(p))?),
            (None, None) => None,
        };
        let backend = cfg.llm.build(cfg.seed)?;
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let store = Store::open(dir)?;
        let elapsed_before = store
            .meta("elapsed_s")?
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.0);
        let checker = Checker {
            compiler: Compiler::default(),
            worker_exe: worker_exe.to_path_buf(),
            robot_dir: cfg.robot.clone(),
            limits: smoke_limits(),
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

    fn go(self) -> Result<Summary, SearchError> {
        self.check_sandbox()?;
        if self.store.meta("estimate_s")?.is_none() {
            let mut sim = self.sim.clone();
            sim.terrain.kind = self.terrains[0]
                .parse()
                .map_err(|e: stride_sim::SimError| SearchError::Setup(e.to_string()))?;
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
        for t in self.terrains.clone() {
            self.terrain(&t)?;
        }
        self.write_summary(Some("done"), true)
    }

    /// Asks a worker started as every worker is which sandbox layers it got; says once what is
    /// missing, and stops the run there if the config says to.
    fn check_sandbox(&self) -> Result<(), SearchError> {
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

    fn stage(&self, terrain: &str, what: String) -> Result<(), SearchError> {
        self.observer.event(&Event::Stage {
            terrain,
            what: what.clone(),
        });
        self.write_summary(Some(&format!("{terrain}: {what}")), false)
            .map(|_| ())
    }

    fn write_summary(&self, stage: Option<&str>, finished: bool) -> Result<Summary, SearchError> {
        let mut current = self.summary_lock.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = stage {
            *current = s.to_string();
        }
        let elapsed = self.elapsed_before + self.started.elapsed().as_secs_f64();
        let b = &self.cfg.budget;
        let head = SummaryHead {
            run_dir: &self.dir,
            method: &self.cfg.method,
            backend: &self.backend.label(),
            task: &self.task.name,
            terrains: &self.terrains,
            iterations: self.cfg.iterations,
            samples: self.cfg.samples,
            budget: serde_json::json!({
                "iterations": self.cfg.iterations,
                "samples": self.cfg.samples,
                "runs": self.cfg.runs,
                "jobs": self.cfg.jobs,
                "threads_per_job": self.cfg.worker_threads(),
                "candidate_minutes": b.candidate_minutes,
                "candidate_steps": b.candidate_steps,
                "final_minutes": b.final_minutes,
                "final_steps": b.final_steps,
                "eval_episodes": b.eval_episodes,
                "repair_retries": b.repair_retries,
            }),
            caveats: self.caveats(),
        };
        let summary = Summary::build(&head, &self.store, elapsed, &current, finished)?;
        summary.write(&self.dir)?;
        self.store.set_meta("elapsed_s", &format!("{elapsed}"))?;
        self.observer.event(&Event::Summary(&summary));
        Ok(summary)
    }

    /// What the summary must say about this configuration before anyone compares its figures.
    fn caveats(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.cfg.llm.backend == "offline" {
            out.push(match self.method {
                Method::Stride => "rewards came from the offline proposer (a deterministic search over a term library), not an LLM".to_string(),
                Method::Eureka => "rewards came from the offline proposer, whose revision rules read the fall rate, success rate and correlations of STRIDE's reflection; Eureka's feedback carries none of them, so a STRIDE-vs-Eureka comparison through it measures the proposer's parser, not the methods".to_string(),
            });
        }
        out
    }

    fn terrain(&self, t: &str) -> Result<(), SearchError> {
        if self.cfg.budget.baselines {
            self.stage(t, "baselines (human and sparse rewards)".into())?;
            let kinds = [
                ("human", stride_reward::HUMAN.source()),
                ("sparse", stride_reward::SPARSE.source()),
            ];
            let done = parallel(self.cfg.jobs as usize, &kinds, |(k, src)| {
                self.fixed_candidate(t, k, src)
            });
            done.into_iter().collect::<Result<Vec<_>, _>>()?;
        }
        // `best` is the global best (reported, trained in the final stage); `bases` are what the
        // next iteration revises: the global best for STRIDE, the iteration's best for Eureka
        // (its greedy selection), or with `population` P > 1 the P best so far, sample s revising
        // member s mod P.
        let mut best: Option<CandidateRecord> = None;
        let mut trained: Vec<CandidateRecord> = Vec::new();
        if let Some(p) = &self.cfg.init_reward {
            self.stage(t, "human initialisation".into())?;
            let src = std::fs::read_to_string(p).map_err(io(p))?;
            let rec = self.fixed_candidate(t, "init", &src)?;
            if rec.status == Status::Trained {
                self.reflect(t, -1, 0, &rec, &[], &[])?;
                self.report(t, -1, std::slice::from_ref(&rec), Some(&rec), 1)?;
                best = Some(rec.clone());
                trained.push(rec);
            }
        }
        let mut bases: Vec<CandidateRecord> = best.iter().cloned().collect();
        for it in 0..self.cfg.iterations as i64 {
            self.stage(t, format!("iteration {}/{}", it + 1, self.cfg.iterations))?;
            let base = bases
                .iter()
                .enumerate()
                .map(|(m, b)| self.base_messages(t, it, m as u32, b))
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
                    .filter(|c| c.status == Status::Trained)
                    .cloned(),
            );
            bases = match (self.cfg.population, self.method) {
                (p, _) if p > 1 => population(&trained, p as usize),
                (_, Method::Stride) => best.iter().cloned().collect(),
                (_, Method::Eureka) => iter_best.map_or(bases, |b| vec![b]),
            };
            let failed: Vec<FailedCandidate> = records
                .iter()
                .filter(|c| matches!(c.status, Status::Rejected | Status::Failed))
                .map(|c| FailedCandidate {
                    id: c.id.clone(),
                    class: c.failure_class.clone().unwrap_or_default(),
                    message: c.message.clone(),
                })
                .collect();
            for (m, b) in bases.iter().enumerate() {
                self.reflect(t, it, m as u32, b, &tried, &failed)?;
            }
            self.report(t, it, &records, best.as_ref(), bases.len())?;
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
            let seeds: Vec<u32> = (0..self.cfg.runs).collect();
            let done = parallel(self.cfg.jobs as usize, &seeds, |r| {
                self.final_training(t, b, *r)
            });
            done.into_iter().collect::<Result<Vec<_>, _>>()?;
        }
        Ok(())
    }

    fn context(&self) -> Context<'_> {
        Context {
            task: &self.task,
            spec: &self.spec,
            control_hz: 1.0 / self.sim.control_dt(),
            training: TrainingFacts {
                env_steps: self.cfg.budget.candidate_steps,
                num_envs: self.train.ppo.num_envs,
                rollout_steps: self.train.ppo.num_steps,
                episode_s: self.sim.episode_length,
                gait_period: self.sim.gait_period,
            },
        }
    }

    /// The conversation of iteration `it` revising population member `member`: the initial
    /// messages, then (once the reflection is recorded) the member reward as the assistant's
    /// answer and the reflection on it.
    fn base_messages(
        &self,
        t: &str,
        it: i64,
        member: u32,
        basis: &CandidateRecord,
    ) -> Result<Vec<Message>, SearchError> {
        let ctx = self.context();
        let mut m = ctx.initial_messages(&self.templates);
        let Some((feedback, human)) = self.store.feedback(t, it - 1, member)? else {
            return Ok(m);
        };
        let answer = match (
            basis.kind.as_str(),
            self.store
                .reply(t, basis.iteration, basis.sample, basis.attempt)?,
        ) {
            ("llm", Some(r)) => r.reply.text,
            _ => fenced(basis.source.as_deref().unwrap_or("")),
        };
        m.push(Message::new(Role::Assistant, answer));
        m.push(ctx.reflection_message(&self.templates, &feedback, human.as_deref()));
        Ok(m)
    }

    /// The conversation of a repair: the previous attempt's conversation, its reply, its error.
    fn messages_for(
        &self,
        t: &str,
        it: i64,
        sample: u32,
        attempt: u32,
        base: &[Message],
    ) -> Result<Vec<Message>, SearchError> {
        if attempt == 0 {
            return Ok(base.to_vec());
        }
        let mut m = self.messages_for(t, it, sample, attempt - 1, base)?;
        let prev = self.store.reply(t, it, sample, attempt - 1)?;
        let failed = self
            .store
            .candidate(&candidate_id(t, it, sample, attempt - 1))?;
        if let (Some(r), Some(c)) = (prev, failed) {
            m.push(Message::new(Role::Assistant, r.reply.text));
            m.push(Message::new(
                Role::User,
                format!(
                    "The reward function above failed ({}): {}\nFix it and write the complete reward function again. {}",
                    c.failure_class.as_deref().unwrap_or("error"),
                    c.message.trim(),
                    self.templates.code_tip.trim()
                ),
            ));
        }
        Ok(m)
    }

    fn request(&self, messages: Vec<Message>, turn: Turn) -> ChatRequest {
        ChatRequest {
            messages,
            temperature: self.cfg.llm.temperature,
            max_tokens: self.cfg.llm.max_tokens,
            turn: Some(turn),
        }
    }

    /// Replies for `places` (sample, conversation): recorded ones from the store, the others
    /// asked in parallel (bounded by `llm.concurrency`) and recorded at once.
    fn ask(
        &self,
        t: &str,
        it: i64,
        attempt: u32,
        places: &[(u32, Vec<Message>)],
    ) -> Result<Vec<Answer>, SearchError> {
        let answers = parallel(self.cfg.llm.concurrency, places, |(sample, messages)| {
            let id = candidate_id(t, it, *sample, attempt);
            if let Some(r) = self.store.reply(t, it, *sample, attempt)? {
                return Ok((*sample, Ok(r.reply)));
            }
            self.observer.event(&Event::Candidate {
                id: &id,
                state: "asking",
                detail: self.backend.label(),
            });
            let req = self.request(
                messages.clone(),
                Turn {
                    terrain: t.to_string(),
                    iteration: it,
                    sample: *sample,
                    attempt,
                },
            );
            let key = stride_llm::request_key(&req, *sample as usize);
            match self.backend.complete_sample(&req, *sample as usize) {
                Ok(reply) => {
                    let msgs = serde_json::to_string_pretty(&req.messages).unwrap_or_default();
                    let dir = self.dir.join(&id);
                    write(&dir.join("prompt.json"), msgs.as_bytes())?;
                    write(&dir.join("reply.md"), reply.text.as_bytes())?;
                    self.store
                        .put_reply(t, it, *sample, attempt, &key, &msgs, &reply)?;
                    Ok((*sample, Ok(reply)))
                }
                Err(e) => Ok((*sample, Err(e.to_string()))),
            }
        });
        let answers: Vec<(u32, Result<ChatReply, String>)> =
            answers.into_iter().collect::<Result<_, SearchError>>()?;
        if attempt == 0
            && answers.iter().all(|(_, r)| r.is_err())
            && let Some((_, Err(e))) = answers.first()
        {
            // Nothing came back: stop here; `--resume` asks again.
            return Err(SearchError::Llm(format!(
                "every request of {t} iteration {it} failed, e.g.: {e}"
            )));
        }
        Ok(answers)
    }

    /// One iteration: K replies, each checked and trained, failures repaired up to the cap.
    /// Sample s continues conversation `bases[s mod len]`.
    fn iteration(
        &self,
        t: &str,
        it: i64,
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
                    Ok((s, self.messages_for(t, it, s, attempt, base)?))
                })
                .collect::<Result<Vec<_>, SearchError>>()?;
            let replies = self.ask(t, it, attempt, &places)?;
            let records = parallel(self.cfg.jobs as usize, &replies, |(s, r)| {
                self.llm_candidate(t, it, *s, attempt, r)
            });
            let records = records.into_iter().collect::<Result<Vec<_>, _>>()?;
            pending = records
                .iter()
                .filter(|c| c.status != Status::Trained)
                .map(|c| c.sample)
                .collect();
            all.extend(records);
        }
        Ok(all)
    }

    fn record(
        &self,
        t: &str,
        id: String,
        kind: &str,
        it: i64,
        sample: u32,
        attempt: u32,
    ) -> CandidateRecord {
        CandidateRecord {
            dir: self.dir.join(&id),
            id,
            terrain: t.into(),
            iteration: it,
            sample,
            attempt,
            kind: kind.into(),
            status: Status::Rejected,
            failure_class: None,
            message: String::new(),
            source: None,
            fitness: None,
            success_rate: None,
            fall_rate: None,
            episode_length_s: None,
            human_corr: None,
            train_s: None,
            env_steps: None,
            stopped_by_time: false,
            learning_auc: None,
        }
    }

    /// Extract → validate → compile → smoke test; records the verdict.
    fn check(&self, rec: &mut CandidateRecord, source: &str) -> Result<(), SearchError> {
        self.observer.event(&Event::Candidate {
            id: &rec.id,
            state: "checking",
            detail: String::new(),
        });
        write(&rec.dir.join("reward.rs"), source.as_bytes())?;
        rec.source = Some(source.to_string());
        let verdict = self.checker.check_source(source, &self.spec);
        write(
            &rec.dir.join("verdict.json"),
            &serde_json::to_vec_pretty(&verdict).unwrap_or_default(),
        )?;
        rec.message = verdict.message.clone();
        if verdict.accepted {
            rec.status = Status::Checked;
        } else {
            rec.status = Status::Rejected;
            rec.failure_class = verdict.class.map(str::to_string);
        }
        self.store.put_candidate(rec)
    }

    fn llm_candidate(
        &self,
        t: &str,
        it: i64,
        sample: u32,
        attempt: u32,
        reply: &Result<ChatReply, String>,
    ) -> Result<CandidateRecord, SearchError> {
        let id = candidate_id(t, it, sample, attempt);
        let rec = match self.store.candidate(&id)? {
            Some(r) if r.status.is_final() => return Ok(r),
            Some(r) => r,
            None => {
                let mut rec = self.record(t, id, "llm", it, sample, attempt);
                match reply {
                    Err(e) => {
                        rec.failure_class = Some("llm".into());
                        rec.message = e.clone();
                        self.store.put_candidate(&rec)?;
                    }
                    Ok(r) => match extract_reward(&r.text, r.truncated) {
                        Err(f) => {
                            rec.failure_class = Some(f.class.name().into());
                            rec.message = f.message;
                            self.store.put_candidate(&rec)?;
                        }
                        Ok(src) => self.check(&mut rec, &src)?,
                    },
                }
                rec
            }
        };
        self.settle(rec)
    }

    /// Trains a checked candidate; reports one that is already decided.
    fn settle(&self, mut rec: CandidateRecord) -> Result<CandidateRecord, SearchError> {
        if rec.status == Status::Checked {
            self.train_and_evaluate(&mut rec, None)?;
        } else {
            self.finished(&rec)?;
        }
        Ok(rec)
    }

    /// A reward not written by the LLM: a baseline or the human initialisation.
    fn fixed_candidate(
        &self,
        t: &str,
        kind: &str,
        source: &str,
    ) -> Result<CandidateRecord, SearchError> {
        let id = format!("{t}/{kind}");
        let rec = match self.store.candidate(&id)? {
            Some(r) if r.status.is_final() => return Ok(r),
            Some(r) => r,
            None => {
                let mut rec = self.record(t, id, kind, -1, 0, 0);
                self.check(&mut rec, source)?;
                rec
            }
        };
        self.settle(rec)
    }

    fn final_training(
        &self,
        t: &str,
        best: &CandidateRecord,
        seed: u32,
    ) -> Result<CandidateRecord, SearchError> {
        let id = format!("{t}/final/seed{seed}");
        if let Some(r) = self.store.candidate(&id)?
            && r.status.is_final()
        {
            return Ok(r);
        }
        let mut rec = self.record(t, id, "final", -1, seed, 0);
        rec.source = best.source.clone();
        rec.status = Status::Checked;
        rec.message = format!("final training of {}", best.id);
        write(
            &rec.dir.join("reward.rs"),
            rec.source.as_deref().unwrap_or("").as_bytes(),
        )?;
        self.store.put_candidate(&rec)?;
        self.train_and_evaluate(&mut rec, Some(seed))?;
        Ok(rec)
    }

    fn finished(&self, rec: &CandidateRecord) -> Result<(), SearchError> {
        let detail = match rec.status {
            Status::Trained => format!(
                "fitness {:.3} m/s, success {:.0}%",
                rec.fitness.unwrap_or(0.0),
                100.0 * rec.success_rate.unwrap_or(0.0)
            ),
            _ => rec.failure_class.clone().unwrap_or_default(),
        };
        let state = match rec.status {
            Status::Trained => "trained",
            Status::Failed => "failed",
            Status::Rejected => "rejected",
            Status::Checked => "checked",
        };
        self.observer.event(&Event::Candidate {
            id: &rec.id,
            state,
            detail,
        });
        self.write_summary(None, false).map(|_| ())
    }

    /// Trains a checked candidate in a worker and scores it on held episodes. `final_seed`:
    /// a final-stage training (longer, curriculum, its own seed).
    fn train_and_evaluate(
        &self,
        rec: &mut CandidateRecord,
        final_seed: Option<u32>,
    ) -> Result<(), SearchError> {
        let b = &self.cfg.budget;
        self.store.training_started(&rec.id)?;
        self.observer.event(&Event::Candidate {
            id: &rec.id,
            state: "training",
            detail: String::new(),
        });
        let out = rec.dir.join("train");
        if out.exists() {
            // An interrupted training: start it again from nothing.
            std::fs::remove_dir_all(&out).map_err(io(&out))?;
        }
        let terrain: TerrainKind = rec
            .terrain
            .parse()
            .map_err(|e: stride_sim::SimError| SearchError::Setup(e.to_string()))?;
        let mut sim = self.sim.clone();
        sim.terrain.kind = terrain;
        sim.command.lin_vel_x = [self.task.command_speed; 2];
        let mut train = self.train.clone();
        train.threads = self.cfg.worker_threads();
        train.target_speed = self.task.target_speed;
        match final_seed {
            None => {
                train.max_minutes = Some(b.candidate_minutes);
                train.total_steps = b.candidate_steps;
                train.seed = self.cfg.seed;
                train.human_reference = true;
            }
            Some(r) => {
                // The R final trainings share the machine, not J candidates.
                train.threads = self.cfg.threads_for(self.cfg.runs);
                train.max_minutes = Some(b.final_minutes);
                train.total_steps = b.final_steps;
                train.seed = self.cfg.seed + 1 + r as u64;
                train.curriculum = Some(train.curriculum.clone().unwrap_or_default());
            }
        }
        let job = WorkerJob {
            source: rec.dir.join("reward.rs"),
            reward: rec.id.clone(),
            robot: self.cfg.robot.clone(),
            sim,
            train,
            out: out.clone(),
        };
        let id = rec.id.clone();
        let mut on_line = |line: &str| {
            if let Ok(m) = serde_json::from_str::<serde_json::Value>(line) {
                self.observer.event(&Event::Training {
                    id: &id,
                    fraction: m["progress"].as_f64().unwrap_or(0.0),
                    speed: m["mean_speed"].as_f64().unwrap_or(0.0),
                });
            }
        };
        let t0 = Instant::now();
        let result = run_training(
            &self.worker_exe,
            &self.checker.compiler,
            &self.spec,
            &job,
            &mut on_line,
        )
        .map_err(io(&out))?;
        rec.train_s = Some(t0.elapsed().as_secs_f64());
        match result {
            Err(f) => {
                rec.status = Status::Failed;
                rec.failure_class = Some(f.class.name().into());
                rec.message = f.message;
            }
            Ok(trained) => {
                self.observer.event(&Event::Candidate {
                    id: &rec.id,
                    state: "evaluating",
                    detail: String::new(),
                });
                let round = final_seed.unwrap_or(0);
                // The policy is read from where this orchestrator told the worker to write it,
                // never from a path the worker reports; statistics and weights that cannot be
                // read as bounded, valid data fail the candidate, not the run.
                let policy_file = out.join(stride_rl::POLICY_FILE);
                let checked = TrainingStats::load(&out.join("metrics.jsonl")).and_then(|s| {
                    let e = self.evaluate(&policy_file, terrain, round)?;
                    Ok((s, e))
                });
                let (stats, last) = match checked {
                    Ok(v) => v,
                    Err(e) => {
                        rec.status = Status::Failed;
                        rec.failure_class =
                            Some(stride_reward::FailureClass::TrainCrashed.name().into());
                        rec.message = format!("the training worker's output is unusable: {e}");
                        self.store.put_candidate(rec)?;
                        return self.finished(rec);
                    }
                };
                let mut report = serde_json::json!({
                    "terrain": rec.terrain,
                    "policy": policy_file,
                    "last_policy": eval_json(&last),
                });
                let mut e = last;
                if final_seed.is_some() {
                    // A long training can peak and then degrade (seen here once the command
                    // outgrew the policy): keep the checkpoint whose training episodes went
                    // fastest, as people pick checkpoints from their logs, and score it on the
                    // same held episodes.
                    let mut cps = checkpoints(&out.join("checkpoints"))?;
                    cps.push((stats.iterations.len() as u64, policy_file.clone()));
                    if let Some((n, path)) = stats.best_checkpoint(&cps, 100)
                        && path != &policy_file
                    {
                        e = self.evaluate(path, terrain, round)?;
                        report["policy"] = serde_json::json!(path);
                        report["selected_iteration"] = serde_json::json!(n);
                    }
                }
                report["selected"] = eval_json(&e);
                if final_seed.is_some() {
                    // The final policy also runs on every terrain of the task.
                    let policy = report["policy"]
                        .as_str()
                        .map(PathBuf::from)
                        .unwrap_or(policy_file.clone());
                    let mut across = serde_json::Map::new();
                    for name in &self.task.terrains {
                        let kind: TerrainKind = name
                            .parse()
                            .map_err(|e: stride_sim::SimError| SearchError::Setup(e.to_string()))?;
                        let other = if kind == terrain {
                            e
                        } else {
                            self.evaluate(&policy, kind, round)?
                        };
                        self.store.put_evaluation(&rec.id, name, &other)?;
                        across.insert(name.clone(), eval_json(&other));
                    }
                    report["terrains"] = serde_json::Value::Object(across);
                }
                write(
                    &rec.dir.join("eval.json"),
                    &serde_json::to_vec_pretty(&report).unwrap_or_default(),
                )?;
                rec.status = Status::Trained;
                rec.fitness = Some(e.mean_speed);
                rec.success_rate = Some(e.success_rate);
                rec.fall_rate = Some(e.fall_rate);
                rec.episode_length_s = Some(e.episode_length_s);
                rec.human_corr = stats.mean_human_corr();
                rec.env_steps = Some(trained.env_steps);
                rec.stopped_by_time = trained.stopped_by_time;
                rec.learning_auc = stats.learning_auc();
                rec.message = format!(
                    "trained {} iterations, {} env steps in {:.1} s",
                    trained.iterations, trained.env_steps, trained.elapsed_s
                );
                if trained.stopped_by_time {
                    rec.message.push_str(&format!(
                        "; stopped by the {} min time guard before its {} step budget, so this result depends on the machine's speed",
                        job.train.max_minutes.unwrap_or(0.0),
                        job.train.total_steps
                    ));
                }
            }
        }
        self.store.put_candidate(rec)?;
        self.finished(rec)
    }

    /// Held evaluation: deterministic actions on episodes seeded apart from training.
    fn evaluate(
        &self,
        policy: &Path,
        terrain: TerrainKind,
        round: u32,
    ) -> Result<Evaluation, SearchError> {
        let err = |e: stride_rl::RlError| SearchError::Eval {
            policy: policy.to_path_buf(),
            reason: e.to_string(),
        };
        let ckpt = Checkpoint::load(policy).map_err(err)?;
        let cfg = EvalConfig {
            terrain,
            level: 0,
            episodes: self.cfg.budget.eval_episodes,
            episode_length: self.task.episode_length_s,
            seed: EVAL_SEED ^ self.cfg.seed.wrapping_add(round as u64),
            threads: self.cfg.worker_threads(),
            target_speed: self.task.target_speed,
            command: Some(self.task.command_speed),
            record: false,
        };
        let r = stride_rl::evaluate(&ckpt, self.spec.clone(), &cfg).map_err(err)?;
        Ok(Evaluation {
            episodes: r.fitness.episodes,
            mean_speed: r.fitness.mean_speed,
            success_rate: r.fitness.success_rate,
            fall_rate: r.fitness.fall_rate,
            episode_length_s: r.fitness.mean_episode_length_s,
        })
    }

    /// A trained candidate's held evaluation, as its record keeps it.
    fn held(&self, c: &CandidateRecord) -> Evaluation {
        Evaluation {
            episodes: self.cfg.budget.eval_episodes,
            mean_speed: c.fitness.unwrap_or(0.0),
            success_rate: c.success_rate.unwrap_or(0.0),
            fall_rate: c.fall_rate.unwrap_or(0.0),
            episode_length_s: c.episode_length_s.unwrap_or(0.0),
        }
    }

    /// What the trained candidates of an iteration tried: each one's held result, the reward it
    /// revised (`bases[sample mod len]`, the bases the iteration started from) and the start of
    /// its reply's analysis.
    fn tried(
        &self,
        records: &[CandidateRecord],
        bases: &[CandidateRecord],
    ) -> Result<Vec<TriedCandidate>, SearchError> {
        let mut out = Vec::new();
        for c in records.iter().filter(|c| c.status == Status::Trained) {
            let reply = self
                .store
                .reply(&c.terrain, c.iteration, c.sample, c.attempt)?;
            out.push(TriedCandidate {
                id: c.id.clone(),
                revised: (!bases.is_empty())
                    .then(|| bases[c.sample as usize % bases.len()].id.clone()),
                eval: self.held(c),
                analysis: reply.map_or(String::new(), |r| analysis_excerpt(&r.reply.text)),
            });
        }
        Ok(out)
    }

    /// Builds and records the reflection on `basis`, population member `member`, after
    /// iteration `it` (with the human's words); STRIDE's also lists what the iteration `tried`.
    fn reflect(
        &self,
        t: &str,
        it: i64,
        member: u32,
        basis: &CandidateRecord,
        tried: &[TriedCandidate],
        failed: &[FailedCandidate],
    ) -> Result<(), SearchError> {
        if self.store.feedback(t, it, member)?.is_some() {
            return Ok(());
        }
        let stats = TrainingStats::load(&basis.dir.join("train").join("metrics.jsonl"))?;
        let eval = self.held(basis);
        let every = self.cfg.budget.epoch_freq;
        // Where the search stands: the LLM learns how much budget is left, and two iterations
        // that reflect on the same reward still ask different questions.
        let when = if it < 0 {
            "before the first iteration".to_string()
        } else {
            format!("after iteration {} of {}", it + 1, self.cfg.iterations)
        };
        let rank = if self.cfg.population > 1 {
            format!(
                ", number {} of the {} best rewards so far",
                member + 1,
                self.cfg.population
            )
        } else {
            String::new()
        };
        let mut text = format!(
            "Search {when} on {t} terrain; the reward below is `{}` (held fitness {:.3} m/s{rank}).\n",
            basis.id, eval.mean_speed
        );
        text.push_str(&match self.method {
            Method::Stride => stride_feedback(
                &stats,
                &eval,
                every,
                (self.task.target_speed, self.task.episode_length_s),
                tried,
                failed,
            ),
            Method::Eureka => eureka_feedback(&stats, &eval, every),
        });
        let human = match &self.human {
            Some(h) => Some(h.clone()),
            None if self.cfg.interactive => {
                let best = format!(
                    "{}: fitness {:.3} m/s, success {:.0}%",
                    basis.id,
                    eval.mean_speed,
                    100.0 * eval.success_rate
                );
                self.observer
                    .human_feedback(t, it, &best)
                    .filter(|s| !s.trim().is_empty())
            }
            None => None,
        };
        let name = if it < 0 {
            "init".to_string()
        } else {
            format!("i{it}")
        };
        let file_name = match member {
            0 => "feedback.md".to_string(),
            m => format!("feedback-{m}.md"),
        };
        let mut file = text.clone();
        if let Some(h) = &human {
            file.push_str(&format!("\nHuman feedback: {h}\n"));
        }
        write(
            &self.dir.join(t).join(name).join(file_name),
            file.as_bytes(),
        )?;
        self.store
            .put_feedback(t, it, member, &text, human.as_deref())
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

fn eval_json(e: &Evaluation) -> serde_json::Value {
    serde_json::json!({
        "episodes": e.episodes,
        "mean_speed": e.mean_speed,
        "success_rate": e.success_rate,
        "fall_rate": e.fall_rate,
        "episode_length_s": e.episode_length_s,
    })
}

/// The checkpoints of a training (`iter_NNNNNN.json`: iterations done, path), in order.
fn checkpoints(dir: &Path) -> Result<Vec<(u64, PathBuf)>, SearchError> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(out);
    };
    for e in entries {
        let p = e.map_err(io(dir))?.path();
        let n = p
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.strip_prefix("iter_"))
            .and_then(|s| s.parse::<u64>().ok());
        if let Some(n) = n {
            out.push((n, p));
        }
    }
    out.sort();
    Ok(out)
}

/// The id (and folder) of sample `sample`, attempt `attempt` of iteration `it` on terrain `t`.
fn candidate_id(t: &str, it: i64, sample: u32, attempt: u32) -> String {
    format!("{t}/i{it}/s{sample}a{attempt}")
}
