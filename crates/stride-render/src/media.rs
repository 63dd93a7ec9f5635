//! A policy's media for one terrain, as a run report shows them: a video and a pose strip from one
//! deterministic rollout.

use std::path::{Path, PathBuf};

use stride_rl::Checkpoint;
use stride_robot::RobotSpec;

use crate::clip::{ClipConfig, ClipStats, FrameSink, clip_fps, render_clip};
use crate::error::RenderError;
use crate::strip::{pose_strip, write_png};
use crate::video::VideoWriter;

/// Where a rollout's media go; either may be left out.
#[derive(Debug, Clone, Default)]
pub struct MediaPaths {
    /// The video (.webm or .mp4).
    pub video: Option<PathBuf>,
    /// The pose strip (.png) of the snapshot times.
    pub poses: Option<PathBuf>,
}

/// The folder layout of a run's media: `DIR/<terrain>/clip.webm` and `DIR/<terrain>/poses.png`.
pub fn media_paths(dir: &Path, terrain: &str) -> MediaPaths {
    MediaPaths {
        video: Some(dir.join(terrain).join("clip.webm")),
        poses: Some(dir.join(terrain).join("poses.png")),
    }
}

/// Renders the policy of `ckpt` once and writes the video and/or the pose strip of
/// `snapshot_times` \[s\].
pub fn render_media(
    ckpt: &Checkpoint,
    spec: RobotSpec,
    cfg: &ClipConfig,
    snapshot_times: &[f64],
    out: &MediaPaths,
) -> Result<ClipStats, RenderError> {
    if out.poses.is_some() && snapshot_times.is_empty() {
        return Err(RenderError::config(
            "snapshots",
            "a pose strip needs at least one snapshot time",
        ));
    }
    for p in [&out.video, &out.poses].into_iter().flatten() {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| RenderError::Io {
                path: dir.to_path_buf(),
                reason: e.to_string(),
            })?;
        }
    }
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    // Opened on the first frame, so a rollout that fails first leaves no empty file.
    let mut video: Option<VideoWriter> = None;
    let fps = clip_fps(ckpt, cfg);
    let mut push = |rgb: &[u8]| -> Result<(), RenderError> {
        if let Some(path) = &out.video {
            if video.is_none() {
                video = Some(VideoWriter::create(path, w, h, fps)?);
            }
            if let Some(v) = video.as_mut() {
                v.push(rgb)?;
            }
        }
        Ok(())
    };
    let sink: Option<FrameSink<'_>> = out.video.as_ref().map(|_| &mut push as FrameSink<'_>);
    let (stats, snaps) = render_clip(ckpt, spec, cfg, snapshot_times, sink)?;
    if let Some(v) = video {
        v.finish()?;
    }
    if let Some(path) = &out.poses {
        let (rgb, width) = pose_strip(&snaps, w, h);
        write_png(path, &rgb, width, h)?;
    }
    Ok(stats)
}
