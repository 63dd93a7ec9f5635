//! A TensorBoard event-file writer for scalars and text.
//!
//! Hand-written because the crate that exists (`tensorboard-rs`) is unmaintained with a security
//! advisory, and these events need very little: TFRecord framing (length, masked CRC-32C of the
//! length, payload, masked CRC-32C of the payload) around `Event` protobufs with `wall_time`
//! (field 1, double), `step` (2, int64) and one of `file_version` (3, string), `summary` (5) or
//! `session_log` (7). A summary holds `Summary.Value`s: `tag` (1, string) with either
//! `simple_value` (2, float) for a scalar, or for text (TensorBoard's text plugin) a `tensor`
//! (8, `TensorProto { dtype (1) = DT_STRING (7), tensor_shape (2) = scalar, string_val (8) }`)
//! and `metadata` (9, `SummaryMetadata { plugin_data (1): PluginData { plugin_name (1) = "text" } }`).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use super::LogError;

/// Writes `events.out.tfevents.*` files TensorBoard can read.
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl EventWriter {
    /// Creates a new event file in `dir`.
    pub fn create(dir: &Path) -> Result<EventWriter, LogError> {
        std::fs::create_dir_all(dir).map_err(|e| LogError::io(dir, e))?;
        let now = wall_time();
        let host = std::fs::read_to_string("/etc/hostname").unwrap_or_else(|_| "localhost".into());
        let name = format!(
            "events.out.tfevents.{}.{}.{}",
            now as u64,
            host.trim(),
            std::process::id()
        );
        let path = dir.join(name);
        let f = File::create(&path).map_err(|e| LogError::io(&path, e))?;
        let mut w = EventWriter {
            path,
            out: BufWriter::new(f),
        };
        let mut ev = Vec::new();
        put_double(&mut ev, 1, now);
        put_bytes(&mut ev, 3, b"brain.Event:2");
        w.record(&ev)?;
        w.flush()?;
        Ok(w)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Adds scalar `value` under `tag` at `step` (TensorBoard keeps it as an `f32`).
    pub fn scalar(&mut self, tag: &str, step: i64, value: f64) -> Result<(), LogError> {
        self.summary(step, &scalar_value(tag, value))
    }

    /// Adds `text` under `tag` at `step`; TensorBoard's text dashboard renders it as Markdown.
    pub fn text(&mut self, tag: &str, step: i64, text: &str) -> Result<(), LogError> {
        self.summary(step, &text_value(tag, text))
    }

    /// Marks a restart at `step`: a TensorBoard that has already loaded earlier files of this
    /// run drops their events at `step` and after, so events written again are not shown twice.
    pub fn session_start(&mut self, step: i64) -> Result<(), LogError> {
        let mut log = Vec::new();
        put_key(&mut log, 1, 0);
        put_varint(&mut log, SESSION_START);
        let mut ev = event_head(step);
        put_bytes(&mut ev, 7, &log);
        self.record(&ev)
    }

    fn summary(&mut self, step: i64, value: &[u8]) -> Result<(), LogError> {
        let mut summary = Vec::new();
        put_bytes(&mut summary, 1, value);
        let mut ev = event_head(step);
        put_bytes(&mut ev, 5, &summary);
        self.record(&ev)
    }

    /// Flushes buffered events to disk.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.out.flush().map_err(|e| LogError::io(&self.path, e))
    }

    fn record(&mut self, data: &[u8]) -> Result<(), LogError> {
        let len = (data.len() as u64).to_le_bytes();
        let mut frame = Vec::with_capacity(data.len() + 16);
        frame.extend_from_slice(&len);
        frame.extend_from_slice(&masked_crc(&len).to_le_bytes());
        frame.extend_from_slice(data);
        frame.extend_from_slice(&masked_crc(data).to_le_bytes());
        self.out
            .write_all(&frame)
            .map_err(|e| LogError::io(&self.path, e))
    }
}

/// `SessionLog.SessionStatus.START`.
const SESSION_START: u64 = 1;

/// `DataType.DT_STRING`.
const DT_STRING: u64 = 7;

/// An `Event` with its wall time and `step`, before its payload.
fn event_head(step: i64) -> Vec<u8> {
    let mut ev = Vec::new();
    put_double(&mut ev, 1, wall_time());
    put_key(&mut ev, 2, 0);
    put_varint(&mut ev, step as u64);
    ev
}

/// `Summary.Value` of a scalar.
fn scalar_value(tag: &str, value: f64) -> Vec<u8> {
    let mut val = Vec::new();
    put_bytes(&mut val, 1, tag.as_bytes());
    put_key(&mut val, 2, 5);
    val.extend_from_slice(&(value as f32).to_le_bytes());
    val
}

/// `Summary.Value` of a text: a scalar string tensor tagged for the text plugin.
fn text_value(tag: &str, text: &str) -> Vec<u8> {
    let mut tensor = Vec::new();
    put_key(&mut tensor, 1, 0);
    put_varint(&mut tensor, DT_STRING);
    put_bytes(&mut tensor, 2, &[]);
    put_bytes(&mut tensor, 8, text.as_bytes());
    let mut plugin = Vec::new();
    put_bytes(&mut plugin, 1, b"text");
    let mut meta = Vec::new();
    put_bytes(&mut meta, 1, &plugin);
    let mut val = Vec::new();
    put_bytes(&mut val, 1, tag.as_bytes());
    put_bytes(&mut val, 8, &tensor);
    put_bytes(&mut val, 9, &meta);
    val
}

fn wall_time() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// TFRecord's CRC mask.
pub fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c::crc32c(data);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn put_key(out: &mut Vec<u8>, field: u32, wire: u32) {
    put_varint(out, ((field << 3) | wire) as u64);
}

fn put_double(out: &mut Vec<u8>, field: u32, v: f64) {
    put_key(out, field, 1);
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_bytes(out: &mut Vec<u8>, field: u32, b: &[u8]) {
    put_key(out, field, 2);
    put_varint(out, b.len() as u64);
    out.extend_from_slice(b);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads back the TFRecord frames, checking both CRCs.
    fn frames(bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < bytes.len() {
            let len = u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap()) as usize;
            let crc = u32::from_le_bytes(bytes[i + 8..i + 12].try_into().unwrap());
            assert_eq!(crc, masked_crc(&bytes[i..i + 8]));
            let data = &bytes[i + 12..i + 12 + len];
            let dcrc = u32::from_le_bytes(bytes[i + 12 + len..i + 16 + len].try_into().unwrap());
            assert_eq!(dcrc, masked_crc(data));
            out.push(data.to_vec());
            i += 16 + len;
        }
        out
    }

    #[test]
    fn event_files_are_valid_tfrecords_with_scalars() {
        // Known answer from the CRC-32C specification (RFC 3720): "123456789" → 0xE3069283.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
        let dir = tempfile::tempdir().unwrap();
        let mut w = EventWriter::create(dir.path()).unwrap();
        w.scalar("reward/total", 7, 1.5).unwrap();
        w.flush().unwrap();
        let bytes = std::fs::read(w.path()).unwrap();
        let f = frames(&bytes);
        assert_eq!(f.len(), 2);
        assert!(f[0].windows(13).any(|x| x == b"brain.Event:2"));
        let ev = &f[1];
        // step = 7 as field 2 varint, the tag, and 1.5f32 as simple_value.
        assert!(ev.windows(2).any(|x| x == [0x10, 7]));
        assert!(ev.windows(12).any(|x| x == b"reward/total"));
        assert!(ev.windows(4).any(|x| x == 1.5f32.to_le_bytes()));
    }

    #[test]
    fn text_is_a_string_tensor_for_the_text_plugin() {
        // Written out by hand from tensorboard/compat/proto/{summary,tensor,types}.proto.
        #[rustfmt::skip]
        let want: &[u8] = &[
            0x0a, 1, b't',                                // tag = "t"
            0x42, 8,                                      // tensor (8) {
                0x08, 7,                                  //   dtype = DT_STRING
                0x12, 0,                                  //   tensor_shape = [] (a scalar)
                0x42, 2, b'h', b'i',                      //   string_val = "hi" }
            0x4a, 8,                                      // metadata (9) {
                0x0a, 6, 0x0a, 4, b't', b'e', b'x', b't', //   plugin_data { plugin_name = "text" } }
        ];
        assert_eq!(text_value("t", "hi"), want);
        // A text longer than 127 bytes needs a two-byte length.
        let long = "x".repeat(300);
        let v = text_value("t", &long);
        let at = v.windows(3).position(|w| w == [0x42, 0xac, 0x02]).unwrap();
        assert_eq!(&v[at + 3..at + 303], long.as_bytes());
    }

    #[test]
    fn a_session_start_and_a_text_are_framed_events_at_their_step() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = EventWriter::create(dir.path()).unwrap();
        w.session_start(0).unwrap();
        w.text("code/s0", 300, "fn f() {}").unwrap();
        w.flush().unwrap();
        let f = frames(&std::fs::read(w.path()).unwrap());
        assert_eq!(f.len(), 3);
        // wall_time (9 bytes), step 0, session_log (7) { status = START }.
        assert_eq!(f[1][0], 0x09);
        assert_eq!(&f[1][9..], [0x10, 0, 0x3a, 2, 0x08, 1]);
        // step 300 = varint ac 02, then summary (5) { value (1) { the text value } }.
        let value = text_value("code/s0", "fn f() {}");
        let mut want = vec![0x10, 0xac, 0x02, 0x2a, value.len() as u8 + 2, 0x0a];
        want.push(value.len() as u8);
        want.extend_from_slice(&value);
        assert_eq!(&f[2][9..], want);
    }
}
