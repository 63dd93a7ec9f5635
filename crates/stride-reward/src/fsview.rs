//! The worker's own filesystem: a mount namespace whose root is an empty, read-only tmpfs holding
//! bind mounts of just what the worker needs — the system libraries, its own binary's folder and the
//! shared libraries the orchestrator has loaded (MuJoCo), the robot files and the candidate
//! library read-only, its job folder read-write — and a fresh `/proc` of its own PID namespace.
//! Everything else (other runs, `$HOME`, the reward cache, the toolchain, the project tree) does
//! not exist for it. The layout follows bubblewrap's: pivot into a scratch tmpfs so the host tree
//! is reachable as `/oldroot` while the new root is filled, then pivot into the new root and
//! detach the old one.
//!
//! The plan is built in the parent; [`MountPlan::enter`] runs in the forked child between `fork`
//! and `exec`, so it makes only system calls on buffers prepared beforehand.

use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

use crate::sandbox::FsPolicy;

/// System paths every worker reads: the dynamic loader and shared libraries, CPU topology for
/// the thread pools, `/dev/null` and `/dev/urandom`.
pub const SYSTEM_READ: &[&str] = &[
    "/usr",
    "/lib",
    "/lib64",
    "/lib32",
    "/bin",
    "/etc/ld.so.cache",
    "/sys/devices/system/cpu",
    "/sys/fs/cgroup",
    "/dev/null",
    "/dev/urandom",
];

/// Where the scratch root is mounted; it must exist on the host.
const SCRATCH: &str = "/tmp";

enum Op {
    /// mkdir (an existing directory is fine).
    Dir(CString),
    /// An empty file to bind a file onto.
    File(CString),
    /// A symbolic link, as on the host (merged-/usr systems link `/lib64` to `usr/lib64`).
    Symlink { target: CString, link: CString },
    /// Bind `src` (under `/oldroot`) onto `dst` (under `/newroot`), then make it read-only
    /// keeping the flags the kernel locks (`nosuid`, `nodev`, `noexec`, atime) when `remount` is
    /// set.
    Bind {
        src: CString,
        dst: CString,
        remount: Option<libc::c_ulong>,
    },
}

/// Every mount and file operation of a worker's view, prepared before the fork.
pub struct MountPlan {
    ops: Vec<Op>,
    scratch: CString,
    scratch_old: CString,
    scratch_new: CString,
    newroot: CString,
    proc_dir: CString,
    cwd: CString,
}

fn cstr(p: &Path) -> CString {
    // Paths from the filesystem never hold NUL; a stray one makes an empty, failing path.
    CString::new(p.as_os_str().as_bytes()).unwrap_or_default()
}

/// The mount flags the kernel will not let a user namespace drop on a bind of this path.
fn locked_flags(p: &Path) -> libc::c_ulong {
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    let c = cstr(p);
    // SAFETY: statvfs writes into the struct it is given; `c` is NUL-terminated.
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return 0;
    }
    let pairs = [
        (libc::ST_NOSUID, libc::MS_NOSUID),
        (libc::ST_NODEV, libc::MS_NODEV),
        (libc::ST_NOEXEC, libc::MS_NOEXEC),
        (libc::ST_NOATIME, libc::MS_NOATIME),
        (libc::ST_NODIRATIME, libc::MS_NODIRATIME),
        (libc::ST_RELATIME, libc::MS_RELATIME),
    ];
    pairs
        .iter()
        .filter(|(st_flag, _)| st.f_flag & st_flag != 0)
        .fold(0, |acc, (_, ms)| acc | ms)
}

/// The shared objects this process has mapped (the worker is the same binary, so it needs the
/// same ones): their directories, so the loader finds them by the names in the binary's RUNPATH.
pub fn loaded_library_dirs() -> Vec<PathBuf> {
    let maps = std::fs::read_to_string("/proc/self/maps").unwrap_or_default();
    let mut dirs: Vec<PathBuf> = maps
        .lines()
        .filter_map(|l| l.split_whitespace().nth(5))
        .filter(|p| p.starts_with('/') && p.contains(".so"))
        .filter_map(|p| Path::new(p).parent().map(Path::to_path_buf))
        .collect();
    dirs.sort();
    dirs.dedup();
    dirs
}

/// The folders in `exe`'s `DT_RUNPATH`/`DT_RPATH` (`$ORIGIN` expanded), where the loader finds
/// the libraries the system does not hold (MuJoCo's, here). Read from the ELF section headers by
/// hand: two tags of one table, not worth an ELF crate; a file that is not a 64-bit
/// little-endian ELF (a wrapper script) has none.
pub fn runpath_dirs(exe: &Path) -> Vec<PathBuf> {
    let Ok(file) = std::fs::File::open(exe) else {
        return Vec::new();
    };
    let origin = exe.parent().unwrap_or(Path::new("/"));
    runpath(&file)
        .unwrap_or_default()
        .split(':')
        .filter(|d| !d.is_empty())
        .map(|d| {
            PathBuf::from(
                d.replace("${ORIGIN}", "$ORIGIN")
                    .replace("$ORIGIN", &origin.to_string_lossy()),
            )
        })
        .collect()
}

/// Reads `len` bytes at `offset` (binaries run to hundreds of MB with debug info: only the
/// headers, the dynamic section and its string table are read).
fn read_at(f: &std::fs::File, offset: u64, len: usize) -> Option<Vec<u8>> {
    use std::os::unix::fs::FileExt;
    if len > 16 << 20 {
        return None;
    }
    let mut buf = vec![0; len];
    f.read_exact_at(&mut buf, offset).ok()?;
    Some(buf)
}

fn runpath(f: &std::fs::File) -> Option<String> {
    let u16_at = |b: &[u8], o: usize| Some(u16::from_le_bytes(b.get(o..o + 2)?.try_into().ok()?));
    let u32_at = |b: &[u8], o: usize| Some(u32::from_le_bytes(b.get(o..o + 4)?.try_into().ok()?));
    let u64_at = |b: &[u8], o: usize| Some(u64::from_le_bytes(b.get(o..o + 8)?.try_into().ok()?));
    let header = read_at(f, 0, 64)?;
    // ELF magic, 64-bit, little-endian.
    if header.get(..6)? != b"\x7fELF\x02\x01" {
        return None;
    }
    let shoff = u64_at(&header, 0x28)?;
    let (shentsize, shnum) = (
        u16_at(&header, 0x3a)? as usize,
        u16_at(&header, 0x3c)? as usize,
    );
    let table = read_at(f, shoff, shentsize.checked_mul(shnum)?)?;
    // Section header: type at +4, offset at +0x18, size at +0x20, link at +0x28.
    let section = |i: usize| {
        let h = i.checked_mul(shentsize)?;
        Some((
            u32_at(&table, h + 4)?,
            u64_at(&table, h + 0x18)?,
            u64_at(&table, h + 0x20)? as usize,
            u32_at(&table, h + 0x28)? as usize,
        ))
    };
    const SHT_DYNAMIC: u32 = 6;
    const DT_RPATH: u64 = 15;
    const DT_RUNPATH: u64 = 29;
    let (_, dyn_off, dyn_size, strtab) = (0..shnum)
        .filter_map(section)
        .find(|(ty, ..)| *ty == SHT_DYNAMIC)?;
    let (_, str_off, str_size, _) = section(strtab)?;
    let dynamic = read_at(f, dyn_off, dyn_size)?;
    let strings = read_at(f, str_off, str_size)?;
    let mut found = None;
    for e in (0..dyn_size / 16).map(|i| 16 * i) {
        let (tag, val) = (u64_at(&dynamic, e)?, u64_at(&dynamic, e + 8)? as usize);
        if tag == DT_RUNPATH || (tag == DT_RPATH && found.is_none()) {
            let s = strings.get(val..)?;
            let end = s.iter().position(|&c| c == 0)?;
            found = Some(String::from_utf8_lossy(&s[..end]).into_owned());
        }
    }
    found
}

impl MountPlan {
    /// The view for a worker running `exe` under `fs`: [`SYSTEM_READ`], `exe`'s folder, the folders of
    /// the shared libraries in [`loaded_library_dirs`] and [`runpath_dirs`], and `fs.read`, read-only, `fs.write`
    /// read-write. Paths that do not exist are left out.
    pub fn new(exe: &Path, fs: &FsPolicy) -> MountPlan {
        let mut wanted: Vec<(PathBuf, bool)> = Vec::new();
        let read = SYSTEM_READ
            .iter()
            .map(PathBuf::from)
            // The binary's folder, not the binary alone: a wrapper script there may exec it.
            .chain(std::iter::once(exe.parent().unwrap_or(exe).to_path_buf()))
            .chain(loaded_library_dirs())
            .chain(runpath_dirs(exe))
            .chain(fs.read.iter().cloned());
        for p in read {
            wanted.push((p, false));
        }
        for p in &fs.write {
            wanted.push((p.clone(), true));
        }
        let mut binds: Vec<(PathBuf, bool)> = Vec::new();
        let mut links: Vec<(PathBuf, PathBuf)> = Vec::new();
        for (p, writable) in wanted {
            ancestor_links(&p, &mut links);
            resolve(&p, writable, &mut binds, &mut links, 0);
        }
        // Parents before children; a read-only path inside another read-only one is already
        // visible.
        binds.sort_by_key(|(p, _)| p.components().count());
        let mut kept: Vec<(PathBuf, bool)> = Vec::new();
        for (p, writable) in binds {
            let covered = kept
                .iter()
                .any(|(k, kw)| p.starts_with(k) && (*kw || !writable));
            if !covered {
                kept.push((p, writable));
            }
        }
        let mut ops = Vec::new();
        let mut made: Vec<PathBuf> = Vec::new();
        for (p, writable) in &kept {
            make_parents(p, &mut made, &mut ops);
            let dst = in_newroot(p);
            ops.push(if p.is_dir() {
                Op::Dir(cstr(&dst))
            } else {
                Op::File(cstr(&dst))
            });
            ops.push(Op::Bind {
                src: cstr(&Path::new("/oldroot").join(p.strip_prefix("/").unwrap_or(p))),
                dst: cstr(&dst),
                remount: (!writable).then(|| locked_flags(p)),
            });
        }
        for (link, target) in links {
            if kept.iter().any(|(k, _)| link.starts_with(k)) {
                continue;
            }
            make_parents(&link, &mut made, &mut ops);
            ops.push(Op::Symlink {
                target: cstr(&target),
                link: cstr(&in_newroot(&link)),
            });
        }
        let cwd = fs
            .write
            .first()
            .cloned()
            .unwrap_or_else(|| PathBuf::from("/"));
        MountPlan {
            ops,
            scratch: cstr(Path::new(SCRATCH)),
            scratch_old: cstr(&Path::new(SCRATCH).join("oldroot")),
            scratch_new: cstr(&Path::new(SCRATCH).join("newroot")),
            newroot: c"/newroot".into(),
            proc_dir: c"/newroot/proc".into(),
            cwd: cstr(&cwd),
        }
    }

    /// Enters the view. Call in a child that has just made its own user, mount and PID
    /// namespaces (and is the first process of the PID namespace, for `/proc`); makes only
    /// system calls, on buffers prepared by [`MountPlan::new`].
    ///
    /// # Safety
    /// Changes the calling process's root for good; meant for a forked child before `exec`.
    pub unsafe fn enter(&self) -> std::io::Result<()> {
        let fail = || Err(std::io::Error::last_os_error());
        let null = std::ptr::null::<libc::c_char>();
        // SAFETY (whole block): every pointer is a NUL-terminated buffer owned by `self` or a
        // static C string; the calls have no other memory effects.
        unsafe {
            if libc::mount(
                null,
                c"/".as_ptr(),
                null,
                libc::MS_REC | libc::MS_PRIVATE,
                null.cast(),
            ) != 0
            {
                return fail();
            }
            if !mount_tmpfs(&self.scratch) {
                return fail();
            }
            if libc::mkdir(self.scratch_old.as_ptr(), 0o755) != 0 {
                return fail();
            }
            if libc::mkdir(self.scratch_new.as_ptr(), 0o755) != 0 {
                return fail();
            }
            if libc::syscall(
                libc::SYS_pivot_root,
                self.scratch.as_ptr(),
                self.scratch_old.as_ptr(),
            ) != 0
            {
                return fail();
            }
            if libc::chdir(c"/".as_ptr()) != 0 {
                return fail();
            }
            // The new root: its own tmpfs, so it can be pivoted into and made read-only.
            if !mount_tmpfs(&self.newroot) {
                return fail();
            }
            for op in &self.ops {
                match op {
                    Op::Dir(p) => {
                        if libc::mkdir(p.as_ptr(), 0o755) != 0
                            && *libc::__errno_location() != libc::EEXIST
                        {
                            return fail();
                        }
                    }
                    Op::File(p) => {
                        let fd = libc::open(
                            p.as_ptr(),
                            libc::O_CREAT | libc::O_WRONLY | libc::O_CLOEXEC,
                            0o644,
                        );
                        if fd < 0 && *libc::__errno_location() != libc::EEXIST {
                            return fail();
                        }
                        if fd >= 0 {
                            libc::close(fd);
                        }
                    }
                    Op::Symlink { target, link } => {
                        if libc::symlink(target.as_ptr(), link.as_ptr()) != 0
                            && *libc::__errno_location() != libc::EEXIST
                        {
                            return fail();
                        }
                    }
                    Op::Bind { src, dst, remount } => {
                        if libc::mount(
                            src.as_ptr(),
                            dst.as_ptr(),
                            null,
                            libc::MS_BIND | libc::MS_REC,
                            null.cast(),
                        ) != 0
                        {
                            return fail();
                        }
                        if let Some(locked) = remount {
                            let flags = libc::MS_REMOUNT | libc::MS_BIND | libc::MS_RDONLY | locked;
                            if libc::mount(null, dst.as_ptr(), null, flags, null.cast()) != 0 {
                                return fail();
                            }
                        }
                    }
                }
            }
            // A /proc of the worker's own PID namespace. Some containers forbid a fresh proc
            // mount; the worker then has none (it needs none: CPU time comes from getrusage).
            if libc::mkdir(self.proc_dir.as_ptr(), 0o555) == 0 {
                let _ = libc::mount(
                    c"proc".as_ptr(),
                    self.proc_dir.as_ptr(),
                    c"proc".as_ptr(),
                    libc::MS_NOSUID | libc::MS_NODEV | libc::MS_NOEXEC,
                    null.cast(),
                );
            }
            // Into the new root; the old one (and the host tree under it) is detached.
            if libc::chdir(self.newroot.as_ptr()) != 0 {
                return fail();
            }
            if libc::syscall(libc::SYS_pivot_root, c".".as_ptr(), c".".as_ptr()) != 0 {
                return fail();
            }
            if libc::umount2(c".".as_ptr(), libc::MNT_DETACH) != 0 {
                return fail();
            }
            if libc::chdir(c"/".as_ptr()) != 0 {
                return fail();
            }
            let ro = libc::MS_REMOUNT
                | libc::MS_BIND
                | libc::MS_RDONLY
                | libc::MS_NOSUID
                | libc::MS_NODEV;
            if libc::mount(null, c"/".as_ptr(), null, ro, null.cast()) != 0 {
                return fail();
            }
            if libc::chdir(self.cwd.as_ptr()) != 0 {
                return fail();
            }
        }
        Ok(())
    }
}

/// Mounts a small tmpfs (1 MiB, mode 0755, nosuid, nodev) on `target`; a raw system call, for
/// between `fork` and `exec`.
fn mount_tmpfs(target: &std::ffi::CStr) -> bool {
    // SAFETY: every pointer is a NUL-terminated static or borrowed C string.
    unsafe {
        libc::mount(
            c"tmpfs".as_ptr(),
            target.as_ptr(),
            c"tmpfs".as_ptr(),
            libc::MS_NOSUID | libc::MS_NODEV,
            c"size=1m,mode=0755".as_ptr().cast(),
        ) == 0
    }
}

/// Adds `p` to the binds, or, where `p` is a symbolic link, the link and its target (followed a
/// few levels, as the loader would).
fn resolve(
    p: &Path,
    writable: bool,
    binds: &mut Vec<(PathBuf, bool)>,
    links: &mut Vec<(PathBuf, PathBuf)>,
    depth: u32,
) {
    if depth > 8 {
        return;
    }
    // The parent's real path, so every directory the view creates is a real one.
    let Some(real) = p
        .parent()
        .and_then(|d| d.canonicalize().ok())
        .and_then(|d| p.file_name().map(|n| d.join(n)))
    else {
        return;
    };
    let Ok(meta) = real.symlink_metadata() else {
        return;
    };
    if !meta.file_type().is_symlink() {
        binds.push((real, writable));
        return;
    }
    let Ok(target) = std::fs::read_link(&real) else {
        return;
    };
    let abs = if target.is_absolute() {
        target.clone()
    } else {
        real.parent().unwrap_or(Path::new("/")).join(&target)
    };
    if !links.iter().any(|(l, _)| *l == real) {
        links.push((real, target));
    }
    resolve(&abs, writable, binds, links, depth + 1);
}

/// Adds every symbolic link among the ancestors of `p` (`/a/vendor` in `/a/vendor/lib`), so the
/// path as written still leads to its bound target inside the view: [`resolve`] binds the real
/// path only, and the loader looks a `DT_RUNPATH` folder up by the path the binary names (a
/// worktree whose `vendor/` links to another checkout's).
fn ancestor_links(p: &Path, links: &mut Vec<(PathBuf, PathBuf)>) {
    for a in p.ancestors().skip(1) {
        let (Some(parent), Some(name)) = (a.parent(), a.file_name()) else {
            continue;
        };
        let Ok(real) = parent.canonicalize().map(|d| d.join(name)) else {
            continue;
        };
        let is_link = real
            .symlink_metadata()
            .is_ok_and(|m| m.file_type().is_symlink());
        if let (true, Ok(target)) = (is_link, std::fs::read_link(&real))
            && !links.iter().any(|(l, _)| *l == real)
        {
            links.push((real, target));
        }
    }
}

/// `p` under the new root (`/newroot/...`, as seen between the two pivots).
fn in_newroot(p: &Path) -> PathBuf {
    Path::new("/newroot").join(p.strip_prefix("/").unwrap_or(p))
}

/// Appends a mkdir for every ancestor of `p` inside the new root not made yet.
fn make_parents(p: &Path, made: &mut Vec<PathBuf>, ops: &mut Vec<Op>) {
    let mut parent = PathBuf::from("/newroot");
    for c in p
        .parent()
        .into_iter()
        .flat_map(|q| q.strip_prefix("/").ok())
        .flat_map(Path::components)
    {
        parent.push(c);
        if !made.contains(&parent) {
            made.push(parent.clone());
            ops.push(Op::Dir(cstr(&parent)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_runpath_of_this_binary_names_the_mujoco_folder_and_a_script_has_none() {
        // Every binary of the workspace is linked with the rpath of .cargo/config.toml.
        let exe = std::env::current_exe().unwrap();
        let dirs = runpath_dirs(&exe);
        let origin = exe.parent().unwrap().to_string_lossy().into_owned();
        assert!(
            dirs.iter()
                .any(|d| d.ends_with("vendor/mujoco/lib")
                    && d.to_string_lossy().starts_with(&origin)),
            "{dirs:?}"
        );
        let script = std::env::temp_dir().join(format!("stride-fsview-{}.sh", std::process::id()));
        std::fs::write(&script, "#!/bin/sh\n").unwrap();
        assert!(runpath_dirs(&script).is_empty());
        std::fs::remove_file(&script).unwrap();
    }

    #[test]
    fn a_symlinked_ancestor_of_a_path_is_recreated_in_the_view() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().canonicalize().unwrap();
        std::fs::create_dir_all(root.join("shared/lib")).unwrap();
        std::fs::create_dir_all(root.join("wt/target/debug")).unwrap();
        std::os::unix::fs::symlink(root.join("shared"), root.join("wt/vendor")).unwrap();
        // As `$ORIGIN/../../vendor/lib` expands for a binary in wt/target/debug.
        let p = root.join("wt/target/debug/../../vendor/lib");
        let mut links = Vec::new();
        ancestor_links(&p, &mut links);
        assert_eq!(links, vec![(root.join("wt/vendor"), root.join("shared"))]);
        let mut links = Vec::new();
        ancestor_links(&root.join("shared/lib"), &mut links);
        assert!(links.is_empty(), "{links:?}");
    }
}
