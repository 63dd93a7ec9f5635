//! `stride bench code`: first-attempt code success over folders of LLM replies (`.md`, checked as
//! a reply: extracted first) and reward sources (`.rs`). Each file is checked exactly as a search
//! checks a first reply (extract → validate → compile → smoke test in the sandboxed worker). A
//! `.rs` file whose first line is `// expect: CLASS`, or a reply with `<!-- expect: CLASS -->`,
//! is meant to be refused with that class; every other file is meant to be accepted.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use stride_reward::{Checker, Compiler, smoke_limits};
use stride_robot::RobotSpec;

/// `stride bench code`
#[derive(Debug, Args)]
pub struct CodeBenchArgs {
    /// Folders of replies (`*.md`) and reward sources (`*.rs`).
    #[arg(default_values = ["bench/replies/real", "bench/replies/styles", "rewards/adversarial"])]
    folders: Vec<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// One file's verdict against what it was meant to get.
#[derive(Debug, Serialize)]
struct FileResult {
    file: PathBuf,
    /// `None`: meant to be accepted; else the failure class it is meant to get.
    expected: Option<String>,
    accepted: bool,
    class: Option<&'static str>,
    message: String,
    as_expected: bool,
}

#[derive(Debug, Serialize)]
struct FolderResult {
    folder: PathBuf,
    files: usize,
    accepted: usize,
    meant_to_be_accepted: usize,
    as_expected: usize,
    results: Vec<FileResult>,
}

fn expectation(path: &Path, text: &str) -> Option<String> {
    let first = text.lines().next().unwrap_or("");
    let tag = if path.extension().is_some_and(|e| e == "md") {
        text.lines()
            .find_map(|l| l.trim().strip_prefix("<!-- expect:"))
            .map(|r| r.trim_end_matches("-->"))
    } else {
        first.strip_prefix("// expect:")
    };
    tag.map(|t| t.trim().to_string())
}

pub fn bench_code(a: CodeBenchArgs) -> Result<()> {
    let spec = RobotSpec::humanoid16();
    let checker = Checker {
        compiler: Compiler::default(),
        worker_exe: std::env::current_exe()
            .context("cannot find the stride executable for the worker")?,
        robot_dir: None,
        limits: smoke_limits(),
    };
    let mut out = Vec::new();
    for folder in &a.folders {
        let mut files: Vec<PathBuf> = std::fs::read_dir(folder)
            .with_context(|| format!("{}: cannot read the folder", folder.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "md" || e == "rs"))
            .collect();
        files.sort();
        let mut results = Vec::new();
        for file in files {
            let text = std::fs::read_to_string(&file)
                .with_context(|| format!("{}: cannot read", file.display()))?;
            let expected = expectation(&file, &text);
            let v = if file.extension().is_some_and(|e| e == "md") {
                checker.check_reply(&text, &spec)
            } else {
                checker.check_source(&text, &spec)
            };
            let as_expected = match &expected {
                None => v.accepted,
                Some(class) => !v.accepted && v.class.map(|c| c.name()) == Some(class.as_str()),
            };
            results.push(FileResult {
                file,
                expected,
                accepted: v.accepted,
                class: v.class.map(|c| c.name()),
                message: v.message,
                as_expected,
            });
        }
        out.push(FolderResult {
            folder: folder.clone(),
            files: results.len(),
            accepted: results.iter().filter(|r| r.accepted).count(),
            meant_to_be_accepted: results.iter().filter(|r| r.expected.is_none()).count(),
            as_expected: results.iter().filter(|r| r.as_expected).count(),
            results,
        });
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{:<28} {:>5} {:>22} {:>16} {:>12}",
        "folder", "files", "accepted (1st attempt)", "meant to accept", "as expected"
    );
    for f in &out {
        let pct = |n: usize| 100.0 * n as f64 / f.files.max(1) as f64;
        println!(
            "{:<28} {:>5} {:>15} ({:>3.0} %) {:>16} {:>5} ({:>3.0} %)",
            f.folder.display(),
            f.files,
            f.accepted,
            pct(f.accepted),
            f.meant_to_be_accepted,
            f.as_expected,
            pct(f.as_expected)
        );
    }
    for r in out
        .iter()
        .flat_map(|f| &f.results)
        .filter(|r| !r.as_expected)
    {
        println!(
            "\nunexpected: {} (meant: {}, got: {}):\n  {}",
            r.file.display(),
            r.expected.as_deref().unwrap_or("accepted"),
            r.class.unwrap_or("accepted"),
            r.message.replace('\n', "\n  ")
        );
    }
    Ok(())
}
