//! `stride train` and `stride eval`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use stride_reward::Reward;
use stride_rl::{EvalConfig, TrainConfig};
use stride_robot::RobotSpec;
use stride_search::WorkerJob;
use stride_sim::{SimConfig, TerrainKind};

/// `stride train`
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Reward: `human`, `sparse`, or a reward source file FILE.rs.
    #[arg(long, default_value = "human")]
    reward: String,
    /// Terrain: flat, wave or random-uniform.
    #[arg(long, default_value = "flat")]
    terrain: String,
    /// Robot folder with robot.urdf and robot.toml (default: the built-in humanoid16).
    #[arg(long, value_name = "DIR")]
    robot: Option<PathBuf>,
    /// Environment steps to train for.
    #[arg(long, default_value_t = 20_000_000)]
    steps: u64,
    /// Also stop after this many minutes of wall time.
    #[arg(long, value_name = "M")]
    max_minutes: Option<f64>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder (policy.json, checkpoints/, metrics.jsonl, tb/, config.json).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Training settings file (TOML: `[ppo]` and the TrainConfig fields).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Simulation settings file (TOML, SimConfig fields).
    #[arg(long, value_name = "FILE")]
    sim_config: Option<PathBuf>,
    /// Threads for environments and gradients.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Success threshold: mean forward speed of an episode [m/s].
    #[arg(long, default_value_t = 1.0)]
    target_speed: f64,
    /// Forward speed command given to the policy [m/s] (default: the target speed).
    #[arg(long)]
    command: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `stride eval`
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    policy: crate::policy_args::PolicyArgs,
    /// Episodes.
    #[arg(long, default_value_t = 32)]
    episodes: usize,
    /// Episode length [s].
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Success threshold [m/s] (default: the training target).
    #[arg(long)]
    target_speed: Option<f64>,
    /// Threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Write the first episode's body poses to this JSON file.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub(crate) fn read_toml<T: serde::de::DeserializeOwned + Default>(
    path: Option<&PathBuf>,
) -> Result<T> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

pub(crate) fn robot(dir: Option<&PathBuf>) -> Result<RobotSpec> {
    Ok(match dir {
        Some(d) => RobotSpec::load(d)?,
        None => RobotSpec::humanoid16(),
    })
}

/// The progress bar of a training run.
pub fn progress_bar() -> ProgressBar {
    let b = ProgressBar::new(1000);
    b.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {percent:>3}% eta {eta} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    b
}

pub fn train(a: TrainArgs) -> Result<()> {
    // Built-in rewards take the same path as LLM-written ones: their source is checked, compiled
    // and trained in a sandboxed worker.
    let (reward_name, builtin_source) = match stride_reward::builtin(&a.reward) {
        Some(r) => (r.name().to_string(), Some(r.source())),
        None if a.reward.ends_with(".rs") => (a.reward.clone(), None),
        None => bail!(
            "--reward: unknown reward `{}` (expected human, sparse or FILE.rs)",
            a.reward
        ),
    };
    let kind: TerrainKind = a.terrain.parse()?;
    let mut sim: SimConfig = read_toml(a.sim_config.as_ref())?;
    sim.terrain.kind = kind;
    if !(a.target_speed.is_finite() && a.target_speed >= 0.0) {
        bail!("--target-speed: {} must be a number >= 0", a.target_speed);
    }
    let command = a.command.unwrap_or(a.target_speed);
    sim.command.lin_vel_x = [command, command];
    let mut train: TrainConfig = read_toml(a.config.as_ref())?;
    train.total_steps = a.steps;
    train.max_minutes = a.max_minutes.or(train.max_minutes);
    train.seed = a.seed;
    train.threads = a.threads;
    train.target_speed = a.target_speed;
    train.validate()?;
    let spec = robot(a.robot.as_ref())?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    let resolved =
        serde_json::json!({ "reward": reward_name, "robot": a.robot, "sim": sim, "train": train });
    std::fs::write(
        a.out.join("config.json"),
        serde_json::to_string_pretty(&resolved)?,
    )?;
    let source = match builtin_source {
        Some(text) => {
            let path = a.out.join("reward.rs");
            std::fs::write(&path, text)
                .with_context(|| format!("{}: cannot write", path.display()))?;
            path
        }
        None => PathBuf::from(&a.reward),
    };
    let job = WorkerJob {
        source,
        reward: reward_name,
        robot: a.robot.clone(),
        sim,
        train,
        out: a.out.clone(),
    };
    crate::candidate::train_candidate(&job, &spec, a.quiet)
}

pub fn eval(a: EvalArgs) -> Result<()> {
    let p = a.policy.load()?;
    let (ckpt, spec) = (&p.ckpt, p.spec);
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        bail!("--seconds: {} must be a positive number", a.seconds);
    }
    let target = a.target_speed.unwrap_or(ckpt.train.target_speed);
    let cfg = EvalConfig {
        terrain: p.terrain,
        level: a.policy.level,
        episodes: a.episodes,
        episode_length: a.seconds,
        seed: a.policy.seed,
        threads: a.threads,
        target_speed: target,
        command: Some(p.command),
        record: a.record.is_some(),
    };
    let r = stride_rl::evaluate(ckpt, spec, &cfg)?;
    if let (Some(path), Some(rec)) = (&a.record, &r.recording) {
        std::fs::write(path, serde_json::to_vec(rec)?)
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        let f = &r.fitness;
        println!(
            "{}: {} episodes of {} s: mean speed {:.3} m/s (no-fall {:.3}), success {:.0}%, falls {:.0}%, mean length {:.2} s",
            r.terrain,
            f.episodes,
            a.seconds,
            f.mean_speed,
            r.no_fall_speed,
            100.0 * f.success_rate,
            100.0 * f.fall_rate,
            f.mean_episode_length_s
        );
    }
    Ok(())
}

/// `stride bench update`
#[derive(Debug, Args)]
pub struct UpdateBenchArgs {
    /// Minibatch rows.
    #[arg(long, default_value_t = 4096)]
    batch: usize,
    /// Observation size.
    #[arg(long, default_value_t = 62)]
    obs: usize,
    /// Action size.
    #[arg(long, default_value_t = 16)]
    act: usize,
    /// Hidden layers (actor and critic).
    #[arg(long, num_args = 1.., default_values_t = [256, 128])]
    hidden: Vec<usize>,
    /// Gradient threads.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Measuring time [s].
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
}

pub fn bench_update(a: UpdateBenchArgs) -> Result<()> {
    if a.batch == 0 || a.obs == 0 || a.act == 0 || a.threads == 0 || a.hidden.contains(&0) {
        bail!("--batch, --obs, --act, --threads and --hidden must be at least 1");
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        bail!("--seconds: {} must be a positive number", a.seconds);
    }
    let r = stride_rl::bench::bench_update(a.batch, a.obs, a.act, &a.hidden, a.threads, a.seconds);
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}
