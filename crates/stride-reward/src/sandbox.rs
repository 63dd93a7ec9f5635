//! The worker sandbox. Set up by the parent: rlimits (CPU time, address space, file size, open
//! files), its own process group so a wall-clock kill takes every descendant, an environment
//! without the orchestrator's secrets, and its own user, mount, PID, network and IPC namespaces
//! with a filesystem view of only what it needs ([`crate::fsview`]). Put up by the worker itself
//! before it loads candidate code: a Landlock fence (files, signals, sockets) and a seccomp
//! allowlist (no exec, no new processes, sessions or namespaces, no sockets, no `io_uring`).

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use crate::fsview::MountPlan;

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
    clear_env(cmd);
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

/// Makes `cmd` (a trusted child: no limits, its environment kept) lead its own process group and
/// die with the thread that starts it, so a kill of the group or of the orchestrator ends it and
/// everything under it.
pub fn tie_to_parent(cmd: &mut Command) {
    cmd.process_group(0);
    // SAFETY: the closure runs in the forked child before exec and only calls prctl, which is
    // async-signal-safe; it allocates nothing.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// [`apply_limits`] plus the worker's own user, mount, PID, network and IPC namespaces, with the
/// filesystem view of [`MountPlan`] for a worker running `exe` under `fs`: no network interface
/// but loopback (down), no System V IPC shared with the host, no other process visible, an
/// identity that is only its own (uid and gid mapped to themselves), and only the files it needs.
///
/// A PID namespace takes effect for the children of the process that makes it, so the spawned
/// child forks once more: the grandchild (PID 1 of the new namespace) enters the view and execs
/// the worker; the child waits for it and exits as it did (code or signal), so the caller sees
/// one process. Both lead nothing but their process group, which the wall-clock kill takes whole.
///
/// On a kernel without unprivileged user namespaces the child goes on with the other layers;
/// [`crate::probe::available_layers`] tells the run so, and the sandbox probe reports it.
pub fn isolate_worker(cmd: &mut Command, limits: Limits, exe: &Path, fs: &FsPolicy) {
    let max_files = limits.max_files as i32;
    apply_limits(cmd, limits);
    // SAFETY: getuid and getgid have no memory effects.
    let (uid, gid) = unsafe { (libc::getuid(), libc::getgid()) };
    // Built before the fork: the closure below must not allocate.
    let uid_map = format!("{uid} {uid} 1").into_bytes();
    let gid_map = format!("{gid} {gid} 1").into_bytes();
    let plan = MountPlan::new(exe, fs);
    // SAFETY: the closure runs in the forked child before exec and only makes async-signal-safe
    // system calls (unshare, open, write, close, prctl, fork, waitpid, mount, _exit) on buffers
    // prepared above.
    unsafe {
        cmd.pre_exec(move || {
            let flags = libc::CLONE_NEWUSER
                | libc::CLONE_NEWNS
                | libc::CLONE_NEWPID
                | libc::CLONE_NEWNET
                | libc::CLONE_NEWIPC;
            if libc::unshare(flags) != 0 {
                return Ok(());
            }
            let ok = write_proc(c"/proc/self/setgroups", b"deny")
                && write_proc(c"/proc/self/uid_map", &uid_map)
                && write_proc(c"/proc/self/gid_map", &gid_map);
            if !ok {
                // Unmapped, the worker could not create its own files: fail the start loudly.
                return Err(std::io::Error::other(
                    "cannot map the worker's user namespace",
                ));
            }
            // Joining a user namespace may clear the parent-death signal; set it again.
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            match libc::fork() {
                -1 => Err(std::io::Error::last_os_error()),
                0 => {
                    // (getppid() is 0 here: the parent is outside the new PID namespace. Should
                    // it die before this line, the process-group kill still takes this one.)
                    if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                        libc::_exit(127);
                    }
                    plan.enter()
                }
                pid => wait_and_exit_as(pid, max_files),
            }
        });
    }
}

/// The middle process of [`isolate_worker`]: closes every descriptor (so the caller's pipes see
/// their end, and `spawn` its exec report, from the worker alone), waits for the worker and
/// ends as it ended.
///
/// # Safety
/// Only for a forked child before exec: it never returns.
unsafe fn wait_and_exit_as(pid: libc::pid_t, max_files: i32) -> ! {
    // SAFETY: close, waitpid, signal, kill and _exit are async-signal-safe; `status` is local.
    unsafe {
        // close_range (Linux 5.9) reaches descriptors above the lowered RLIMIT_NOFILE too (the
        // exec report pipe may be one); the loop is for older kernels.
        if libc::syscall(libc::SYS_close_range, 0u32, u32::MAX, 0u32) != 0 {
            for fd in 0..max_files.max(3) {
                libc::close(fd);
            }
        }
        let mut status = 0;
        loop {
            let r = libc::waitpid(pid, &mut status, 0);
            if r == pid {
                break;
            }
            if r < 0 && *libc::__errno_location() != libc::EINTR {
                libc::_exit(127);
            }
        }
        if libc::WIFSIGNALED(status) {
            let sig = libc::WTERMSIG(status);
            libc::signal(sig, libc::SIG_DFL);
            libc::kill(libc::getpid(), sig);
            libc::_exit(128 + sig);
        }
        libc::_exit(libc::WEXITSTATUS(status))
    }
}

/// Writes `data` to a /proc file with raw system calls (async-signal-safe, for `pre_exec`).
fn write_proc(path: &std::ffi::CStr, data: &[u8]) -> bool {
    // SAFETY: `path` is NUL-terminated and `data` valid for its length; the fd is closed.
    unsafe {
        let fd = libc::open(path.as_ptr(), libc::O_WRONLY | libc::O_CLOEXEC);
        if fd < 0 {
            return false;
        }
        let n = libc::write(fd, data.as_ptr().cast(), data.len());
        libc::close(fd);
        n == data.len() as isize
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

/// Environment variables a worker keeps; everything else (API keys above all) is removed. The
/// toolchain variables let a worker that misses the reward cache run `rustc` through rustup.
pub const WORKER_ENV: &[&str] = &[
    "PATH",
    "HOME",
    "RUSTUP_HOME",
    "RUSTUP_TOOLCHAIN",
    "CARGO_HOME",
    "RUSTC",
    "STRIDE_CACHE",
    "XDG_CACHE_HOME",
    "STRIDE_LOG",
    "RUST_BACKTRACE",
];

/// Clears `cmd`'s environment down to [`WORKER_ENV`], so a compromised worker cannot read the
/// orchestrator's secrets from its own environment.
pub fn clear_env(cmd: &mut Command) {
    cmd.env_clear();
    for k in WORKER_ENV {
        if let Some(v) = std::env::var_os(k) {
            cmd.env(k, v);
        }
    }
}

/// What a sealed worker may still reach on the filesystem.
#[derive(Debug, Clone, Default)]
pub struct FsPolicy {
    /// Read (and map) only: the candidate library, the robot folder.
    pub read: Vec<std::path::PathBuf>,
    /// Read and write: the job folder.
    pub write: Vec<std::path::PathBuf>,
}

/// `p` with every symbolic link resolved (unchanged if it does not exist): a worker's mount view
/// holds real paths only, so every path handed to a worker must be one.
pub fn real_path(p: &Path) -> std::path::PathBuf {
    p.canonicalize().unwrap_or_else(|_| p.to_path_buf())
}

/// Which layers [`seal`] put up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sealed {
    /// Landlock filesystem, signal and abstract-socket fence fully enforced (false: the kernel
    /// lacks Landlock or some of its rights).
    pub landlock: bool,
}

/// Besides the system paths of the mount view, a sealed worker reads its own `/proc` entries.
const PROC_READ: &[&str] = &["/proc/self", "/proc/thread-self"];

/// Seals the calling process before it loads candidate code: a Landlock ruleset (files: read
/// only `fs.read` and the system paths, write only `fs.write`; no signals to processes outside
/// the sandbox, no abstract Unix sockets, no TCP) and the seccomp allowlist of [`restrict_syscalls`].
/// Both hold for every thread created afterwards.
pub fn seal(fs: &FsPolicy) -> Result<Sealed, String> {
    let landlock = landlock_fence(fs)?;
    restrict_syscalls()?;
    Ok(Sealed { landlock })
}

fn landlock_fence(fs: &FsPolicy) -> Result<bool, String> {
    use landlock::{
        ABI, Access, AccessFs, AccessNet, Ruleset, RulesetAttr, RulesetCreatedAttr, RulesetStatus,
        Scope, path_beneath_rules,
    };
    let abi = ABI::V6;
    let err = |e: landlock::RulesetError| format!("landlock: {e}");
    let read = AccessFs::from_read(abi);
    let status = Ruleset::default()
        .handle_access(AccessFs::from_all(abi))
        .map_err(err)?
        .handle_access(AccessNet::from_all(abi))
        .map_err(err)?
        .scope(Scope::from_all(abi))
        .map_err(err)?
        .create()
        .map_err(err)?
        .add_rules(path_beneath_rules(
            crate::fsview::SYSTEM_READ.iter().chain(PROC_READ),
            read,
        ))
        .map_err(err)?
        .add_rules(path_beneath_rules(&fs.read, read))
        .map_err(err)?
        .add_rules(path_beneath_rules(&fs.write, AccessFs::from_all(abi)))
        .map_err(err)?
        .restrict_self()
        .map_err(err)?;
    Ok(status.ruleset == RulesetStatus::FullyEnforced)
}

/// System calls a sealed worker may make; every other one fails with EPERM. Found by tracing
/// smoke and training workers (`strace -f` after the seal: futex, read/write, openat/close,
/// mmap/mprotect/munmap/brk, clone of threads, statx, mkdir/rename for checkpoints, sigaltstack,
/// prctl for thread names) and widened only by what the same code may need on another path
/// (panics, allocation, sleeps, the terminal check of the logger) — nothing that starts a
/// process, changes identity, namespaces or mounts, sends a signal to another process, opens a
/// socket or reaches another process's memory.
const ALLOWED_SYSCALLS: &[libc::c_long] = &[
    // Files, inside what Landlock and the mount view leave.
    libc::SYS_read,
    libc::SYS_write,
    libc::SYS_readv,
    libc::SYS_writev,
    libc::SYS_pread64,
    libc::SYS_pwrite64,
    libc::SYS_lseek,
    libc::SYS_openat,
    libc::SYS_close,
    libc::SYS_fstat,
    libc::SYS_newfstatat,
    libc::SYS_statx,
    libc::SYS_fstatfs,
    libc::SYS_statfs,
    libc::SYS_faccessat,
    libc::SYS_faccessat2,
    libc::SYS_readlinkat,
    libc::SYS_getdents64,
    libc::SYS_mkdirat,
    libc::SYS_renameat,
    libc::SYS_renameat2,
    libc::SYS_unlinkat,
    libc::SYS_ftruncate,
    libc::SYS_fsync,
    libc::SYS_fdatasync,
    libc::SYS_fcntl,
    libc::SYS_dup,
    libc::SYS_dup3,
    libc::SYS_getcwd,
    // Memory.
    libc::SYS_mmap,
    libc::SYS_munmap,
    libc::SYS_mprotect,
    libc::SYS_mremap,
    libc::SYS_madvise,
    libc::SYS_brk,
    // Threads (clone itself is allowed only with CLONE_THREAD, below) and their signals.
    libc::SYS_futex,
    libc::SYS_set_robust_list,
    libc::SYS_rseq,
    libc::SYS_set_tid_address,
    libc::SYS_sched_yield,
    libc::SYS_sched_getaffinity,
    libc::SYS_gettid,
    libc::SYS_getpid,
    libc::SYS_exit,
    libc::SYS_exit_group,
    libc::SYS_rt_sigaction,
    libc::SYS_rt_sigprocmask,
    libc::SYS_rt_sigreturn,
    libc::SYS_sigaltstack,
    libc::SYS_restart_syscall,
    // Time, randomness, own usage and limits.
    libc::SYS_clock_gettime,
    libc::SYS_clock_getres,
    libc::SYS_gettimeofday,
    libc::SYS_nanosleep,
    libc::SYS_clock_nanosleep,
    libc::SYS_getrandom,
    libc::SYS_getrusage,
    libc::SYS_prlimit64,
    libc::SYS_getuid,
    libc::SYS_geteuid,
    libc::SYS_getgid,
    libc::SYS_getegid,
    libc::SYS_uname,
    libc::SYS_sysinfo,
];

/// Installs a seccomp allowlist on the calling process (every thread, and every thread created
/// afterwards): [`ALLOWED_SYSCALLS`]; `clone` only with `CLONE_THREAD` (a thread, never a
/// process); `tgkill` only to this process (`abort` raises its signal so); `prctl` only to name
/// threads; `ioctl` only for the terminal queries of `isatty` and the window size. Anything else
/// — exec, fork, sockets, `ptrace`, `io_uring`, `setsid`, `unshare`, `mount`, `kill` — fails with
/// EPERM. `clone3` answers ENOSYS, which makes glibc create its threads with `clone`, where the
/// flags can be checked (`clone3` passes them in memory).
pub fn restrict_syscalls() -> Result<(), String> {
    use seccompiler::{
        BpfProgram, SeccompAction, SeccompCmpArgLen, SeccompCmpOp, SeccompCondition, SeccompFilter,
        SeccompRule, TargetArch,
    };
    let arch = if cfg!(target_arch = "x86_64") {
        TargetArch::x86_64
    } else if cfg!(target_arch = "aarch64") {
        TargetArch::aarch64
    } else {
        return Err("seccomp: unsupported architecture".into());
    };
    let e = |e: seccompiler::BackendError| format!("seccomp: {e}");
    let mut rules: std::collections::BTreeMap<i64, Vec<SeccompRule>> =
        ALLOWED_SYSCALLS.iter().map(|&s| (s, vec![])).collect();
    #[cfg(target_arch = "x86_64")]
    for s in [
        libc::SYS_open,
        libc::SYS_stat,
        libc::SYS_lstat,
        libc::SYS_access,
        libc::SYS_readlink,
        libc::SYS_mkdir,
        libc::SYS_rename,
        libc::SYS_unlink,
        libc::SYS_dup2,
        libc::SYS_arch_prctl,
        libc::SYS_getrlimit,
    ] {
        rules.insert(s, vec![]);
    }
    let arg_is = |i: u8, v: u64| {
        // These arguments are C ints: compare the low 32 bits only.
        SeccompCondition::new(i, SeccompCmpArgLen::Dword, SeccompCmpOp::Eq, v).map_err(e)
    };
    let one_of = |i: u8, vs: &[u64]| -> Result<Vec<SeccompRule>, String> {
        vs.iter()
            .map(|&v| SeccompRule::new(vec![arg_is(i, v)?]).map_err(e))
            .collect()
    };
    let thread = SeccompCondition::new(
        0,
        SeccompCmpArgLen::Qword,
        SeccompCmpOp::MaskedEq(libc::CLONE_THREAD as u64),
        libc::CLONE_THREAD as u64,
    )
    .map_err(e)?;
    rules.insert(
        libc::SYS_clone,
        vec![SeccompRule::new(vec![thread]).map_err(e)?],
    );
    // SAFETY: getpid has no memory effects.
    let me = unsafe { libc::getpid() } as u64;
    rules.insert(libc::SYS_tgkill, one_of(0, &[me])?);
    rules.insert(
        libc::SYS_prctl,
        one_of(0, &[libc::PR_SET_NAME as u64, libc::PR_GET_NAME as u64])?,
    );
    rules.insert(
        libc::SYS_ioctl,
        one_of(1, &[libc::TCGETS, libc::TIOCGWINSZ])?,
    );
    let compile = |rules, mismatch, matched| -> Result<BpfProgram, String> {
        let filter = SeccompFilter::new(rules, mismatch, matched, arch).map_err(e)?;
        filter
            .try_into()
            .map_err(|e: seccompiler::BackendError| format!("seccomp: {e}"))
    };
    // Every filter runs and the strictest answer wins (an errno beats allow). The clone3 filter
    // goes on first, because the allowlist, once on, refuses the prctl and seccomp calls that
    // install a filter; the allowlist lets clone3 through so that the clone3 filter's ENOSYS is
    // the answer.
    rules.insert(libc::SYS_clone3, vec![]);
    let allow = compile(
        rules,
        SeccompAction::Errno(libc::EPERM as u32),
        SeccompAction::Allow,
    )?;
    let clone3 = compile(
        [(libc::SYS_clone3, vec![])].into_iter().collect(),
        SeccompAction::Allow,
        SeccompAction::Errno(libc::ENOSYS as u32),
    )?;
    for prog in [&clone3, &allow] {
        seccompiler::apply_filter_all_threads(prog).map_err(|e| format!("seccomp: {e}"))?;
    }
    Ok(())
}

/// CPU time (user + system) this process has used \[s\], all threads (a sandboxed worker may
/// have no `/proc`).
pub fn process_cpu_seconds() -> f64 {
    // SAFETY: a zeroed rusage is a valid value of this plain C struct.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage writes into the struct it is given.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return 0.0;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(u.ru_utime) + secs(u.ru_stime)
}
