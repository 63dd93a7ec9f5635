//! `stride render`: a trained policy drawn by MuJoCo's renderer, headless, into a video and/or a
//! pose strip.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use stride_render::{ClipCamera, ClipConfig, MediaPaths, render_media};

use crate::policy_args::PolicyArgs;

/// `stride render`
#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    policy: PolicyArgs,
    /// Length of the clip [s].
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Output: a video (.webm = VP9, .mp4 = H.264), or with --snapshots a pose strip (.png).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Times [s] of the poses to draw side by side, e.g. 1,1.5,2.
    #[arg(long, value_delimiter = ',', value_name = "T,T,...")]
    snapshots: Vec<f64>,
    /// Also write the pose strip of --snapshots here while rendering a video.
    #[arg(long, value_name = "FILE.png")]
    poses: Option<PathBuf>,
    /// Image width [px] (even).
    #[arg(long, default_value_t = 640)]
    width: u32,
    /// Image height [px] (even).
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Frame rate [frames/s] (rounded to a whole number of control steps).
    #[arg(long, default_value_t = 25.0)]
    fps: f64,
    /// Camera: track (follows the base) or fixed (stays at the start).
    #[arg(long, default_value = "track")]
    camera: String,
    /// Print what the clip showed as JSON (frames, fps, falls, the base position of every frame).
    #[arg(long)]
    json: bool,
}

pub fn render(a: RenderArgs) -> Result<()> {
    let p = a.policy.load()?;
    let out = match a.out.extension().and_then(|e| e.to_str()) {
        Some("png") if a.poses.is_some() => bail!("--poses: --out is already the pose strip"),
        Some("png") => MediaPaths {
            video: None,
            poses: Some(a.out.clone()),
        },
        Some("webm" | "mp4") => MediaPaths {
            video: Some(a.out.clone()),
            poses: a.poses.clone(),
        },
        _ => bail!(
            "--out: {}: must end in .webm, .mp4 (a video) or .png (a pose strip)",
            a.out.display()
        ),
    };
    if out.poses.is_some() && a.snapshots.is_empty() {
        bail!("--snapshots: a pose strip needs the times to draw, e.g. --snapshots 1,1.5,2");
    }
    let camera = match a.camera.as_str() {
        "track" => ClipCamera::Track,
        "fixed" => ClipCamera::Fixed,
        other => bail!("--camera: unknown camera `{other}` (expected track or fixed)"),
    };
    let cfg = ClipConfig {
        terrain: p.terrain,
        level: a.policy.level,
        seconds: a.seconds,
        width: a.width,
        height: a.height,
        fps: a.fps,
        seed: a.policy.seed,
        command: Some(p.command),
        camera,
    };
    let t0 = Instant::now();
    let stats = render_media(&p.ckpt, p.spec, &cfg, &a.snapshots, &out)?;
    if a.json {
        println!("{}", serde_json::to_string(&stats)?);
        return Ok(());
    }
    let wrote: Vec<String> = [&out.video, &out.poses]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .collect();
    println!(
        "{}: {} frames at {:.1} fps ({} falls) in {:.1} s",
        wrote.join(", "),
        stats.frames,
        stats.fps,
        stats.falls,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `stride play`
#[derive(Debug, Args)]
pub struct PlayArgs {
    #[command(flatten)]
    policy: PolicyArgs,
    /// Stop after this many seconds (default: when the window is closed).
    #[arg(long)]
    seconds: Option<f64>,
    /// Print what was shown as JSON at the end.
    #[arg(long)]
    json: bool,
}

#[cfg(feature = "viewer")]
pub fn play(a: PlayArgs) -> Result<()> {
    let p = a.policy.load()?;
    if let Some(s) = a.seconds.filter(|s| !(s.is_finite() && *s > 0.0)) {
        bail!("--seconds: {s} must be a positive number");
    }
    let cfg = stride_render::PlayConfig {
        terrain: p.terrain,
        level: a.policy.level,
        seconds: a.seconds,
        seed: a.policy.seed,
        command: Some(p.command),
    };
    let stats = stride_render::play(&p.ckpt, p.spec, &cfg)?;
    if a.json {
        println!("{}", serde_json::to_string(&stats)?);
    } else {
        println!(
            "{} control steps shown in {} frames ({} falls)",
            stats.steps, stats.frames, stats.falls
        );
    }
    Ok(())
}

#[cfg(not(feature = "viewer"))]
pub fn play(_: PlayArgs) -> Result<()> {
    bail!(
        "this stride was built without the viewer: build it with `--features viewer` (the default)"
    )
}
