//! Line charts as inline SVG, drawn by `plotters`' SVG backend (which escapes every text and
//! attribute it writes). The legend is left to the page (HTML, escaped there too): a reward can
//! have twenty components, and a legend inside the plot area would hide the lines.

use plotters::prelude::*;

use crate::RunReportError;

/// Width and height of every chart \[px\].
const SIZE: (u32, u32) = (720, 300);

/// Series this short get a marker at every point.
const MARKERS_UP_TO: usize = 40;

/// One named line.
pub struct Series<'a> {
    /// Legend name.
    pub name: &'a str,
    /// (x, y) points in x order.
    pub points: &'a [(f64, f64)],
}

/// A drawn chart.
#[derive(Debug, Clone)]
pub struct Chart {
    /// The `<svg>` element.
    pub svg: String,
    /// Each series' name and CSS colour, in drawing order.
    pub legend: Vec<(String, String)>,
}

/// The colour of series `i`.
fn colour(i: usize) -> RGBColor {
    let (r, g, b) = Palette99::pick(i).rgb();
    RGBColor(r, g, b)
}

/// A range that contains every value and has a width, so a flat line still gets an axis.
fn span(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1e-3)
    };
    Some((lo - pad, hi + pad))
}

/// An environment-step count as an axis label: 2.5M, 400k, 256.
fn steps(v: &f64) -> String {
    match v.abs() {
        a if a >= 1e6 => format!("{:.1}M", v / 1e6),
        a if a >= 1e4 => format!("{:.0}k", v / 1e3),
        a if a >= 1e3 => format!("{:.1}k", v / 1e3),
        _ => format!("{v:.0}"),
    }
}

fn plot_error(e: impl std::fmt::Display) -> RunReportError {
    RunReportError::Plot(e.to_string())
}

/// Draws `series` against one pair of axes; `None` when no series has a point.
pub fn line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<Option<Chart>, RunReportError> {
    chart(title, x_label, y_label, series, false)
}

/// As [`line_chart`], for x values that are iterations: only whole numbers are labelled.
pub fn iteration_chart(
    title: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<Option<Chart>, RunReportError> {
    chart(title, "iteration", y_label, series, true)
}

fn chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    whole_x: bool,
) -> Result<Option<Chart>, RunReportError> {
    let all = || series.iter().flat_map(|s| s.points.iter());
    let (Some(xs), Some(ys)) = (span(all().map(|p| p.0)), span(all().map(|p| p.1))) else {
        return Ok(None);
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)
            .map_err(plot_error)?;
        let whole = |v: &f64| match v.fract() {
            0.0 => format!("{v:.0}"),
            _ => String::new(),
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(x_label)
            .y_desc(y_label)
            .y_labels(6)
            .light_line_style(WHITE.mix(0.0));
        if whole_x {
            mesh.x_labels((xs.1 - xs.0).ceil() as usize + 1)
                .x_label_formatter(&whole);
        } else {
            mesh.x_labels(6).x_label_formatter(&steps);
        }
        mesh.draw().map_err(plot_error)?;
        for (i, s) in series.iter().enumerate() {
            let c = colour(i);
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                .map_err(plot_error)?;
            // A series of one point draws no line; markers show it (and short series' points).
            if s.points.len() <= MARKERS_UP_TO {
                chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 2, c.filled())))
                    .map_err(plot_error)?;
            }
        }
        root.present().map_err(plot_error)?;
    }
    let legend = series
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let RGBColor(r, g, b) = colour(i);
            (s.name.to_string(), format!("rgb({r},{g},{b})"))
        })
        .collect();
    Ok(Some(Chart { svg, legend }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_is_one_svg_with_a_line_per_series_and_escaped_text() {
        let a = [(0.0, 1.0), (1.0, 2.0), (2.0, 1.5)];
        let b = [(1.0, 3.0)];
        let c = line_chart(
            "</svg><script>x()</script>",
            "steps",
            "m/s",
            &[
                Series {
                    name: "a",
                    points: &a,
                },
                Series {
                    name: "b",
                    points: &b,
                },
            ],
        )
        .unwrap()
        .unwrap();
        assert!(c.svg.starts_with("<svg") && c.svg.trim_end().ends_with("</svg>"));
        assert_eq!(c.svg.matches("<svg").count(), 1);
        assert!(!c.svg.contains("<script>"), "{}", c.svg);
        assert!(c.svg.contains("&lt;/svg&gt;&lt;script&gt;"));
        // One 2-px polyline per series (axes and ticks are 1 px), a marker per point.
        assert_eq!(c.svg.matches(r#"stroke-width="2""#).count(), 2, "{}", c.svg);
        assert_eq!(c.svg.matches("<circle").count(), 4);
        assert_eq!(c.legend.len(), 2);
        assert_ne!(c.legend[0].1, c.legend[1].1);
        assert!(line_chart("t", "x", "y", &[]).unwrap().is_none());
        assert_eq!(
            [steps(&2.5e6), steps(&4.0e5), steps(&1500.0), steps(&256.0)],
            ["2.5M", "400k", "1.5k", "256"]
        );
    }
}
