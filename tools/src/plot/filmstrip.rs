//! Stick figures of a robot at several configurations side by side, sagittal view (x–z),
//! in the manner of the paper's Fig. 3.

use super::{render, Area, Drawn, Target, FONT};
use anyhow::{bail, Result};
use controller::model::kinematics::{forward_kinematics, frame_placement};
use controller::model::{Data, Model};
use nalgebra::Vector3;
use plotters::prelude::*;
use std::path::Path;

/// Frames drawn by default: a model frame is joined to its body's origin when its name
/// starts with one of these (so `l_sole` brings the sole corners `l_sole_fl`, ... too).
pub const STICK_FRAMES: &[&str] = &["l_sole", "r_sole", "l_palm", "r_palm", "head"];

/// One picture of the strip.
#[derive(Clone, Debug)]
pub struct Pose<'a> {
    /// Configuration, `model.nq` values.
    pub q: &'a [f64],
    /// Caption under the picture (a time, a phase name).
    pub label: String,
    /// Optional target marker (world coordinates; y is dropped).
    pub target: Option<Vector3<f64>>,
}

/// Width of one picture, pixels; the height follows the figures' extent (equal axes).
const PICTURE_WIDTH: u32 = 260;
const PICTURE_HEIGHT: u32 = 480;

/// A segment of the figure in the x–z plane, coloured by side (left, right, centre).
type Segment = ([(f64, f64); 2], RGBColor);

/// Draw `model` at each pose side by side: a segment from every body's origin to its
/// parent's and to each frame matched by `frames` (see [`STICK_FRAMES`]), the joints as
/// dots, the ground line z = 0, the target as a cross. Left limbs blue, right red.
pub fn filmstrip(
    path: &Path,
    title: &str,
    model: &Model,
    poses: &[Pose],
    frames: &[&str],
) -> Result<()> {
    plot(Target::Png(path), title, model, poses, frames)
}

/// Pixel size of a filmstrip of `n` pictures.
pub fn filmstrip_size(n: usize) -> (u32, u32) {
    (PICTURE_WIDTH * n.max(1) as u32, PICTURE_HEIGHT + 40)
}

pub(super) fn plot(
    target: Target,
    title: &str,
    model: &Model,
    poses: &[Pose],
    frames: &[&str],
) -> Result<()> {
    if poses.is_empty() {
        bail!("filmstrip '{title}' has no poses");
    }
    let mut data = Data::new(model);
    let mut pictures = Vec::with_capacity(poses.len());
    for (i, pose) in poses.iter().enumerate() {
        if pose.q.len() != model.nq {
            bail!(
                "pose {i} has {} coordinates, the model {} needs {}",
                pose.q.len(),
                model.name,
                model.nq
            );
        }
        if let Some(j) = pose.q.iter().position(|v| !v.is_finite()) {
            bail!("pose {i}: q[{j}] is not finite");
        }
        pictures.push(segments(model, &mut data, pose.q, frames));
    }
    render(target, filmstrip_size(poses.len()), |root| {
        draw(root, title, poses, &pictures)
    })
}

fn side_color(name: &str) -> RGBColor {
    if name.starts_with("l_") {
        RGBColor(31, 119, 180)
    } else if name.starts_with("r_") {
        RGBColor(214, 39, 40)
    } else {
        RGBColor(40, 40, 40)
    }
}

fn xz(p: &Vector3<f64>) -> (f64, f64) {
    (p.x, p.z)
}

pub(super) fn segments(model: &Model, data: &mut Data, q: &[f64], frames: &[&str]) -> Vec<Segment> {
    forward_kinematics(model, data, q);
    let mut out = Vec::new();
    for (i, body) in model.bodies.iter().enumerate() {
        if let Some(p) = body.parent {
            let ends = [xz(&data.omi[p].trans), xz(&data.omi[i].trans)];
            out.push((ends, side_color(&body.name)));
        }
    }
    for (id, frame) in model.frames.iter().enumerate() {
        if !frames.iter().any(|f| frame.name.starts_with(f)) {
            continue;
        }
        let origin = data.omi[frame.body].trans;
        let at = frame_placement(model, data, id).trans;
        if (at - origin).norm() > 1e-9 {
            out.push(([xz(&origin), xz(&at)], side_color(&frame.name)));
        }
    }
    out
}

/// x and z ranges holding every picture and the ground, with the aspect of one picture.
fn extent(
    pictures: &[Vec<Segment>],
    poses: &[Pose],
    aspect: f64,
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let points = pictures
        .iter()
        .flatten()
        .flat_map(|(ends, _)| ends.iter().copied())
        .chain(poses.iter().filter_map(|p| p.target.as_ref().map(xz)))
        .chain([(0.0, 0.0)]);
    let (mut x0, mut x1, mut z0, mut z1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, z) in points {
        (x0, x1, z0, z1) = (x0.min(x), x1.max(x), z0.min(z), z1.max(z));
    }
    let margin = 0.08 * (x1 - x0).max(z1 - z0).max(0.1);
    let (mut w, mut h) = (x1 - x0 + 2.0 * margin, z1 - z0 + 2.0 * margin);
    // Equal scale on both axes: widen the narrower extent.
    if w / h < aspect {
        w = h * aspect;
    } else {
        h = w / aspect;
    }
    let (cx, cz) = (0.5 * (x0 + x1), 0.5 * (z0 + z1));
    (cx - 0.5 * w..cx + 0.5 * w, cz - 0.5 * h..cz + 0.5 * h)
}

fn draw(root: &Area, title: &str, poses: &[Pose], pictures: &[Vec<Segment>]) -> Result<()> {
    let body = root.titled(title, (FONT, 22)).drawn()?;
    let cells = body.split_evenly((1, poses.len()));
    let (w, h) = cells[0].dim_in_pixel();
    let caption_height = 30.0;
    let aspect = f64::from(w) / (f64::from(h) - caption_height).max(1.0);
    let (xr, zr) = extent(pictures, poses, aspect);
    for ((cell, pose), segs) in cells.iter().zip(poses).zip(pictures) {
        let mut chart = ChartBuilder::on(cell)
            .caption(&pose.label, (FONT, 16))
            .margin(4)
            .build_cartesian_2d(xr.clone(), zr.clone())
            .drawn()?;
        let ground = ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(2);
        chart
            .draw_series(LineSeries::new([(xr.start, 0.0), (xr.end, 0.0)], ground))
            .drawn()?;
        chart
            .draw_series(
                segs.iter()
                    .map(|(ends, c)| PathElement::new(ends.to_vec(), c.stroke_width(3))),
            )
            .drawn()?;
        chart
            .draw_series(
                segs.iter()
                    .map(|(ends, c)| Circle::new(ends[1], 3, c.filled())),
            )
            .drawn()?;
        if let Some(t) = &pose.target {
            let style = RGBColor(0, 150, 0).stroke_width(3);
            chart.draw_series([Cross::new(xz(t), 8, style)]).drawn()?;
        }
    }
    Ok(())
}
