//! `stride env bench`: environment steps per second against bare `mj_step` on the same model, in
//! the same process, with the same thread count and the same kind of random actions.
//!
//! The two loops alternate in short rounds, so a change in machine load hits both alike; the ratio
//! `env_steps_per_s × substeps / mj_steps_per_s` is the share of physics throughput the wrapper keeps
//! (1.0 = no overhead).

use std::sync::Arc;
use std::time::{Duration, Instant};

use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::Serialize;

use crate::error::SimError;
use crate::model::SimModel;
use crate::vec_env::{VecEnv, env_seed};

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Environments.
    pub envs: usize,
    /// Threads.
    pub threads: usize,
    /// Total measuring time, split evenly between the two loops \[s\].
    pub seconds: f64,
    /// Seed.
    pub seed: u64,
    /// Actions are uniform in ±`action_noise` (0 = hold the default pose).
    pub action_noise: f32,
}

/// What was measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    /// Terrain name.
    pub terrain: String,
    /// Environments.
    pub envs: usize,
    /// Threads.
    pub threads: usize,
    /// Physics steps per control step.
    pub substeps: u32,
    /// Control steps per second of the environments (all envs together).
    pub env_steps_per_s: f64,
    /// Bare `mj_step` calls per second on the same model and threads.
    pub mj_steps_per_s: f64,
    /// `env_steps_per_s × substeps / mj_steps_per_s`: the share of bare physics throughput kept.
    pub efficiency: f64,
    /// Control steps taken in the environment loop.
    pub env_steps: u64,
    /// Episodes that ended (falls and time-outs) in the environment loop.
    pub episodes_ended: u64,
    /// Seconds spent in each loop.
    pub seconds_each: f64,
}

/// Runs both loops for `cfg.seconds` in total.
pub fn run_bench(model: Arc<SimModel>, cfg: &BenchConfig) -> Result<BenchResult, SimError> {
    let mut venv = VecEnv::new(model.clone(), cfg.envs, cfg.threads, cfg.seed)?;
    let mut bare = BareLoop::new(model.clone(), cfg)?;
    let na = model.num_actions();
    let mut rng = Pcg64::seed_from_u64(cfg.seed);
    let mut actions = vec![0.0f32; cfg.envs * na];
    let rounds = 6;
    let slice = Duration::from_secs_f64((cfg.seconds / 2.0 / rounds as f64).max(0.05));
    let (mut env_steps, mut env_time, mut ended) = (0u64, Duration::ZERO, 0u64);
    let (mut mj_steps, mut mj_time) = (0u64, Duration::ZERO);
    // Warm up both paths (page faults, thread start) before timing.
    venv.step(&actions)?;
    bare.step_round();
    for _ in 0..rounds {
        let t0 = Instant::now();
        while t0.elapsed() < slice {
            if cfg.action_noise > 0.0 {
                actions
                    .iter_mut()
                    .for_each(|a| *a = rng.random_range(-cfg.action_noise..=cfg.action_noise));
            }
            venv.step(&actions)?;
            env_steps += cfg.envs as u64;
            ended += venv.outcomes().iter().filter(|o| o.done()).count() as u64;
        }
        env_time += t0.elapsed();
        let t0 = Instant::now();
        while t0.elapsed() < slice {
            mj_steps += bare.step_round();
        }
        mj_time += t0.elapsed();
    }
    let env_steps_per_s = env_steps as f64 / env_time.as_secs_f64();
    let mj_steps_per_s = mj_steps as f64 / mj_time.as_secs_f64();
    let substeps = model.sim.substeps;
    Ok(BenchResult {
        terrain: model.sim.terrain.kind.name().to_string(),
        envs: cfg.envs,
        threads: cfg.threads,
        substeps,
        env_steps_per_s,
        mj_steps_per_s,
        efficiency: env_steps_per_s * substeps as f64 / mj_steps_per_s,
        env_steps,
        episodes_ended: ended,
        seconds_each: env_time.as_secs_f64(),
    })
}

/// The baseline: `MjData`s stepped with random PD targets and nothing else, except putting a robot
/// back on its feet when it has fallen or its episode is over (so both loops simulate the same mix
/// of standing, stumbling and fresh starts). No state, observation, contact or noise-free reset work.
struct BareLoop {
    model: Arc<SimModel>,
    datas: Vec<(MjData<Arc<MjModel>>, Pcg64)>,
    pool: Option<rayon::ThreadPool>,
    noise: f32,
}

impl BareLoop {
    fn new(model: Arc<SimModel>, cfg: &BenchConfig) -> Result<Self, SimError> {
        let datas = (0..cfg.envs)
            .map(|i| {
                let mut d = MjData::new(model.mujoco_arc());
                reset_bare(&model, &mut d);
                (d, Pcg64::seed_from_u64(env_seed(cfg.seed ^ 0xBA5E, i)))
            })
            .collect();
        let pool = if cfg.threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(cfg.threads)
                    .build()
                    .map_err(|e| SimError::Config {
                        field: "threads".into(),
                        reason: e.to_string(),
                    })?,
            )
        } else {
            None
        };
        Ok(BareLoop {
            model,
            datas,
            pool,
            noise: cfg.action_noise,
        })
    }

    /// One control step's worth of physics for every data; returns the number of `mj_step` calls.
    fn step_round(&mut self) -> u64 {
        let m = &*self.model;
        let noise = self.noise;
        let work = |(d, rng): &mut (MjData<Arc<MjModel>>, Pcg64)| {
            for i in 0..m.num_actions() {
                let a = if noise > 0.0 {
                    rng.random_range(-noise..=noise)
                } else {
                    0.0
                } as f64;
                d.ctrl_mut()[i] = m.spec.config.default_pose[i] + m.spec.config.action_scale * a;
            }
            for _ in 0..m.sim.substeps {
                d.step();
            }
            // The environment's own fall test (height above terrain, tilt) and time-out, so both
            // loops reset equally often.
            let q = d.qpos();
            let height = q[2] - m.terrain.height(q[0], q[1]);
            let up_z = 1.0 - 2.0 * (q[4] * q[4] + q[5] * q[5]);
            if height < m.spec.config.fall_height
                || up_z < m.sim.termination.max_tilt.cos()
                || d.time() >= m.sim.episode_length
            {
                reset_bare(m, d);
            }
        };
        match &self.pool {
            Some(p) => p.install(|| self.datas.par_iter_mut().for_each(work)),
            None => self.datas.iter_mut().for_each(work),
        }
        (self.datas.len() as u32 * m.sim.substeps) as u64
    }
}

fn reset_bare(m: &SimModel, d: &mut MjData<Arc<MjModel>>) {
    d.reset();
    let (x, y) = m.terrain.spawn_point(0, 0);
    let z = m.terrain.height(x, y) + m.standing_base_height() + 0.01;
    m.set_default_pose(d, [x, y, z], 0.0);
    d.forward();
}
