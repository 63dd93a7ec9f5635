//! The best policy's video (`media/<terrain>/clip.webm`, VP9 WebM) and pose strip
//! (`media/<terrain>/poses.png`), embedded as `data:` URIs so the report stays one file.

use std::path::Path;

use base64::Engine;

use crate::RunReportError;

/// A media file, or why it is not shown.
#[derive(Debug, Clone, PartialEq)]
pub enum Embedded {
    /// The file as a `data:` URI.
    Uri(String),
    /// Why there is none ("not rendered", or what is wrong with the file).
    Missing(String),
}

/// The media of one terrain.
#[derive(Debug, Clone, PartialEq)]
pub struct Media {
    /// The video.
    pub video: Embedded,
    /// The pose strip.
    pub poses: Embedded,
}

/// The first bytes of an EBML (Matroska/WebM) file.
const WEBM_MAGIC: &[u8] = &[0x1a, 0x45, 0xdf, 0xa3];
/// The PNG signature.
const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";

/// `path` as a `data:` URI of type `mime`, if it is there and starts with `magic`: the MIME
/// type is fixed by the report, and a file that is not what its name says is refused rather
/// than shown broken.
fn embed(path: &Path, mime: &str, magic: &[u8]) -> Result<Embedded, RunReportError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Embedded::Missing("not rendered".into()));
        }
        Err(e) => return Err(RunReportError::io(path, e)),
    };
    if !bytes.starts_with(magic) {
        return Ok(Embedded::Missing(format!(
            "{} is not a {mime} file",
            path.display()
        )));
    }
    let b64 = base64::engine::general_purpose::STANDARD.encode(&bytes);
    Ok(Embedded::Uri(format!("data:{mime};base64,{b64}")))
}

impl Media {
    /// Reads the media folder of one terrain.
    pub fn load(dir: &Path) -> Result<Media, RunReportError> {
        Ok(Media {
            video: embed(&dir.join("clip.webm"), "video/webm", WEBM_MAGIC)?,
            poses: embed(&dir.join("poses.png"), "image/png", PNG_MAGIC)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_are_embedded_checked_or_said_missing() {
        let dir = tempfile::tempdir().unwrap();
        let m = Media::load(dir.path()).unwrap();
        assert_eq!(m.video, Embedded::Missing("not rendered".into()));
        assert_eq!(m.poses, Embedded::Missing("not rendered".into()));
        std::fs::write(dir.path().join("poses.png"), b"\x89PNG\r\n\x1a\nabc").unwrap();
        std::fs::write(dir.path().join("clip.webm"), b"<html>").unwrap();
        let m = Media::load(dir.path()).unwrap();
        // base64 of the 11 bytes, worked out by hand: iVBORw0KGgphYmM=
        assert_eq!(
            m.poses,
            Embedded::Uri("data:image/png;base64,iVBORw0KGgphYmM=".into())
        );
        assert!(matches!(m.video, Embedded::Missing(ref w) if w.contains("not a video/webm")));
    }
}
