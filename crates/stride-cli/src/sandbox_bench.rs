//! `stride bench sandbox`: what the worker sandbox costs at start-up. A worker is started the
//! way a smoke or training worker is (`stride worker layers`: plan, start, seal, report, exit), once
//! with the process limits alone and once inside its namespaces and mount view, alternately, and
//! the medians are compared. (Per reward call, the sandbox costs nothing: the seal is per
//! process; the training-time checks are measured by `stride bench reward`.)

use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use stride_reward::sandbox::{FsPolicy, apply_limits, isolate_worker};
use stride_reward::smoke_limits;

/// `stride bench sandbox`
#[derive(Debug, Args)]
pub struct SandboxBenchArgs {
    /// Starts of each kind.
    #[arg(long, default_value_t = 20)]
    starts: usize,
}

#[derive(Serialize)]
struct SandboxBench {
    starts: usize,
    limits_only_median_ms: f64,
    isolated_median_ms: f64,
    isolated_over_limits_only: f64,
}

fn start_ms(isolated: bool) -> Result<f64> {
    let exe = std::env::current_exe().context("cannot find the stride executable")?;
    // From before the sandbox is planned (the mount plan reads the binary's headers) to exit.
    let t0 = Instant::now();
    let mut cmd = Command::new(&exe);
    cmd.args(["worker", "layers", "--parent-user-ns", "-"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if isolated {
        isolate_worker(&mut cmd, smoke_limits(), &exe, &FsPolicy::default());
    } else {
        apply_limits(&mut cmd, smoke_limits());
    }
    let out = cmd.output().context("cannot start a worker")?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    if !out.status.success() {
        bail!(
            "the worker failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(ms)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn bench_sandbox(a: SandboxBenchArgs) -> Result<()> {
    if a.starts == 0 {
        bail!("--starts must be at least 1");
    }
    let (mut plain, mut isolated) = (Vec::new(), Vec::new());
    for _ in 0..a.starts {
        plain.push(start_ms(false)?);
        isolated.push(start_ms(true)?);
    }
    let (p, i) = (median(plain), median(isolated));
    let r = SandboxBench {
        starts: a.starts,
        limits_only_median_ms: p,
        isolated_median_ms: i,
        isolated_over_limits_only: i / p,
    };
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}
