//! `scripts/rescore-table.py`, the tool behind the README's re-scored reading of the real-LLM runs:
//! a recorded search replayed turn by turn on another seed trains the very same rewards again on
//! another training seed, and the table averages each sample's figures over the scorings and
//! counts the steps where that mean rises.

mod common;

use std::path::Path;
use std::process::Command;

use common::{assert_success, repo_path, search, stride};

fn run_json(args: &[String]) -> serde_json::Value {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = stride(&args);
    assert_success(&o);
    serde_json::from_slice(&o.stdout).unwrap()
}

/// (iteration, sample, candidate id, held fitness) of every trained candidate of a summary.
fn trained(summary: &serde_json::Value) -> Vec<(u64, u64, String, f64)> {
    let mut out = Vec::new();
    for it in summary["iterations"].as_array().unwrap() {
        for c in it["candidates"].as_array().unwrap() {
            if c["status"] == "trained" {
                out.push((
                    it["iteration"].as_u64().unwrap(),
                    c["sample"].as_u64().unwrap(),
                    c["id"].as_str().unwrap().to_string(),
                    c["fitness"].as_f64().unwrap(),
                ));
            }
        }
    }
    out
}

fn table(root: &Path, runs: &[&str]) -> String {
    let o = Command::new("python3")
        .arg(repo_path("scripts/rescore-table.py"))
        .arg(root)
        .args(runs)
        .output()
        .expect("python3 runs scripts/rescore-table.py");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// The table's row of `run` at `iteration`, split into its cells.
fn row(table: &str, run: &str, iteration: u64) -> Vec<String> {
    table
        .lines()
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .find(|c| c[0] == run && c[1] == iteration.to_string())
        .unwrap_or_else(|| panic!("no row {run} {iteration} in\n{table}"))
}

#[test]
fn a_rescore_trains_the_same_rewards_on_another_seed_and_the_table_averages_them() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("bench");
    let (run, rec) = (root.join("run-s0"), dir.path().join("rec"));
    let base = |out: &Path| search::tiny_three_iterations(dir.path(), 512, out);
    let mut args = base(&run);
    args.extend(["--record".to_string(), rec.display().to_string()]);
    let search = run_json(&args);
    // The re-score replays a copy, gone by the time its fork resumes: the fork must answer from
    // the folder `--llm-dir` names.
    let copy = dir.path().join("rec-copy");
    std::fs::create_dir_all(&copy).unwrap();
    for e in std::fs::read_dir(&rec).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, copy.join(p.file_name().unwrap())).unwrap();
    }
    let rescored = run.join("rescore/seed7");
    let mut args = base(&rescored);
    args.extend([
        "--seed".to_string(),
        "7".to_string(),
        "--llm".to_string(),
        format!("replay-turns:{}", copy.display()),
    ]);
    let again = run_json(&args);

    let (a, b) = (trained(&search), trained(&again));
    assert_eq!(a.len(), 6, "{search}");
    assert_eq!(
        a.iter().map(|c| (c.0, c.1)).collect::<Vec<_>>(),
        b.iter().map(|c| (c.0, c.1)).collect::<Vec<_>>()
    );
    // The same reward, trained again on another seed: the same source, another figure.
    for (x, y) in a.iter().zip(&b) {
        let src =
            |r: &Path, id: &str| std::fs::read_to_string(r.join(id).join("reward.rs")).unwrap();
        assert_eq!(src(&run, &x.2), src(&rescored, &y.2), "{}", x.2);
    }
    assert!(a.iter().zip(&b).any(|(x, y)| x.3 != y.3), "{a:?} {b:?}");

    let out = table(&root, &["run-s0"]);
    let mut prev: Option<f64> = None;
    let mut rises = 0;
    for it in 0..3 {
        let at = |v: &[(u64, u64, String, f64)]| {
            v.iter()
                .filter(|c| c.0 == it)
                .map(|c| c.3)
                .collect::<Vec<_>>()
        };
        let (fa, fb) = (at(&a), at(&b));
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let joint = mean(
            &fa.iter()
                .zip(&fb)
                .map(|(x, y)| (x + y) / 2.0)
                .collect::<Vec<_>>(),
        );
        let cells = row(&out, "run-s0", it);
        assert_eq!(cells[2], "2", "{out}");
        assert_eq!(cells[3], format!("{:.3}", mean(&fa)), "{out}");
        assert_eq!(cells[4], format!("{:.3}", mean(&fb)), "{out}");
        assert_eq!(cells[5], format!("{joint:.3}"), "{out}");
        let want = match prev {
            None => "–",
            Some(p) if joint > p => {
                rises += 1;
                "rises"
            }
            Some(_) => "falls",
        };
        assert_eq!(cells[6], want, "{out}");
        prev = Some(joint);
    }
    assert!(out.contains(&format!("rises: {rises} of 2")), "{out}");
    // One training's spread: the sample deviation of the six differences, over √2.
    let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x.3 - y.3).collect();
    let m = d.iter().sum::<f64>() / 6.0;
    let sd = (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 5.0).sqrt();
    let spread = format!("spread: {:.3} m/s (6 candidates", sd / 2f64.sqrt());
    assert!(out.contains(&spread), "{spread} in\n{out}");

    // A forked run is re-scored from its source's re-score: cut after iteration 0, the replay
    // pointed at the fork's transcript (here the same replies), resumed. It trains what the whole
    // re-score trained, to the last digit.
    std::fs::remove_dir_all(&copy).unwrap();
    let fork = dir.path().join("fork");
    let o = Command::new("python3")
        .arg(repo_path("scripts/fork-run.py"))
        .args([
            rescored.to_str().unwrap(),
            fork.to_str().unwrap(),
            "--keep",
            "1",
        ])
        .args(["--llm-dir", rec.to_str().unwrap()])
        .output()
        .expect("python3 runs scripts/fork-run.py");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let forked = run_json(&[
        "run".into(),
        "--resume".into(),
        fork.display().to_string(),
        "--quiet".into(),
        "--json".into(),
    ]);
    let fitness = |v: &[(u64, u64, String, f64)]| v.iter().map(|c| c.3).collect::<Vec<_>>();
    assert_eq!(fitness(&trained(&forked)), fitness(&b));
}

#[test]
fn a_sample_that_trained_in_one_scoring_only_is_left_out_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let cand = |sample: u64, attempt: u64, fitness: Option<f64>| {
        serde_json::json!({
            "id": format!("flat/i0/s{sample}a{attempt}"),
            "sample": sample,
            "attempt": attempt,
            "status": if fitness.is_some() { "trained" } else { "failed" },
            "fitness": fitness,
        })
    };
    let summary = |cands: Vec<serde_json::Value>| serde_json::json!({ "iterations": [{ "iteration": 0, "candidates": cands }] });
    let run = dir.path().join("r-s0");
    std::fs::create_dir_all(run.join("rescore/seed1")).unwrap();
    // Sample 0 trained at its repair in the search and at its first attempt in the re-score.
    let write = |p: &Path, s: serde_json::Value| std::fs::write(p, s.to_string()).unwrap();
    write(
        &run.join("summary.json"),
        summary(vec![
            cand(0, 0, None),
            cand(0, 1, Some(1.0)),
            cand(1, 0, Some(0.5)),
            cand(2, 0, Some(2.0)),
        ]),
    );
    write(
        &run.join("rescore/seed1/summary.json"),
        summary(vec![
            cand(0, 0, Some(0.6)),
            cand(1, 0, Some(0.7)),
            cand(2, 0, None),
        ]),
    );
    let out = table(dir.path(), &["r-s0"]);
    let cells = row(&out, "r-s0", 0);
    // Samples 0 and 1: (1.0 + 0.6) / 2 and (0.5 + 0.7) / 2.
    assert_eq!(cells[3..6], ["0.750", "0.650", "0.700"], "{out}");
    assert!(cells[6].contains("sample 2 left out"), "{out}");
}

/// `scripts/revision-table.py`: each revision against its parent on the re-score seed alone (the
/// seed that chose nothing), with the terms it removed and added.
#[test]
fn a_revision_is_read_against_its_parent_on_the_rescore_seed_with_the_terms_it_changed() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("r-s0");
    std::fs::create_dir_all(run.join("rescore/seed1")).unwrap();
    std::fs::create_dir_all(run.join("transcript")).unwrap();
    let write = |p: &Path, s: serde_json::Value| std::fs::write(p, s.to_string()).unwrap();
    let cand = |it: u64, sample: u64, attempt: u64, fitness: f64| {
        serde_json::json!({
            "id": format!("flat/i{it}/s{sample}a{attempt}"),
            "sample": sample, "attempt": attempt, "status": "trained", "fitness": fitness,
        })
    };
    let iteration = |it: u64, best: &str, cands: Vec<serde_json::Value>| serde_json::json!({ "iteration": it, "best_so_far": { "id": best }, "candidates": cands });
    // The parent, sample 1, trained at its repair in the search (its luckiest figure, 2.0) and at
    // its first attempt in the re-score (1.0).
    write(
        &run.join("summary.json"),
        serde_json::json!({ "iterations": [
            iteration(0, "flat/i0/s1a1", vec![cand(0, 0, 0, 0.5), cand(0, 1, 1, 2.0)]),
            iteration(1, "flat/i1/s0a0", vec![cand(1, 0, 0, 1.5), cand(1, 1, 0, 0.2)]),
        ]}),
    );
    write(
        &run.join("rescore/seed1/summary.json"),
        serde_json::json!({ "iterations": [
            iteration(0, "flat/i0/s1a0", vec![cand(0, 0, 0, 0.6), cand(0, 1, 0, 1.0)]),
            iteration(1, "flat/i1/s0a0", vec![cand(1, 0, 0, 1.25), cand(1, 1, 0, 0.5)]),
        ]}),
    );
    let reply = |it: u64, sample: u64, attempt: u64, body: &str| {
        let text =
            format!("Analysis.\n\n```rust\npub fn compute_reward() -> f64 {{\n{body}\n}}\n```\n");
        write(
            &run.join(format!("transcript/{it}{sample}{attempt}.json")),
            serde_json::json!({
                "turn": { "terrain": "flat", "iteration": it, "sample": sample, "attempt": attempt },
                "request": {},
                "reply": { "text": text },
            }),
        );
    };
    reply(0, 0, 0, r#"t.add("speed", 1.0)"#);
    reply(0, 1, 0, "a first attempt the search refused");
    reply(
        0,
        1,
        1,
        r#"r += t.add("progress", v); r += t.add("step_len", l); r += t.add("alive", a);"#,
    );
    // Sample 0 changes a weight only; sample 1 drops the step term for an air-time charge.
    reply(
        1,
        0,
        0,
        r#"r += t.add("progress", 2.0 * v); r += t.add("step_len", l); r += t.add("alive", a);"#,
    );
    reply(
        1,
        1,
        0,
        r#"r += t.add("progress", v); r += t.add( "air_charge", -c); r += t.add("alive", a);"#,
    );

    let o = Command::new("python3")
        .arg(repo_path("scripts/revision-table.py"))
        .arg(dir.path())
        .arg("r-s0")
        .output()
        .expect("python3 runs scripts/revision-table.py");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    let cells = |id: &str| {
        out.lines()
            .map(|l| {
                l.trim_matches('|')
                    .split('|')
                    .map(|c| c.trim().to_string())
                    .collect::<Vec<_>>()
            })
            .find(|c| c.len() > 1 && c[1] == id)
            .unwrap_or_else(|| panic!("no row {id} in\n{out}"))
    };
    // 1.25 − 1.0 and 0.5 − 1.0 on the re-score seed; on the search's seed both would look worse.
    assert_eq!(
        cells("flat/i1/s0a0")[2..7],
        ["flat/i0/s1a1", "+0.250", "+0.250", "–", "–"],
        "{out}"
    );
    assert_eq!(
        cells("flat/i1/s1a0")[3..7],
        ["-0.500", "-0.500", "step_len", "air_charge"],
        "{out}"
    );
    assert!(
        out.contains("all revisions: 2, mean difference -0.125 m/s, 1 better than their parent"),
        "{out}"
    );
    assert!(
        out.contains("removed a leg term: 1, mean difference -0.500 m/s, 0 better"),
        "{out}"
    );
    assert!(
        out.contains("kept every leg term: 1, mean difference +0.250 m/s, 1 better"),
        "{out}"
    );
}
