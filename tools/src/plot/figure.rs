//! Stacked panels sharing one time axis (the paper's Fig. 4/5 style).

use super::{color, padded, render, Area, Drawn, Target, FONT};
use anyhow::{bail, Result};
use plotters::prelude::*;
use std::path::Path;

/// A figure of panels stacked top to bottom over one shared x (time) axis.
///
/// ```ignore
/// let mut fig = Figure::new("COG error", "time [s]");
/// fig.panel("COG error", "m").line("x", &t, &ex).line("y", &t, &ey).reference("zone", 0.05);
/// fig.save_png(Path::new("cog.png"))?;
/// ```
#[derive(Clone, Debug)]
pub struct Figure {
    title: String,
    x_label: String,
    width: u32,
    panel_height: u32,
    panels: Vec<Panel>,
}

/// One panel: a title, a y label (with units), named lines and dashed reference levels.
#[derive(Clone, Debug)]
pub struct Panel {
    title: String,
    y_label: String,
    lines: Vec<Line>,
    references: Vec<(String, f64)>,
    hairlines: bool,
}

#[derive(Clone, Debug)]
struct Line {
    name: String,
    x: Vec<f64>,
    y: Vec<f64>,
}

/// Height of the figure title strip, pixels.
const TITLE_HEIGHT: u32 = 40;

impl Figure {
    /// An empty figure, 1200 px wide with 300 px per panel.
    pub fn new(title: impl Into<String>, x_label: impl Into<String>) -> Self {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            width: 1200,
            panel_height: 300,
            panels: Vec::new(),
        }
    }

    /// Change the width and the height of each panel, pixels.
    pub fn with_size(mut self, width: u32, panel_height: u32) -> Self {
        self.width = width;
        self.panel_height = panel_height;
        self
    }

    /// Append a panel below the others and return it to add lines to.
    pub fn panel(&mut self, title: impl Into<String>, y_label: impl Into<String>) -> &mut Panel {
        self.panels.push(Panel {
            title: title.into(),
            y_label: y_label.into(),
            lines: Vec::new(),
            references: Vec::new(),
            hairlines: false,
        });
        let last = self.panels.len() - 1;
        &mut self.panels[last]
    }

    /// Size of the PNG [`save_png`](Self::save_png) writes, pixels.
    pub fn pixel_size(&self) -> (u32, u32) {
        let n = self.panels.len().max(1) as u32;
        (self.width, TITLE_HEIGHT + n * self.panel_height)
    }

    /// Write the figure as a PNG. Fails on a figure without panels, on a line whose x and
    /// y differ in length, or when no font or file can be had.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        self.render(Target::Png(path))
    }

    fn render(&self, target: Target) -> Result<()> {
        self.check()?;
        render(target, self.pixel_size(), |root| self.draw(root))
    }

    #[cfg(test)]
    pub(super) fn pixels(&self, buf: &mut Vec<u8>) -> Result<()> {
        self.render(Target::Pixels(buf))
    }

    fn check(&self) -> Result<()> {
        if self.panels.is_empty() {
            bail!("figure '{}' has no panels", self.title);
        }
        for p in &self.panels {
            for l in &p.lines {
                if l.x.len() != l.y.len() {
                    bail!(
                        "line '{}' of panel '{}' has {} x values but {} y values",
                        l.name,
                        p.title,
                        l.x.len(),
                        l.y.len()
                    );
                }
            }
        }
        Ok(())
    }

    fn draw(&self, root: &Area) -> Result<()> {
        let body = root.titled(&self.title, (FONT, 24)).drawn()?;
        let (x_lo, x_hi) = self
            .panels
            .iter()
            .flat_map(|p| p.lines.iter())
            .flat_map(|l| l.x.iter().copied())
            .filter(|x| x.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            });
        let x_range = if x_lo < x_hi {
            x_lo..x_hi
        } else {
            padded(x_lo, x_hi)
        };
        let areas = body.split_evenly((self.panels.len(), 1));
        let last = self.panels.len() - 1;
        for (i, (panel, area)) in self.panels.iter().zip(&areas).enumerate() {
            let x_label = if i == last { self.x_label.as_str() } else { "" };
            panel.draw(area, x_range.clone(), x_label)?;
        }
        Ok(())
    }
}

impl Panel {
    /// Add a named line through the points (x[i], y[i]); non-finite points break the line.
    pub fn line(&mut self, name: impl Into<String>, x: &[f64], y: &[f64]) -> &mut Self {
        self.lines.push(Line {
            name: name.into(),
            x: x.to_vec(),
            y: y.to_vec(),
        });
        self
    }

    /// Add a dashed horizontal reference line at `y` (a joint limit, an activation zone).
    pub fn reference(&mut self, name: impl Into<String>, y: f64) -> &mut Self {
        self.references.push((name.into(), y));
        self
    }

    /// Draw this panel's lines 1 px wide instead of 2: for spiky data (timing), where
    /// plotters' wide lines overshoot sharp peaks far past the chart (plotters issue #549).
    pub fn hairlines(&mut self) -> &mut Self {
        self.hairlines = true;
        self
    }

    fn y_range(&self) -> std::ops::Range<f64> {
        let values = self
            .lines
            .iter()
            .flat_map(|l| l.y.iter().copied())
            .chain(self.references.iter().map(|r| r.1));
        let (lo, hi) = values
            .filter(|y| y.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
                (lo.min(y), hi.max(y))
            });
        padded(lo, hi)
    }

    fn draw(&self, area: &Area, x_range: std::ops::Range<f64>, x_label: &str) -> Result<()> {
        let (x0, x1) = (x_range.start, x_range.end);
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 18))
            .margin(8)
            .x_label_area_size(if x_label.is_empty() { 25 } else { 45 })
            .y_label_area_size(70)
            .build_cartesian_2d(x_range, self.y_range())
            .drawn()?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(&self.y_label)
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .drawn()?;
        for (k, line) in self.lines.iter().enumerate() {
            let style = color(k).stroke_width(if self.hairlines { 1 } else { 2 });
            let mut runs = finite_runs(&line.x, &line.y);
            let first = runs.next().unwrap_or_default();
            chart
                .draw_series(LineSeries::new(first, style))
                .drawn()?
                .label(line.name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            for run in runs {
                chart.draw_series(LineSeries::new(run, style)).drawn()?;
            }
        }
        for (k, (name, y)) in self.references.iter().enumerate() {
            let style = color(self.lines.len() + k).stroke_width(1);
            chart
                .draw_series(DashedLineSeries::new([(x0, *y), (x1, *y)], 8, 6, style))
                .drawn()?
                .label(format!("{name} (ref)"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        if !(self.lines.is_empty() && self.references.is_empty()) {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 13))
                .draw()
                .drawn()?;
        }
        Ok(())
    }
}

/// The maximal runs of consecutive points whose coordinates are both finite.
pub(super) fn finite_runs<'a>(
    x: &'a [f64],
    y: &'a [f64],
) -> impl Iterator<Item = Vec<(f64, f64)>> + 'a {
    let mut points = x.iter().copied().zip(y.iter().copied()).peekable();
    std::iter::from_fn(move || {
        while points
            .next_if(|(a, b)| !(a.is_finite() && b.is_finite()))
            .is_some()
        {}
        let run: Vec<_> =
            std::iter::from_fn(|| points.next_if(|(a, b)| a.is_finite() && b.is_finite()))
                .collect();
        (!run.is_empty()).then_some(run)
    })
}
