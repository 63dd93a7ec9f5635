//! `stride env info` and `stride env bench`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use serde_json::json;
use stride_robot::RobotSpec;
use stride_sim::bench::{BenchConfig, run_bench};
use stride_sim::{SimConfig, SimModel, TerrainKind};

/// `stride env …`
#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// Robot, joint table, observation/action sizes and terrain parameters.
    Info(InfoArgs),
    /// Environment steps per second against bare mj_step on the same model.
    Bench(BenchArgs),
}

/// Where the robot and the sim settings come from.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Robot folder with robot.urdf and robot.toml (default: the built-in humanoid16).
    #[arg(long, value_name = "DIR")]
    robot: Option<PathBuf>,
    /// Simulation settings file (TOML, fields of stride_sim::SimConfig; default: built-in defaults).
    #[arg(long, value_name = "FILE")]
    sim_config: Option<PathBuf>,
}

/// `stride env info`
#[derive(Debug, Args)]
pub struct InfoArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Terrain: flat, wave or random-uniform [default: the sim config's, else flat].
    #[arg(long)]
    terrain: Option<String>,
    /// Print the generated MuJoCo MJCF instead.
    #[arg(long)]
    mjcf: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `stride env bench`
#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Terrain: flat, wave, random-uniform, or all [default: the sim config's, else flat].
    #[arg(long)]
    terrain: Option<String>,
    /// Number of environments.
    #[arg(long, default_value_t = 64)]
    envs: usize,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Measuring time per terrain, split between the env loop and the bare mj_step loop [s].
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Random actions uniform in ±noise (0 holds the default pose).
    #[arg(long, default_value_t = 0.5)]
    action_noise: f32,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON (one object per terrain, one per line).
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: EnvCommand) -> Result<()> {
    match cmd {
        EnvCommand::Info(a) => info(a),
        EnvCommand::Bench(a) => bench(a),
    }
}

fn load_model(args: &ModelArgs, terrain: Option<TerrainKind>) -> Result<std::sync::Arc<SimModel>> {
    let spec = match &args.robot {
        Some(dir) => RobotSpec::load(dir)?,
        None => RobotSpec::humanoid16(),
    };
    let mut sim = match &args.sim_config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            toml::from_str::<SimConfig>(&text)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
        }
        None => SimConfig::default(),
    };
    if let Some(kind) = terrain {
        sim.terrain.kind = kind;
    }
    Ok(SimModel::new(spec, sim)?)
}

fn info(a: InfoArgs) -> Result<()> {
    let kind = a
        .terrain
        .as_deref()
        .map(str::parse::<TerrainKind>)
        .transpose()?;
    let model = load_model(&a.model, kind)?;
    if a.mjcf {
        print!("{}", model.mjcf);
        return Ok(());
    }
    let spec = &model.spec;
    let r = &spec.robot;
    if a.json {
        let joints: Vec<_> = r
            .actuated_joints()
            .enumerate()
            .map(|(i, j)| {
                json!({
                    "index": i, "name": j.name, "axis": j.axis, "lower": j.limits.lower, "upper": j.limits.upper,
                    "effort": j.limits.effort, "velocity": j.limits.velocity,
                    "default": spec.config.default_pose[i], "kp": spec.config.kp[i], "kd": spec.config.kd[i],
                })
            })
            .collect();
        let out = json!({
            "robot": r.name, "mass_kg": r.total_mass(), "standing_height_m": spec.standing_height(),
            "base_link": spec.config.base_link, "feet": spec.config.feet, "joints": joints,
            "num_observations": model.num_observations(), "num_actions": model.num_actions(),
            "physics_dt": model.sim.physics_dt, "substeps": model.sim.substeps, "control_dt": model.sim.control_dt(),
            "terrain": model.sim.terrain,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "robot      {} ({} links, {} actuated joints)",
        r.name,
        r.links.len(),
        r.num_dofs()
    );
    println!("mass       {:.2} kg", r.total_mass());
    println!(
        "height     {:.3} m standing in the default pose",
        spec.standing_height()
    );
    println!(
        "base       {} (standing height {:.3} m)",
        spec.config.base_link,
        model.standing_base_height()
    );
    println!("feet       {}", spec.config.feet.join(", "));
    println!(
        "control    {} Hz ({} physics steps of {} s); action scale {} rad",
        (1.0 / model.sim.control_dt()).round(),
        model.sim.substeps,
        model.sim.physics_dt,
        spec.config.action_scale
    );
    println!(
        "sizes      observation {}, action {}",
        model.num_observations(),
        model.num_actions()
    );
    let t = &model.sim.terrain;
    println!(
        "terrain    {} — {} m long, {} lanes of {} m (difficulty levels), cell {} m, seed {}",
        t.kind, t.length, t.levels, t.lane_width, t.cell, t.seed
    );
    match t.kind {
        TerrainKind::Flat => {}
        TerrainKind::Wave => println!(
            "           amplitude {} m, wavelength {} m",
            t.wave.amplitude, t.wave.wavelength
        ),
        TerrainKind::RandomUniform => println!(
            "           height range ±{} m, step {} m, patch {} m",
            t.random_uniform.height_range, t.random_uniform.step, t.random_uniform.patch
        ),
    }
    println!("\njoints\n{}", spec.joint_table());
    println!("links\n{}", spec.link_table());
    Ok(())
}

fn bench(a: BenchArgs) -> Result<()> {
    let kinds: Vec<Option<TerrainKind>> = match a.terrain.as_deref() {
        Some("all") => TerrainKind::ALL.into_iter().map(Some).collect(),
        Some(name) => vec![Some(name.parse()?)],
        None => vec![None],
    };
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        anyhow::bail!("--seconds: {} must be a positive number", a.seconds);
    }
    if !(a.action_noise.is_finite() && a.action_noise >= 0.0) {
        anyhow::bail!("--action-noise: {} must be a number >= 0", a.action_noise);
    }
    if !a.json {
        println!("| terrain | envs | threads | env steps/s | mj_step/s | substeps | efficiency |");
        println!("|---|---|---|---|---|---|---|");
    }
    for kind in kinds {
        let model = load_model(&a.model, kind)?;
        let cfg = BenchConfig {
            envs: a.envs,
            threads: a.threads,
            seconds: a.seconds,
            seed: a.seed,
            action_noise: a.action_noise,
        };
        let r = run_bench(model, &cfg)?;
        if a.json {
            println!("{}", serde_json::to_string(&r)?);
        } else {
            println!(
                "| {} | {} | {} | {:.0} | {:.0} | {} | {:.3} |",
                r.terrain,
                r.envs,
                r.threads,
                r.env_steps_per_s,
                r.mj_steps_per_s,
                r.substeps,
                r.efficiency
            );
        }
    }
    Ok(())
}
