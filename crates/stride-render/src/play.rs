//! `stride play`: a saved policy acting live in MuJoCo's interactive viewer (a window; needs a
//! display). Behind the `viewer` cargo feature, so people who never open a window never build winit.

use std::sync::Arc;
use std::time::{Duration, Instant};

use mujoco_rs::prelude::*;
use mujoco_rs::viewer::MjViewer;
use stride_rl::{Checkpoint, DeterministicPolicy, policy_model};
use stride_robot::RobotSpec;
use stride_sim::{Env, TerrainKind};

use crate::error::RenderError;

/// What to play.
#[derive(Debug, Clone)]
pub struct PlayConfig {
    /// Terrain.
    pub terrain: TerrainKind,
    /// Terrain difficulty level.
    pub level: u32,
    /// Stop after this long \[s\] (`None`: until the window is closed).
    pub seconds: Option<f64>,
    /// Seed of the initial state.
    pub seed: u64,
    /// Forward speed command \[m/s\] (`None`: the checkpoint's range).
    pub command: Option<f64>,
}

/// What a session showed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlayStats {
    /// Control steps simulated.
    pub steps: u64,
    /// Frames the viewer drew.
    pub frames: u64,
    /// Episodes that ended in a fall (the robot is reset).
    pub falls: u32,
}

/// Opens the viewer and runs the policy of `ckpt` in real time until the window closes or
/// `cfg.seconds` pass.
pub fn play(
    ckpt: &Checkpoint,
    spec: RobotSpec,
    cfg: &PlayConfig,
) -> Result<PlayStats, RenderError> {
    let set = |v: &str| std::env::var_os(v).is_some_and(|s| !s.is_empty());
    if !set("DISPLAY") && !set("WAYLAND_DISPLAY") {
        return Err(RenderError::Viewer {
            reason: "neither DISPLAY nor WAYLAND_DISPLAY is set".into(),
        });
    }
    let episode = cfg.seconds.unwrap_or(3600.0).max(1.0);
    let model = policy_model(ckpt, spec, cfg.terrain, episode, cfg.command)?;
    // The builder panics when the display offers no usable GL configuration; that is the
    // machine's state, not a bug, so it becomes an error.
    let viewer = std::panic::catch_unwind(|| {
        MjViewer::builder()
            .window_name(format!("stride play: {}", ckpt.reward))
            .build_passive(model.mujoco())
    });
    let mut viewer = match viewer {
        Ok(Ok(v)) => v,
        Ok(Err(e)) => {
            return Err(RenderError::Gl {
                reason: e.to_string(),
            });
        }
        Err(_) => {
            return Err(RenderError::Gl {
                reason: "the display offers no usable OpenGL configuration".into(),
            });
        }
    };
    let mut shown: MjData<Arc<MjModel>> = MjData::new(model.mujoco_arc());
    let mut env = Env::new(model.clone(), cfg.seed);
    env.set_level(cfg.level);
    env.reset();
    let mut policy = DeterministicPolicy::new(ckpt);
    let mut obs = vec![0.0f32; model.num_observations()];
    let dt = Duration::from_secs_f64(model.sim.control_dt());
    let mut stats = PlayStats {
        steps: 0,
        frames: 0,
        falls: 0,
    };
    // The played time starts once the window shows the first frame: opening a window and
    // compiling its shaders can take seconds on a software rasteriser, and that is not play.
    show(&mut viewer, &mut shown, &env)?;
    stats.frames += 1;
    let start = Instant::now();
    while viewer.running() {
        if cfg
            .seconds
            .is_some_and(|s| start.elapsed().as_secs_f64() >= s)
        {
            break;
        }
        // Real time: every control step due by now, several per frame when drawing is slower
        // than the control rate (at most 10, so a stalled window does not freeze on a backlog).
        let due = (start.elapsed().as_secs_f64() / dt.as_secs_f64()) as u64 + 1;
        for _ in 0..due.saturating_sub(stats.steps).clamp(1, 10) {
            env.observe(&mut obs);
            let outcome = env.step(policy.act(&obs, 1));
            stats.steps += 1;
            if outcome.done() {
                stats.falls += u32::from(outcome.terminated);
                env.reset();
            }
        }
        show(&mut viewer, &mut shown, &env)?;
        stats.frames += 1;
        let next = start + dt.mul_f64(stats.steps as f64);
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    Ok(stats)
}

/// Draws the env's current pose in the viewer.
fn show(
    viewer: &mut MjViewer,
    shown: &mut MjData<Arc<MjModel>>,
    env: &Env,
) -> Result<(), RenderError> {
    shown.qpos_mut().copy_from_slice(env.data().qpos());
    shown.forward();
    viewer.sync_data(shown);
    viewer
        .render()
        .map_err(|e| RenderError::Renderer(e.to_string()))
}
