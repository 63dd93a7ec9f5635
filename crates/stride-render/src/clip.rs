//! A clip: a saved policy run deterministically on one terrain, drawn every few control steps.

use stride_rl::{Checkpoint, DeterministicPolicy, policy_model};
use stride_robot::RobotSpec;
use stride_sim::{Env, TerrainKind};

use crate::error::RenderError;
use crate::scene::{CameraView, Scene};

/// What to render.
#[derive(Debug, Clone)]
pub struct ClipConfig {
    /// Terrain (the checkpoint's other simulation settings are kept).
    pub terrain: TerrainKind,
    /// Terrain difficulty level.
    pub level: u32,
    /// Length of the clip \[s\].
    pub seconds: f64,
    /// Image width \[px\] (even).
    pub width: u32,
    /// Image height \[px\] (even).
    pub height: u32,
    /// Wanted frame rate; the clip uses the nearest rate that is a whole number of control steps.
    pub fps: f64,
    /// Seed of the initial state (as `stride eval --seed`).
    pub seed: u64,
    /// Forward speed command \[m/s\] (`None`: the checkpoint's range).
    pub command: Option<f64>,
    /// Camera.
    pub camera: ClipCamera,
}

/// The camera of a clip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClipCamera {
    /// Follows the base.
    Track,
    /// Looks at where the base starts and stays there.
    Fixed,
}

/// A pose drawn at a requested time.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Clip time of the drawn control step \[s\].
    pub time: f64,
    /// The image (RGB, rows top to bottom).
    pub rgb: Vec<u8>,
}

/// What a clip showed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClipStats {
    /// Frames of the clip (drawn when a frame sink was given).
    pub frames: usize,
    /// Frame rate of the clip \[frames/s\].
    pub fps: f64,
    /// Episodes that ended in a fall (the robot is reset and the clip goes on).
    pub falls: u32,
    /// Base position (x, y, z) at every frame \[m\].
    pub base: Vec<[f64; 3]>,
}

/// Something that takes a clip's frames (RGB, rows top to bottom).
pub type FrameSink<'a> = &'a mut dyn FnMut(&[u8]) -> Result<(), RenderError>;

/// Runs the policy of `ckpt` for `cfg.seconds`, hands every frame (`cfg.width` × `cfg.height`) to
/// `frames` if given, and draws the poses at `snapshot_times` \[s\]. Without `frames` only the
/// snapshots are drawn.
pub fn render_clip(
    ckpt: &Checkpoint,
    spec: RobotSpec,
    cfg: &ClipConfig,
    snapshot_times: &[f64],
    mut frames: Option<FrameSink<'_>>,
) -> Result<(ClipStats, Vec<Snapshot>), RenderError> {
    if !(cfg.seconds.is_finite() && cfg.seconds > 0.0 && cfg.seconds <= 3600.0) {
        return Err(RenderError::config(
            "seconds",
            format!("{} must be in (0, 3600]", cfg.seconds),
        ));
    }
    if !(cfg.fps.is_finite() && cfg.fps > 0.0) {
        return Err(RenderError::config(
            "fps",
            format!("{} must be > 0", cfg.fps),
        ));
    }
    if let Some(t) = snapshot_times
        .iter()
        .find(|t| !(t.is_finite() && **t >= 0.0 && **t <= cfg.seconds))
    {
        return Err(RenderError::config(
            "snapshots",
            format!("{t} s is outside the clip (0..={} s)", cfg.seconds),
        ));
    }
    // Episodes as long as the clip, so a policy that stays up is never cut by a time-out reset.
    let model = policy_model(ckpt, spec, cfg.terrain, cfg.seconds.max(1.0), cfg.command)?;
    let dt = model.sim.control_dt();
    let every = frame_every(dt, cfg.fps);
    let steps = (cfg.seconds / dt).round() as usize;
    let snap_steps: Vec<usize> = snapshot_times
        .iter()
        .map(|t| (t / dt).round() as usize)
        .collect();

    let mut env = Env::new(model.clone(), cfg.seed);
    env.set_level(cfg.level);
    env.reset();
    let view = match cfg.camera {
        ClipCamera::Track => CameraView::Track,
        ClipCamera::Fixed => CameraView::Fixed {
            lookat: env.state().base_pos,
        },
    };
    let mut scene = Scene::new(&model, cfg.width, cfg.height, view)?;
    let mut policy = DeterministicPolicy::new(ckpt);
    let mut obs = vec![0.0f32; model.num_observations()];
    let mut stats = ClipStats {
        frames: 0,
        fps: clip_fps(ckpt, cfg),
        falls: 0,
        base: Vec::new(),
    };
    let mut snapshots = Vec::new();
    for step in 0..steps {
        let frame_step = step % every == 0;
        if frame_step {
            stats.frames += 1;
            stats.base.push(env.state().base_pos);
        }
        let sink = frames.as_mut().filter(|_| frame_step);
        let snaps = snap_steps.iter().filter(|s| **s == step).count();
        if sink.is_some() || snaps > 0 {
            let rgb = scene.draw(env.data().qpos())?;
            if let Some(sink) = sink {
                sink(rgb)?;
            }
            for _ in 0..snaps {
                snapshots.push(Snapshot {
                    time: step as f64 * dt,
                    rgb: rgb.to_vec(),
                });
            }
        }
        env.observe(&mut obs);
        let outcome = env.step(policy.act(&obs, 1));
        if outcome.done() {
            stats.falls += u32::from(outcome.terminated);
            env.reset();
        }
    }
    // A snapshot at the clip's very end is the state after the last step.
    for _ in snap_steps.iter().filter(|s| **s == steps) {
        let rgb = scene.draw(env.data().qpos())?;
        snapshots.push(Snapshot {
            time: steps as f64 * dt,
            rgb: rgb.to_vec(),
        });
    }
    snapshots.sort_by(|a, b| a.time.total_cmp(&b.time));
    Ok((stats, snapshots))
}

/// Control steps between two frames: the whole number nearest to the wanted rate.
fn frame_every(control_dt: f64, fps: f64) -> usize {
    ((1.0 / (fps * control_dt)).round() as usize).max(1)
}

/// The frame rate [`render_clip`] will use for `ckpt` and `cfg` \[frames/s\].
pub fn clip_fps(ckpt: &Checkpoint, cfg: &ClipConfig) -> f64 {
    let dt = ckpt.sim.control_dt();
    1.0 / (frame_every(dt, cfg.fps) as f64 * dt)
}
