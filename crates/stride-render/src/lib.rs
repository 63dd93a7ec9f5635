//! Headless rendering of stride policies with MuJoCo's own renderer.
//!
//! [`Scene`] draws one state of a [`stride_sim::SimModel`] into an RGB image through an offscreen
//! OpenGL context from EGL (on a machine without a GPU or display, Mesa's software rasteriser
//! provides it); a tracking camera follows the robot's base. [`render_clip`] runs a saved policy
//! deterministically (the same actions evaluation scores) and streams the frames to ffmpeg
//! ([`VideoWriter`]); [`pose_strip`] draws the poses at chosen times side by side into one PNG;
//! [`render_run_media`] draws a finished run's final policy on every terrain of its task.
#![warn(missing_docs)]

mod clip;
mod error;
mod media;
#[cfg(feature = "viewer")]
mod play;
mod run_media;
mod scene;
mod strip;
mod video;

pub use clip::{ClipCamera, ClipConfig, ClipStats, FrameSink, Snapshot, clip_fps, render_clip};
pub use error::RenderError;
pub use media::{MediaPaths, media_paths, render_media};
#[cfg(feature = "viewer")]
pub use play::{PlayConfig, PlayStats, play};
pub use run_media::{MEDIA_DIR, SNAPSHOT_TIMES, TerrainMedia, render_run_media};
pub use scene::{CameraView, Scene};
pub use strip::{pose_strip, write_png};
pub use video::{VideoFormat, VideoWriter};
