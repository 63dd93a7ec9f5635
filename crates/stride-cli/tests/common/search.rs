//! A tiny search's moving parts: reward sources that train, fail to compile or diverge, an
//! OpenAI-compatible test server that serves them, and the `stride run` arguments of a tiny run.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::path::Path;
use std::sync::{Arc, Mutex};

use serde_json::Value;

pub const GOOD: &str = "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = p;
    let mut r = t.add(\"alive\", 0.5);
    r += t.add(\"forward\", 2.0 * s.base_lin_vel_world[0].clamp(-1.0, 3.0));
    r += t.add(\"upright\", -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2)));
    r
}";

pub const GOOD_REPAIRED: &str =
    "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = p;
    let mut r = t.add(\"alive\", 1.0);
    r += t.add(\"forward\", 1.5 * s.base_lin_vel_world[0].clamp(-1.0, 3.0));
    r
}";

/// Passes the smoke test (whose states carry the default 1 m/s command) but returns 1e300 (beyond f32) under
/// the sprint task's 2.5 m/s command: training diverges.
pub const DIVERGES: &str = "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = p;
    if s.command[0] > 2.0 { t.add(\"boom\", 1.0e300) } else { t.add(\"boom\", 1.0) }
}";

pub const COMPILE_ERROR: &str =
    "pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = (p, t);
    s.base_height + undefined_speed
}";

/// Prefix of a test-server reply sent with `finish_reason: "length"`.
pub const TRUNCATED: &str = "[length]";

pub fn fenced(code: &str) -> String {
    format!("Here is the reward.\n\n```rust\n{code}\n```\n")
}

/// What the test server saw.
#[derive(Default)]
pub struct Log {
    /// The requests, in arrival order.
    pub requests: Vec<Value>,
}

/// An OpenAI-compatible server: the first replies of the first iteration come from `first` in
/// arrival order; a repair request gets GOOD_REPAIRED; anything else gets GOOD.
pub fn server(first: Vec<String>) -> (String, Arc<Mutex<Log>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let log = Arc::new(Mutex::new(Log::default()));
    let seen = log.clone();
    let first = Arc::new(Mutex::new(first.into_iter()));
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(stream) = stream else { return };
            let (seen, first) = (seen.clone(), first.clone());
            std::thread::spawn(move || {
                let mut reader = BufReader::new(stream.try_clone().unwrap());
                let mut line = String::new();
                if reader.read_line(&mut line).is_err() || line.is_empty() {
                    return;
                }
                let mut len = 0;
                loop {
                    let mut h = String::new();
                    reader.read_line(&mut h).unwrap();
                    let h = h.trim_end();
                    if h.is_empty() {
                        break;
                    }
                    if let Some((k, v)) = h.split_once(':')
                        && k.eq_ignore_ascii_case("content-length")
                    {
                        len = v.trim().parse().unwrap();
                    }
                }
                let mut body = vec![0; len];
                reader.read_exact(&mut body).unwrap();
                let req: Value = serde_json::from_slice(&body).unwrap();
                let msgs = req["messages"].as_array().unwrap();
                let last = msgs.last().unwrap()["content"]
                    .as_str()
                    .unwrap()
                    .to_string();
                let assistants = msgs.iter().filter(|m| m["role"] == "assistant").count();
                let text = if last.starts_with("The reward function above failed") {
                    fenced(GOOD_REPAIRED)
                } else if assistants == 0 {
                    first.lock().unwrap().next().unwrap_or_else(|| fenced(GOOD))
                } else {
                    fenced(GOOD)
                };
                seen.lock().unwrap().requests.push(req);
                // `[length]` marks a reply the server cut off at the token limit.
                let (text, finish) = match text.strip_prefix(TRUNCATED) {
                    Some(t) => (t.to_string(), "length"),
                    None => (text, "stop"),
                };
                let reply = serde_json::json!({
                    "choices": [{"message": {"role": "assistant", "content": text}, "finish_reason": finish}],
                    "usage": {"prompt_tokens": 1000, "completion_tokens": 100}
                })
                .to_string();
                let mut s = stream;
                let _ = write!(
                    s,
                    "HTTP/1.1 200 OK\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n{reply}",
                    reply.len()
                );
            });
        }
    });
    (format!("http://{addr}/v1"), log)
}

/// A run config: tiny networks and budgets, one request at a time (a deterministic order).
pub fn tiny(dir: &Path, steps: u64) -> Vec<String> {
    let train = super::tiny_train_config(dir);
    let cfg = dir.join("run.toml");
    std::fs::write(&cfg, "[llm]\nconcurrency = 1\n").unwrap();
    [
        "run",
        "--config",
        cfg.to_str().unwrap(),
        "--train-config",
        train.to_str().unwrap(),
        "--candidate-steps",
        &steps.to_string(),
        "--final-steps",
        "256",
        "--eval-episodes",
        "4",
        "--media-seconds",
        "0",
        "--quiet",
        "--json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// [`tiny`] as a recorded real-LLM run is shaped: 2 samples, 3 iterations, no baselines, no
/// final stage, into `out`.
pub fn tiny_three_iterations(dir: &Path, steps: u64, out: &Path) -> Vec<String> {
    let mut args = tiny(dir, steps);
    for a in [
        "--samples",
        "2",
        "--iterations",
        "3",
        "--runs",
        "0",
        "--no-baselines",
        "--out",
        out.to_str().unwrap(),
    ] {
        args.push(a.to_string());
    }
    args
}

pub fn http_args(base: &str) -> Vec<String> {
    [
        "--llm",
        "openai",
        "--llm-url",
        base,
        "--llm-model",
        "test-model",
        "--llm-key-env",
        "",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// `stride run` of one iteration of `samples` candidates of `steps` each on `executor`, with
/// `executor_toml` (the `[executor.…]` table) in its config, started in the background.
pub fn spawn_cluster_run(
    dir: &Path,
    run: &Path,
    executor: &str,
    samples: u32,
    steps: u64,
    executor_toml: &str,
) -> std::process::Child {
    let mut args = tiny(dir, steps);
    std::fs::write(
        dir.join("run.toml"),
        format!("[llm]\nconcurrency = 1\n\n{executor_toml}"),
    )
    .unwrap();
    args.extend(
        [
            "--executor",
            executor,
            "--iterations",
            "1",
            "--samples",
            &samples.to_string(),
            "--runs",
            "0",
            "--no-baselines",
            "--out",
            run.to_str().unwrap(),
        ]
        .map(String::from),
    );
    std::process::Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// The executor's handle the run in `run` recorded for candidate `id`, once it was submitted.
pub fn job_handle(run: &Path, id: &str, within: std::time::Duration) -> String {
    let t0 = std::time::Instant::now();
    loop {
        if let Ok(store) = stride_search::Store::open(run)
            && let Ok(Some(h)) = store.meta(&format!("job:{id}"))
        {
            return h;
        }
        assert!(t0.elapsed() < within, "{id} was never submitted");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}
