//! The worker's seccomp filter really blocks exec and sockets. Alone in its own test binary,
//! because the filter applies to the whole process for good.

use std::net::TcpListener;
use std::process::Command;

use stride_reward::sandbox::deny_syscalls;

#[test]
fn after_the_filter_exec_and_sockets_fail_but_files_work() {
    assert!(
        Command::new("true").status().is_ok(),
        "exec works before the filter"
    );
    deny_syscalls().expect("install the filter");
    let e = Command::new("true").status().expect_err("exec must fail");
    assert_eq!(e.kind(), std::io::ErrorKind::PermissionDenied, "{e}");
    let e = TcpListener::bind("127.0.0.1:0").expect_err("sockets must fail");
    assert_eq!(e.kind(), std::io::ErrorKind::PermissionDenied, "{e}");
    let dir = std::env::temp_dir().join(format!("stride-seccomp-{}", std::process::id()));
    std::fs::write(&dir, b"checkpoint").expect("files still work (checkpoints)");
    std::fs::remove_file(&dir).unwrap();
    // Threads still start (the trainer's thread pools are created after the filter).
    assert_eq!(std::thread::spawn(|| 7).join().unwrap(), 7);
}
