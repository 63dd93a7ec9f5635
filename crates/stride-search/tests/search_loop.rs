//! The search loop on fakes: a scripted LLM, a checker and an executor that decide each candidate
//! from markers in its reward source, in milliseconds and the same every time. What is tested is
//! the loop itself — failures of every class, repairs, the STRIDE and Eureka selection rules, and
//! resuming after a crash at each stage — not MuJoCo or PPO (the end-to-end tests do those).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use stride_llm::{ChatBackend, ChatReply, ChatRequest, LlmError, Usage};
use stride_reward::{Failure, FailureClass, Verdict};
use stride_rl::fitness::FitnessStats;
use stride_rl::{IterationMetrics, METRICS_FILE};
use stride_robot::RobotSpec;
use stride_search::job::{JobOutcome, JobSpec, OUTCOME_FILE, PolicyChoice, TrainedJob};
use stride_search::{
    BudgetConfig, CheckCandidate, Executor, JobEnd, JobHandle, JobState, Quiet, RunConfig,
    SearchError, Services, Status, Store, Summary, Trained,
};
use stride_sim::TerrainKind;

/// What the scripted LLM answers at (iteration, sample, attempt): a marker for the fakes, or
/// `None` for a transport error.
type Script = dyn Fn(i64, u32, u32) -> Option<String> + Send + Sync;

/// Answers from a script; every request is kept.
struct ScriptedLlm {
    script: Box<Script>,
    requests: Mutex<Vec<ChatRequest>>,
    /// Fails every request from this count on (a crash while asking).
    fail_from: Option<usize>,
}

impl ChatBackend for ScriptedLlm {
    fn label(&self) -> String {
        "scripted".into()
    }

    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError> {
        let n = {
            let mut r = self.requests.lock().unwrap();
            r.push(request.clone());
            r.len()
        };
        if self.fail_from.is_some_and(|f| n > f) {
            return Err(LlmError::Transport("connection refused".into()));
        }
        let turn = request.turn.clone().expect("the loop names every turn");
        let Some(marker) = (self.script)(turn.iteration, turn.sample, turn.attempt) else {
            return Err(LlmError::Transport("connection reset".into()));
        };
        let place = format!("i{}s{}a{}", turn.iteration, turn.sample, turn.attempt);
        let text = if marker == "NO_CODE" {
            format!("I would reward speed ({place}).")
        } else {
            format!(
                "Reward for {place}.\n```rust\nfn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {{\n    // PLACE={place} {marker}\n    0.0\n}}\n```\n"
            )
        };
        Ok(ChatReply {
            text,
            truncated: false,
            usage: Usage {
                input_tokens: 100,
                output_tokens: 10,
            },
            cost_usd: 0.0,
            backend: self.label(),
            attempts: 1,
        })
    }
}

/// The value of `KEY=` in a source.
fn marker<'a>(source: &'a str, key: &str) -> Option<&'a str> {
    source
        .split_whitespace()
        .find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
}

fn class(name: &str) -> FailureClass {
    serde_json::from_str(&format!("\"{name}\"")).expect("a failure class name")
}

/// Rejects a source marked `REJECT=<class>`.
struct MarkerChecker;

impl CheckCandidate for MarkerChecker {
    fn check_source(&self, source: &str, _spec: &RobotSpec) -> Verdict {
        let class = marker(source, "REJECT").map(class);
        Verdict {
            accepted: class.is_none(),
            class,
            message: class.map_or("accepted".into(), |c| format!("marked {c}")),
            library: None,
            cached: false,
            smoke: None,
        }
    }
}

/// Decides each job from its source: `FIT=v` trains to held fitness v, `FAIL=<class>` fails
/// with that class, `DIE` and `CANCEL` end the job without an outcome, `HANG` runs until it is
/// cancelled (its time limit is 50 ms).
#[derive(Default)]
struct MarkerExecutor {
    states: Mutex<HashMap<JobHandle, JobState>>,
    submitted: Mutex<Vec<String>>,
    specs: Mutex<Vec<JobSpec>>,
    cancelled: Mutex<Vec<JobHandle>>,
    batches: AtomicUsize,
    /// The submit call (0-based) that fails, as a crash would.
    crash_at_submit: Option<usize>,
    /// Fail every state query once this many batches were submitted (a crash while jobs run,
    /// after their outcomes were written).
    crash_polling_after: Option<usize>,
}

fn metrics_line(i: u64, fit: f64) -> IterationMetrics {
    IterationMetrics {
        iteration: i,
        env_steps: 1000 * (i + 1),
        reward_terms: [
            ("speed".to_string(), fit * (i + 1) as f64),
            ("alive".to_string(), 1.0),
        ]
        .into(),
        fitness: FitnessStats {
            episodes: 4,
            mean_speed: fit * i as f64 / 3.0,
            success_rate: 0.0,
            fall_rate: 0.5,
            mean_episode_length_s: 5.0,
        },
        progress: (i + 1) as f64 / 4.0,
        ..IterationMetrics::default()
    }
}

fn held(fit: f64) -> FitnessStats {
    FitnessStats {
        episodes: 8,
        mean_speed: fit,
        success_rate: if fit >= 1.5 { 1.0 } else { 0.0 },
        fall_rate: 0.25,
        mean_episode_length_s: 10.0,
    }
}

impl MarkerExecutor {
    fn run(&self, job: &JobSpec) -> JobState {
        let train = job.train_dir();
        std::fs::create_dir_all(&train).unwrap();
        let write_outcome = |o: &JobOutcome| {
            std::fs::write(job.dir.join(OUTCOME_FILE), serde_json::to_vec(o).unwrap()).unwrap()
        };
        if job.source.contains("DIE") {
            return JobState::Ended(JobEnd::Died("node lost".into()));
        }
        if job.source.contains("HANG") {
            return JobState::Running;
        }
        if job.source.contains("CANCEL") {
            return JobState::Ended(JobEnd::Cancelled(
                "preempted by a higher priority job".into(),
            ));
        }
        if let Some(c) = marker(&job.source, "FAIL") {
            write_outcome(&JobOutcome::Failed {
                failure: Failure::new(class(c), format!("marked {c}")),
            });
            return JobState::Ended(JobEnd::Completed);
        }
        let fit: f64 = marker(&job.source, "FIT").map_or(0.0, |v| v.parse().unwrap());
        // A final training (its own seed, longer) does a little better.
        let fit = if job.eval.choice == PolicyChoice::Validated {
            fit + 0.01
        } else {
            fit
        };
        let lines: Vec<String> = (0..4)
            .map(|i| serde_json::to_string(&metrics_line(i, fit)).unwrap())
            .collect();
        std::fs::write(train.join(METRICS_FILE), lines.join("\n") + "\n").unwrap();
        let terrains = job
            .eval
            .terrains
            .iter()
            .map(|&t| (t, held(fit / 2.0)))
            .collect();
        write_outcome(&JobOutcome::Trained(Box::new(TrainedJob {
            trained: Trained {
                iterations: 4,
                env_steps: job.train.total_steps,
                elapsed_s: 1.0,
                cores_busy: 1.0,
                policy: train.join("policy.json"),
                stopped_by_time: false,
            },
            policy: train.join("policy.json"),
            selected_iteration: None,
            last_policy: held(fit),
            evaluation: held(fit),
            terrains,
            validation: None,
            learning_auc: Some(fit / 2.0),
            human_corr: Some(0.5),
        })));
        JobState::Ended(JobEnd::Completed)
    }
}

impl Executor for MarkerExecutor {
    fn name(&self) -> &'static str {
        "fake"
    }
    fn prepare(&self) -> Result<(), SearchError> {
        Ok(())
    }
    fn submit(&self, jobs: &[&JobSpec]) -> Result<Vec<JobHandle>, SearchError> {
        let n = self.batches.fetch_add(1, Ordering::SeqCst);
        if self.crash_at_submit == Some(n) {
            return Err(SearchError::Setup("crash while submitting".into()));
        }
        let mut out = Vec::new();
        for job in jobs {
            let h = JobHandle(format!("fake-{}", job.id));
            let state = self.run(job);
            self.states.lock().unwrap().insert(h.clone(), state);
            self.submitted.lock().unwrap().push(job.id.clone());
            self.specs.lock().unwrap().push((*job).clone());
            out.push(h);
        }
        Ok(out)
    }
    fn state(&self, job: &JobHandle) -> Result<JobState, SearchError> {
        if self
            .crash_polling_after
            .is_some_and(|n| self.batches.load(Ordering::SeqCst) > n)
        {
            return Err(SearchError::Setup("crash while the jobs ran".into()));
        }
        Ok(self.states.lock().unwrap()[job].clone())
    }
    fn cancel(&self, job: &JobHandle) -> Result<(), SearchError> {
        self.cancelled.lock().unwrap().push(job.clone());
        self.states.lock().unwrap().insert(
            job.clone(),
            JobState::Ended(JobEnd::Cancelled("cancelled".into())),
        );
        Ok(())
    }
    fn poll_interval(&self) -> Duration {
        Duration::from_millis(1)
    }
    fn runs_here(&self) -> bool {
        false
    }
    fn time_limit(&self, _job: &JobSpec) -> Duration {
        Duration::from_millis(50)
    }
}

/// The fakes of one session, shared with the test that inspects them afterwards.
struct Fakes {
    llm: &'static ScriptedLlm,
    exec: &'static MarkerExecutor,
}

fn fakes(script: Box<Script>, exec: MarkerExecutor, fail_llm_from: Option<usize>) -> Fakes {
    Fakes {
        llm: Box::leak(Box::new(ScriptedLlm {
            script,
            requests: Mutex::new(Vec::new()),
            fail_from: fail_llm_from,
        })),
        exec: Box::leak(Box::new(exec)),
    }
}

/// Forwards to a leaked fake, so the test keeps looking at it after the run.
struct Shared<T: 'static>(&'static T);

impl ChatBackend for Shared<ScriptedLlm> {
    fn label(&self) -> String {
        self.0.label()
    }
    fn complete(&self, r: &ChatRequest) -> Result<ChatReply, LlmError> {
        self.0.complete(r)
    }
}

impl Executor for Shared<MarkerExecutor> {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn prepare(&self) -> Result<(), SearchError> {
        self.0.prepare()
    }
    fn submit(&self, jobs: &[&JobSpec]) -> Result<Vec<JobHandle>, SearchError> {
        self.0.submit(jobs)
    }
    fn state(&self, job: &JobHandle) -> Result<JobState, SearchError> {
        self.0.state(job)
    }
    fn cancel(&self, job: &JobHandle) -> Result<(), SearchError> {
        self.0.cancel(job)
    }
    fn poll_interval(&self) -> Duration {
        self.0.poll_interval()
    }
    fn runs_here(&self) -> bool {
        self.0.runs_here()
    }
    fn time_limit(&self, job: &JobSpec) -> Duration {
        self.0.time_limit(job)
    }
}

impl Fakes {
    fn services(&self) -> Services {
        Services {
            backend: Box::new(Shared(self.llm)),
            checker: Box::new(MarkerChecker),
            executor: Box::new(Shared(self.exec)),
        }
    }

    fn requests(&self) -> Vec<ChatRequest> {
        self.llm.requests.lock().unwrap().clone()
    }

    fn submitted(&self) -> Vec<String> {
        self.exec.submitted.lock().unwrap().clone()
    }
}

fn config(method: &str, iterations: u32, samples: u32) -> RunConfig {
    RunConfig {
        method: method.parse().unwrap(),
        iterations,
        samples,
        runs: 1,
        budget: BudgetConfig {
            baselines: false,
            repair_retries: 1,
            ..BudgetConfig::default()
        },
        ..RunConfig::default()
    }
}

fn worker() -> PathBuf {
    PathBuf::from("/nonexistent/stride")
}

fn start(cfg: RunConfig, dir: &Path, f: &Fakes) -> Result<Summary, SearchError> {
    stride_search::run_with(cfg, dir, &worker(), Some(f.services()), &Quiet)
}

fn resume(dir: &Path, f: &Fakes) -> Result<Summary, SearchError> {
    stride_search::resume_with(dir, &worker(), Some(f.services()), &Quiet)
}

#[test]
fn every_failure_class_is_recorded_and_repaired_up_to_the_cap() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // Sample by sample, first reply → repair.
    let f = fakes(
        Box::new(|it, s, a| {
            Some(
                match (it, s, a) {
                    (_, 0, _) => "FIT=0.5",
                    (_, 1, 0) => "REJECT=validate",
                    (_, 1, _) => "FIT=0.7",
                    (_, 2, _) => "FAIL=train_diverged",
                    (_, 3, 0) => "DIE",
                    (_, 3, _) => "CANCEL",
                    (_, 4, 0) => "NO_CODE",
                    (_, 4, _) => "REJECT=smoke_panic",
                    (_, 5, 0) => return None,
                    (_, 5, _) => "FIT=0.2",
                    (_, 6, 0) => "HANG",
                    (_, 6, _) => "FAIL=train_out_of_memory",
                    _ => unreachable!(),
                }
                .to_string(),
            )
        }),
        MarkerExecutor::default(),
        None,
    );
    let summary = start(config("stride", 1, 7), &run, &f).unwrap();
    let store = Store::open(&run).unwrap();
    let class_of = |id: &str| store.candidate(id).unwrap().unwrap().failure_class();
    assert_eq!(class_of("flat/i0/s0a0"), None);
    assert_eq!(class_of("flat/i0/s1a0"), Some(FailureClass::Validate));
    assert_eq!(class_of("flat/i0/s1a1"), None);
    assert_eq!(class_of("flat/i0/s2a0"), Some(FailureClass::TrainDiverged));
    assert_eq!(class_of("flat/i0/s2a1"), Some(FailureClass::TrainDiverged));
    assert_eq!(class_of("flat/i0/s3a0"), Some(FailureClass::TrainCrashed));
    assert_eq!(class_of("flat/i0/s3a1"), Some(FailureClass::TrainCancelled));
    assert_eq!(class_of("flat/i0/s4a0"), Some(FailureClass::Extract));
    assert_eq!(class_of("flat/i0/s4a1"), Some(FailureClass::SmokePanic));
    assert_eq!(class_of("flat/i0/s5a0"), Some(FailureClass::Llm));
    assert_eq!(class_of("flat/i0/s5a1"), None);
    assert_eq!(class_of("flat/i0/s6a0"), Some(FailureClass::TrainTimedOut));
    assert_eq!(
        class_of("flat/i0/s6a1"),
        Some(FailureClass::TrainOutOfMemory)
    );
    // The job past its time limit was cancelled by the loop, and says why it failed.
    assert_eq!(f.exec.cancelled.lock().unwrap().len(), 1);
    let hung = store.candidate("flat/i0/s6a0").unwrap().unwrap();
    assert!(
        hung.message().contains("past its 0.1 s limit"),
        "{}",
        hung.message()
    );
    // The executor's reason reaches the record.
    let died = store.candidate("flat/i0/s3a0").unwrap().unwrap();
    assert!(died.message().contains("node lost"), "{}", died.message());
    let cancelled = store.candidate("flat/i0/s3a1").unwrap().unwrap();
    assert!(
        cancelled.message().contains("preempted"),
        "{}",
        cancelled.message()
    );
    // Repairs: the cap is one, so nothing has an attempt 2; each repair quotes its error.
    assert!(store.candidate("flat/i0/s2a2").unwrap().is_none());
    let reqs = f.requests();
    assert_eq!(reqs.len(), 7 + 6, "7 first replies, 6 repairs");
    let repair = |s: u32| {
        reqs.iter()
            .find(|r| {
                r.turn
                    .as_ref()
                    .is_some_and(|t| t.sample == s && t.attempt == 1)
            })
            .unwrap()
            .messages
            .last()
            .unwrap()
            .content
            .clone()
    };
    assert!(
        repair(1).contains("(validate): marked validate"),
        "{}",
        repair(1)
    );
    assert!(repair(2).contains("(train_diverged)"), "{}", repair(2));
    assert!(repair(3).contains("(train_crashed)") && repair(3).contains("node lost"));
    assert!(repair(4).contains("(extract)"), "{}", repair(4));
    // Only checked candidates became jobs: s0, s1a1, s2 ×2, s3 ×2, s5a1, s6 ×2, and the final.
    assert_eq!(f.submitted().len(), 10, "{:?}", f.submitted());
    // Code success counts every decided reply: 3 of 13 trained.
    let sc = &summary.scores["flat"];
    assert!(
        (sc.code_success_rate.unwrap() - 3.0 / 13.0).abs() < 1e-12,
        "{sc:?}"
    );
    assert_eq!(sc.best_fitness, Some(0.7));
    // The final stage trained the best (s1a1) and scored it on every terrain of the task.
    let fin = &summary.final_stage["flat"];
    assert_eq!(fin.reward.as_deref(), Some("flat/i0/s1a1"));
    let seed0 = store.candidate("flat/final/seed0").unwrap().unwrap();
    assert_eq!(seed0.status(), Status::Trained);
    let terrains: Vec<TerrainKind> = seed0
        .terrain_evaluations()
        .iter()
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(terrains, TerrainKind::ALL);
    assert_eq!(fin.per_terrain.len(), 3);
    // It trained on all three at once (a block of lanes each), with the level curriculum; the
    // search candidates trained on the searched terrain alone.
    let specs = f.exec.specs.lock().unwrap().clone();
    let (finals, search): (Vec<_>, Vec<_>) = specs
        .iter()
        .partition(|s| s.eval.choice == PolicyChoice::Validated);
    assert_eq!(finals.len(), 1);
    assert_eq!(finals[0].sim.terrain.mix, TerrainKind::ALL);
    assert!(finals[0].train.curriculum.is_some());
    assert!(
        search
            .iter()
            .all(|s| s.sim.terrain.mix.is_empty() && s.sim.terrain.kind == TerrainKind::Flat)
    );
}

/// Iteration 0: s1 best (0.9). Iteration 1: both worse (0.3, 0.4). Iteration 2 then revises the
/// global best under STRIDE and iteration 1's best under Eureka.
fn selection_script() -> Box<Script> {
    Box::new(|it, s, _| {
        Some(
            match (it, s) {
                (0, 0) => "FIT=0.5",
                (0, 1) => "FIT=0.9",
                (1, 0) => "FIT=0.3",
                (1, 1) => "FIT=0.4",
                _ => "FIT=0.1",
            }
            .to_string(),
        )
    })
}

/// The reward the requests of iteration `it` revise (the assistant message they carry).
fn revised_in(reqs: &[ChatRequest], it: i64) -> Vec<String> {
    reqs.iter()
        .filter(|r| {
            r.turn
                .as_ref()
                .is_some_and(|t| t.iteration == it && t.attempt == 0)
        })
        .map(|r| {
            let assistant = &r.messages[r.messages.len() - 2].content;
            marker(assistant, "PLACE").unwrap_or("?").to_string()
        })
        .collect()
}

#[test]
fn stride_revises_the_global_best_and_eureka_the_iterations_best() {
    let dir = tempfile::tempdir().unwrap();
    let f = fakes(selection_script(), MarkerExecutor::default(), None);
    let s = start(config("stride", 3, 2), &dir.path().join("stride"), &f).unwrap();
    assert_eq!(revised_in(&f.requests(), 1), ["i0s1a0", "i0s1a0"]);
    assert_eq!(revised_in(&f.requests(), 2), ["i0s1a0", "i0s1a0"]);
    assert_eq!(
        s.iterations[2].best_so_far.as_ref().unwrap().id,
        "flat/i0/s1a0"
    );

    let f = fakes(selection_script(), MarkerExecutor::default(), None);
    let s = start(config("eureka", 3, 2), &dir.path().join("eureka"), &f).unwrap();
    assert_eq!(revised_in(&f.requests(), 1), ["i0s1a0", "i0s1a0"]);
    assert_eq!(revised_in(&f.requests(), 2), ["i1s1a0", "i1s1a0"]);
    // The global best is the same: selection changes what is revised, not what is reported.
    assert_eq!(
        s.iterations[2].best_so_far.as_ref().unwrap().id,
        "flat/i0/s1a0"
    );
    assert_eq!(
        s.final_stage["flat"].reward.as_deref(),
        Some("flat/i0/s1a0")
    );

    // The first iteration starts from the task's prompt alone (system + user).
    assert!(
        f.requests()
            .iter()
            .filter(|r| r.turn.as_ref().unwrap().iteration == 0)
            .all(|r| r.messages.len() == 2)
    );
}

#[test]
fn the_final_command_curriculum_can_leave_the_command_at_the_tasks_from_the_start() {
    let dir = tempfile::tempdir().unwrap();
    let final_curriculum = |name: &str, ramp: bool| {
        let f = fakes(selection_script(), MarkerExecutor::default(), None);
        let mut cfg = config("stride", 1, 1);
        cfg.budget.final_command_curriculum = ramp;
        start(cfg, &dir.path().join(name), &f).unwrap();
        let specs = f.exec.specs.lock().unwrap().clone();
        let fin = specs
            .iter()
            .find(|s| s.eval.choice == PolicyChoice::Validated)
            .unwrap()
            .clone();
        (fin.sim.command.lin_vel_x, fin.train.curriculum.unwrap())
    };
    assert!(!BudgetConfig::default().final_command_curriculum);
    let (command, ramped) = final_curriculum("ramp", true);
    assert_eq!(command, [2.5, 2.5], "the sprint task's command");
    assert_eq!(ramped, stride_rl::CurriculumConfig::default());
    assert!(ramped.command_start < command[1]);
    let (_, flat) = final_curriculum("flat", false);
    assert_eq!(flat.command_start, command[1]);
    assert!(flat.terrain_levels, "the terrain levels still move");
}

/// The candidates of a run and what became of them, for comparing runs.
fn outcomes(dir: &Path) -> Vec<(String, Status, Option<f64>)> {
    let store = Store::open(dir).unwrap();
    store
        .candidates("flat")
        .unwrap()
        .into_iter()
        .map(|c| (c.id.to_string(), c.status(), c.fitness()))
        .collect()
}

#[test]
fn a_crash_at_any_stage_resumes_without_retraining_or_reasking() {
    let dir = tempfile::tempdir().unwrap();
    let script = || -> Box<Script> {
        Box::new(|it, s, a| {
            Some(
                match (it, s, a) {
                    (0, 0, 0) => "REJECT=compile",
                    (0, 0, _) => "FIT=0.6",
                    (_, 1, _) => "FIT=0.4",
                    (i, _, _) => return Some(format!("FIT=0.{}", 2 + i)),
                }
                .to_string(),
            )
        })
    };
    let reference = dir.path().join("reference");
    let r = fakes(script(), MarkerExecutor::default(), None);
    start(config("stride", 2, 2), &reference, &r).unwrap();
    // Batches: i0 first replies, i0 repair, i1, final.
    assert_eq!(r.exec.batches.load(Ordering::SeqCst), 4);
    let (asked, trained) = (r.requests().len(), r.submitted().len());
    let crashes: Vec<(&str, MarkerExecutor, Option<usize>)> = vec![
        (
            "submitting iteration 0",
            MarkerExecutor {
                crash_at_submit: Some(0),
                ..Default::default()
            },
            None,
        ),
        (
            "submitting the repair",
            MarkerExecutor {
                crash_at_submit: Some(1),
                ..Default::default()
            },
            None,
        ),
        (
            "polling iteration 1",
            MarkerExecutor {
                crash_polling_after: Some(2),
                ..Default::default()
            },
            None,
        ),
        (
            "submitting the final stage",
            MarkerExecutor {
                crash_at_submit: Some(3),
                ..Default::default()
            },
            None,
        ),
        ("asking iteration 1", MarkerExecutor::default(), Some(3)),
    ];
    for (stage, exec, fail_llm_from) in crashes {
        let run = dir.path().join(stage.replace(' ', "-"));
        let first = fakes(script(), exec, fail_llm_from);
        let err = start(config("stride", 2, 2), &run, &first).unwrap_err();
        let second = fakes(script(), MarkerExecutor::default(), None);
        let summary = resume(&run, &second).unwrap();
        assert!(summary.finished, "{stage}: {err}");
        assert_eq!(outcomes(&run), outcomes(&reference), "{stage}");
        // Every reply was asked once over both sessions (a request that failed is asked again).
        let failed_asks = fail_llm_from.map_or(0, |n| first.requests().len() - n);
        assert_eq!(
            first.requests().len() + second.requests().len() - failed_asks,
            asked,
            "{stage}: {err}"
        );
        // No job whose outcome was written ran again.
        let mut all = first.submitted();
        all.extend(second.submitted());
        let mut unique = all.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), trained, "{stage}");
        assert_eq!(all.len(), trained, "{stage}: a job ran twice: {all:?}");
    }
}

#[test]
fn a_resumed_run_keeps_the_settings_it_started_with() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let train = dir.path().join("train.toml");
    let sim = dir.path().join("sim.toml");
    std::fs::write(&train, "[ppo]\nnum_envs = 64\n").unwrap();
    std::fs::write(&sim, "episode_length = 8.0\n").unwrap();
    let mut cfg = config("stride", 2, 1);
    cfg.train_config = Some(train.clone());
    cfg.sim_config = Some(sim.clone());
    let script = || -> Box<Script> { Box::new(|_, _, _| Some("FIT=0.5".to_string())) };
    let first = fakes(
        script(),
        MarkerExecutor {
            crash_at_submit: Some(1),
            ..Default::default()
        },
        None,
    );
    start(cfg, &run, &first).unwrap_err();
    // Edited after the start: a resume must not pick these up.
    std::fs::write(&train, "[ppo]\nnum_envs = 4\n").unwrap();
    std::fs::write(&sim, "episode_length = 2.0\n").unwrap();
    let second = fakes(script(), MarkerExecutor::default(), None);
    resume(&run, &second).unwrap();
    let specs = second.exec.specs.lock().unwrap().clone();
    assert_eq!(specs.len(), 2, "iteration 1 and the final training");
    for s in &specs {
        assert_eq!(s.train.ppo.num_envs, 64, "{}", s.id);
        assert_eq!(s.sim.episode_length, 8.0, "{}", s.id);
    }
    // The saved settings say so too, and a settings file that is not one is refused by name.
    let saved = stride_search::Settings::load(&run.join(stride_search::CONFIG_FILE)).unwrap();
    assert_eq!(saved.train.ppo.num_envs, 64);
    std::fs::write(run.join(stride_search::CONFIG_FILE), "iterations = 3\n").unwrap();
    let e = resume(&run, &second).unwrap_err().to_string();
    assert!(
        e.contains("run.toml") && e.contains("not the settings"),
        "{e}"
    );
}
