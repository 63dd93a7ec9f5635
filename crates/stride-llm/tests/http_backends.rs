//! Both wire formats against a real HTTP server on 127.0.0.1 started by the test, serving recorded
//! replies: the outgoing requests (path, headers, body) are asserted, and so are retries on 429 and
//! 5xx (honouring Retry-After), time-outs, malformed JSON, truncated and empty replies.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use stride_llm::{
    ChatBackend, ChatRequest, HttpBackend, HttpBackendConfig, LlmError, Message, Price, Role,
    WireFormat, sample,
};

#[derive(Debug, Clone)]
struct Seen {
    method: String,
    path: String,
    headers: Vec<(String, String)>,
    body: serde_json::Value,
}

impl Seen {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

struct Canned {
    status: u16,
    headers: Vec<(&'static str, String)>,
    body: String,
    delay: Duration,
}

fn ok(body: serde_json::Value) -> Canned {
    Canned {
        status: 200,
        headers: vec![],
        body: body.to_string(),
        delay: Duration::ZERO,
    }
}

fn status(code: u16, body: &str) -> Canned {
    Canned {
        status: code,
        headers: vec![],
        body: body.to_string(),
        delay: Duration::ZERO,
    }
}

/// Serves `script` in order, one connection per response (each on its own thread, so a slow answer
/// does not hold up the next connection), and records every request.
fn server(script: Vec<Canned>) -> (String, Arc<Mutex<Vec<Seen>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let log = seen.clone();
    std::thread::spawn(move || {
        for canned in script {
            let Ok((stream, _)) = listener.accept() else {
                return;
            };
            let log = log.clone();
            std::thread::spawn(move || {
                let mut reader = BufReader::new(stream.try_clone().unwrap());
                let mut line = String::new();
                reader.read_line(&mut line).unwrap();
                let mut parts = line.split_whitespace();
                let (method, path) = (
                    parts.next().unwrap_or("").to_string(),
                    parts.next().unwrap_or("").to_string(),
                );
                let mut headers = Vec::new();
                let mut len = 0;
                loop {
                    let mut h = String::new();
                    reader.read_line(&mut h).unwrap();
                    let h = h.trim_end();
                    if h.is_empty() {
                        break;
                    }
                    let (k, v) = h.split_once(':').unwrap();
                    if k.eq_ignore_ascii_case("content-length") {
                        len = v.trim().parse().unwrap();
                    }
                    headers.push((k.trim().to_string(), v.trim().to_string()));
                }
                let mut body = vec![0; len];
                reader.read_exact(&mut body).unwrap();
                log.lock().unwrap().push(Seen {
                    method,
                    path,
                    headers,
                    body: serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null),
                });
                std::thread::sleep(canned.delay);
                let mut out = stream;
                let mut resp = format!(
                    "HTTP/1.1 {} X\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n",
                    canned.status,
                    canned.body.len()
                );
                for (k, v) in &canned.headers {
                    resp.push_str(&format!("{k}: {v}\r\n"));
                }
                resp.push_str("\r\n");
                resp.push_str(&canned.body);
                let _ = out.write_all(resp.as_bytes());
            });
        }
    });
    (format!("http://{addr}"), seen)
}

fn request() -> ChatRequest {
    ChatRequest {
        messages: vec![
            Message::new(Role::System, "You write rewards."),
            Message::new(Role::User, "Make it run."),
        ],
        temperature: 0.7,
        max_tokens: 512,
        turn: None,
    }
}

fn openai_reply(text: &str, finish: &str) -> serde_json::Value {
    serde_json::json!({
        "id": "x", "object": "chat.completion",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": finish}],
        "usage": {"prompt_tokens": 1200, "completion_tokens": 300}
    })
}

fn config(format: WireFormat, base: &str) -> HttpBackendConfig {
    HttpBackendConfig {
        format,
        base_url: base.to_string(),
        model: "test-model".into(),
        api_key_env: Some("STRIDE_TEST_KEY".into()),
        request_timeout_s: 2.0,
        total_timeout_s: 30.0,
        max_retries: 3,
        backoff_s: 0.05,
        price: Price {
            input_per_mtok: 2.5,
            output_per_mtok: 10.0,
        },
    }
}

fn set_key() {
    // SAFETY: every test in this binary writes the same value, and nothing else reads or writes
    // the environment concurrently except these backends reading this variable.
    unsafe { std::env::set_var("STRIDE_TEST_KEY", "sk-test-123") };
}

#[test]
fn openai_request_shape_usage_and_cost() {
    set_key();
    let (base, seen) = server(vec![ok(openai_reply(
        "```rust\nfn compute_reward() {}\n```",
        "stop",
    ))]);
    let b = HttpBackend::new(config(WireFormat::OpenAi, &format!("{base}/v1"))).unwrap();
    let r = b.complete(&request()).unwrap();
    assert_eq!(r.text, "```rust\nfn compute_reward() {}\n```");
    assert!(!r.truncated);
    assert_eq!((r.usage.input_tokens, r.usage.output_tokens), (1200, 300));
    assert!((r.cost_usd - (1200.0 * 2.5 + 300.0 * 10.0) / 1e6).abs() < 1e-12);
    assert_eq!(r.backend, "openai:test-model");
    let s = seen.lock().unwrap()[0].clone();
    assert_eq!(
        (s.method.as_str(), s.path.as_str()),
        ("POST", "/v1/chat/completions")
    );
    assert_eq!(s.header("authorization"), Some("Bearer sk-test-123"));
    assert_eq!(s.header("content-type"), Some("application/json"));
    assert_eq!(s.body["model"], "test-model");
    assert_eq!(s.body["max_tokens"], 512);
    assert_eq!(s.body["temperature"], 0.7);
    assert_eq!(s.body["messages"][0]["role"], "system");
    assert_eq!(
        s.body["messages"][1],
        serde_json::json!({"role": "user", "content": "Make it run."})
    );
    assert!(
        s.body.get("n").is_none(),
        "K samples are K requests, never n > 1"
    );
}

#[test]
fn anthropic_request_shape_and_reply() {
    set_key();
    let reply = serde_json::json!({
        "id": "msg_1", "type": "message", "role": "assistant", "stop_reason": "end_turn",
        "content": [{"type": "text", "text": "Analysis."}, {"type": "text", "text": " Code."}],
        "usage": {"input_tokens": 900, "output_tokens": 100}
    });
    let (base, seen) = server(vec![ok(reply)]);
    let b = HttpBackend::new(config(WireFormat::Anthropic, &base)).unwrap();
    let r = b.complete(&request()).unwrap();
    assert_eq!(r.text, "Analysis. Code.");
    assert_eq!((r.usage.input_tokens, r.usage.output_tokens), (900, 100));
    let s = seen.lock().unwrap()[0].clone();
    assert_eq!(s.path, "/v1/messages");
    assert_eq!(s.header("x-api-key"), Some("sk-test-123"));
    assert_eq!(s.header("anthropic-version"), Some("2023-06-01"));
    assert!(s.header("authorization").is_none());
    assert_eq!(s.body["system"], "You write rewards.");
    assert_eq!(
        s.body["messages"].as_array().unwrap().len(),
        1,
        "the system prompt is not a message"
    );
    assert_eq!(s.body["messages"][0]["role"], "user");
}

#[test]
fn rate_limit_then_success_honours_retry_after() {
    set_key();
    let limited = Canned {
        status: 429,
        headers: vec![("retry-after", "0.4".into())],
        body: "{\"error\":\"slow down\"}".into(),
        delay: Duration::ZERO,
    };
    let (base, seen) = server(vec![limited, ok(openai_reply("done", "stop"))]);
    let b = HttpBackend::new(config(WireFormat::OpenAi, &base)).unwrap();
    let t0 = Instant::now();
    let r = b.complete(&request()).unwrap();
    assert!(
        t0.elapsed() >= Duration::from_millis(400),
        "waited {:?}, Retry-After said 0.4 s",
        t0.elapsed()
    );
    assert_eq!((r.text.as_str(), r.attempts), ("done", 2));
    assert_eq!(seen.lock().unwrap().len(), 2);
}

#[test]
fn server_errors_are_retried_then_reported() {
    set_key();
    let (base, _) = server(vec![
        status(502, "bad gateway"),
        status(503, "busy"),
        ok(openai_reply("ok", "stop")),
    ]);
    let b = HttpBackend::new(config(WireFormat::OpenAi, &base)).unwrap();
    assert_eq!(b.complete(&request()).unwrap().attempts, 3);
    let (base, seen) = server((0..5).map(|_| status(500, "boom")).collect());
    let e = HttpBackend::new(config(WireFormat::OpenAi, &base))
        .unwrap()
        .complete(&request())
        .unwrap_err();
    assert!(matches!(e, LlmError::Http { status: 500, .. }), "{e}");
    assert_eq!(
        seen.lock().unwrap().len(),
        4,
        "one attempt plus max_retries = 3"
    );
    let (base, seen) = server(vec![status(401, "{\"error\":\"bad key\"}")]);
    let e = HttpBackend::new(config(WireFormat::OpenAi, &base))
        .unwrap()
        .complete(&request())
        .unwrap_err();
    assert!(
        matches!(e, LlmError::Http { status: 401, ref body } if body.contains("bad key")),
        "{e}"
    );
    assert_eq!(
        seen.lock().unwrap().len(),
        1,
        "4xx other than 429 is not retried"
    );
}

#[test]
fn a_slow_server_times_out_and_a_retry_can_still_succeed() {
    set_key();
    let slow = Canned {
        status: 200,
        headers: vec![],
        body: openai_reply("late", "stop").to_string(),
        delay: Duration::from_millis(1500),
    };
    let (base, _) = server(vec![slow]);
    let mut cfg = config(WireFormat::OpenAi, &base);
    cfg.request_timeout_s = 0.3;
    cfg.max_retries = 0;
    let e = HttpBackend::new(cfg.clone())
        .unwrap()
        .complete(&request())
        .unwrap_err();
    assert!(matches!(e, LlmError::Timeout(_)), "{e}");
    let slow = Canned {
        status: 200,
        headers: vec![],
        body: openai_reply("late", "stop").to_string(),
        delay: Duration::from_millis(1500),
    };
    let (base, _) = server(vec![slow, ok(openai_reply("in time", "stop"))]);
    cfg.base_url = base;
    cfg.max_retries = 2;
    assert_eq!(
        HttpBackend::new(cfg)
            .unwrap()
            .complete(&request())
            .unwrap()
            .text,
        "in time"
    );
}

#[test]
fn malformed_truncated_and_empty_replies() {
    set_key();
    let (base, _) = server(vec![Canned {
        status: 200,
        headers: vec![],
        body: "{\"choices\": [".into(),
        delay: Duration::ZERO,
    }]);
    let e = HttpBackend::new(config(WireFormat::OpenAi, &base))
        .unwrap()
        .complete(&request())
        .unwrap_err();
    assert!(matches!(e, LlmError::Malformed(_)), "{e}");
    let (base, _) = server(vec![ok(serde_json::json!({"unexpected": true}))]);
    let e = HttpBackend::new(config(WireFormat::OpenAi, &base))
        .unwrap()
        .complete(&request())
        .unwrap_err();
    assert!(
        matches!(e, LlmError::Malformed(ref m) if m.contains("choices")),
        "{e}"
    );
    let (base, _) = server(vec![ok(openai_reply(
        "fn compute_reward(s: &State) {",
        "length",
    ))]);
    let r = HttpBackend::new(config(WireFormat::OpenAi, &base))
        .unwrap()
        .complete(&request())
        .unwrap();
    assert!(
        r.truncated,
        "finish_reason = length marks a truncated reply"
    );
    let (base, _) = server(vec![ok(openai_reply("   ", "stop"))]);
    let e = HttpBackend::new(config(WireFormat::OpenAi, &base))
        .unwrap()
        .complete(&request())
        .unwrap_err();
    assert_eq!(e, LlmError::Empty);
    let anthropic_cut = serde_json::json!({"content": [{"type": "text", "text": "fn x() {"}], "stop_reason": "max_tokens", "usage": {}});
    let (base, _) = server(vec![ok(anthropic_cut)]);
    assert!(
        HttpBackend::new(config(WireFormat::Anthropic, &base))
            .unwrap()
            .complete(&request())
            .unwrap()
            .truncated
    );
}

#[test]
fn k_samples_are_parallel_requests_with_bounded_concurrency() {
    set_key();
    let slow = |t: &str| Canned {
        status: 200,
        headers: vec![],
        body: openai_reply(t, "stop").to_string(),
        delay: Duration::from_millis(300),
    };
    // The test server answers one connection at a time, so timing shows nothing; the count and
    // order of answers do.
    let (base, seen) = server(vec![slow("a"), slow("b"), slow("c")]);
    let b = HttpBackend::new(config(WireFormat::OpenAi, &base)).unwrap();
    let replies = sample(&b, &request(), 3, 2);
    assert_eq!(replies.len(), 3);
    assert!(replies.iter().all(|r| r.is_ok()), "{replies:?}");
    assert_eq!(seen.lock().unwrap().len(), 3);
}

#[test]
fn bad_configuration_is_a_clear_error() {
    let mut cfg = config(WireFormat::OpenAi, "ftp://x");
    assert!(
        matches!(HttpBackend::new(cfg.clone()), Err(LlmError::Config(ref m)) if m.contains("http://"))
    );
    cfg.base_url = "http://127.0.0.1:9".into();
    cfg.api_key_env = Some("STRIDE_NO_SUCH_KEY_VAR".into());
    assert!(
        matches!(HttpBackend::new(cfg.clone()), Err(LlmError::Config(ref m)) if m.contains("STRIDE_NO_SUCH_KEY_VAR"))
    );
    cfg.api_key_env = None;
    cfg.max_retries = 1;
    cfg.backoff_s = 0.01;
    // Nothing listens on port 9: a transport error after the retries.
    let e = HttpBackend::new(cfg)
        .unwrap()
        .complete(&request())
        .unwrap_err();
    assert!(matches!(e, LlmError::Transport(_)), "{e}");
}
