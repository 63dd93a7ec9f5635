//! The worker's seccomp allowlist really blocks exec, sockets and calls it does not list. Alone in its own test binary,
//! because the filter applies to the whole process for good.

use std::net::TcpListener;
use std::process::Command;

use stride_reward::sandbox::restrict_syscalls;

#[test]
fn after_the_filter_exec_and_sockets_fail_but_files_work() {
    assert!(
        Command::new("true").status().is_ok(),
        "exec works before the filter"
    );
    restrict_syscalls().expect("install the filter");
    let e = Command::new("true").status().expect_err("exec must fail");
    assert_eq!(e.kind(), std::io::ErrorKind::PermissionDenied, "{e}");
    let e = TcpListener::bind("127.0.0.1:0").expect_err("sockets must fail");
    assert_eq!(e.kind(), std::io::ErrorKind::PermissionDenied, "{e}");
    let dir = std::env::temp_dir().join(format!("stride-seccomp-{}", std::process::id()));
    std::fs::write(&dir, b"checkpoint").expect("files still work (checkpoints)");
    std::fs::remove_file(&dir).unwrap();
    // A call off the allowlist fails, one on it works.
    // SAFETY: sched_setaffinity with a zeroed mask of the right size, getrusage into a local.
    unsafe {
        let mask: libc::cpu_set_t = std::mem::zeroed();
        let r = libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mask);
        assert_eq!(
            (r, std::io::Error::last_os_error().raw_os_error()),
            (-1, Some(libc::EPERM))
        );
        let mut u: libc::rusage = std::mem::zeroed();
        assert_eq!(libc::getrusage(libc::RUSAGE_SELF, &mut u), 0);
    }
    // Threads still start (the trainer's thread pools are created after the filter).
    assert_eq!(std::thread::spawn(|| 7).join().unwrap(), 7);
}
