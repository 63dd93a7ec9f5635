//! `stride bench walk`: how soon the human reward's policy first walks, for each training
//! variant × terrain × seed, with the loop's speed beside the environment's alone on the same
//! threads.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use stride_rl::{TrainConfig, TrainSetup, WalkCriterion, WalkResult, walk_bench};
use stride_sim::bench::{BenchConfig, run_bench};
use stride_sim::{SimConfig, SimModel, TerrainKind};

/// `stride bench walk`
#[derive(Debug, Args)]
pub struct WalkBenchArgs {
    /// Training variant NAME=FILE (a training settings TOML, as `stride train --config`); repeat
    /// to compare. Default: one variant, `default`, the built-in settings.
    #[arg(long = "variant", value_name = "NAME=FILE")]
    variants: Vec<String>,
    /// Terrains to train and score on (repeat).
    #[arg(long = "terrain", default_values = ["flat", "random-uniform"])]
    terrains: Vec<String>,
    /// Seeds: N of them, from `--first-seed` on.
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// The first seed (to spread one table's seeds over several processes).
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Environment-step budget of each training: a policy that has not walked by then counts
    /// as not walking.
    #[arg(long, default_value_t = 12_000_000)]
    steps: u64,
    /// Score a checkpoint about every this many environment steps (rounded to whole iterations).
    #[arg(long, default_value_t = 400_000)]
    check_steps: u64,
    /// Held episodes per check.
    #[arg(long, default_value_t = 32)]
    episodes: usize,
    /// Length of each held episode [s].
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Forward command in training and in the held episodes [m/s]. The human reward tracks its
    /// command, so a policy asked for exactly the target speed averages just under it.
    #[arg(long, default_value_t = 1.5)]
    command: f64,
    /// Mean held speed that counts as walking [m/s].
    #[arg(long, default_value_t = 1.0)]
    target_speed: f64,
    /// Threads for environments and gradients (the environment alone is measured on as many).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Simulation settings file (TOML, SimConfig fields).
    #[arg(long, value_name = "FILE")]
    sim_config: Option<PathBuf>,
    /// Where the trainings write their checkpoints and `walk.json` goes.
    #[arg(long, value_name = "DIR", default_value = "runs/bench-walk")]
    out: PathBuf,
}

#[derive(Serialize)]
struct Row {
    variant: String,
    /// Environment steps per second of the environments alone, same envs and threads.
    env_steps_per_s: f64,
    result: WalkResult,
}

fn variants(a: &WalkBenchArgs) -> Result<Vec<(String, TrainConfig)>> {
    if a.variants.is_empty() {
        return Ok(vec![("default".into(), TrainConfig::default())]);
    }
    a.variants
        .iter()
        .map(|v| {
            let Some((name, file)) = v.split_once('=') else {
                bail!("--variant {v}: expected NAME=FILE");
            };
            let path = PathBuf::from(file);
            let cfg: TrainConfig = crate::train_cmd::read_toml(Some(&path))?;
            Ok((name.to_string(), cfg))
        })
        .collect()
}

pub fn bench_walk(a: WalkBenchArgs) -> Result<()> {
    if !(a.command.is_finite() && a.target_speed.is_finite() && a.seconds > 0.0) {
        bail!("--command, --target-speed and --seconds must be finite numbers, --seconds > 0");
    }
    if a.seeds == 0 || a.episodes == 0 || a.check_steps == 0 {
        bail!("--seeds, --episodes and --check-steps must be at least 1");
    }
    let terrains: Vec<TerrainKind> = a
        .terrains
        .iter()
        .map(|t| t.parse())
        .collect::<Result<_, _>>()?;
    let variants = variants(&a)?;
    let base_sim: SimConfig = crate::train_cmd::read_toml(a.sim_config.as_ref())?;
    let spec = stride_robot::RobotSpec::humanoid16();
    let criterion = WalkCriterion {
        episodes: a.episodes,
        episode_length_s: a.seconds,
        command: a.command,
        target_speed: a.target_speed,
        seed: 1_000_003,
    };
    let mut rows = Vec::new();
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    let path = a.out.join("walk.json");
    println!(
        "| variant | terrain | seed | walks after | env steps | held m/s (falls) | loop env steps/s | env alone | loop ÷ env | cores busy |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, cfg) in &variants {
        for &terrain in &terrains {
            let mut sim = base_sim.clone();
            sim.terrain.kind = terrain;
            sim.command.lin_vel_x = [a.command, a.command];
            let env = run_bench(
                SimModel::new(spec.clone(), sim.clone())?,
                &BenchConfig {
                    envs: cfg.ppo.num_envs,
                    threads: a.threads,
                    seconds: 10.0,
                    seed: 0,
                    action_noise: 0.5,
                },
            )?;
            for seed in a.first_seed..a.first_seed.saturating_add(a.seeds) {
                let mut train = cfg.clone();
                train.total_steps = a.steps;
                train.seed = seed;
                train.threads = a.threads;
                train.target_speed = a.target_speed;
                let batch = train.ppo.batch_size().max(1) as u64;
                train.checkpoint_every =
                    (a.check_steps as f64 / batch as f64).round().max(1.0) as u64;
                train.validate()?;
                let out = a
                    .out
                    .join(name)
                    .join(terrain.name())
                    .join(format!("seed{seed}"));
                std::fs::create_dir_all(&out)
                    .with_context(|| format!("{}: cannot create", out.display()))?;
                let setup = TrainSetup {
                    spec: spec.clone(),
                    robot_dir: None,
                    sim: sim.clone(),
                    train,
                    out,
                };
                let result = walk_bench(&setup, &stride_reward::HUMAN, &criterion)?;
                let walked = match &result.first_walk {
                    Some(c) => format!(
                        "**{:.2} min** | {:.2} M | {:.2} ({:.0} %)",
                        c.train_s / 60.0,
                        c.env_steps as f64 / 1e6,
                        c.fitness.mean_speed,
                        c.fitness.fall_rate * 100.0
                    ),
                    None => {
                        let best = result
                            .checks
                            .iter()
                            .map(|c| c.fitness.mean_speed)
                            .fold(f64::NAN, f64::max);
                        format!(
                            "not by {:.1} M steps | – | best {best:.2}",
                            a.steps as f64 / 1e6
                        )
                    }
                };
                println!(
                    "| {name} | {terrain} | {seed} | {walked} | {:.0} | {:.0} | {:.2} | {:.2} |",
                    result.loop_steps_per_s,
                    env.env_steps_per_s,
                    result.loop_steps_per_s / env.env_steps_per_s,
                    result.cores_busy
                );
                rows.push(Row {
                    variant: name.clone(),
                    env_steps_per_s: env.env_steps_per_s,
                    result,
                });
                // Written after every training, so a benchmark stopped early keeps what it did.
                std::fs::write(&path, serde_json::to_string_pretty(&rows)?)
                    .with_context(|| format!("{}: cannot write", path.display()))?;
            }
        }
    }
    eprintln!("every check: {}", path.display());
    Ok(())
}
