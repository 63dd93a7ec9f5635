//! Recording any backend and replaying the transcript; the manual backend's prompt/reply files.

use std::time::Duration;

use stride_llm::{
    ChatBackend, ChatReply, ChatRequest, LlmError, ManualBackend, Message, OfflineProposer,
    Recorder, ReplayBackend, ReplayMatch, Role, Turn, Usage, sample,
};

struct Counter(std::sync::atomic::AtomicUsize);

impl ChatBackend for Counter {
    fn label(&self) -> String {
        "counter".into()
    }
    fn complete(&self, _: &ChatRequest) -> Result<ChatReply, LlmError> {
        let n = self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        Ok(ChatReply {
            text: format!("reply {n}"),
            truncated: false,
            usage: Usage {
                input_tokens: 10,
                output_tokens: 5,
            },
            cost_usd: 0.001,
            backend: "counter".into(),
            attempts: 1,
        })
    }
}

/// Answers with the sample asked for, as the offline proposer does.
struct PerSample;

impl ChatBackend for PerSample {
    fn label(&self) -> String {
        "per-sample".into()
    }
    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError> {
        self.complete_sample(request, 0)
    }
    fn complete_sample(&self, _: &ChatRequest, index: usize) -> Result<ChatReply, LlmError> {
        Ok(ChatReply {
            text: format!("sample {index}"),
            truncated: false,
            usage: Usage::default(),
            cost_usd: 0.0,
            backend: "per-sample".into(),
            attempts: 1,
        })
    }
}

fn request(text: &str) -> ChatRequest {
    ChatRequest {
        messages: vec![Message::new(Role::User, text)],
        temperature: 1.0,
        max_tokens: 100,
        turn: None,
    }
}

#[test]
fn recorded_replies_replay_in_order_per_request() {
    let dir = tempfile::tempdir().unwrap();
    let rec = Recorder::new(Counter(Default::default()), dir.path()).unwrap();
    let a = sample(&rec, &request("a"), 3, 2);
    let b = rec.complete(&request("b")).unwrap();
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 4);
    let replay = ReplayBackend::new(dir.path()).unwrap();
    let mut texts: Vec<String> = (0..3)
        .map(|_| replay.complete(&request("a")).unwrap().text)
        .collect();
    let mut want: Vec<String> = a.into_iter().map(|r| r.unwrap().text).collect();
    texts.sort();
    want.sort();
    assert_eq!(texts, want, "the three samples of `a` come back");
    let rb = replay.complete(&request("b")).unwrap();
    assert_eq!(rb.text, b.text);
    assert_eq!(rb.usage, b.usage);
    assert!(rb.backend.starts_with("replay("));
    let e = replay.complete(&request("a")).unwrap_err();
    assert!(
        matches!(e, LlmError::Config(ref m) if m.contains("no recorded reply")),
        "{e}"
    );
    assert!(ReplayBackend::new(&dir.path().join("none")).is_err());
}

#[test]
fn recording_keeps_each_sample_of_a_backend_whose_answer_depends_on_it() {
    let dir = tempfile::tempdir().unwrap();
    let rec = Recorder::new(PerSample, dir.path()).unwrap();
    let texts: Vec<String> = sample(&rec, &request("a"), 3, 3)
        .into_iter()
        .map(|r| r.unwrap().text)
        .collect();
    assert_eq!(texts, ["sample 0", "sample 1", "sample 2"]);
    // A request asked for one sample only, as a repair of sample 2 is.
    rec.complete_sample(&request("repair"), 2).unwrap();
    // An exact replay serves each sample its own reply, in any order of asking.
    let replay = ReplayBackend::new(dir.path()).unwrap();
    for k in [2, 1, 0] {
        let r = replay.complete_sample(&request("a"), k).unwrap();
        assert_eq!(r.text, format!("sample {k}"));
    }
    let r = replay.complete_sample(&request("repair"), 2).unwrap();
    assert_eq!(r.text, "sample 2");
    // The same request and sample asked again is kept beside the first reply, not over it.
    rec.complete_sample(&request("repair"), 2).unwrap();
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 5);

    // The offline proposer recorded gives K different rewards, each the one it gives unrecorded.
    let dir = tempfile::tempdir().unwrap();
    let task = request("Run forward as fast as you can without falling.");
    let rec = Recorder::new(OfflineProposer::new(7), dir.path()).unwrap();
    let recorded: Vec<String> = sample(&rec, &task, 3, 3)
        .into_iter()
        .map(|r| r.unwrap().text)
        .collect();
    let direct: Vec<String> = (0..3)
        .map(|k| {
            OfflineProposer::new(7)
                .complete_sample(&task, k)
                .unwrap()
                .text
        })
        .collect();
    assert_eq!(recorded, direct);
    assert!(
        recorded[0] != recorded[1] && recorded[1] != recorded[2] && recorded[0] != recorded[2],
        "{recorded:#?}"
    );
}

fn at(text: &str, iteration: i64, sample: u32, attempt: u32) -> ChatRequest {
    ChatRequest {
        turn: Some(Turn {
            terrain: "flat".into(),
            iteration,
            sample,
            attempt,
        }),
        ..request(text)
    }
}

#[test]
fn a_turn_replay_answers_by_place_in_the_search_whatever_the_request_says() {
    let dir = tempfile::tempdir().unwrap();
    let rec = Recorder::new(Counter(Default::default()), dir.path()).unwrap();
    let first = rec
        .complete(&at("feedback at 500 k steps", 1, 0, 0))
        .unwrap();
    let second = rec
        .complete(&at("feedback at 500 k steps", 1, 1, 0))
        .unwrap();
    let repair = rec.complete(&at("an error", 1, 1, 1)).unwrap();
    let replay = ReplayBackend::with_match(dir.path(), ReplayMatch::Turn).unwrap();
    // Other numbers in the feedback (another budget): the same turns get the same replies, and
    // the sample index of the call does not override the turn.
    assert_eq!(
        replay
            .complete_sample(&at("feedback at 6 k steps", 1, 1, 0), 0)
            .unwrap()
            .text,
        second.text
    );
    let r = replay.complete(&at("other words", 1, 0, 0)).unwrap();
    assert_eq!((r.text, r.usage), (first.text, first.usage));
    assert_eq!(replay.complete(&at("", 1, 1, 1)).unwrap().text, repair.text);
    let e = replay.complete(&at("", 2, 0, 0)).unwrap_err().to_string();
    assert!(
        e.contains("no recorded reply") && e.contains("iteration: 2"),
        "{e}"
    );
    let e = replay
        .complete(&request("no turn"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("turn"), "{e}");
    // An exact replay of the same folder still wants the same request.
    let exact = ReplayBackend::new(dir.path()).unwrap();
    assert!(exact.complete(&at("other words", 1, 0, 0)).is_err());
    assert_eq!(
        exact
            .complete(&at("feedback at 500 k steps", 1, 0, 0))
            .unwrap()
            .text,
        "reply 0"
    );
    // A recording without its turn cannot be replayed by turn, and says which file and field.
    Recorder::new(Counter(Default::default()), dir.path())
        .unwrap()
        .complete(&request("old"))
        .unwrap();
    let e = ReplayBackend::with_match(dir.path(), ReplayMatch::Turn)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains(".json") && e.contains("turn: missing"), "{e}");
}

#[test]
fn manual_backend_writes_the_prompt_and_waits_for_the_reply_file() {
    let dir = tempfile::tempdir().unwrap();
    // The folder is made when missing.
    let m = ManualBackend::new(&dir.path().join("new/folder"), Duration::from_secs(10)).unwrap();
    let req = ChatRequest {
        messages: vec![
            Message::new(Role::System, "sys"),
            Message::new(Role::User, "write a reward"),
        ],
        temperature: 1.0,
        max_tokens: 10,
        turn: None,
    };
    let (prompt, reply) = m.paths(&req, 0);
    // K samples of one request are K prompt files, each answered on its own.
    let (p1, r1) = m.paths(&req, 1);
    assert_ne!(p1, prompt);
    assert!(p1.to_string_lossy().ends_with("-sample1.prompt.md"));
    std::fs::write(&r1, "second design\n").unwrap();
    assert_eq!(m.complete_sample(&req, 1).unwrap().text, "second design\n");
    let writer = std::thread::spawn(move || {
        while !prompt.exists() {
            std::thread::sleep(Duration::from_millis(20));
        }
        let p = std::fs::read_to_string(&prompt).unwrap();
        assert!(p.contains("=== system ===\nsys") && p.contains("write a reward"));
        std::fs::write(&reply, "half").unwrap();
        std::thread::sleep(Duration::from_millis(300));
        std::fs::write(&reply, "```rust\nfn compute_reward() {}\n```\n").unwrap();
    });
    let r = m.complete(&req).unwrap();
    writer.join().unwrap();
    assert_eq!(
        r.text, "```rust\nfn compute_reward() {}\n```\n",
        "the half-written file was not taken"
    );
    let quick = ManualBackend::new(dir.path(), Duration::from_millis(300)).unwrap();
    assert!(matches!(
        quick.complete(&request("nobody answers")),
        Err(LlmError::Timeout(_))
    ));
}
