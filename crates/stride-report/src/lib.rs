//! The run report: one self-contained HTML file (inline SVG plots, media as `data:` URIs, no
//! script, nothing loaded at view time) made from a run directory, or two compared.
#![warn(missing_docs)]

mod curves;
mod diff;
mod media;
mod page;
mod plot;
mod run;
mod section;

use std::path::{Path, PathBuf};

pub use curves::Curves;
pub use media::{Embedded, Media};
pub use run::{Candidate, IterationRow, Reflection, Reply, RunData, TerrainRun};

/// The report's file name inside a run directory, where `stride run` writes it.
pub const REPORT_FILE: &str = "report.html";

/// A run report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RunReportError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A file of the run is not what a run writes.
    #[error("{}: {reason}", path.display())]
    Run {
        /// The file or directory.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The run's summary or store could not be read.
    #[error(transparent)]
    Search(#[from] stride_search::SearchError),
    /// A plot could not be drawn.
    #[error("plot: {0}")]
    Plot(String),
}

impl RunReportError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> RunReportError {
        RunReportError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// The report of the run in `run` (compared with the run in `other`, when given) as HTML.
pub fn render(run: &Path, other: Option<&Path>) -> Result<String, RunReportError> {
    let a = RunData::load(run)?;
    let b = other.map(RunData::load).transpose()?;
    let runs: Vec<&RunData> = std::iter::once(&a).chain(b.as_ref()).collect();
    page::document(&runs)
}

/// Writes the report of `run` (compared with `other`) to `out`, atomically (a browser open on
/// the old report never reads half a file), and returns `out`.
pub fn write_report(
    run: &Path,
    other: Option<&Path>,
    out: &Path,
) -> Result<PathBuf, RunReportError> {
    let html = render(run, other)?;
    let name = out
        .file_name()
        .map_or("report.html".into(), |n| n.to_string_lossy());
    let tmp = out.with_file_name(format!(".{name}.tmp"));
    std::fs::write(&tmp, html).map_err(|e| RunReportError::io(&tmp, e))?;
    std::fs::rename(&tmp, out).map_err(|e| RunReportError::io(out, e))?;
    Ok(out.to_path_buf())
}
