//! `stride run`: the search loop with a live terminal view, then the summary table.

use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use stride_search::{Event, RunConfig, SearchObserver, Summary};

use crate::search_board::SearchBoard;

/// `stride run`
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Run settings file (TOML, the RunConfig fields); the flags below override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Task file, or a shipped task by name: sprint, walk [default: sprint].
    #[arg(long, value_name = "FILE")]
    task: Option<PathBuf>,
    /// Terrain: flat, wave, random-uniform, or all (each of the task's terrains in turn)
    /// [default: the task's first].
    #[arg(long)]
    terrain: Option<String>,
    /// stride or eureka [default: stride].
    #[arg(long)]
    method: Option<stride_llm::Method>,
    /// Search iterations [default: 3].
    #[arg(long, value_name = "N")]
    iterations: Option<u32>,
    /// Candidates per iteration (K) [default: 4].
    #[arg(long, value_name = "K")]
    samples: Option<u32>,
    /// Rewards each iteration revises: 1 = the method's own selection, P > 1 = the P best so
    /// far, one per sample in turn (a population) [default: 1].
    #[arg(long, value_name = "P")]
    population: Option<u32>,
    /// Final trainings (seeds) of the best reward (R) [default: 1].
    #[arg(long, value_name = "R")]
    runs: Option<u32>,
    /// Candidates trained at once (J) [default: 2].
    #[arg(long, value_name = "J")]
    jobs: Option<u32>,
    /// Threads per training worker [default: 0 = the cores divided by J]; results do not
    /// depend on it.
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Where trainings run: local (child processes here, J at a time), slurm (sbatch job arrays;
    /// `[executor.slurm]` of the config) or ray (a Ray cluster's Jobs API; `[executor.ray]`)
    /// [default: local].
    #[arg(long, value_name = "local|slurm|ray")]
    executor: Option<stride_search::ExecutorKind>,
    /// Where the kernel lacks a sandbox layer: warn and go on, or refuse to run [default: warn].
    #[arg(long, value_name = "warn|refuse")]
    missing_sandbox_layers: Option<stride_search::MissingLayers>,
    /// LLM backend: offline, openai, anthropic, replay:DIR (the same requests), replay-turns:DIR
    /// (the replies recorded at the same turns, on any budget) or manual:DIR [default: offline].
    #[arg(long, value_name = "BACKEND")]
    llm: Option<String>,
    /// Model name (openai, anthropic).
    #[arg(long)]
    llm_model: Option<String>,
    /// Server base URL (openai, anthropic), e.g. http://127.0.0.1:8080/v1.
    #[arg(long, value_name = "URL")]
    llm_url: Option<String>,
    /// Environment variable with the API key ("" for none).
    #[arg(long, value_name = "VAR")]
    llm_key_env: Option<String>,
    /// Also record every LLM reply into DIR (replay it with --llm replay:DIR).
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// A human-written reward to start from (human initialisation).
    #[arg(long, value_name = "FILE.rs")]
    init_reward: Option<PathBuf>,
    /// Human feedback added to every reflection.
    #[arg(long, value_name = "TEXT", conflicts_with_all = ["feedback_file", "interactive"])]
    feedback: Option<String>,
    /// A file of human feedback added to every reflection.
    #[arg(long, value_name = "FILE", conflicts_with = "interactive")]
    feedback_file: Option<PathBuf>,
    /// Ask for feedback on the terminal between iterations.
    #[arg(long)]
    interactive: bool,
    /// Wall-time guard of one candidate's training, in minutes [default: 10]. The budget is
    /// --candidate-steps; the guard only stops a training that would overrun, and says so.
    #[arg(long, value_name = "M")]
    candidate_minutes: Option<f64>,
    /// Environment steps per candidate [default: 600000].
    #[arg(long, value_name = "N")]
    candidate_steps: Option<u64>,
    /// Wall-time guard of each final training, in minutes [default: 60].
    #[arg(long, value_name = "M")]
    final_minutes: Option<f64>,
    /// Environment steps of each final training [default: 4000000].
    #[arg(long, value_name = "N")]
    final_steps: Option<u64>,
    /// Held evaluation episodes per policy [default: 32].
    #[arg(long, value_name = "N")]
    eval_episodes: Option<usize>,
    /// Skip the human and sparse baselines (no human-normalised score).
    #[arg(long)]
    no_baselines: bool,
    /// Training settings file for every training (TOML, as `stride train --config`).
    #[arg(long, value_name = "FILE")]
    train_config: Option<PathBuf>,
    /// Simulation settings file (TOML).
    #[arg(long, value_name = "FILE")]
    sim_config: Option<PathBuf>,
    /// Robot folder [default: the built-in humanoid16].
    #[arg(long, value_name = "DIR")]
    robot: Option<PathBuf>,
    /// Folder of prompt templates overriding the method's.
    #[arg(long, value_name = "DIR")]
    prompts: Option<PathBuf>,
    /// Seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Run directory [default: runs/<task>-<method>-<unix time>].
    #[arg(long, value_name = "DIR", conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Continue the run in DIR (its settings come from DIR/run.toml).
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// No live view.
    #[arg(long)]
    quiet: bool,
    /// Print summary.json instead of the table at the end.
    #[arg(long)]
    json: bool,
    /// Seconds of video of the final policy on each terrain, rendered headless into
    /// RUN_DIR/media/ at the end (0: none).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    media_seconds: f64,
}

impl RunArgs {
    fn config(&self) -> Result<RunConfig> {
        let mut c = match &self.config {
            Some(p) => RunConfig::load(p)?,
            None => RunConfig::default(),
        };
        macro_rules! set {
            ($($field:ident).+ = $v:expr) => {
                if let Some(v) = $v.clone() {
                    c.$($field).+ = v;
                }
            };
        }
        set!(task = self.task);
        set!(method = self.method);
        set!(iterations = self.iterations);
        set!(samples = self.samples);
        set!(population = self.population);
        set!(runs = self.runs);
        set!(jobs = self.jobs);
        set!(seed = self.seed);
        set!(budget.candidate_minutes = self.candidate_minutes);
        set!(budget.candidate_steps = self.candidate_steps);
        set!(budget.final_minutes = self.final_minutes);
        set!(budget.final_steps = self.final_steps);
        set!(budget.eval_episodes = self.eval_episodes);
        set!(budget.threads = self.threads);
        set!(sandbox.missing_layers = self.missing_sandbox_layers);
        set!(executor.kind = self.executor);
        for (slot, v) in [
            (&mut c.init_reward, &self.init_reward),
            (&mut c.feedback_file, &self.feedback_file),
            (&mut c.train_config, &self.train_config),
            (&mut c.sim_config, &self.sim_config),
            (&mut c.robot, &self.robot),
            (&mut c.prompts, &self.prompts),
            (&mut c.llm.record, &self.record),
        ] {
            if v.is_some() {
                slot.clone_from(v);
            }
        }
        if self.terrain.is_some() {
            c.terrain.clone_from(&self.terrain);
        }
        if self.feedback.is_some() {
            c.feedback.clone_from(&self.feedback);
        }
        if let Some(b) = &self.llm {
            c.llm.set_backend(b);
        }
        if self.llm_model.is_some() {
            c.llm.model.clone_from(&self.llm_model);
        }
        if self.llm_url.is_some() {
            c.llm.base_url.clone_from(&self.llm_url);
        }
        if self.llm_key_env.is_some() {
            c.llm.api_key_env.clone_from(&self.llm_key_env);
        }
        c.interactive |= self.interactive;
        if self.no_baselines {
            c.budget.baselines = false;
        }
        Ok(c)
    }
}

/// The live view: a header line (stage, best so far) and one line per candidate in flight; and
/// the TensorBoard events of the search.
struct View {
    board: SearchBoard,
    multi: MultiProgress,
    header: ProgressBar,
    bars: Mutex<HashMap<String, ProgressBar>>,
    tty: bool,
    quiet: bool,
}

impl View {
    fn new(quiet: bool, run_dir: &Path) -> View {
        let tty = std::io::stderr().is_terminal() && !quiet;
        let multi = MultiProgress::new();
        if !tty {
            multi.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        }
        let header = multi.add(ProgressBar::new_spinner());
        header.set_style(
            ProgressStyle::with_template("{spinner} {elapsed_precise} {msg}").expect("template"),
        );
        header.enable_steady_tick(std::time::Duration::from_millis(200));
        View {
            board: SearchBoard::new(run_dir),
            multi,
            header,
            bars: Mutex::new(HashMap::new()),
            tty,
            quiet,
        }
    }

    fn bar(&self, id: &str) -> ProgressBar {
        let mut bars = self.bars.lock().unwrap_or_else(|e| e.into_inner());
        bars.entry(id.to_string())
            .or_insert_with(|| {
                let b = self.multi.add(ProgressBar::new(1000));
                b.set_style(
                    ProgressStyle::with_template("  {prefix:<22} [{bar:24}] {msg}")
                        .expect("template")
                        .progress_chars("=> "),
                );
                b.set_prefix(id.to_string());
                b
            })
            .clone()
    }

    fn say(&self, line: String) {
        if self.quiet {
            return;
        }
        if self.tty {
            self.multi.suspend(|| eprintln!("{line}"));
        } else {
            eprintln!("{line}");
        }
    }
}

impl SearchObserver for View {
    fn event(&self, e: &Event<'_>) {
        match e {
            Event::Estimate(e) => self.say(e.to_string()),
            Event::SandboxLayersMissing(missing) => self.say(format!(
                "WARNING: the worker sandbox lacks {} on this machine; candidate code runs with the other layers only (set [sandbox] missing_layers = \"refuse\" or --missing-sandbox-layers refuse to stop instead)",
                missing.join(", ")
            )),
            Event::Stage { terrain, what } => {
                self.header.set_message(format!("[{terrain}] {what}"));
                self.say(format!("[{terrain}] {what}"));
            }
            Event::Candidate { id, state, detail } => {
                let b = self.bar(id);
                b.set_message(format!("{state} {detail}"));
                if matches!(*state, "trained" | "failed" | "rejected") {
                    b.finish_and_clear();
                    self.bars
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .remove(*id);
                    self.say(format!("  {id}: {state} {detail}"));
                }
            }
            Event::Training {
                id,
                fraction,
                speed,
            } => {
                let b = self.bar(id);
                b.set_position((fraction * 1000.0) as u64);
                b.set_message(format!("training | speed {speed:.2} m/s"));
            }
            Event::Iteration(r) => {
                if let Err(e) = self.board.write(r) {
                    self.say(format!("WARNING: TensorBoard events not written: {e}"));
                }
            }
            Event::Summary(s) => {
                let best = s
                    .iterations
                    .iter()
                    .rev()
                    .find_map(|i| i.best_so_far.as_ref())
                    .map_or("—".to_string(), |b| {
                        format!("{:.3} m/s ({})", b.fitness, b.id)
                    });
                self.header
                    .set_message(format!("{} | best so far {best}", s.stage));
            }
        }
    }

    fn human_feedback(&self, terrain: &str, iteration: i64, best: &str) -> Option<String> {
        self.multi.suspend(|| {
            eprintln!(
                "\n[{terrain}] after iteration {iteration}: best {best}\nfeedback for the next iteration (Enter for none): "
            );
            let mut line = String::new();
            std::io::stdin().read_line(&mut line).ok()?;
            Some(line.trim().to_string())
        })
    }
}

fn default_dir(c: &RunConfig) -> PathBuf {
    let stem = c
        .task
        .file_stem()
        .map_or("run".into(), |s| s.to_string_lossy().to_string());
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{stem}-{}-{now}", c.method))
}

pub fn run(a: RunArgs) -> Result<()> {
    let min = stride_render::SNAPSHOT_TIMES[2];
    if !(a.media_seconds == 0.0 || (a.media_seconds >= min && a.media_seconds <= 600.0)) {
        anyhow::bail!(
            "--media-seconds: {} must be 0 (no media) or in {min}..=600 (the pose strip is drawn at {:?} s)",
            a.media_seconds,
            stride_render::SNAPSHOT_TIMES
        );
    }
    let exe = std::env::current_exe().context("cannot find the stride executable for workers")?;
    let (view, summary): (View, Summary) = match &a.resume {
        Some(dir) => {
            let view = View::new(a.quiet, dir);
            let summary = stride_search::resume(dir, &exe, &view)?;
            (view, summary)
        }
        None => {
            let cfg = a.config()?;
            let dir = a.out.clone().unwrap_or_else(|| default_dir(&cfg));
            let view = View::new(a.quiet, &dir);
            view.say(format!("run directory: {}", dir.display()));
            let summary = stride_search::run(cfg, &dir, &exe, &view)?;
            (view, summary)
        }
    };
    view.header.finish_and_clear();
    if a.media_seconds > 0.0 {
        media(&summary, a.media_seconds, a.quiet);
    }
    // The run's results are safe in its directory whatever happens here: a report that cannot
    // be written is said, and `stride report DIR` can make it again.
    let dir = &summary.run_dir;
    let report = stride_report::write_report(dir, None, &dir.join(stride_report::REPORT_FILE));
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", summary.table());
    }
    match report {
        // stdout carries the JSON summary alone with --json.
        Ok(p) if a.json => eprintln!("report: {}", p.display()),
        Ok(p) => println!("report: {}", p.display()),
        Err(e) => eprintln!("warning: the report could not be written: {e}"),
    }
    Ok(())
}

/// Renders the final policy on every terrain; a machine without EGL or ffmpeg loses the videos, not
/// the run.
fn media(summary: &Summary, seconds: f64, quiet: bool) {
    for m in stride_render::render_run_media(&summary.run_dir, summary, seconds) {
        match &m.outcome {
            Ok(s) if !quiet => eprintln!(
                "{}: {} s of the final policy ({} falls) in {}",
                m.terrain,
                seconds,
                s.falls,
                m.paths
                    .video
                    .as_deref()
                    .unwrap_or(m.policy.as_path())
                    .display()
            ),
            Ok(_) => {}
            Err(e) => eprintln!("warning: {}: no video of the final policy: {e}", m.terrain),
        }
    }
}
