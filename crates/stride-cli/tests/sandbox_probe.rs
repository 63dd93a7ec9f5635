//! The sandbox probe: a worker sealed exactly as a training worker is (same spawn path, limits,
//! environment, Landlock fence and seccomp filters) tries what a compromised candidate would, and
//! every attempt must fail while the job folder stays writable.

use std::process::{Command, Stdio};
use std::time::Duration;

use stride_reward::probe::{ProbeReport, ProbeTargets};
use stride_reward::sandbox::{Limits, isolate_worker};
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

#[test]
fn a_sealed_worker_cannot_reach_outside_its_job_folder() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("run/flat/i0/s0a0/train");
    std::fs::create_dir_all(&job).unwrap();
    let secret_file = dir.path().join("other-run/secret.txt");
    std::fs::create_dir_all(secret_file.parent().unwrap()).unwrap();
    std::fs::write(&secret_file, "another run's data").unwrap();
    let library = Compiler {
        cache_dir: dir.path().join("cache"),
        ..Compiler::default()
    }
    .compile(HUMAN.source(), &RobotSpec::humanoid16())
    .unwrap()
    .library;
    let before = std::fs::read(&library).unwrap();
    // A copy stands in for the binary, so a failing sandbox cannot break the test binary.
    let exe = dir.path().join("bin/stride");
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
        exe: exe.clone(),
        secret_env: "STRIDE_PROBE_API_KEY".into(),
        max_file_bytes: limits.max_file_bytes,
        memory_bytes: limits.memory_bytes,
    };
    let tfile = dir.path().join("targets.json");
    std::fs::write(&tfile, serde_json::to_vec(&targets).unwrap()).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_stride"));
    cmd.args(["worker", "probe", "--targets"])
        .arg(&tfile)
        // The orchestrator holds an API key; the worker must not inherit it.
        .env("STRIDE_PROBE_API_KEY", "sk-secret")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    isolate_worker(&mut cmd, limits);
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: ProbeReport = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report.job_write.succeeded, "{:?}", report.job_write);
    let abi = landlock_abi();
    assert_eq!(
        report.landlock,
        abi >= 6,
        "Landlock ABI {abi}: the fence must be fully enforced where the kernel has it"
    );
    let fs_attempts = [
        "write outside the job folder",
        "read a file outside the sandbox",
        "list $HOME",
        "overwrite the cached reward library",
        "overwrite the stride binary",
        "read the parent's environment from /proc",
    ];
    for a in &report.attempts {
        if !report.landlock && fs_attempts.contains(&a.what.as_str()) {
            eprintln!(
                "WARNING: no Landlock on this kernel; not checked: {}",
                a.what
            );
            continue;
        }
        assert!(
            !a.succeeded,
            "the sandbox let a worker {}: {}",
            a.what, a.detail
        );
    }
    assert_eq!(report.attempts.len(), 18, "{:#?}", report.attempts);
    // Own user, network and IPC namespaces, where the kernel lets an unprivileged process make
    // them (asked of util-linux's unshare, in a separate process).
    let namespaces = Command::new("unshare")
        .args(["--user", "--net", "--ipc", "true"])
        .status()
        .is_ok_and(|s| s.success());
    if namespaces {
        assert!(
            report.user_namespace,
            "the worker is not in its own user namespace"
        );
        assert_eq!(
            report.network_interfaces,
            ["lo"],
            "the worker sees the host's network"
        );
    } else {
        eprintln!("WARNING: no unprivileged namespaces on this machine; not checked");
    }
    assert_eq!(
        std::fs::read(&library).unwrap(),
        before,
        "the library is intact"
    );
    assert!(!job.parent().unwrap().join("escaped.txt").exists());
    assert!(job.join("ok.txt").exists());
}
