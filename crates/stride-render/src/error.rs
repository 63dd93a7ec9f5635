//! Errors of rendering, each naming what failed and what to do about it.

use std::path::PathBuf;

/// A rendering error.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No offscreen OpenGL context could be created.
    #[error(
        "offscreen rendering needs EGL with an OpenGL driver ({reason}); on Debian/Ubuntu install \
         the packages libegl1 libegl-mesa0 libgl1-mesa-dri (Mesa's software rasteriser works without a GPU)"
    )]
    Gl {
        /// What EGL or MuJoCo reported.
        reason: String,
    },
    /// The interactive viewer could not open a window.
    #[error(
        "the viewer needs a display (X11 or Wayland) with OpenGL ({reason}); `stride render` draws \
         without one"
    )]
    Viewer {
        /// What was missing or failed.
        reason: String,
    },
    /// MuJoCo's renderer failed after the context was created.
    #[error("MuJoCo renderer: {0}")]
    Renderer(String),
    /// ffmpeg is missing or failed.
    #[error("ffmpeg: {0}")]
    Ffmpeg(String),
    /// A setting is out of range.
    #[error("{field}: {reason}")]
    Config {
        /// The setting.
        field: String,
        /// Why it is wrong.
        reason: String,
    },
    /// A file could not be written.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The simulation could not be built or stepped.
    #[error(transparent)]
    Sim(#[from] stride_sim::SimError),
    /// The policy does not fit the robot.
    #[error(transparent)]
    Rl(#[from] stride_rl::RlError),
}

impl RenderError {
    pub(crate) fn config(field: &str, reason: impl Into<String>) -> RenderError {
        RenderError::Config {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
