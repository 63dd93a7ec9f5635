//! The report document: head (styles, a content security policy that allows no script and no
//! network), each run's header and terrain sections, and with two runs the comparison first.

use maud::{DOCTYPE, Markup, PreEscaped, html};
use stride_search::Summary;

use crate::RunReportError;
use crate::plot::{Series, iteration_chart};
use crate::run::RunData;
use crate::section::{best_points, figure, num, pct, terrain_section};

/// The page needs no script and loads nothing: everything is inline or a `data:` URI. Escaping
/// is what keeps hostile text inert; this policy is the second layer.
const CSP: &str = "default-src 'none'; img-src data:; media-src data:; style-src 'unsafe-inline'";

const STYLE: &str = "
body { font: 14px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1, h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .8em 0; }
th, td { border: 1px solid #ddd; padding: .25em .6em; text-align: right; vertical-align: top; }
th { background: #f4f4f4; }
td:first-child, th:first-child, table.run td { text-align: left; }
pre { background: #f8f8f8; padding: .6em; overflow-x: auto; white-space: pre-wrap; }
td pre { margin: 0; text-align: left; max-width: 60em; }
figure.plot { margin: 1em 0; }
figure.plot svg { display: block; }
ul.legend { list-style: none; padding: 0; margin: .3em 0; columns: 3; font-size: 12px; }
.swatch { display: inline-block; width: 12px; height: 12px; margin-right: .4em; vertical-align: middle; }
.diff .del { background: #fdd; } .diff .ins { background: #dfd; } .diff .hunk { color: #888; }
.empty { color: #777; font-style: italic; }
.media video, .media img { display: block; max-width: 100%; margin: .5em 0; }
.runs { display: flex; gap: 2em; }
";

/// The budget object as `key = value` pairs.
fn budget(b: &serde_json::Value) -> String {
    match b.as_object() {
        Some(o) => o
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", "),
        None => b.to_string(),
    }
}

fn header(label: &str, s: &Summary) -> Markup {
    html! {
        table.run {
            tr { th { "run" } td { @if !label.is_empty() { (label) " " } code { (s.run_dir.display().to_string()) } } }
            tr { th { "method" } td { (s.method) } }
            tr { th { "LLM backend" } td { (s.backend) } }
            tr { th { "task" } td { (s.task) } }
            tr { th { "terrains" } td { (s.terrains.join(", ")) } }
            tr { th { "budget" } td { (budget(&s.budget)) } }
            tr { th { "wall time" } td { (format!("{:.1} min", s.elapsed_s / 60.0)) } }
            tr { th { "stage" } td { (s.stage) @if !s.finished { " (not finished)" } } }
            tr { th { "LLM use" } td { (s.llm.replies) " replies, " (s.llm.input_tokens) " + "
                (s.llm.output_tokens) " tokens, $" (format!("{:.4}", s.llm.cost_usd)) } }
        }
        @for c in &s.caveats { p.caveat { "Note: " (c) } }
    }
}

fn run_body(label: &str, r: &RunData) -> Result<Markup, RunReportError> {
    let sections = r
        .terrains
        .iter()
        .map(|t| terrain_section(&r.summary, t))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(html! {
        (header(label, &r.summary))
        @for s in sections { (s) }
    })
}

/// The rows of the comparison table: a measure and its value in each run.
fn compare_rows(terrain: &str, runs: &[&RunData]) -> Vec<(&'static str, Vec<String>)> {
    let per = |f: &dyn Fn(&RunData) -> String| runs.iter().map(|r| f(r)).collect::<Vec<_>>();
    let score = |r: &RunData| r.summary.scores.get(terrain).cloned();
    let fin = |r: &RunData| r.summary.final_stage.get(terrain).cloned();
    vec![
        ("method", per(&|r| r.summary.method.clone())),
        ("LLM backend", per(&|r| r.summary.backend.clone())),
        ("budget", per(&|r| budget(&r.summary.budget))),
        (
            "best fitness [m/s]",
            per(&|r| num(score(r).and_then(|s| s.best_fitness))),
        ),
        (
            "max success score",
            per(&|r| pct(score(r).and_then(|s| s.max_success_score))),
        ),
        (
            "code success rate",
            per(&|r| pct(score(r).and_then(|s| s.code_success_rate))),
        ),
        (
            "human-normalised score",
            per(&|r| num(score(r).and_then(|s| s.human_normalised_score))),
        ),
        (
            "final fitness [m/s]",
            per(&|r| num(fin(r).and_then(|f| f.mean_fitness))),
        ),
        (
            "final success",
            per(&|r| pct(fin(r).and_then(|f| f.mean_success_rate))),
        ),
        (
            "LLM tokens",
            per(&|r| (r.summary.llm.input_tokens + r.summary.llm.output_tokens).to_string()),
        ),
        (
            "LLM cost [USD]",
            per(&|r| format!("{:.4}", r.summary.llm.cost_usd)),
        ),
        (
            "wall time [min]",
            per(&|r| format!("{:.1}", r.summary.elapsed_s / 60.0)),
        ),
    ]
}

fn comparison(runs: &[&RunData], labels: &[&str]) -> Result<Markup, RunReportError> {
    let mut terrains: Vec<&str> = Vec::new();
    for r in runs {
        for t in &r.summary.terrains {
            if !terrains.contains(&t.as_str()) {
                terrains.push(t);
            }
        }
    }
    let mut out = Vec::new();
    for t in terrains {
        let points: Vec<Vec<(f64, f64)>> = runs
            .iter()
            .map(|r| r.terrain(t).map(|tr| best_points(tr).0).unwrap_or_default())
            .collect();
        let names: Vec<String> = runs
            .iter()
            .zip(labels)
            .map(|(r, l)| format!("{l}: {}", r.summary.method))
            .collect();
        let series: Vec<Series<'_>> = names
            .iter()
            .zip(&points)
            .map(|(name, points)| Series { name, points })
            .collect();
        let chart = iteration_chart(
            "best fitness so far per iteration",
            "held fitness [m/s]",
            &series,
        )?;
        out.push(html! {
            section.compare data-terrain=(t) {
                h2 { "Comparison on " (t) }
                table.compare data-terrain=(t) {
                    thead { tr { th { "" } @for n in &names { th { (n) } } } }
                    tbody { @for (what, vals) in compare_rows(t, runs) {
                        tr { th { (what) } @for v in vals { td { (v) } } }
                    } }
                }
                (figure(chart, "Neither run trained a candidate on this terrain."))
            }
        });
    }
    Ok(html! { @for m in out { (m) } })
}

/// The whole document for one run, or two compared.
pub fn document(runs: &[&RunData]) -> Result<String, RunReportError> {
    // A single run needs no label.
    let labels: &[&str] = if runs.len() > 1 { &["A", "B"] } else { &[""] };
    let title = match runs {
        [a] => format!("stride run report: {}", a.dir.display()),
        _ => "stride run comparison".to_string(),
    };
    let compare = if runs.len() > 1 {
        Some(comparison(runs, labels)?)
    } else {
        None
    };
    let bodies = runs
        .iter()
        .zip(labels)
        .map(|(r, l)| run_body(l, r))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta http-equiv="Content-Security-Policy" content=(CSP);
                title { (title) }
                style { (PreEscaped(STYLE)) }
            }
            body {
                h1 { (title) }
                @if let Some(c) = compare { (c) }
                @for (b, l) in bodies.into_iter().zip(labels) {
                    div.runreport data-run=(l) {
                        @if runs.len() > 1 { h1 { "Run " (l) } }
                        (b)
                    }
                }
            }
        }
    }
    .into_string())
}
