//! Running a sandboxed child to its end: its stdout read line by line (each line bounded), its
//! stderr kept (bounded), a wall-clock deadline and a cancel request that kill its whole process
//! group, and how it ended read back as a [`Crash`] when it ended badly. The smoke test and the
//! training worker both run their children through here.

use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::ExitStatusExt;
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::sandbox::kill_group;

/// Longest stdout line kept \[bytes\]; a real progress line is about 2 KiB.
pub const MAX_LINE_BYTES: u64 = 64 * 1024;

/// Most stderr kept \[bytes\].
pub const MAX_STDERR_BYTES: u64 = 64 * 1024;

/// How a child ended.
#[derive(Debug)]
pub struct ChildEnd {
    /// Its exit status; `None` when it was killed at the deadline or on a cancel request.
    pub status: Option<ExitStatus>,
    /// Whether it was killed because `cancelled` said so.
    pub cancelled: bool,
    /// Its stderr, up to [`MAX_STDERR_BYTES`].
    pub stderr: String,
}

/// Spawns `cmd` with stdout and stderr piped and runs it to its end, passing each stdout line to
/// `on_line` on this thread. It is killed (with its process group) once `wall` has passed or
/// `cancelled` returns true. The calling thread owns the child: a child started with
/// `PR_SET_PDEATHSIG` dies with that thread, so it must not return before the child ends.
pub fn run_child(
    cmd: &mut Command,
    wall: Duration,
    on_line: &mut dyn FnMut(&str),
    cancelled: &dyn Fn() -> bool,
) -> std::io::Result<ChildEnd> {
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    let mut child = cmd.spawn()?;
    let stdout = child.stdout.take().expect("stdout is piped");
    let stderr = child.stderr.take().expect("stderr is piped");
    let errors = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.take(MAX_STDERR_BYTES).read_to_string(&mut s);
        s
    });
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        let mut r = BufReader::new(stdout);
        while let Some(line) = bounded_line(&mut r) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let deadline = Instant::now() + wall;
    let mut sleep = Duration::from_millis(1);
    let (status, was_cancelled) = loop {
        while let Ok(line) = rx.try_recv() {
            on_line(&line);
        }
        if let Some(st) = child.try_wait()? {
            break (Some(st), false);
        }
        let cancel = cancelled();
        if cancel || Instant::now() >= deadline {
            kill_group(&child);
            let _ = child.wait();
            break (None, cancel);
        }
        std::thread::sleep(sleep);
        sleep = (sleep * 2).min(Duration::from_millis(50));
    };
    let _ = reader.join();
    for line in rx.try_iter() {
        on_line(&line);
    }
    Ok(ChildEnd {
        status,
        cancelled: was_cancelled,
        stderr: errors.join().unwrap_or_default(),
    })
}

/// The next line of `r`, cut at [`MAX_LINE_BYTES`] (the rest of an overlong line is read and
/// dropped), so a child flooding its stdout cannot make the reader hold more than one bounded
/// line; `None` at the end.
pub fn bounded_line(r: &mut impl BufRead) -> Option<String> {
    let mut buf = Vec::new();
    let n = r
        .by_ref()
        .take(MAX_LINE_BYTES)
        .read_until(b'\n', &mut buf)
        .ok()?;
    if n == 0 {
        return None;
    }
    if !buf.ends_with(b"\n") && n as u64 == MAX_LINE_BYTES {
        // Skip the rest of the overlong line, a chunk at a time.
        loop {
            let chunk = r.fill_buf().ok()?;
            if chunk.is_empty() {
                break;
            }
            match chunk.iter().position(|&b| b == b'\n') {
                Some(i) => {
                    r.consume(i + 1);
                    break;
                }
                None => {
                    let len = chunk.len();
                    r.consume(len);
                }
            }
        }
    }
    Some(String::from_utf8_lossy(&buf).trim_end().to_string())
}

/// Why a child that gave no answer ended, read from its exit status and stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Crash {
    /// An allocation failed (the memory limit).
    OutOfMemory,
    /// Rust reported a stack overflow.
    StackOverflow,
    /// SIGSEGV or SIGBUS (also how an unreported stack overflow ends).
    Segfault,
    /// SIGXCPU or SIGKILL: the CPU-time limit.
    CpuTime,
    /// SIGABRT.
    Abort,
    /// Another signal.
    Signal(i32),
    /// It exited by itself without an answer.
    Exited,
}

impl Crash {
    /// Classifies how a child ended.
    pub fn of(status: &ExitStatus, stderr: &str) -> Crash {
        if stderr.contains("memory allocation") || stderr.contains("capacity overflow") {
            return Crash::OutOfMemory;
        }
        if stderr.contains("overflowed its stack") {
            return Crash::StackOverflow;
        }
        match status.signal() {
            Some(libc::SIGSEGV | libc::SIGBUS) => Crash::Segfault,
            Some(libc::SIGXCPU | libc::SIGKILL) => Crash::CpuTime,
            Some(libc::SIGABRT) => Crash::Abort,
            Some(s) => Crash::Signal(s),
            None => Crash::Exited,
        }
    }
}

/// The last `n` lines of `stderr`, joined by ` | `, newest first.
pub fn stderr_tail(stderr: &str, n: usize) -> String {
    stderr.lines().rev().take(n).collect::<Vec<_>>().join(" | ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_overlong_line_is_cut_and_the_next_line_survives() {
        let mut text = vec![b'x'; 10 * MAX_LINE_BYTES as usize];
        text.extend_from_slice(b"\n{\"progress\":0.5}\n");
        let mut r = std::io::BufReader::new(&text[..]);
        assert_eq!(bounded_line(&mut r).unwrap().len(), MAX_LINE_BYTES as usize);
        assert_eq!(bounded_line(&mut r).unwrap(), "{\"progress\":0.5}");
        assert!(bounded_line(&mut r).is_none());
    }

    fn limits() -> crate::sandbox::Limits {
        crate::sandbox::Limits {
            cpu_seconds: 60,
            memory_bytes: 1 << 30,
            wall: Duration::from_secs(60),
            max_file_bytes: 1 << 20,
            max_files: 64,
        }
    }

    #[test]
    fn a_child_past_its_deadline_or_cancelled_is_killed_and_lines_arrive() {
        let mut lines = Vec::new();
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "echo one; echo two; echo err >&2; sleep 30"]);
        crate::sandbox::apply_limits(&mut cmd, limits());
        let t0 = Instant::now();
        let end = run_child(
            &mut cmd,
            Duration::from_millis(500),
            &mut |l| lines.push(l.to_string()),
            &|| false,
        )
        .unwrap();
        assert!(end.status.is_none() && !end.cancelled);
        assert!(t0.elapsed() < Duration::from_secs(10));
        assert_eq!(lines, ["one", "two"]);
        assert_eq!(end.stderr.trim(), "err");
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "sleep 30"]);
        crate::sandbox::apply_limits(&mut cmd, limits());
        let end = run_child(&mut cmd, Duration::from_secs(60), &mut |_| {}, &|| true).unwrap();
        assert!(end.status.is_none() && end.cancelled);
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "kill -SEGV $$"]);
        let end = run_child(&mut cmd, Duration::from_secs(60), &mut |_| {}, &|| false).unwrap();
        assert_eq!(
            Crash::of(&end.status.unwrap(), &end.stderr),
            Crash::Segfault
        );
    }
}
