//! Children started with `apply_limits` run under the limits, in their own process group, and a
//! wall-clock deadline kills them.

use std::process::Command;
use std::time::{Duration, Instant};

use stride_reward::sandbox::{Limits, apply_limits, wait_with_deadline};

fn limits(wall: Duration) -> Limits {
    Limits {
        cpu_seconds: 5,
        memory_bytes: 256 << 20,
        wall,
        max_file_bytes: 1 << 20,
        max_files: 32,
    }
}

#[test]
fn limits_apply_in_the_child() {
    let mut cmd = Command::new("sh");
    cmd.args([
        "-c",
        "echo $(ulimit -v) $(ulimit -t) $(ulimit -n) $(ulimit -f)",
    ]);
    apply_limits(&mut cmd, limits(Duration::from_secs(10)));
    let out = cmd.output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    // ulimit -v and -f report KiB and 512-byte blocks respectively.
    assert_eq!(
        text.split_whitespace().collect::<Vec<_>>(),
        ["262144", "5", "32", "2048"],
        "{text}"
    );
}

#[test]
fn a_hanging_child_and_its_children_are_killed_at_the_deadline() {
    let mut cmd = Command::new("sh");
    cmd.args(["-c", "sleep 30 & sleep 30"]);
    apply_limits(&mut cmd, limits(Duration::from_millis(300)));
    let mut child = cmd.spawn().unwrap();
    let t0 = Instant::now();
    assert!(wait_with_deadline(&mut child, Duration::from_millis(300)).is_none());
    assert!(t0.elapsed() < Duration::from_secs(5));
    // The whole group is gone, the background `sleep` included.
    std::thread::sleep(Duration::from_millis(100));
    let ps = Command::new("ps")
        .args(["-eo", "pgid=,stat="])
        .output()
        .unwrap();
    let left: Vec<String> = String::from_utf8_lossy(&ps.stdout)
        .lines()
        .filter(|l| {
            l.split_whitespace().next() == Some(&child.id().to_string()) && !l.contains('Z')
        })
        .map(String::from)
        .collect();
    assert!(left.is_empty(), "left over in the group: {left:?}");
}
