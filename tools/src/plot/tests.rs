//! Each plot kind rendered to a PNG file (header checked) and to pixels (content checked).

use super::*;
use controller::model::builtin::humanoid;
use controller::model::configuration::neutral;
use controller::model::{BaseKind, Data};
use hdrhistogram::Histogram;
use std::path::PathBuf;

/// A fresh directory under the system temp dir, removed on drop unless `WBC_KEEP_PLOTS`
/// is set (to look at the pictures).
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("wbc-plot-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("WBC_KEEP_PLOTS").is_some() {
            eprintln!("plots kept in {}", self.0.display());
            return;
        }
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Width and height from a PNG file's IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(
        bytes.len() > 1000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

/// Fraction of pixels that are not white.
fn ink(buf: &[u8]) -> f64 {
    let px = buf.chunks_exact(3);
    let n = px.len();
    px.filter(|p| p != &[255, 255, 255]).count() as f64 / n as f64
}

fn has_color(buf: &[u8], c: RGBColor) -> bool {
    buf.chunks_exact(3).any(|p| p == [c.0, c.1, c.2])
}

fn figure() -> Figure {
    let t: Vec<f64> = (0..500).map(|i| i as f64 * 0.01).collect();
    let x: Vec<f64> = t.iter().map(|t| 0.05 * (-t).exp()).collect();
    let mut y: Vec<f64> = t.iter().map(|t| 0.02 * (3.0 * t).sin()).collect();
    y[250] = f64::NAN;
    let mut fig = Figure::new("COG error", "time [s]").with_size(800, 250);
    fig.panel("COG error", "error [m]")
        .line("x", &t, &x)
        .line("y", &t, &y)
        .reference("zone", 0.04);
    fig.panel("joint", "q [rad]")
        .line("knee", &t, &y)
        .reference("lower", -0.03)
        .reference("upper", 0.03);
    fig
}

#[test]
fn figure_png_and_pixels() {
    let dir = TempDir::new("figure");
    let fig = figure();
    let path = dir.0.join("fig.png");
    fig.save_png(&path).unwrap();
    assert_eq!(png_size(&path), (800, 40 + 2 * 250));
    let mut buf = Vec::new();
    fig.pixels(&mut buf).unwrap();
    assert_eq!(buf.len(), 3 * 800 * 540);
    let ink = ink(&buf);
    assert!(ink > 0.02 && ink < 0.6, "ink {ink}");
    // Two lines and a reference in the first panel: three colours.
    for k in 0..3 {
        assert!(has_color(&buf, color(k)), "colour {k} missing");
    }
}

#[test]
fn figure_rejects_bad_input() {
    let dir = TempDir::new("figure-bad");
    let path = dir.0.join("bad.png");
    let mut fig = Figure::new("bad", "t");
    let err = fig.save_png(&path).unwrap_err().to_string();
    assert!(err.contains("no panels"), "{err}");
    fig.panel("p", "m").line("short", &[0.0, 1.0], &[0.0]);
    let err = fig.save_png(&path).unwrap_err().to_string();
    assert!(
        err.contains("'short'") && err.contains("2 x values but 1 y"),
        "{err}"
    );
    assert!(!path.exists());
}

#[test]
fn non_finite_points_break_lines() {
    let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
    let y = [0.0, f64::NAN, 2.0, 3.0, f64::INFINITY, 5.0];
    let runs: Vec<_> = figure::finite_runs(&x, &y).collect();
    assert_eq!(
        runs,
        vec![
            vec![(0.0, 0.0)],
            vec![(2.0, 2.0), (3.0, 3.0)],
            vec![(5.0, 5.0)]
        ]
    );
    assert_eq!(figure::finite_runs(&[f64::NAN], &[1.0]).count(), 0);
}

#[test]
fn padded_ranges() {
    assert_eq!(padded(0.0, 10.0), -0.5..10.5);
    assert_eq!(padded(2.0, 2.0), 1.5..2.5);
    assert_eq!(padded(f64::INFINITY, f64::NEG_INFINITY), 0.0..1.0);
}

fn uniform_us(lo: u64, hi: u64) -> Histogram<u64> {
    let mut h = Histogram::new_with_bounds(1, 60_000_000_000, 3).unwrap();
    for us in lo..=hi {
        h.record(us * 1000).unwrap();
    }
    h
}

#[test]
fn percentile_png_and_pixels() {
    let dir = TempDir::new("percentile");
    let ours = uniform_us(10, 1010);
    let floor = uniform_us(2, 50);
    let empty = Histogram::new(3).unwrap();
    let curves = [("ours", &ours), ("floor", &floor), ("none", &empty)];
    let path = dir.0.join("p.png");
    percentile_curves(&path, "round trip", &curves).unwrap();
    assert_eq!(png_size(&path), PERCENTILE_SIZE);
    let mut buf = Vec::new();
    percentile::plot(Target::Pixels(&mut buf), "round trip", &curves).unwrap();
    let ink = ink(&buf);
    assert!(ink > 0.02 && ink < 0.6, "ink {ink}");
    assert!(has_color(&buf, color(0)) && has_color(&buf, color(1)));
    assert!(percentile_curves(&path, "none", &[]).is_err());
}

#[test]
fn percentile_curve_shape() {
    let h = uniform_us(1, 1000);
    let pts = percentile::curve_points(&h);
    assert_eq!(pts[0].0, 0.0);
    assert!((pts[0].1 - 1.0).abs() < 0.01, "{:?}", pts[0]);
    let last = pts[pts.len() - 1];
    assert!((last.0 - 3.0).abs() < 1e-12, "{last:?}");
    assert!((last.1 - 1000.0).abs() < 1.0, "{last:?}");
    assert!(pts.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 <= w[1].1));
    // p = 90 %: 900 µs, at one decade.
    let p90 = pts.iter().find(|p| (p.0 - 1.0).abs() < 1e-9).unwrap();
    assert!((p90.1 - 900.0).abs() < 5.0, "{p90:?}");
    assert!(percentile::curve_points(&Histogram::new(3).unwrap()).is_empty());
}

#[test]
fn percentile_tick_labels() {
    let labels: Vec<String> = (0..6)
        .map(|k| percentile::percentile_label(&(k as f64)))
        .collect();
    assert_eq!(labels, ["0%", "90%", "99%", "99.9%", "99.99%", "99.999%"]);
    assert_eq!(percentile::percentile_label(&1.5), "");
}

/// The humanoid's neutral configuration with its soles on the ground.
fn standing(model: &controller::model::Model) -> Vec<f64> {
    let mut q = neutral(model);
    q[2] = 0.848;
    q
}

#[test]
fn filmstrip_png_and_pixels() {
    let dir = TempDir::new("filmstrip");
    let model = humanoid(BaseKind::Floating);
    let q0 = standing(&model);
    // Left leg bent (left and right overlap in a sagittal view of a symmetric pose).
    let mut q1 = q0.clone();
    q1[2] -= 0.05;
    let knee = model.joint_index("l_knee").unwrap();
    q1[7 + knee] = 0.8;
    let poses = [
        Pose {
            q: &q0,
            label: "t = 0 s".into(),
            target: None,
        },
        Pose {
            q: &q1,
            label: "t = 1 s".into(),
            target: Some(nalgebra::Vector3::new(0.3, 0.0, 1.0)),
        },
    ];
    let path = dir.0.join("f.png");
    filmstrip(&path, "crouch", &model, &poses, STICK_FRAMES).unwrap();
    assert_eq!(png_size(&path), filmstrip_size(2));
    let mut buf = Vec::new();
    filmstrip::plot(
        Target::Pixels(&mut buf),
        "crouch",
        &model,
        &poses,
        STICK_FRAMES,
    )
    .unwrap();
    let ink = ink(&buf);
    assert!(ink > 0.01 && ink < 0.5, "ink {ink}");
    // Left limbs, right limbs and the target marker are all drawn.
    for c in [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(0, 150, 0),
    ] {
        assert!(has_color(&buf, c), "{c:?} missing");
    }
}

#[test]
fn filmstrip_segments_stand_on_the_ground() {
    let model = humanoid(BaseKind::Floating);
    let mut data = Data::new(&model);
    let segs = filmstrip::segments(&model, &mut data, &standing(&model), STICK_FRAMES);
    // Every body but the root joins its parent, plus the matched frames.
    assert!(segs.len() > model.bodies.len());
    let z_min = segs
        .iter()
        .flat_map(|(e, _)| e.iter().map(|p| p.1))
        .fold(f64::INFINITY, f64::min);
    let z_max = segs
        .iter()
        .flat_map(|(e, _)| e.iter().map(|p| p.1))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(z_min.abs() < 1e-3, "soles at z = {z_min}");
    assert!(z_max > 1.4 && z_max < 1.8, "head top at z = {z_max}");
}

#[test]
fn filmstrip_rejects_bad_configurations() {
    let dir = TempDir::new("filmstrip-bad");
    let model = humanoid(BaseKind::Floating);
    let path = dir.0.join("bad.png");
    let short = vec![0.0; model.nq - 1];
    let pose = |q| Pose {
        q,
        label: String::new(),
        target: None,
    };
    let err = filmstrip(&path, "x", &model, &[pose(&short)], STICK_FRAMES).unwrap_err();
    assert!(
        err.to_string().contains(&format!("needs {}", model.nq)),
        "{err}"
    );
    let mut nan = neutral(&model);
    nan[9] = f64::NAN;
    let err = filmstrip(&path, "x", &model, &[pose(&nan)], STICK_FRAMES).unwrap_err();
    assert!(err.to_string().contains("q[9] is not finite"), "{err}");
    assert!(filmstrip(&path, "x", &model, &[], STICK_FRAMES).is_err());
}
