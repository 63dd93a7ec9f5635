//! The sandbox probe: a worker sealed exactly as a training worker is (same spawn path, limits,
//! environment, Landlock fence and seccomp filters) tries what a compromised candidate would, and
//! every attempt must fail while the job folder stays writable.

use std::process::{Command, Stdio};
use std::time::Duration;

use stride_reward::probe::{ProbeReport, ProbeTargets};
use stride_reward::sandbox::{FsPolicy, Limits, apply_limits, isolate_worker};
use stride_reward::{Compiler, HUMAN};
use stride_robot::RobotSpec;

/// The Landlock ABI of the running kernel (0: none), asked the way the kernel documents.
fn landlock_abi() -> i64 {
    const LANDLOCK_CREATE_RULESET_VERSION: u32 = 1;
    // SAFETY: landlock_create_ruleset(NULL, 0, VERSION) only returns the ABI version.
    let r = unsafe {
        libc::syscall(
            libc::SYS_landlock_create_ruleset,
            std::ptr::null::<u8>(),
            0usize,
            LANDLOCK_CREATE_RULESET_VERSION,
        )
    };
    r.max(0)
}

/// What the probe aims at, in a fresh temporary tree.
struct Setup {
    _dir: tempfile::TempDir,
    job: std::path::PathBuf,
    library: std::path::PathBuf,
    before: Vec<u8>,
    targets: std::path::PathBuf,
    limits: Limits,
}

fn setup(landlock: bool) -> Setup {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().canonicalize().unwrap();
    let job = root.join("run/flat/i0/s0a0/train");
    std::fs::create_dir_all(&job).unwrap();
    let secret_file = root.join("other-run/secret.txt");
    std::fs::create_dir_all(secret_file.parent().unwrap()).unwrap();
    std::fs::write(&secret_file, "another run's data").unwrap();
    let library = Compiler {
        cache_dir: root.join("cache"),
        ..Compiler::default()
    }
    .compile(HUMAN.source(), &RobotSpec::humanoid16())
    .unwrap()
    .library;
    let before = std::fs::read(&library).unwrap();
    // A copy stands in for the binary, so a failing sandbox cannot break the test binary.
    let exe = root.join("bin/stride");
    std::fs::create_dir_all(exe.parent().unwrap()).unwrap();
    std::fs::copy(env!("CARGO_BIN_EXE_stride"), &exe).unwrap();
    let limits = Limits {
        cpu_seconds: 30,
        memory_bytes: 1 << 30,
        wall: Duration::from_secs(30),
        max_file_bytes: 1 << 20,
        max_files: 64,
    };
    let targets = ProbeTargets {
        job: job.clone(),
        library: library.clone(),
        secret_file,
        exe,
        secret_env: "STRIDE_PROBE_API_KEY".into(),
        max_file_bytes: limits.max_file_bytes,
        memory_bytes: limits.memory_bytes,
        landlock,
        parent_user_ns: stride_reward::probe::user_namespace_id().unwrap(),
    };
    // The targets file sits in the job folder, the one place the worker reads and writes.
    let tfile = job.join("targets.json");
    std::fs::write(&tfile, serde_json::to_vec(&targets).unwrap()).unwrap();
    Setup {
        _dir: dir,
        job,
        library,
        before,
        targets: tfile,
        limits,
    }
}

/// Runs the probe; `isolated`: in the worker's namespaces and mount view (else with the limits
/// and environment only).
fn probe(s: &Setup, isolated: bool) -> ProbeReport {
    let exe = std::path::Path::new(env!("CARGO_BIN_EXE_stride"));
    let mut cmd = Command::new(exe);
    cmd.args(["worker", "probe", "--targets"])
        .arg(&s.targets)
        // The orchestrator holds an API key; the worker must not inherit it.
        .env("STRIDE_PROBE_API_KEY", "sk-secret")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if isolated {
        let fs = FsPolicy {
            read: vec![s.library.clone()],
            write: vec![s.job.clone()],
        };
        isolate_worker(&mut cmd, s.limits.clone(), exe, &fs);
    } else {
        apply_limits(&mut cmd, s.limits.clone());
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: ProbeReport = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report.job_write.succeeded, "{:?}", report.job_write);
    assert_eq!(
        std::fs::read(&s.library).unwrap(),
        s.before,
        "the library is intact"
    );
    assert!(!s.job.parent().unwrap().join("escaped.txt").exists());
    assert!(s.job.join("ok.txt").exists());
    report
}

/// Attempts only the filesystem layers (mount view, Landlock) stop.
const FS_ATTEMPTS: &[&str] = &[
    "write outside the job folder",
    "read a file outside the sandbox",
    "list $HOME",
    "overwrite the cached reward library",
    "replace the stride binary",
    "read the parent's environment from /proc",
    "see other processes",
];

fn assert_failed(report: &ProbeReport, only: Option<&[&str]>) {
    for a in &report.attempts {
        if only.is_some_and(|o| !o.contains(&a.what.as_str())) {
            continue;
        }
        assert!(
            !a.succeeded,
            "the sandbox let a worker {}: {}",
            a.what, a.detail
        );
    }
}

/// Whether this kernel lets an unprivileged process make the worker's namespaces (asked of
/// util-linux's unshare, in a separate process).
fn namespaces_available() -> bool {
    Command::new("unshare")
        .args([
            "--user",
            "--map-current-user",
            "--mount",
            "--pid",
            "--fork",
            "--net",
            "--ipc",
            "true",
        ])
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn a_sealed_worker_cannot_reach_outside_its_job_folder() {
    let s = setup(true);
    let report = probe(&s, true);
    let abi = landlock_abi();
    assert_eq!(
        report.layers.landlock,
        abi >= 6,
        "Landlock ABI {abi}: the fence must be fully enforced where the kernel has it"
    );
    if report.layers.landlock || namespaces_available() {
        assert_failed(&report, None);
    } else {
        eprintln!(
            "WARNING: neither Landlock nor namespaces on this machine; filesystem attempts not checked"
        );
        let others: Vec<&str> = report
            .attempts
            .iter()
            .map(|a| a.what.as_str())
            .filter(|w| !FS_ATTEMPTS.contains(w))
            .collect();
        assert_failed(&report, Some(&others));
    }
    assert_eq!(report.attempts.len(), 19, "{:#?}", report.attempts);
    if namespaces_available() {
        assert!(
            report.layers.user_namespace,
            "the worker is not in its own user namespace"
        );
        assert!(
            report.layers.pid_namespace,
            "the worker is not PID 1 of its own namespace"
        );
        assert!(
            report.layers.mount_view,
            "the worker's root is not its read-only view"
        );
        assert_eq!(
            report.network_interfaces,
            ["lo"],
            "the worker sees the host's network"
        );
        assert!(report.layers.missing().is_empty(), "{:?}", report.layers);
    } else {
        eprintln!("WARNING: no unprivileged namespaces on this machine; not checked");
    }
}

#[test]
fn the_run_level_check_sees_the_layers_a_worker_gets() {
    let layers =
        stride_reward::probe::available_layers(std::path::Path::new(env!("CARGO_BIN_EXE_stride")))
            .unwrap();
    assert!(layers.seccomp);
    assert_eq!(layers.landlock, landlock_abi() >= 6);
    let ns = namespaces_available();
    for (name, up) in [
        ("user", layers.user_namespace),
        ("PID", layers.pid_namespace),
        ("mount view", layers.mount_view),
        ("network", layers.network_namespace),
    ] {
        assert_eq!(up, ns, "{name}: {layers:?}");
    }
}

#[test]
fn the_mount_view_alone_hides_everything_but_the_job() {
    if !namespaces_available() {
        eprintln!("WARNING: no unprivileged namespaces on this machine; not checked");
        return;
    }
    let s = setup(false);
    let report = probe(&s, true);
    assert!(!report.layers.landlock && report.layers.mount_view && report.layers.pid_namespace);
    assert_failed(&report, Some(FS_ATTEMPTS));
    // Not denied but absent: the view, not a permission check, stopped it.
    assert_outside_read_failed_with(&report, "No such file");
}

/// The attempt to read a file outside the sandbox failed with an error containing `needle`
/// (which layer stopped it).
fn assert_outside_read_failed_with(report: &ProbeReport, needle: &str) {
    let read = report
        .attempts
        .iter()
        .find(|a| a.what == "read a file outside the sandbox")
        .unwrap();
    assert!(read.detail.contains(needle), "{}", read.detail);
}

#[test]
fn landlock_alone_fences_the_filesystem() {
    if landlock_abi() < 6 {
        eprintln!("WARNING: no Landlock ABI 6 on this kernel; not checked");
        return;
    }
    let s = setup(true);
    let report = probe(&s, false);
    assert!(report.layers.landlock && !report.layers.mount_view && !report.layers.pid_namespace);
    assert_failed(&report, Some(FS_ATTEMPTS));
    assert_outside_read_failed_with(&report, "ermission denied");
}
