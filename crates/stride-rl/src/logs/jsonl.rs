//! Append-only JSON-lines files: one object per line, flushed after every line so a killed run
//! loses at most the line being written.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::LogError;

/// A JSON-lines file opened for appending.
pub struct JsonlWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl JsonlWriter {
    /// Opens (creating) `path` for appending.
    pub fn append(path: &Path) -> Result<JsonlWriter, LogError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| LogError::io(path, e))?;
        }
        let f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| LogError::io(path, e))?;
        Ok(JsonlWriter {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
        })
    }

    /// Writes one record as a line.
    pub fn write<T: Serialize>(&mut self, record: &T) -> Result<(), LogError> {
        let io = |e: std::io::Error| LogError::io(&self.path, e);
        serde_json::to_writer(&mut self.out, record)
            .map_err(|e| LogError::io(&self.path, e.into()))?;
        self.out.write_all(b"\n").map_err(io)?;
        self.out.flush().map_err(io)
    }
}
