//! `stride report`: the self-contained HTML report of a run, or of two runs side by side.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

/// `stride report`
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The run directory.
    run: PathBuf,
    /// A second run directory to compare with (e.g. the Eureka baseline on the same budget).
    other: Option<PathBuf>,
    /// Output file [default: RUN/report.html].
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

pub fn report(a: ReportArgs) -> Result<()> {
    let out = a
        .out
        .unwrap_or_else(|| a.run.join(stride_report::REPORT_FILE));
    let path = stride_report::write_report(&a.run, a.other.as_deref(), &out)?;
    println!("{}", path.display());
    Ok(())
}
