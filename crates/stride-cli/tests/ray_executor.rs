//! `stride run --executor ray` against a real local Ray head (opt-in: Ray weighs 390 MB and
//! 660 MB of memory, so it is not part of the default test run):
//!
//! ```sh
//! scripts/setup-ray.sh && cargo test -p stride-cli --test ray_executor -- --ignored
//! scripts/setup-ray.sh stop
//! ```
//!
//! A tiny search whose candidates train as Ray jobs through the Jobs REST API, one of them
//! stopped with `POST /api/jobs/{id}/stop` while it runs: it becomes a failed candidate with Ray's
//! reason, its repair trains, and the search finishes.

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use stride_reward::FailureClass;
use stride_search::{Status, Store};

use common::search::{job_handle, spawn_cluster_run};

const HEAD: &str = "127.0.0.1:8265";

/// One plain HTTP/1.1 request to the Ray head; the answer's body.
fn http(method: &str, path: &str) -> String {
    let mut s = TcpStream::connect(HEAD).expect("no Ray head: run scripts/setup-ray.sh first");
    let body = if method == "POST" { "{}" } else { "" };
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {HEAD}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out.split_once("\r\n\r\n")
        .map_or(out.clone(), |(_, b)| b.to_string())
}

fn status(id: &str) -> String {
    let v: serde_json::Value =
        serde_json::from_str(&http("GET", &format!("/api/jobs/{id}"))).unwrap_or_default();
    v["status"].as_str().unwrap_or("").to_string()
}

#[test]
#[ignore = "needs a Ray head: scripts/setup-ray.sh"]
fn a_tiny_search_trains_as_ray_jobs_and_a_stopped_job_fails_its_candidate() {
    assert!(
        http("GET", "/api/version").contains("ray_version"),
        "no Ray head at {HEAD}: run scripts/setup-ray.sh first"
    );
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let child = spawn_cluster_run(
        dir.path(),
        &run,
        "ray",
        2,
        100_000,
        &format!("[executor.ray]\naddress = \"http://{HEAD}\"\npoll_s = 0.2\n"),
    );
    let victim = job_handle(&run, "flat/i0/s1a0", Duration::from_secs(300));
    let t0 = Instant::now();
    while status(&victim) != "RUNNING" {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "{victim} never ran"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(http("POST", &format!("/api/jobs/{victim}/stop")).contains("true"));
    let out = child.wait_with_output().unwrap();
    common::assert_success(&out);

    let store = Store::open(&run).unwrap();
    let stopped = store.candidate("flat/i0/s1a0").unwrap().unwrap();
    assert_eq!(
        stopped.failure_class(),
        Some(FailureClass::TrainCancelled),
        "{stopped:?}"
    );
    assert!(
        stopped.message().contains("ray job") && stopped.message().contains("STOPPED"),
        "{}",
        stopped.message()
    );
    for id in ["flat/i0/s0a0", "flat/i0/s1a1"] {
        let c = store.candidate(id).unwrap().unwrap();
        assert_eq!(c.status(), Status::Trained, "{c:?}");
        let h = store.meta(&format!("job:{id}")).unwrap().unwrap();
        assert_eq!(status(&h), "SUCCEEDED", "{h}");
    }
    assert_eq!(status(&victim), "STOPPED");
}
