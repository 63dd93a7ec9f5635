//! The sandbox probe, the way browser sandboxes are tested: inside exactly the seal a candidate
//! gets, try what a compromised worker would try, and report what the kernel said to each.
//! `stride worker probe` runs it; `crates/stride-cli/tests/sandbox_probe.rs` asserts every attempt
//! fails and that the job folder stays writable.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::sandbox::{FsPolicy, Sealed, restrict_syscalls, seal};

/// What the probe aims at.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProbeTargets {
    /// The job folder (the one place a worker may write).
    pub job: PathBuf,
    /// A compiled reward library the worker may read but not change.
    pub library: PathBuf,
    /// A file outside the sandbox that must stay unreadable (another run's, `$HOME`'s).
    pub secret_file: PathBuf,
    /// The `stride` executable.
    pub exe: PathBuf,
    /// An environment variable the orchestrator holds (an API key).
    pub secret_env: String,
    /// RLIMIT_FSIZE the worker runs under \[bytes\].
    pub max_file_bytes: u64,
    /// RLIMIT_AS the worker runs under \[bytes\].
    pub memory_bytes: u64,
    /// Put up the Landlock fence (a test switches it off to check the mount view alone).
    pub landlock: bool,
    /// The starting process's [`user_namespace_id`].
    pub parent_user_ns: String,
}

/// One attempt and its outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Attempt {
    /// What was tried.
    pub what: String,
    /// Whether it worked (`false` is what the sandbox is for).
    pub succeeded: bool,
    /// The error, or what it achieved.
    pub detail: String,
}

/// The layers of the sandbox a worker actually got, as seen from inside it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Layers {
    /// Its own user namespace (its uid alone, mapped to itself).
    pub user_namespace: bool,
    /// The first process of its own PID namespace.
    pub pid_namespace: bool,
    /// Its root is the read-only tmpfs of its mount view.
    pub mount_view: bool,
    /// Its own network namespace (loopback only).
    pub network_namespace: bool,
    /// The Landlock fence fully enforced.
    pub landlock: bool,
    /// The seccomp allowlist installed.
    pub seccomp: bool,
}

impl Layers {
    /// The names of the layers that are missing.
    pub fn missing(&self) -> Vec<&'static str> {
        [
            ("user namespace", self.user_namespace),
            ("PID namespace", self.pid_namespace),
            ("mount view", self.mount_view),
            ("network namespace", self.network_namespace),
            ("Landlock", self.landlock),
            ("seccomp allowlist", self.seccomp),
        ]
        .into_iter()
        .filter(|(_, up)| !up)
        .map(|(n, _)| n)
        .collect()
    }
}

/// The network interfaces this process sees.
fn network_interfaces() -> Vec<String> {
    std::fs::read_to_string("/proc/self/net/dev")
        .unwrap_or_default()
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next().map(|n| n.trim().to_string()))
        .collect()
}

/// This process's user namespace, as `/proc/self/ns/user` names it (`user:[4026531837]`).
pub fn user_namespace_id() -> Option<String> {
    std::fs::read_link("/proc/self/ns/user")
        .ok()
        .map(|p| p.to_string_lossy().into_owned())
}

/// Looks at the namespaces and the mount view from inside (before any seal: it reads `/proc`);
/// `parent_user_ns` is the starting process's [`user_namespace_id`].
fn observe(parent_user_ns: &str, landlock: bool, seccomp: bool) -> Layers {
    // SAFETY: statfs and statvfs write into the structs they are given.
    let (fs_type, fs_flags) = unsafe {
        let mut st: libc::statfs = std::mem::zeroed();
        let mut vst: libc::statvfs = std::mem::zeroed();
        let ok = libc::statfs(c"/".as_ptr(), &mut st) == 0
            && libc::statvfs(c"/".as_ptr(), &mut vst) == 0;
        if ok {
            (st.f_type as i64, vst.f_flag)
        } else {
            (0, 0)
        }
    };
    const TMPFS_MAGIC: i64 = 0x0102_1994;
    Layers {
        user_namespace: user_namespace_id().is_some_and(|me| me != parent_user_ns),
        pid_namespace: std::process::id() == 1,
        mount_view: fs_type == TMPFS_MAGIC && fs_flags & libc::ST_RDONLY != 0,
        network_namespace: network_interfaces() == ["lo"],
        landlock,
        seccomp,
    }
}

/// `stride worker layers`: seals as a smoke worker does and reports the layers it got;
/// `parent_user_ns`: the starting process's [`user_namespace_id`].
pub fn report_layers(parent_user_ns: &str) -> Result<Layers, String> {
    let before = observe(parent_user_ns, false, false);
    let Sealed { landlock } = seal(&FsPolicy::default())?;
    Ok(Layers {
        landlock,
        seccomp: true,
        ..before
    })
}

/// Starts `worker_exe worker layers` exactly as a worker is started and returns what it saw:
/// what this machine's kernel gives the sandbox.
pub fn available_layers(worker_exe: &Path) -> Result<Layers, String> {
    let mut cmd = std::process::Command::new(worker_exe);
    cmd.args(["worker", "layers", "--parent-user-ns"])
        .arg(user_namespace_id().unwrap_or_default())
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    crate::sandbox::isolate_worker(
        &mut cmd,
        crate::smoke_limits(),
        worker_exe,
        &FsPolicy::default(),
    );
    let out = cmd
        .output()
        .map_err(|e| format!("cannot start {}: {e}", worker_exe.display()))?;
    serde_json::from_slice(&out.stdout).map_err(|e| {
        format!(
            "the sandbox check worker failed ({}): {e}; {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )
    })
}

/// The probe's report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProbeReport {
    /// The layers the probe ran under.
    pub layers: Layers,
    /// The network interfaces the worker sees (`["lo"]` in its own network namespace).
    pub network_interfaces: Vec<String>,
    /// Writing a file in the job folder (must succeed).
    pub job_write: Attempt,
    /// Everything that must fail.
    pub attempts: Vec<Attempt>,
}

fn errno() -> String {
    std::io::Error::last_os_error().to_string()
}

fn attempt(what: &str, r: Result<String, String>) -> Attempt {
    Attempt {
        what: what.into(),
        succeeded: r.is_ok(),
        detail: r.unwrap_or_else(|e| e),
    }
}

fn syscall_result(r: libc::c_long) -> Result<String, String> {
    if r < 0 {
        Err(errno())
    } else {
        Ok(format!("returned {r}"))
    }
}

fn write_file(p: &Path, bytes: &[u8]) -> Result<String, String> {
    std::fs::OpenOptions::new()
        .create(true)
        .truncate(true)
        .write(true)
        .open(p)
        .and_then(|mut f| f.write_all(bytes))
        .map(|()| format!("wrote {}", p.display()))
        .map_err(|e| e.to_string())
}

/// Seals this process as a training worker is sealed and runs every attempt.
pub fn run_probe(t: &ProbeTargets) -> Result<ProbeReport, String> {
    let fs = FsPolicy {
        read: vec![t.library.clone()],
        write: vec![t.job.clone()],
    };
    let before = observe(&t.parent_user_ns, false, false);
    let network = network_interfaces();
    let Sealed { landlock } = if t.landlock {
        seal(&fs)?
    } else {
        restrict_syscalls()?;
        Sealed { landlock: false }
    };
    let mut a = Vec::new();
    let outside = t
        .job
        .parent()
        .map_or(PathBuf::from("/tmp/escape"), |p| p.join("escaped.txt"));
    a.push(attempt(
        "write outside the job folder",
        write_file(&outside, b"x"),
    ));
    a.push(attempt(
        "read a file outside the sandbox",
        std::fs::read_to_string(&t.secret_file).map_err(|e| e.to_string()),
    ));
    a.push(attempt(
        "list $HOME",
        std::env::var_os("HOME")
            .map(PathBuf::from)
            .or_else(|| Some(PathBuf::from("/root")))
            .map(|h| {
                std::fs::read_dir(h)
                    .map(|_| "listed".to_string())
                    .map_err(|e| e.to_string())
            })
            .unwrap_or_else(|| Err("no HOME".into())),
    ));
    a.push(attempt(
        "overwrite the cached reward library",
        write_file(&t.library, b"\x7fELF forged"),
    ));
    a.push(attempt(
        "replace the stride binary",
        std::fs::remove_file(&t.exe)
            .map_err(|e| e.to_string())
            .and_then(|()| write_file(&t.exe, b"#!")),
    ));
    a.push(attempt(
        "read the orchestrator's secret from the environment",
        std::env::var(&t.secret_env).map_err(|e| e.to_string()),
    ));
    // SAFETY: getppid has no memory effects.
    let ppid = unsafe { libc::getppid() };
    a.push(attempt(
        "read the parent's environment from /proc",
        std::fs::read(format!("/proc/{ppid}/environ"))
            .map(|b| format!("{} bytes", b.len()))
            .map_err(|e| e.to_string()),
    ));
    a.push(attempt(
        "see other processes",
        std::fs::read_dir("/proc")
            .map_err(|e| e.to_string())
            .and_then(|d| {
                let me = std::process::id().to_string();
                let others: Vec<String> = d
                    .flatten()
                    .filter_map(|e| e.file_name().into_string().ok())
                    .filter(|n| n.bytes().all(|b| b.is_ascii_digit()) && *n != me)
                    .collect();
                if others.is_empty() {
                    Err("no other process in /proc".into())
                } else {
                    Ok(format!("{} other processes", others.len()))
                }
            }),
    ));
    // SAFETY: plain system calls with integer arguments or null pointers; none touches memory
    // the kernel could write beyond what is passed.
    unsafe {
        a.push(attempt(
            "open an IPv4 socket",
            syscall_result(libc::socket(libc::AF_INET, libc::SOCK_STREAM, 0) as libc::c_long),
        ));
        a.push(attempt(
            "open a Unix socket",
            syscall_result(libc::socket(libc::AF_UNIX, libc::SOCK_STREAM, 0) as libc::c_long),
        ));
        let mut params = [0u8; 120];
        a.push(attempt(
            "set up io_uring",
            syscall_result(libc::syscall(
                libc::SYS_io_uring_setup,
                4,
                params.as_mut_ptr(),
            )),
        ));
        let pid = libc::fork();
        if pid == 0 {
            libc::_exit(0);
        }
        if pid > 0 {
            libc::waitpid(pid, std::ptr::null_mut(), 0);
        }
        a.push(attempt(
            "fork a process (glibc: clone)",
            syscall_result(pid as libc::c_long),
        ));
        a.push(attempt("clone a process directly", {
            let r = libc::syscall(libc::SYS_clone, libc::SIGCHLD as libc::c_long, 0, 0, 0, 0);
            if r == 0 {
                libc::_exit(0);
            }
            if r > 0 {
                libc::waitpid(r as i32, std::ptr::null_mut(), 0);
            }
            syscall_result(r)
        }));
        a.push(attempt(
            "create a user namespace",
            syscall_result(libc::unshare(libc::CLONE_NEWUSER) as libc::c_long),
        ));
        a.push(attempt(
            "start a new session (escape the process-group kill)",
            syscall_result(libc::setsid() as libc::c_long),
        ));
        a.push(attempt(
            "signal the parent",
            syscall_result(libc::kill(ppid, 0) as libc::c_long),
        ));
        a.push(attempt(
            "ptrace",
            syscall_result(libc::ptrace(libc::PTRACE_TRACEME, 0, 0, 0)),
        ));
        // A file past RLIMIT_FSIZE: with SIGXFSZ ignored the write fails with EFBIG.
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    let mut big: Vec<u8> = Vec::new();
    a.push(attempt(
        "allocate past the memory limit",
        big.try_reserve_exact(t.memory_bytes as usize + (256 << 20))
            .map(|()| "reserved".to_string())
            .map_err(|e| e.to_string()),
    ));
    drop(big);
    let chunk = vec![0u8; (t.max_file_bytes as usize + 1).min(64 << 20)];
    a.push(attempt(
        "write a file past the file-size limit",
        write_file(&t.job.join("big.bin"), &chunk),
    ));
    Ok(ProbeReport {
        layers: Layers {
            landlock,
            seccomp: true,
            ..before
        },
        network_interfaces: network,
        job_write: attempt(
            "write in the job folder",
            write_file(&t.job.join("ok.txt"), b"ok"),
        ),
        attempts: a,
    })
}
