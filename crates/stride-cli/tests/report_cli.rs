//! `stride report` on real tiny runs (replies from the test LLM server, some hostile), with the
//! final policy's media rendered by the run itself (MuJoCo headless + ffmpeg), loaded in a real
//! headless Chromium driven over the DevTools
//! protocol: no console error or exception, every plot and image drawn, the video plays, the
//! figures match the run's own summary, and hostile text renders as text without running.

mod common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::search::{GOOD, fenced, http_args, server, tiny};
use headless_chrome::protocol::cdp::types::Event;
use headless_chrome::{Browser, LaunchOptions, Tab};
use serde_json::Value;

const CHROMIUM: &str = "/usr/bin/chromium";

/// A reward that trains, with a hostile comment and component name (the name reaches the plot
/// legends).
fn hostile_reward() -> String {
    GOOD.replace(
        "let _ = p;",
        "let _ = p;\n    // </script><script>window.__pwned = 1</script>\n    t.add(\"x</svg><img src=x onerror=window.__pwned=2>\", 0.0);",
    )
}

/// Prose around no code: fails to extract; the reply text is shown in the report.
const HOSTILE_PROSE: &str = "I would reward speed <img src=x onerror=\"window.__pwned=3\"> and </pre><script>window.__pwned=3</script>.";

const HOSTILE_FEEDBACK: &str = "</details><script>window.__pwned=4</script><b>bold?</b>";

/// Fails loudly, naming the set-up script, when a tool the test needs is missing.
fn require(tool: &str) {
    assert!(
        Path::new(tool).exists(),
        "{tool} is missing: run scripts/setup-test-tools.sh"
    );
}

fn run(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn stride(args: &[String]) -> std::process::Output {
    run(Command::new(env!("CARGO_BIN_EXE_stride")).args(args))
}

fn summary(dir: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

/// Tiny settings with episodes short enough to end during training (so learning curves have
/// points) and `extra`.
fn args(dir: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let sim = dir.join("sim.toml");
    std::fs::write(&sim, "episode_length = 0.5\n").unwrap();
    let mut a = tiny(dir, 512);
    a.extend(
        [
            "--sim-config",
            sim.to_str().unwrap(),
            "--no-baselines",
            "--out",
            out.to_str().unwrap(),
        ]
        .iter()
        .chain(extra)
        .map(|s| s.to_string()),
    );
    a
}

/// Console errors, exceptions and error log entries the page produced.
type Errors = Arc<Mutex<Vec<String>>>;

fn browser(profile: &Path) -> Browser {
    require(CHROMIUM);
    let flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
    ];
    let opts = LaunchOptions {
        path: Some(PathBuf::from(CHROMIUM)),
        headless: true,
        sandbox: false,
        user_data_dir: Some(profile.to_path_buf()),
        disable_default_args: true,
        args: flags.iter().map(OsStr::new).collect(),
        window_size: Some((1200, 900)),
        idle_browser_timeout: Duration::from_secs(120),
        ..LaunchOptions::default()
    };
    Browser::new(opts).expect("start headless Chromium")
}

/// Opens `file` in a new tab that records every error the page reports.
fn open(b: &Browser, file: &Path) -> (Arc<Tab>, Errors) {
    let tab = b.new_tab().unwrap();
    let errors: Errors = Arc::default();
    let seen = errors.clone();
    tab.add_event_listener(Arc::new(move |e: &Event| {
        let msg = match e {
            Event::RuntimeExceptionThrown(x) => Some(format!("exception: {:?}", x.params)),
            Event::RuntimeConsoleAPICalled(x)
                if format!("{:?}", x.params.Type).eq_ignore_ascii_case("error") =>
            {
                Some(format!("console.error: {:?}", x.params.args))
            }
            Event::LogEntryAdded(x) if format!("{:?}", x.params.entry.level) == "Error" => {
                Some(format!("log: {}", x.params.entry.text))
            }
            _ => None,
        };
        if let Some(m) = msg {
            seen.lock().unwrap().push(m);
        }
    }))
    .unwrap();
    tab.enable_runtime().unwrap();
    tab.enable_log().unwrap();
    let url = format!("file://{}", file.canonicalize().unwrap().display());
    tab.navigate_to(&url)
        .unwrap()
        .wait_until_navigated()
        .unwrap();
    (tab, errors)
}

/// The value of a JavaScript expression (awaited when it is a promise), through JSON: the
/// protocol returns objects and arrays by reference otherwise.
fn js(tab: &Tab, expr: &str) -> Value {
    let wrapped = format!("(async () => JSON.stringify(await ({expr})))()");
    let v = tab
        .evaluate(&wrapped, true)
        .unwrap_or_else(|e| panic!("{expr}: {e}"))
        .value;
    match v {
        Some(Value::String(json)) => serde_json::from_str(&json).unwrap(),
        other => panic!("{expr}: {other:?}"),
    }
}

/// Text of the cells of each row of the table matching `selector`.
fn table(tab: &Tab, selector: &str) -> Vec<Vec<String>> {
    let v = js(
        tab,
        &format!(
            "[...document.querySelectorAll('{selector} tbody tr')].map(r => [...r.cells].map(c => c.textContent.trim()))"
        ),
    );
    serde_json::from_value(v).unwrap()
}

/// Every `<svg>` and `<img>` has a size and every image decoded.
fn assert_all_drawn(tab: &Tab, svgs: u64, imgs: u64) {
    let v = js(
        tab,
        "({svgs: [...document.querySelectorAll('svg')].map(s => { const r = s.getBoundingClientRect(); return [r.width, r.height]; }), imgs: [...document.images].map(i => [i.complete, i.naturalWidth, i.getBoundingClientRect().height])})",
    );
    let svg = v["svgs"].as_array().unwrap();
    assert_eq!(svg.len() as u64, svgs, "{v}");
    for s in svg {
        assert!(
            s[0].as_f64().unwrap() > 0.0 && s[1].as_f64().unwrap() > 0.0,
            "{v}"
        );
    }
    let img = v["imgs"].as_array().unwrap();
    assert_eq!(img.len() as u64, imgs, "{v}");
    for i in img {
        assert!(
            i[0] == true && i[1].as_f64().unwrap() > 0.0 && i[2].as_f64().unwrap() > 0.0,
            "{v}"
        );
    }
}

fn f3(v: f64) -> String {
    format!("{v:.3}")
}

#[test]
fn the_report_of_a_real_run_renders_in_chromium_with_hostile_text_inert() {
    let dir = tempfile::tempdir().unwrap();
    let (a_dir, b_dir) = (dir.path().join("a"), dir.path().join("b"));
    let (base, log) = server(vec![fenced(&hostile_reward()), HOSTILE_PROSE.into()]);
    let mut a_args = args(
        dir.path(),
        &a_dir,
        &[
            "--iterations",
            "2",
            "--samples",
            "2",
            "--runs",
            "1",
            "--feedback",
            HOSTILE_FEEDBACK,
        ],
    );
    a_args.extend(http_args(&base));
    // Real media: `stride run` renders 2 s of its final policy on each of the task's terrains.
    let at = a_args.iter().position(|a| a == "--media-seconds").unwrap();
    a_args[at + 1] = "2".into();
    let out = stride(&a_args);
    // `stride run` writes the report itself and names it.
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("report: {}", a_dir.join("report.html").display())),
        "{err}"
    );
    assert!(a_dir.join("report.html").is_file());
    stride(&args(
        dir.path(),
        &b_dir,
        &[
            "--method",
            "eureka",
            "--iterations",
            "2",
            "--samples",
            "2",
            "--runs",
            "0",
        ],
    ));
    for t in ["flat", "random-uniform", "wave"] {
        let m = a_dir.join("media").join(t);
        assert!(
            m.join("clip.webm").is_file() && m.join("poses.png").is_file(),
            "{err}"
        );
    }
    let single = dir.path().join("single.html");
    let out = stride(&[
        "report".into(),
        a_dir.to_str().unwrap().into(),
        "--out".into(),
        single.to_str().unwrap().into(),
    ]);
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        single.to_str().unwrap()
    );
    let html = std::fs::read_to_string(&single).unwrap();
    // No script, no stylesheet or other file to fetch.
    for needle in ["<script", "<link", "<iframe"] {
        assert!(!html.contains(needle), "the report contains {needle}");
    }

    let s = summary(&a_dir);
    let replies_per_iteration: Vec<usize> = (0..2)
        .map(|i| s["iterations"][i]["candidates"].as_array().unwrap().len())
        .collect();
    // The test server answers every request with 1000 prompt + 100 completion tokens.
    assert_eq!(
        log.lock().unwrap().requests.len(),
        replies_per_iteration.iter().sum::<usize>()
    );

    let profile = tempfile::tempdir().unwrap();
    let b = browser(profile.path());
    let (tab, errors) = open(&b, &single);

    // Self-contained: whatever the page points at is inline.
    let refs = js(
        &tab,
        "[...document.querySelectorAll('[src],[href]')].map(e => (e.getAttribute('src') || e.getAttribute('href')).slice(0, 5)).join(',')",
    );
    assert_eq!(
        refs,
        ["data:"; 6].join(","),
        "media (a video and a pose strip for each of 3 terrains) are data: URIs and nothing else is referenced"
    );
    // Hostile text is on the page as text, and nothing of it ran or became an element.
    assert_eq!(js(&tab, "typeof window.__pwned"), "undefined");
    assert_eq!(js(&tab, "document.scripts.length"), 0);
    let text = js(&tab, "document.body.textContent");
    let text = text.as_str().unwrap();
    for hostile in [
        HOSTILE_FEEDBACK,
        HOSTILE_PROSE,
        "// </script><script>window.__pwned = 1</script>",
        "x</svg><img src=x onerror=window.__pwned=2>",
    ] {
        assert!(
            text.contains(hostile),
            "the page does not show `{hostile}` as text"
        );
    }

    // 6 plots: best fitness per iteration, learning curves, the best reward's components, and
    // the final training's command range, terrain level and learning curve; one image (poses).
    assert_all_drawn(&tab, 6, 3);
    let legend = js(
        &tab,
        "[...document.querySelectorAll('ul.legend li')].map(l => l.textContent).join('|')",
    );
    assert!(legend.as_str().unwrap().contains("forward"), "{legend}");
    let played = js(
        &tab,
        "(async () => { const v = document.querySelector('video'); v.muted = true; await v.play(); const t0 = v.currentTime; await new Promise(r => setTimeout(r, 800)); return [t0, v.currentTime, v.videoWidth, v.paused]; })()",
    );
    assert!(
        played[1].as_f64().unwrap() > played[0].as_f64().unwrap(),
        "the video did not play: {played}"
    );
    assert_eq!(played[2], 640);
    assert_eq!(played[3], false);

    // The per-iteration table agrees with the run's summary, computed here independently.
    let rows = table(&tab, "table.iterations[data-terrain=flat]");
    assert_eq!(rows.len(), 2);
    for (i, row) in rows.iter().enumerate() {
        let cands = s["iterations"][i]["candidates"].as_array().unwrap();
        let fit: Vec<f64> = cands
            .iter()
            .filter(|c| c["status"] == "trained")
            .map(|c| c["fitness"].as_f64().unwrap())
            .collect();
        let best = fit.iter().copied().fold(f64::MIN, f64::max);
        let mean = fit.iter().sum::<f64>() / fit.len() as f64;
        assert_eq!(row[0], i.to_string());
        assert_eq!(row[1], f3(best), "{row:?}");
        assert_eq!(row[2], f3(mean), "{row:?}");
        let so_far = &s["iterations"][i]["best_so_far"];
        assert_eq!(
            row[4],
            format!(
                "{} {}",
                f3(so_far["fitness"].as_f64().unwrap()),
                so_far["id"].as_str().unwrap()
            )
        );
        let code = 100.0 * fit.len() as f64 / cands.len() as f64;
        assert_eq!(row[5], format!("{code:.0}%"));
        assert_eq!(row[6], (1100 * replies_per_iteration[i]).to_string());
    }
    // The prose reply failed to extract; its class and message are listed.
    let failed = table(&tab, "table.failures[data-terrain=flat]");
    assert!(
        failed
            .iter()
            .any(|r| r[0] == "flat/i0/s1a0" && r[1] == "extract"),
        "{failed:?}"
    );
    // The best reward's code is the one the store recorded, shown verbatim.
    let best_id = s["iterations"][1]["best_so_far"]["id"].as_str().unwrap();
    let code = std::fs::read_to_string(a_dir.join(best_id).join("reward.rs")).unwrap();
    let shown = js(&tab, "document.querySelector('pre.code').textContent");
    assert_eq!(shown.as_str().unwrap().trim(), code.trim());
    assert!(
        errors.lock().unwrap().is_empty(),
        "{:?}",
        errors.lock().unwrap()
    );

    // A diff against the previous best exactly when the best changed during the search.
    let first_best = s["iterations"][0]["best_so_far"]["id"].as_str().unwrap();
    let diffs = js(&tab, "document.querySelectorAll('pre.diff').length");
    assert_eq!(
        diffs,
        if first_best == best_id { 0 } else { 1 },
        "{first_best} → {best_id}"
    );

    // Two runs: a comparison table per terrain and one plot with both runs' best so far.
    let cmp = dir.path().join("cmp.html");
    stride(&[
        "report".into(),
        a_dir.to_str().unwrap().into(),
        b_dir.to_str().unwrap().into(),
        "--out".into(),
        cmp.to_str().unwrap().into(),
    ]);
    let (tab, errors) = open(&b, &cmp);
    let rows = table(&tab, "table.compare[data-terrain=flat]");
    let sb = summary(&b_dir);
    assert_eq!(rows[0], ["method", "stride", "eureka"]);
    let best = |s: &Value| f3(s["scores"]["flat"]["best_fitness"].as_f64().unwrap());
    assert_eq!(
        rows[3],
        ["best fitness [m/s]".to_string(), best(&s), best(&sb)]
    );
    // Series are drawn 2 px wide (axes and ticks 1 px), one colour each.
    let strokes = js(
        &tab,
        "[...document.querySelectorAll('section.compare svg polyline[stroke-width=\"2\"]')].map(p => p.getAttribute('stroke'))",
    );
    let strokes = strokes.as_array().unwrap();
    assert!(
        strokes.len() == 2 && strokes[0] != strokes[1],
        "{strokes:?}"
    );
    // Both runs' full reports follow: 6 + 3 plots (B has no final stage) and the comparison.
    assert_all_drawn(&tab, 10, 3);
    assert_eq!(js(&tab, "typeof window.__pwned"), "undefined");
    assert!(
        errors.lock().unwrap().is_empty(),
        "{:?}",
        errors.lock().unwrap()
    );

    // A directory that is not a run gives one clear error.
    common::fails_with(
        &["report", dir.path().to_str().unwrap()],
        "not a stride run directory (no summary.json)",
    );
}
