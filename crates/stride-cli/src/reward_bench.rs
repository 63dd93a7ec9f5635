//! `stride bench reward`: the cost of one reward evaluation against one environment step, and the
//! median compile time of a reward. The benchmark loads the library in its own process (it is
//! trusted code from the repository); `stride train` never does.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use stride_reward::{
    Compiler, GuardedReward, LoadedReward, Progress, Reward, Terms, smoke_states, validate,
};
use stride_robot::RobotSpec;
use stride_sim::{Env, SimConfig, SimModel};

/// `stride bench reward`
#[derive(Debug, Args)]
pub struct RewardBenchArgs {
    /// Reward source to measure.
    #[arg(default_value = "rewards/good/sprint_terms.rs")]
    file: PathBuf,
    /// Fresh compilations to time (the cache is bypassed).
    #[arg(long, default_value_t = 7)]
    compiles: usize,
    /// Seconds per timing loop.
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
}

#[derive(Serialize)]
struct RewardBench {
    file: String,
    lines: usize,
    compile_median_s: f64,
    compile_min_s: f64,
    reward_ns_per_call: f64,
    guarded_reward_ns_per_call: f64,
    env_step_ns: f64,
    reward_share_of_env_step: f64,
}

pub fn bench_reward(a: RewardBenchArgs) -> Result<()> {
    if a.compiles == 0 || !(a.seconds.is_finite() && a.seconds > 0.0) {
        bail!("--compiles must be at least 1 and --seconds positive");
    }
    let source = std::fs::read_to_string(&a.file)
        .with_context(|| format!("{}: cannot read", a.file.display()))?;
    validate(&source)?;
    let spec = RobotSpec::humanoid16();
    let cache = std::env::temp_dir().join(format!("stride-bench-{}", std::process::id()));
    let compiler = Compiler {
        cache_dir: cache.clone(),
        ..Compiler::default()
    };
    let mut times = Vec::new();
    let mut library = None;
    for i in 0..a.compiles {
        // A different trailing comment gives a different hash, so every round really compiles.
        let src = format!("{source}\n// round {i}\n");
        let t0 = Instant::now();
        let c = compiler.compile(&src, &spec)?;
        times.push(t0.elapsed().as_secs_f64());
        library = Some(c.library);
    }
    times.sort_by(f64::total_cmp);
    let library = library.expect("compiled at least once");
    let states = smoke_states(&spec, 3).map_err(anyhow::Error::msg)?;
    let reward = LoadedReward::load(&library, "bench")?;
    let reward_ns = ns_per_call(&states, a.seconds, |s, p, t| {
        reward.call(s, p, t).unwrap_or(0.0)
    });
    // The same library behind the training-time checks (timing, finiteness of every term).
    let guarded = GuardedReward::new(LoadedReward::load(&library, "bench")?);
    let guarded_ns = ns_per_call(&states, a.seconds, |s, p, t| guarded.evaluate(s, p, t));
    let model = SimModel::new(spec, SimConfig::default())?;
    let mut env = Env::new(model.clone(), 0);
    let zero = vec![0.0f32; model.num_actions()];
    let (mut steps, t0) = (0u64, Instant::now());
    while t0.elapsed().as_secs_f64() < a.seconds {
        if env.step(&zero).done() {
            env.reset();
        }
        steps += 1;
    }
    let env_ns = t0.elapsed().as_secs_f64() * 1e9 / steps as f64;
    let _ = std::fs::remove_dir_all(&cache);
    let r = RewardBench {
        file: a.file.display().to_string(),
        lines: source.lines().count(),
        compile_median_s: times[times.len() / 2],
        compile_min_s: times[0],
        reward_ns_per_call: reward_ns,
        guarded_reward_ns_per_call: guarded_ns,
        env_step_ns: env_ns,
        reward_share_of_env_step: reward_ns / env_ns,
    };
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}

/// Mean wall time of one call of `reward` over `states`, looping for `seconds`.
fn ns_per_call(
    states: &[stride_sim::State],
    seconds: f64,
    reward: impl Fn(&stride_sim::State, &Progress, &mut Terms) -> f64,
) -> f64 {
    let mut terms = Terms::EMPTY;
    let progress = Progress::START;
    let (mut calls, mut sink) = (0u64, 0.0);
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < seconds {
        for s in states {
            terms.clear();
            sink += reward(s, &progress, &mut terms);
        }
        calls += states.len() as u64;
    }
    std::hint::black_box(sink);
    t0.elapsed().as_secs_f64() * 1e9 / calls as f64
}
