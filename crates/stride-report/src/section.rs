//! One terrain of one run: the per-iteration table, the plots, the final stage, the media, the
//! best reward's code and diff, the reflections and the failures.

use maud::{Markup, PreEscaped, html};
use stride_search::{Status, Summary};

use crate::RunReportError;
use crate::curves::Curves;
use crate::diff::diff;
use crate::media::Embedded;
use crate::plot::{Chart, Series, iteration_chart, line_chart};
use crate::run::TerrainRun;

/// A number to 3 decimals, or a dash.
pub fn num(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{x:.3}"))
}

/// A share as a percentage, or a dash.
pub fn pct(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{:.0}%", 100.0 * x))
}

/// A chart with its legend, or `empty` when there was nothing to draw.
pub fn figure(c: Option<Chart>, empty: &str) -> Markup {
    html! {
        @match c {
            Some(c) => figure.plot {
                (PreEscaped(c.svg))
                @if c.legend.len() > 1 {
                    ul.legend {
                        @for (name, colour) in &c.legend {
                            li { span.swatch style={ "background:" (colour) } {} (name) }
                        }
                    }
                }
            },
            None => p.empty { (empty) },
        }
    }
}

/// (x, y) points of one line.
pub type Points = Vec<(f64, f64)>;

/// Best so far per iteration (and each iteration's own best) as (iteration, fitness) points.
pub fn best_points(t: &TerrainRun) -> (Points, Points) {
    let so_far = t
        .rows
        .iter()
        .filter_map(|r| Some((r.iteration as f64, r.best_so_far.as_ref()?.1)))
        .collect();
    let own = t
        .rows
        .iter()
        .filter_map(|r| Some((r.iteration as f64, r.best_fitness?)))
        .collect();
    (so_far, own)
}

fn iteration_table(t: &TerrainRun) -> Markup {
    html! {
        table.iterations data-terrain=(t.terrain) {
            thead { tr {
                th { "iteration" } th { "best fitness [m/s]" } th { "mean fitness [m/s]" }
                th { "best held success" } th { "best so far" } th { "code success" }
                th { "tokens" } th { "cost [USD]" }
            } }
            tbody {
                @for r in &t.rows {
                    tr {
                        td { (r.iteration) }
                        td { (num(r.best_fitness)) }
                        td { (num(r.mean_fitness)) }
                        td { (pct(r.best_success)) }
                        td { @if let Some((id, f)) = &r.best_so_far { (format!("{f:.3}")) " " code { (id) } } @else { "—" } }
                        td { (pct(r.code_success)) }
                        td { (r.tokens) }
                        td { (format!("{:.4}", r.cost_usd)) }
                    }
                }
            }
        }
    }
}

fn curriculum(finals: &[(&str, &Curves)]) -> Result<Markup, RunReportError> {
    let series = |f: fn(&Curves) -> &Vec<(f64, f64)>| -> Vec<Series<'_>> {
        finals
            .iter()
            .map(|(id, c)| Series {
                name: id,
                points: f(c),
            })
            .collect()
    };
    let command = line_chart(
        "final training: forward command range (upper end)",
        "environment steps",
        "command max [m/s]",
        &series(|c| &c.command_max),
    )?;
    let level = line_chart(
        "final training: mean terrain level",
        "environment steps",
        "terrain level",
        &series(|c| &c.terrain_level),
    )?;
    let fitness = line_chart(
        "final training: learning curve",
        "environment steps",
        "training episodes' speed [m/s]",
        &series(|c| &c.fitness),
    )?;
    Ok(html! {
        (figure(command, "The final training logged no command range."))
        (figure(level, "The final training logged no terrain level."))
        (figure(fitness, "No training episode ended during the final training."))
    })
}

fn media(t: &TerrainRun) -> Markup {
    html! {
        @for (terrain, m) in &t.media {
            div.media {
                h4 { "On " (terrain) }
                @match &m.video {
                    Embedded::Uri(u) => video controls muted loop preload="auto" src=(u) {},
                    Embedded::Missing(why) => p.empty { "Video: " (why) "." },
                }
                @match &m.poses {
                    Embedded::Uri(u) => img.poses src=(u) alt={ "poses of the final policy on " (terrain) };
                    Embedded::Missing(why) => p.empty { "Pose strip: " (why) "." },
                }
            }
        }
    }
}

fn code_section(t: &TerrainRun) -> Markup {
    let source = |id: &Option<String>| {
        id.as_deref()
            .and_then(|i| t.candidate(i))
            .and_then(|c| c.record.source.clone())
    };
    let (best, prev) = (source(&t.best), source(&t.previous_best));
    html! {
        @if let (Some(id), Some(code)) = (&t.best, &best) {
            h3 { "Best reward " code { (id) } }
            pre.code { (code) }
            @match (&t.previous_best, &prev) {
                (Some(pid), Some(p)) => {
                    h4 { "Diff against the previous best " code { (pid) } }
                    (diff(p, code))
                }
                _ => p { "No earlier best to compare with." },
            }
        } @else {
            p.empty { "No reward trained on this terrain." }
        }
    }
}

fn reflections(t: &TerrainRun) -> Markup {
    html! {
        h3 { "Reflections" }
        @if t.reflections.is_empty() { p.empty { "None recorded." } }
        @for r in &t.reflections {
            details.reflection {
                summary { "after iteration " (r.iteration) @if r.member > 0 { " (population member " (r.member) ")" } }
                pre.text { (r.text) }
                @if let Some(h) = &r.human { p { b { "Human feedback: " } span.human { (h) } } }
            }
        }
    }
}

fn failures(t: &TerrainRun) -> Markup {
    let failed: Vec<_> = t
        .candidates
        .iter()
        .filter(|c| matches!(c.record.status(), Status::Failed | Status::Rejected))
        .collect();
    html! {
        h3 { "Failed candidates" }
        @if failed.is_empty() { p.empty { "None." } } @else {
            table.failures data-terrain=(t.terrain) {
                thead { tr { th { "candidate" } th { "class" } th { "message" } } }
                tbody { @for c in &failed { tr {
                    td { code { (c.record.id) } }
                    td { (c.record.failure_class().map_or("?", |f| f.name())) }
                    td { pre.text { (c.record.message()) } }
                } } }
            }
        }
        h3 { "LLM replies" }
        @for c in t.searched().filter(|c| c.reply.is_some()) {
            details.reply {
                summary { code { (c.record.id) } }
                pre.text { (c.reply.as_ref().map_or("", |r| r.text.as_str())) }
            }
        }
    }
}

/// The whole section of terrain `t` of a run summarised by `s`.
pub fn terrain_section(s: &Summary, t: &TerrainRun) -> Result<Markup, RunReportError> {
    let (so_far, own) = best_points(t);
    let best_plot = iteration_chart(
        "best fitness per iteration",
        "held fitness [m/s]",
        &[
            Series {
                name: "best so far",
                points: &so_far,
            },
            Series {
                name: "best of the iteration",
                points: &own,
            },
        ],
    )?;
    let learning: Vec<Series<'_>> = t
        .searched()
        .filter(|c| c.record.status() == Status::Trained)
        .map(|c| Series {
            name: c.record.id.as_str(),
            points: &c.curves.fitness,
        })
        .collect();
    let learning = line_chart(
        "learning curves of the searched rewards",
        "environment steps",
        "training episodes' speed [m/s]",
        &learning,
    )?;
    let best = t.best.as_deref().and_then(|id| t.candidate(id));
    let terms: Vec<Series<'_>> = best
        .map(|b| {
            b.curves
                .terms
                .iter()
                .map(|(name, points)| Series { name, points })
                .collect()
        })
        .unwrap_or_default();
    let terms = line_chart(
        "best reward's components over training",
        "environment steps",
        "mean per-step value",
        &terms,
    )?;
    let finals: Vec<(&str, &Curves)> = t
        .finals()
        .map(|c| (c.record.id.as_str(), &c.curves))
        .collect();
    let sc = s.scores.get(&t.terrain);
    let fin = s.final_stage.get(&t.terrain);
    Ok(html! {
        section.terrain data-terrain=(t.terrain) {
            h2 { "Terrain " (t.terrain) }
            @if let Some(sc) = sc {
                p.scores {
                    "Max success score " b { (pct(sc.max_success_score)) }
                    " · best fitness " b { (num(sc.best_fitness)) " m/s" }
                    " · code success rate " b { (pct(sc.code_success_rate)) }
                    " · human-normalised score " b { (num(sc.human_normalised_score)) }
                    @if let Some(n) = &sc.human_normalised_note { " (" (n) ")" }
                }
            }
            @if let Some(b) = s.baselines.get(&t.terrain) {
                p { "Baselines: " @for (k, c) in b { (k) " " (num(c.fitness)) " m/s (" (pct(c.success_rate)) ") " } }
            }
            h3 { "Iterations" }
            (iteration_table(t))
            (figure(best_plot, "No candidate trained."))
            (figure(learning, "No training episode ended while the searched rewards trained."))
            (figure(terms, "The best reward logged no components."))
            h3 { "Final stage" }
            @if let Some(f) = fin {
                p { "Reward " code { (f.reward.as_deref().unwrap_or("—")) } ", " (f.seeds.len()) " seed(s): fitness "
                    (num(f.mean_fitness)) " m/s, success " (pct(f.mean_success_rate)) " (best seed " (pct(f.max_success_rate)) ")" }
                table.final data-terrain=(t.terrain) {
                    thead { tr { th { "evaluated on" } th { "fitness [m/s]" } th { "success" } th { "falls" } } }
                    tbody { @for (k, r) in &f.per_terrain { tr {
                        td { (k) } td { (format!("{:.3}", r.mean_fitness)) }
                        td { (pct(Some(r.mean_success_rate))) } td { (pct(Some(r.mean_fall_rate))) }
                    } } }
                }
                (curriculum(&finals)?)
            } @else { p.empty { "No final stage ran." } }
            h3 { "Best policy" }
            (media(t))
            (code_section(t))
            (reflections(t))
            (failures(t))
        }
    })
}
