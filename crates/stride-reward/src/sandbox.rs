//! Process limits for untrusted work: rlimits (CPU time, address space, file size, open files) set
//! in the child before it runs, its own process group so a wall-clock kill takes every descendant,
//! an environment without the orchestrator's secrets, and the seal a worker puts on itself before
//! it loads candidate code: a Landlock fence (files, signals, sockets) and seccomp filters (no exec,
//! no new processes, sessions or namespaces, no sockets, no `io_uring`).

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

/// [`apply_limits`] plus new user, network and IPC namespaces for a worker that will run
/// candidate code: no network interface but loopback (down), no System V IPC shared with the
/// host, and an identity that is only its own (uid and gid mapped to themselves). On a kernel
/// without unprivileged user namespaces the child goes on with the other layers, and the sandbox
/// probe reports it.
pub fn isolate_worker(cmd: &mut Command, limits: Limits) {
    apply_limits(cmd, limits);
    // SAFETY: getuid and getgid have no memory effects.
    let (uid, gid) = unsafe { (libc::getuid(), libc::getgid()) };
    // Built before the fork: the closure below must not allocate.
    let uid_map = format!("{uid} {uid} 1").into_bytes();
    let gid_map = format!("{gid} {gid} 1").into_bytes();
    // SAFETY: the closure runs in the forked child before exec and only makes async-signal-safe
    // system calls (unshare, open, write, close, prctl) on buffers prepared above.
    unsafe {
        cmd.pre_exec(move || {
            if libc::unshare(libc::CLONE_NEWUSER | libc::CLONE_NEWNET | libc::CLONE_NEWIPC) != 0 {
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
            Ok(())
        });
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

/// Which layers [`seal`] put up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sealed {
    /// Landlock filesystem, signal and abstract-socket fence fully enforced (false: the kernel
    /// lacks Landlock or some of its rights).
    pub landlock: bool,
}

/// System paths every worker reads after sealing: shared libraries for `dlopen` of the
/// candidate, its own `/proc/self` entries, CPU topology for the thread pools, `/dev/null`.
const SYSTEM_READ: &[&str] = &[
    "/usr",
    "/lib",
    "/lib64",
    "/etc/ld.so.cache",
    "/proc/self",
    "/proc/thread-self",
    "/sys/devices/system/cpu",
    "/sys/fs/cgroup",
    "/dev/null",
    "/dev/urandom",
];

/// Seals the calling process before it loads candidate code: a Landlock ruleset (files: read
/// only `fs.read` and the system paths, write only `fs.write`; no signals to processes outside
/// the sandbox, no abstract Unix sockets, no TCP) and the seccomp filter of [`deny_syscalls`].
/// Both hold for every thread created afterwards.
pub fn seal(fs: &FsPolicy) -> Result<Sealed, String> {
    let landlock = landlock_fence(fs)?;
    deny_syscalls()?;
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
        .add_rules(path_beneath_rules(SYSTEM_READ, read))
        .map_err(err)?
        .add_rules(path_beneath_rules(&fs.read, read))
        .map_err(err)?
        .add_rules(path_beneath_rules(&fs.write, AccessFs::from_all(abi)))
        .map_err(err)?
        .restrict_self()
        .map_err(err)?;
    Ok(status.ruleset == RulesetStatus::FullyEnforced)
}

/// Installs seccomp filters on the calling process (every thread, and every thread created
/// afterwards). Refused with EPERM: exec, new processes (`fork`, `vfork`, and `clone` without
/// `CLONE_THREAD`), new sessions and namespaces, mounts, sockets, `ptrace` and cross-process
/// memory access, `io_uring`, `bpf`, `perf_event_open`, `userfaultfd`, keyrings, signals by
/// `kill`/`tkill`/`rt_sigqueueinfo`. `clone3` answers ENOSYS, which makes glibc create its
/// threads with `clone`, where the flags can be checked (`clone3` passes them in memory).
pub fn deny_syscalls() -> Result<(), String> {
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
        libc::SYS_process_vm_readv,
        libc::SYS_setsid,
        libc::SYS_setpgid,
        libc::SYS_unshare,
        libc::SYS_setns,
        libc::SYS_mount,
        libc::SYS_umount2,
        libc::SYS_pivot_root,
        libc::SYS_chroot,
        libc::SYS_io_uring_setup,
        libc::SYS_io_uring_enter,
        libc::SYS_io_uring_register,
        libc::SYS_bpf,
        libc::SYS_perf_event_open,
        libc::SYS_userfaultfd,
        libc::SYS_keyctl,
        libc::SYS_add_key,
        libc::SYS_request_key,
        libc::SYS_kill,
        libc::SYS_tkill,
        libc::SYS_rt_sigqueueinfo,
        libc::SYS_rt_tgsigqueueinfo,
    ];
    #[cfg(target_arch = "x86_64")]
    denied.extend([libc::SYS_fork, libc::SYS_vfork]);
    let mut rules: std::collections::BTreeMap<i64, Vec<SeccompRule>> =
        denied.into_iter().map(|s| (s, vec![])).collect();
    // clone(flags, …) without CLONE_THREAD makes a process.
    let no_thread = SeccompCondition::new(
        0,
        SeccompCmpArgLen::Qword,
        SeccompCmpOp::MaskedEq(libc::CLONE_THREAD as u64),
        0,
    )
    .map_err(e)?;
    rules.insert(
        libc::SYS_clone,
        vec![SeccompRule::new(vec![no_thread]).map_err(e)?],
    );
    let compile = |rules, action| -> Result<BpfProgram, String> {
        let filter = SeccompFilter::new(rules, SeccompAction::Allow, action, arch).map_err(e)?;
        filter
            .try_into()
            .map_err(|e: seccompiler::BackendError| format!("seccomp: {e}"))
    };
    let deny = compile(rules, SeccompAction::Errno(libc::EPERM as u32))?;
    let clone3 = compile(
        [(libc::SYS_clone3, vec![])].into_iter().collect(),
        SeccompAction::Errno(libc::ENOSYS as u32),
    )?;
    for prog in [&clone3, &deny] {
        seccompiler::apply_filter_all_threads(prog).map_err(|e| format!("seccomp: {e}"))?;
    }
    Ok(())
}
