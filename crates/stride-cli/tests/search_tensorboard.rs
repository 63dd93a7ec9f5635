//! `stride run`'s TensorBoard events, read back with TensorBoard's own reader: the per-iteration
//! scalars are the run's summary.json and store, the texts its reward code and reflections, and a
//! resume neither loses nor doubles a point.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::search::{COMPILE_ERROR, GOOD, fenced, http_args, server, tiny};
use serde_json::Value;
use stride_search::Store;

type Points<T> = BTreeMap<String, Vec<(i64, T)>>;

/// The code inside a Markdown fence: its first line opens it, its last line closes it.
fn unfence(text: &str) -> &str {
    let (open, rest) = text.split_once('\n').expect("a fenced text");
    let fence = open.trim_end_matches(|c: char| c.is_ascii_alphanumeric());
    assert!(
        fence.len() >= 3 && fence.chars().all(|c| c == '`'),
        "{text}"
    );
    rest.strip_suffix(&format!("\n{fence}"))
        .unwrap_or_else(|| panic!("unclosed fence: {text}"))
}

/// The search run of `flat` as TensorBoard reads `run/tb/search`: scalars, texts (unfenced).
fn read(run: &Path) -> (Points<f32>, Points<String>) {
    let runs = common::tensorboard_read(&run.join("tb/search"));
    let r = &runs["flat"];
    assert!(r.is_object(), "no run `flat` in {runs}");
    let points = |kind: &str| -> Vec<(String, Vec<(i64, Value)>)> {
        r[kind]
            .as_object()
            .unwrap()
            .iter()
            .map(|(tag, p)| {
                let p = p.as_array().unwrap();
                let p = p.iter().map(|p| (p[0].as_i64().unwrap(), p[1].clone()));
                (tag.clone(), p.collect())
            })
            .collect()
    };
    let scalars = points("scalars")
        .into_iter()
        // TensorBoard keeps f32; serde_json may read its f64 print 1 ULP off.
        .map(|(t, p)| {
            (
                t,
                p.into_iter()
                    .map(|(s, v)| (s, v.as_f64().unwrap() as f32))
                    .collect(),
            )
        })
        .collect();
    let texts = points("texts")
        .into_iter()
        .map(|(t, p)| {
            let p = p
                .into_iter()
                .map(|(s, v)| (s, unfence(v.as_str().unwrap()).to_string()));
            (t, p.collect())
        })
        .collect();
    (scalars, texts)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn search_events_are_the_summary_the_store_and_the_sent_reflections() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // Iteration 0: a reward that trains, one that does not compile and a reply without code,
    // both repaired; iteration 1: three that train.
    let (base, _log) = server(vec![
        fenced(GOOD),
        fenced(COMPILE_ERROR),
        "A reward should favour speed.".into(),
    ]);
    let mut args = tiny(dir.path(), 512);
    args.extend(http_args(&base));
    let more = [
        "--iterations",
        "2",
        "--samples",
        "3",
        "--runs",
        "0",
        "--no-baselines",
        "--out",
        run.to_str().unwrap(),
    ];
    args.extend(more.map(String::from));
    let stride = |args: &[String]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_stride"))
            .args(args)
            .output()
            .unwrap();
        common::assert_success(&o);
    };
    stride(&args);
    let events = run.join("tb/search/flat");
    let files = || -> Vec<_> {
        std::fs::read_dir(&events)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect()
    };
    let first_session = files();
    assert_eq!(first_session.len(), 1, "{first_session:?}");
    let kept = dir.path().join("first-session-events");
    std::fs::copy(&first_session[0], &kept).unwrap();

    // What TensorBoard must show, from summary.json and the store.
    let summary: Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    let store = Store::open(&run).unwrap();
    let (mut scalars, mut texts): (Points<f32>, Points<String>) = Default::default();
    let mut put = |tag: &str, step: i64, v: f64| {
        scalars
            .entry(tag.into())
            .or_default()
            .push((step, v as f32));
    };
    let (mut total_in, mut total_out) = (0, 0);
    let iterations = summary["iterations"].as_array().unwrap();
    assert_eq!(iterations.len(), 2);
    for it in iterations {
        let i = it["iteration"].as_i64().unwrap();
        let step = i + 1;
        let cands = it["candidates"].as_array().unwrap();
        let trained: Vec<&Value> = cands.iter().filter(|c| c["status"] == "trained").collect();
        let f: Vec<f64> = trained
            .iter()
            .map(|c| c["fitness"].as_f64().unwrap())
            .collect();
        let s: Vec<f64> = trained
            .iter()
            .map(|c| c["success_rate"].as_f64().unwrap())
            .collect();
        put(
            "best_so_far/fitness",
            step,
            it["best_so_far"]["fitness"].as_f64().unwrap(),
        );
        put(
            "best_so_far/success_rate",
            step,
            it["best_so_far"]["success_rate"].as_f64().unwrap(),
        );
        put(
            "iteration/best_fitness",
            step,
            f.iter().copied().fold(f64::MIN, f64::max),
        );
        put("iteration/mean_fitness", step, mean(&f));
        put(
            "iteration/max_success_rate",
            step,
            s.iter().copied().fold(f64::MIN, f64::max),
        );
        put("iteration/mean_success_rate", step, mean(&s));
        let samples = 3.0;
        let first = cands
            .iter()
            .filter(|c| c["attempt"] == 0 && c["status"] == "trained");
        put(
            "code/first_attempt_success",
            step,
            first.count() as f64 / samples,
        );
        let last_trained = (0..3u64).filter(|k| {
            let of = cands.iter().filter(|c| c["sample"] == *k);
            of.max_by_key(|c| c["attempt"].as_u64()).unwrap()["status"] == "trained"
        });
        put(
            "code/final_success",
            step,
            last_trained.count() as f64 / samples,
        );
        let (mut tin, mut tout) = (0, 0);
        for c in cands {
            let (k, a) = (
                c["sample"].as_u64().unwrap(),
                c["attempt"].as_u64().unwrap(),
            );
            let r = store.reply("flat", i, k as u32, a as u32).unwrap().unwrap();
            tin += r.reply.usage.input_tokens;
            tout += r.reply.usage.output_tokens;
        }
        (total_in, total_out) = (total_in + tin, total_out + tout);
        put("llm/input_tokens", step, tin as f64);
        put("llm/output_tokens", step, tout as f64);
        for c in &trained {
            let id = c["id"].as_str().unwrap();
            let code = store.candidate(id).unwrap().unwrap().source.unwrap();
            let tag = format!("reward_code/{}", id.rsplit('/').next().unwrap());
            texts.entry(tag).or_default().push((step, code));
        }
    }
    assert_eq!(summary["llm"]["input_tokens"], total_in);
    assert_eq!(summary["llm"]["output_tokens"], total_out);
    // Iteration 0 repaired two of three samples; the checks below are not all ones.
    assert_eq!(scalars["code/first_attempt_success"][0], (1, 1.0 / 3.0));
    assert_eq!(scalars["code/final_success"][0], (1, 1.0));
    assert_eq!(texts["reward_code/s1a1"].len(), 1);

    let check = |why: &str| {
        let (got_scalars, got_texts) = read(&run);
        assert_eq!(got_scalars, scalars, "{why}");
        let mut got_texts = got_texts;
        let reflections = got_texts.remove("reflection/m0").expect("reflection/m0");
        assert_eq!(got_texts, texts, "{why}");
        // The reflection after iteration 1 is the last message iteration 2 sent the LLM; the one
        // after the last iteration is never sent, but it is the recorded feedback.
        assert_eq!(reflections.iter().map(|r| r.0).collect::<Vec<_>>(), [1, 2]);
        let prompt: Value =
            serde_json::from_slice(&std::fs::read(run.join("flat/i1/s0a0/prompt.json")).unwrap())
                .unwrap();
        let sent = prompt.as_array().unwrap().last().unwrap()["content"]
            .as_str()
            .unwrap();
        assert_eq!(reflections[0].1, sent, "{why}");
        let last = std::fs::read_to_string(run.join("flat/i1/feedback.md")).unwrap();
        assert!(
            reflections[1].1.contains(last.trim()),
            "{why}: {}",
            reflections[1].1
        );
    };
    check("after the run");

    // A resume replays every finished iteration from the store into a new file, which replaces
    // the old one...
    stride(&[
        "run".into(),
        "--media-seconds".into(),
        "0".into(),
        "--resume".into(),
        run.to_str().unwrap().into(),
        "--quiet".into(),
    ]);
    let second_session = files();
    assert_eq!(second_session.len(), 1, "{second_session:?}");
    assert_ne!(second_session, first_session);
    check("after a resume");
    // ...and a TensorBoard that had loaded the old file drops its points at the new file's
    // session start rather than showing them twice.
    std::fs::copy(&kept, &first_session[0]).unwrap();
    assert_eq!(files().len(), 2);
    check("with the first session's file still there");
}
