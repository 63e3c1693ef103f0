//! Latency by percentile, as HdrHistogram's plotter draws it: x is the percentile on the
//! log scale of 1/(1−p) (0 %, 90 %, 99 %, 99.9 %, ...), y the latency.

use super::{color, render, Area, Drawn, Target, FONT};
use anyhow::{bail, Result};
use hdrhistogram::Histogram;
use plotters::prelude::*;
use std::path::Path;

/// Pixel size of a percentile plot.
pub const SIZE: (u32, u32) = (1100, 650);

/// Plot several latency histograms (values in ns) as curves of latency (µs, log axis, since
/// floors in µs and host stalls in ms must share one chart) against percentile. Each curve
/// ends at its maximum, placed at 1/(1−p) = its sample count; empty histograms are listed
/// in the legend as "(empty)".
pub fn percentile_curves(
    path: &Path,
    title: &str,
    curves: &[(&str, &Histogram<u64>)],
) -> Result<()> {
    plot(Target::Png(path), title, curves)
}

pub(super) fn plot(target: Target, title: &str, curves: &[(&str, &Histogram<u64>)]) -> Result<()> {
    if curves.is_empty() {
        bail!("percentile plot '{title}' has no curves");
    }
    render(target, SIZE, |root| draw(root, title, curves))
}

/// x coordinate of percentile `q`: decades of 1/(1−q) (0 at p = 0, 2 at p = 99 %).
fn decades(q: f64) -> f64 {
    if q >= 1.0 {
        f64::INFINITY
    } else {
        -(1.0 - q).log10()
    }
}

/// The curve of one histogram: (decades, µs), capped at the decades its sample count
/// resolves, one point per HdrHistogram percentile-iteration step.
pub(super) fn curve_points(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    if h.is_empty() {
        return Vec::new();
    }
    let cap = (h.len() as f64).log10();
    let mut points: Vec<(f64, f64)> = Vec::new();
    for v in h.iter_quantiles(5) {
        let x = decades(v.quantile_iterated_to()).min(cap);
        let y = (v.value_iterated_to() as f64 / 1e3).max(MIN_US);
        match points.last_mut() {
            // Past the resolvable tail only the largest value at the cap matters.
            Some(last) if last.0 >= cap => last.1 = last.1.max(y),
            _ => points.push((x, y)),
        }
    }
    points
}

/// Floor of the log y axis, µs (a histogram may hold zeros).
const MIN_US: f64 = 0.01;

/// Tick label of an x coordinate: the percentile at whole decades, nothing between.
pub(super) fn percentile_label(x: &f64) -> String {
    let k = x.round();
    if (x - k).abs() > 1e-6 || k < 0.0 {
        return String::new();
    }
    if k == 0.0 {
        return "0%".into();
    }
    let p = 100.0 * (1.0 - 10f64.powf(-k));
    format!("{p:.*}%", (k as usize).saturating_sub(2))
}

fn draw(root: &Area, title: &str, curves: &[(&str, &Histogram<u64>)]) -> Result<()> {
    let all: Vec<Vec<(f64, f64)>> = curves.iter().map(|(_, h)| curve_points(h)).collect();
    let flat = || all.iter().flatten();
    let x_max = flat().map(|p| p.0).fold(5.0, f64::max).ceil();
    let y_max = flat().map(|p| p.1).fold(1.0, f64::max) * 1.5;
    let y_min = flat()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .min(y_max / 10.0)
        / 1.5;
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 24))
        .margin(15)
        .margin_right(45)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x_max, (y_min.max(MIN_US)..y_max).log_scale())
        .drawn()?;
    chart
        .configure_mesh()
        .x_labels(x_max as usize + 1)
        .x_label_formatter(&percentile_label)
        .x_desc("percentile")
        .y_desc("latency [µs]")
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .drawn()?;
    for (k, ((name, h), points)) in curves.iter().zip(&all).enumerate() {
        let style = color(k).stroke_width(2);
        let label = if h.is_empty() {
            format!("{name} (empty)")
        } else {
            format!("{name} (n={})", h.len())
        };
        chart
            .draw_series(LineSeries::new(points.iter().copied(), style))
            .drawn()?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .draw()
        .drawn()
}
