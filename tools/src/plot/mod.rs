//! PNG plots for the whole project (plotters, bitmap backend, ab_glyph text):
//! [`Figure`] (stacked time-series panels), [`percentile_curves`] (latency by percentile
//! in the manner of HdrHistogram's plotter) and [`filmstrip`] (stick figures of a robot).
//!
//! Text needs a TrueType font: at first use one is loaded from `$WBC_FONT` or from the
//! usual system paths ([`FONT_PATHS`]) and registered as `sans-serif`. Without one every
//! plot fails with an error saying what to install; plots are never drawn without text.

// The plot, record and scenario subcommands and `wbc latency` call these as they land.
#![allow(dead_code, unused_imports)]

mod figure;
mod filmstrip;
mod percentile;
#[cfg(test)]
mod tests;

pub use figure::{Figure, Panel};
pub use filmstrip::{filmstrip, filmstrip_size, Pose, STICK_FRAMES};
pub use percentile::{percentile_curves, SIZE as PERCENTILE_SIZE};

use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Where a sans-serif TrueType font is looked for (after `$WBC_FONT`), Debian/Ubuntu first.
pub const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
];

/// The family name every plot's text uses.
const FONT: &str = "sans-serif";

/// Load and register the font once per process; later calls return the first outcome.
fn ensure_font() -> Result<()> {
    static LOADED: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    LOADED
        .get_or_init(load_font)
        .clone()
        .map_err(|e| anyhow!(e))
}

fn load_font() -> std::result::Result<(), String> {
    let from_env = std::env::var("WBC_FONT").ok();
    let candidates = from_env
        .iter()
        .map(String::as_str)
        .chain(FONT_PATHS.iter().copied());
    for path in candidates {
        let Ok(bytes) = std::fs::read(path) else {
            continue;
        };
        // plotters keeps fonts for the whole process: the bytes live as long.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        if plotters::style::register_font(FONT, FontStyle::Normal, bytes).is_ok() {
            return Ok(());
        }
    }
    Err(format!(
        "no usable TrueType font for plot text (tried $WBC_FONT and {}); install one \
         (Debian: apt-get install fonts-dejavu-core) or point WBC_FONT at a .ttf file",
        FONT_PATHS.join(", ")
    ))
}

/// The drawing area every plot draws on (a PNG file or, in tests, a pixel buffer).
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Turn a plotters error (not `Send` for every backend) into an anyhow error.
trait Drawn<T> {
    fn drawn(self) -> Result<T>;
}

impl<T, E: std::fmt::Display> Drawn<T> for std::result::Result<T, E> {
    fn drawn(self) -> Result<T> {
        self.map_err(|e| anyhow!("drawing failed: {e}"))
    }
}

/// Where a plot goes: a PNG file (its directory must exist) or, for tests, RGB pixels.
enum Target<'a> {
    Png(&'a Path),
    #[cfg(test)]
    Pixels(&'a mut Vec<u8>),
}

/// Draw on a white canvas of `size` pixels and write it to `target`.
fn render(target: Target, size: (u32, u32), draw: impl FnOnce(&Area) -> Result<()>) -> Result<()> {
    ensure_font()?;
    let (backend, path) = match target {
        Target::Png(path) => (BitMapBackend::new(path, size), Some(path)),
        #[cfg(test)]
        Target::Pixels(buf) => {
            buf.clear();
            buf.resize(3 * size.0 as usize * size.1 as usize, 0);
            (BitMapBackend::with_buffer(buf, size), None)
        }
    };
    let root = backend.into_drawing_area();
    root.fill(&WHITE).drawn()?;
    draw(&root)?;
    root.present().drawn().with_context(|| match path {
        Some(p) => format!("cannot write {}", p.display()),
        None => "cannot draw".into(),
    })
}

/// Distinct line colours, cycled.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// `[lo, hi]` widened by 5 % each side, or to a unit-wide range around a single value.
fn padded(lo: f64, hi: f64) -> std::ops::Range<f64> {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return 0.0..1.0;
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(1.0) {
        let half = (0.1 * lo.abs()).max(0.5);
        return lo - half..hi + half;
    }
    lo - 0.05 * span..hi + 0.05 * span
}
