//! Process limits for untrusted work: rlimits (CPU time, address space, file size, open files) set
//! in the child before it runs, its own process group so a wall-clock kill takes every descendant,
//! and a seccomp filter that the worker installs on itself (no exec, no sockets, no new processes).

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// Resource limits of a child process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Limits {
    /// RLIMIT_CPU \[s\]: the kernel sends SIGXCPU, then SIGKILL.
    pub cpu_seconds: u64,
    /// RLIMIT_AS \[bytes\]: allocations beyond it fail.
    pub memory_bytes: u64,
    /// Wall-clock limit, enforced by the parent killing the process group.
    pub wall: Duration,
    /// RLIMIT_FSIZE \[bytes\].
    pub max_file_bytes: u64,
    /// RLIMIT_NOFILE.
    pub max_files: u64,
}

/// Makes `cmd` start in its own process group with `limits` applied (the wall-clock limit is the
/// caller's: see [`wait_with_deadline`]).
pub fn apply_limits(cmd: &mut Command, limits: Limits) {
    cmd.process_group(0);
    // SAFETY: the closure runs in the forked child before exec and only calls setrlimit, which is
    // async-signal-safe; it allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            set_rlimit(libc::RLIMIT_CPU, limits.cpu_seconds)?;
            set_rlimit(libc::RLIMIT_AS, limits.memory_bytes)?;
            set_rlimit(libc::RLIMIT_FSIZE, limits.max_file_bytes)?;
            set_rlimit(libc::RLIMIT_NOFILE, limits.max_files)?;
            set_rlimit(libc::RLIMIT_CORE, 0)?;
            // A worker must not outlive its orchestrator (after a kill -9 of `stride run`, an
            // orphan would keep writing into a run directory that `--resume` reuses).
            // prctl(PR_SET_PDEATHSIG) takes a signal number and is async-signal-safe.
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// Applies `limits` (except the wall clock) to the calling process.
pub fn limit_self(limits: &Limits) -> std::io::Result<()> {
    set_rlimit(libc::RLIMIT_CPU, limits.cpu_seconds)?;
    set_rlimit(libc::RLIMIT_AS, limits.memory_bytes)?;
    set_rlimit(libc::RLIMIT_FSIZE, limits.max_file_bytes)?;
    set_rlimit(libc::RLIMIT_NOFILE, limits.max_files)?;
    set_rlimit(libc::RLIMIT_CORE, 0)
}

fn set_rlimit(resource: libc::__rlimit_resource_t, value: u64) -> std::io::Result<()> {
    let lim = libc::rlimit {
        rlim_cur: value,
        rlim_max: value,
    };
    // SAFETY: setrlimit reads a valid rlimit struct.
    if unsafe { libc::setrlimit(resource, &lim) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Waits for `child` until `wall` has passed; then kills its whole process group and returns `None`.
pub fn wait_with_deadline(child: &mut Child, wall: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + wall;
    let mut sleep = Duration::from_millis(1);
    loop {
        match child.try_wait() {
            Ok(Some(st)) => return Some(st),
            Ok(None) if Instant::now() < deadline => {
                std::thread::sleep(sleep);
                sleep = (sleep * 2).min(Duration::from_millis(50));
            }
            _ => {
                kill_group(child);
                let _ = child.wait();
                return None;
            }
        }
    }
}

/// Sends SIGKILL to the child's process group (it leads its own group, see [`apply_limits`]).
pub fn kill_group(child: &Child) {
    let pid = child.id() as i32;
    // SAFETY: kill with a negative pid signals that process group; it has no memory effects here.
    unsafe {
        libc::kill(-pid, libc::SIGKILL);
    }
}

/// Whether the process died from a resource limit (SIGKILL, SIGXCPU, SIGXFSZ, SIGSEGV from a stack
/// overflow, SIGABRT from a failed allocation).
pub fn killed_by_limit(st: &ExitStatus) -> bool {
    matches!(
        st.signal(),
        Some(libc::SIGKILL | libc::SIGXCPU | libc::SIGXFSZ | libc::SIGSEGV | libc::SIGABRT)
    )
}

/// Installs a seccomp filter on the calling thread and every thread it creates afterwards: exec,
/// new processes and sockets fail with EPERM. Call it after the reward library is loaded.
pub fn deny_exec_and_network() -> Result<(), String> {
    use seccompiler::{BpfProgram, SeccompAction, SeccompFilter, TargetArch};
    let arch = if cfg!(target_arch = "x86_64") {
        TargetArch::x86_64
    } else if cfg!(target_arch = "aarch64") {
        TargetArch::aarch64
    } else {
        return Err("seccomp: unsupported architecture".into());
    };
    let mut denied = vec![
        libc::SYS_execve,
        libc::SYS_execveat,
        libc::SYS_socket,
        libc::SYS_socketpair,
        libc::SYS_connect,
        libc::SYS_bind,
        libc::SYS_listen,
        libc::SYS_accept,
        libc::SYS_accept4,
        libc::SYS_sendto,
        libc::SYS_recvfrom,
        libc::SYS_ptrace,
        libc::SYS_process_vm_writev,
    ];
    #[cfg(target_arch = "x86_64")]
    denied.extend([libc::SYS_fork, libc::SYS_vfork]);
    let rules = denied.into_iter().map(|s| (s, vec![])).collect();
    let filter = SeccompFilter::new(
        rules,
        SeccompAction::Allow,
        SeccompAction::Errno(libc::EPERM as u32),
        arch,
    )
    .map_err(|e| format!("seccomp: {e}"))?;
    let prog: BpfProgram = filter
        .try_into()
        .map_err(|e: seccompiler::BackendError| format!("seccomp: {e}"))?;
    seccompiler::apply_filter_all_threads(&prog).map_err(|e| format!("seccomp: {e}"))
}
