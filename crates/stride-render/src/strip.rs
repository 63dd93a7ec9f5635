//! The pose strip: snapshots side by side in one PNG, as papers show a gait.

use std::io::BufWriter;
use std::path::Path;

use crate::clip::Snapshot;
use crate::error::RenderError;

/// White columns between two snapshots \[px\].
const GAP: usize = 6;

/// Puts `snaps` (each `width` × `height` RGB) side by side with a white gap; returns the image and
/// its width.
pub fn pose_strip(snaps: &[Snapshot], width: usize, height: usize) -> (Vec<u8>, usize) {
    let n = snaps.len();
    let total = n * width + n.saturating_sub(1) * GAP;
    let mut out = vec![255u8; total * height * 3];
    for (k, s) in snaps.iter().enumerate() {
        let x0 = k * (width + GAP);
        for row in 0..height {
            let src = &s.rgb[row * width * 3..(row + 1) * width * 3];
            let at = (row * total + x0) * 3;
            out[at..at + width * 3].copy_from_slice(src);
        }
    }
    (out, total)
}

/// Writes an RGB image as PNG.
pub fn write_png(path: &Path, rgb: &[u8], width: usize, height: usize) -> Result<(), RenderError> {
    let io = |e: String| RenderError::Io {
        path: path.to_path_buf(),
        reason: e,
    };
    let file = std::fs::File::create(path).map_err(|e| io(e.to_string()))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| io(e.to_string()))?;
    w.write_image_data(rgb).map_err(|e| io(e.to_string()))?;
    w.finish().map_err(|e| io(e.to_string()))
}
