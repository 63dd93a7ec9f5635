//! Video encoding by piping raw frames into ffmpeg (Debian's build has VP9 and H.264). A child
//! process rather than an encoder crate: the Rust encoders for these codecs are either bindings to
//! the same C libraries or far slower, and ffmpeg also writes a container Chromium plays.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use crate::error::RenderError;

/// Container and codec, chosen by the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VideoFormat {
    /// `.webm`: VP9.
    WebmVp9,
    /// `.mp4`: H.264.
    Mp4H264,
}

impl VideoFormat {
    /// The format of `path`, from its extension.
    pub fn of(path: &Path) -> Result<VideoFormat, RenderError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("webm") => Ok(VideoFormat::WebmVp9),
            Some("mp4") => Ok(VideoFormat::Mp4H264),
            _ => Err(RenderError::config(
                "out",
                format!("{}: the video must end in .webm or .mp4", path.display()),
            )),
        }
    }

    fn codec_args(self) -> &'static [&'static str] {
        match self {
            // Real-time settings: software VP9 at its default speed takes seconds per frame.
            VideoFormat::WebmVp9 => &[
                "-c:v",
                "libvpx-vp9",
                "-deadline",
                "realtime",
                "-cpu-used",
                "8",
                "-row-mt",
                "1",
                "-b:v",
                "0",
                "-crf",
                "33",
            ],
            VideoFormat::Mp4H264 => &[
                "-c:v",
                "libx264",
                "-preset",
                "veryfast",
                "-crf",
                "23",
                "-movflags",
                "+faststart",
            ],
        }
    }
}

/// An ffmpeg process encoding RGB frames into a file.
pub struct VideoWriter {
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Option<std::thread::JoinHandle<String>>,
    path: PathBuf,
    frame_bytes: usize,
}

impl VideoWriter {
    /// Starts encoding `width` × `height` frames at `fps` into `path` (.webm or .mp4).
    pub fn create(
        path: &Path,
        width: usize,
        height: usize,
        fps: f64,
    ) -> Result<VideoWriter, RenderError> {
        let format = VideoFormat::of(path)?;
        let mut child = Command::new("ffmpeg")
            .args(["-hide_banner", "-loglevel", "error", "-nostdin", "-y"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
            .args([
                "-s",
                &format!("{width}x{height}"),
                "-framerate",
                &format!("{fps}"),
            ])
            .args(["-i", "-"])
            .args(format.codec_args())
            .args(["-pix_fmt", "yuv420p"])
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                RenderError::Ffmpeg(format!(
                    "cannot start `ffmpeg` ({e}); install it (Debian/Ubuntu package ffmpeg)"
                ))
            })?;
        let stdin = child.stdin.take();
        // Drained on its own thread so a chatty ffmpeg cannot block on a full pipe while we write.
        let stderr = child.stderr.take().map(|mut s| {
            std::thread::spawn(move || {
                let mut text = String::new();
                let _ = s.read_to_string(&mut text);
                text
            })
        });
        Ok(VideoWriter {
            child,
            stdin,
            stderr,
            path: path.to_path_buf(),
            frame_bytes: width * height * 3,
        })
    }

    /// Appends one frame (RGB, rows top to bottom).
    pub fn push(&mut self, rgb: &[u8]) -> Result<(), RenderError> {
        if rgb.len() != self.frame_bytes {
            return Err(RenderError::config(
                "frame",
                format!("{} bytes, expected {}", rgb.len(), self.frame_bytes),
            ));
        }
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(RenderError::Ffmpeg("the encoder is already closed".into()));
        };
        if stdin.write_all(rgb).is_err() {
            // ffmpeg exited early; its own message says why.
            return Err(self
                .close()
                .err()
                .unwrap_or_else(|| RenderError::Ffmpeg("ffmpeg stopped reading frames".into())));
        }
        Ok(())
    }

    /// Closes the input and waits for ffmpeg to write the file.
    pub fn finish(mut self) -> Result<PathBuf, RenderError> {
        self.close()?;
        Ok(self.path.clone())
    }

    fn close(&mut self) -> Result<(), RenderError> {
        drop(self.stdin.take());
        let status = self
            .child
            .wait()
            .map_err(|e| RenderError::Ffmpeg(e.to_string()))?;
        let stderr = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if status.success() {
            Ok(())
        } else {
            let _ = std::fs::remove_file(&self.path);
            Err(RenderError::Ffmpeg(format!(
                "{} ({status}): {}",
                self.path.display(),
                stderr.trim()
            )))
        }
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if self.stdin.is_some() {
            drop(self.stdin.take());
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
