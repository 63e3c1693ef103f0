//! `wbc plot DIR`: PNG plots of a `wbc record` recording into `DIR/plots/`: task errors
//! and level ranks, joint positions against their limits, commanded torques, timing
//! (compute, state age, round trip, cycle period) and a stick-figure filmstrip of the robot
//! at evenly spaced instants (the paper's Fig. 3).

use crate::plot::{filmstrip, Figure, Pose, STICK_FRAMES};
use crate::record::{self, col, Recording};
use anyhow::{bail, Context, Result};
use clap::Args;
use controller::model::{builtin, BaseKind, Model};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct PlotArgs {
    /// Directory written by `wbc record` (recording.json and the CSVs); the PNGs go to
    /// DIR/plots/.
    dir: PathBuf,
    /// URDF of the recorded robot, for the filmstrip and the joint limits (needed when the
    /// recording's robot is not a built-in one).
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// Pictures in the filmstrip, at evenly spaced instants of the recording.
    #[arg(long, default_value_t = 6, value_name = "N",
          value_parser = clap::value_parser!(u16).range(1..=24))]
    frames: u16,
    /// The behavior the controller ran (built-in name or TOML file): its primitives name
    /// the task-error lines (the wire carries errors by index only). Without it they are
    /// "task 0", "task 1", ...
    #[arg(long, value_name = "NAME|FILE")]
    behavior: Option<String>,
}

/// Points per line beyond which a line is thinned (the PNG has ~1100 px of width).
const MAX_POINTS: usize = 3000;
/// Joints per torque panel.
const TORQUES_PER_PANEL: usize = 6;

/// A CSV file read into columns of numbers (empty fields are NaN).
#[derive(Debug)]
struct Table {
    path: PathBuf,
    names: Vec<String>,
    cols: Vec<Vec<f64>>,
}

impl Table {
    fn read(path: &Path) -> Result<Table> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        Table::parse(path, &text)
    }

    /// An empty text is a stream that had no samples: a table without columns or rows.
    fn parse(path: &Path, text: &str) -> Result<Table> {
        let mut lines = text.lines().enumerate();
        let names: Vec<String> = match lines.next() {
            Some((_, header)) => header.split(',').map(str::to_string).collect(),
            None => Vec::new(),
        };
        let mut cols = vec![Vec::new(); names.len()];
        for (i, line) in lines {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != names.len() {
                bail!(
                    "{}:{}: {} fields, the header has {} (truncated or corrupt file)",
                    path.display(),
                    i + 1,
                    fields.len(),
                    names.len()
                );
            }
            for ((c, field), name) in cols.iter_mut().zip(&fields).zip(&names) {
                let x = if field.is_empty() {
                    f64::NAN
                } else {
                    field.parse().with_context(|| {
                        format!(
                            "{}:{}: column '{name}': '{field}' is not a number",
                            path.display(),
                            i + 1
                        )
                    })?
                };
                c.push(x);
            }
        }
        Ok(Table {
            path: path.to_path_buf(),
            names,
            cols,
        })
    }

    fn rows(&self) -> usize {
        self.cols.first().map_or(0, Vec::len)
    }

    fn has(&self, name: &str) -> bool {
        self.names.iter().any(|n| n == name)
    }

    fn col(&self, name: &str) -> Result<&[f64]> {
        match self.names.iter().position(|n| n == name) {
            Some(i) => Ok(&self.cols[i]),
            None => bail!("{} has no column '{name}'", self.path.display()),
        }
    }
}

/// Every `stride`-th point, or with `peaks` the largest of each run of `stride` points (so
/// timing spikes survive), when there are more than `max` points.
fn thin(x: &[f64], y: &[f64], max: usize, peaks: bool) -> (Vec<f64>, Vec<f64>) {
    let n = x.len().min(y.len());
    let stride = n.div_ceil(max.max(1)).max(1);
    (0..n)
        .step_by(stride)
        .map(|start| {
            let end = (start + stride).min(n);
            let pick = if peaks {
                (start..end)
                    .filter(|&i| y[i].is_finite())
                    .max_by(|&a, &b| y[a].total_cmp(&y[b]))
                    .unwrap_or(start)
            } else {
                start
            };
            (x[pick], y[pick])
        })
        .unzip()
}

/// A line of `y` over `t`, thinned for drawing; `spiky` data (timing) keeps its peaks and
/// is drawn 1 px wide.
fn add_line(panel: &mut crate::plot::Panel, name: &str, t: &[f64], y: &[f64], spiky: bool) {
    let (tx, ty) = thin(t, y, MAX_POINTS, spiky);
    panel.line(name, &tx, &ty);
    if spiky {
        panel.hairlines();
    }
}

/// The plant time of each `seq`: from the state with that seq, else seq × period.
fn times(seqs: &[f64], state_time: &HashMap<u64, f64>, period_s: f64) -> Vec<f64> {
    seqs.iter()
        .map(|&s| state_time.get(&(s as u64)).copied().unwrap_or(s * period_s))
        .collect()
}

/// The recorded robot: the URDF given, or the built-in model of that name.
fn model(rec: &Recording, urdf: Option<&Path>) -> Result<Model> {
    let base = if rec.robot.floating_base {
        BaseKind::Floating
    } else {
        BaseKind::Fixed
    };
    let m = match urdf {
        Some(path) => Model::from_urdf_file(path, base)
            .with_context(|| format!("loading {}", path.display()))?,
        None => [builtin::humanoid(base), builtin::arm7()]
            .into_iter()
            .find(|m| m.name == rec.robot.robot)
            .with_context(|| {
                format!(
                    "robot '{}' is not a built-in model: pass its URDF with --urdf",
                    rec.robot.robot
                )
            })?,
    };
    if m.joint_names != rec.robot.joint_names {
        bail!(
            "model '{}' has joints [{}] but the recording has [{}]",
            m.name,
            m.joint_names.join(", "),
            rec.robot.joint_names.join(", ")
        );
    }
    Ok(m)
}

fn read_recording(dir: &Path) -> Result<Recording> {
    let path = dir.join(record::RECORDING_JSON);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "cannot read {} (is {} a directory written by wbc record?)",
            path.display(),
            dir.display()
        )
    })?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a wbc record summary", path.display()))
}

pub fn run(args: PlotArgs) -> Result<()> {
    let rec = read_recording(&args.dir)?;
    let state = Table::read(&args.dir.join(record::STATE_CSV))?;
    if state.rows() == 0 {
        bail!(
            "{} has no rows: the recording holds no state, nothing to plot",
            state.path.display()
        );
    }
    let command = Table::read(&args.dir.join(record::COMMAND_CSV))?;
    let diag = Table::read(&args.dir.join(record::DIAGNOSTICS_CSV))?;
    let model = model(&rec, args.urdf.as_deref())?;
    let out = args.dir.join("plots");
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    if rec.state.seq.restarts > 0 {
        eprintln!(
            "wbc plot: the recording spans {} driver restarts: their times overlap in the plots",
            rec.state.seq.restarts
        );
    }

    let t = state.col(col::TIME)?;
    let state_time: HashMap<u64, f64> = state
        .col(col::SEQ)?
        .iter()
        .zip(t)
        .map(|(&s, &t)| (s as u64, t))
        .collect();
    let period_s = rec.robot.period_ns as f64 * 1e-9;
    let mut written = Vec::new();
    let mut skipped = Vec::new();
    let mut save = |name: &str, fig: Option<Figure>, why: &str| -> Result<()> {
        match fig {
            Some(f) => {
                let path = out.join(name);
                f.save_png(&path)?;
                written.push(path);
            }
            None => skipped.push(format!("{name}: {why}")),
        }
        Ok(())
    };
    let diag_t = (diag.rows() > 0)
        .then(|| diag.col(col::SEQ).map(|s| times(s, &state_time, period_s)))
        .transpose()?;
    let cmd_t = (command.rows() > 0)
        .then(|| {
            command
                .col(col::SEQ)
                .map(|s| times(s, &state_time, period_s))
        })
        .transpose()?;

    let names: Vec<String> = match &args.behavior {
        Some(b) => {
            let behavior = controller::control::Behavior::builtin_or_file(&model, b)
                .with_context(|| format!("--behavior {b}"))?;
            behavior
                .hierarchy
                .primitives
                .iter()
                .map(|p| p.name.clone())
                .collect()
        }
        None => Vec::new(),
    };
    let tasks = diag_t
        .as_ref()
        .map(|dt| task_figure(&diag, dt, &names))
        .transpose()?;
    save("task_errors.png", tasks, "diagnostics.csv has no rows")?;
    save(
        "joint_positions.png",
        Some(joint_figure(&state, t, &model)?),
        "",
    )?;
    let torques = cmd_t
        .as_ref()
        .map(|ct| torque_figure(&command, ct, &model))
        .transpose()?;
    save("torques.png", torques, "command.csv has no rows")?;
    save(
        "timing.png",
        Some(timing_figure(
            &state,
            t,
            cmd_t.as_deref().map(|ct| (&command, ct)),
            diag_t.as_deref().map(|dt| (&diag, dt)),
        )?),
        "",
    )?;
    let strip = out.join("filmstrip.png");
    filmstrip_png(&strip, &state, t, &model, &rec, usize::from(args.frames))?;
    written.push(strip);

    println!("wbc plot: wrote");
    for p in &written {
        println!("  {}", p.display());
    }
    for s in &skipped {
        println!("  skipped {s}");
    }
    Ok(())
}

/// Task errors per primitive, and the rank kept of each level.
fn task_figure(diag: &Table, t: &[f64], names: &[String]) -> Result<Figure> {
    let mut fig = Figure::new("Task errors (diagnostics)", "plant time [s]");
    let tasks: Vec<usize> = (0..)
        .take_while(|&i| diag.has(&col::task_error(i)))
        .collect();
    let title = if tasks.is_empty() {
        "no task errors in this recording (the control law reports none)"
    } else {
        "error norm per primitive (behavior order)"
    };
    let p = fig.panel(title, "m or rad");
    for &i in &tasks {
        let name = names.get(i).cloned().unwrap_or_else(|| format!("task {i}"));
        add_line(p, &name, t, diag.col(&col::task_error(i))?, false);
    }
    let levels: Vec<usize> = (0..)
        .take_while(|&l| diag.has(&col::level_rank(l)))
        .collect();
    if !levels.is_empty() {
        let p = fig.panel("rank kept per level (controllable directions)", "rank");
        for &l in &levels {
            add_line(
                p,
                &format!("level {l}"),
                t,
                diag.col(&col::level_rank(l))?,
                false,
            );
        }
    }
    Ok(fig)
}

/// One panel per joint: its position and its limits as reference lines.
fn joint_figure(state: &Table, t: &[f64], model: &Model) -> Result<Figure> {
    let mut fig =
        Figure::new("Joint positions against their limits", "plant time [s]").with_size(1200, 170);
    for (j, lim) in model.joint_names.iter().zip(&model.limits) {
        let p = fig.panel(j.as_str(), "rad");
        add_line(p, "q", t, state.col(&col::q(j))?, false);
        for (name, y) in [("lower", lim.lower), ("upper", lim.upper)] {
            if y.is_finite() {
                p.reference(name, y);
            }
        }
    }
    Ok(fig)
}

/// Commanded torques, a few joints per panel.
fn torque_figure(command: &Table, t: &[f64], model: &Model) -> Result<Figure> {
    let mut fig = Figure::new("Commanded joint torques", "plant time [s]").with_size(1200, 260);
    for joints in model.joint_names.chunks(TORQUES_PER_PANEL) {
        let p = fig.panel(joints.join(", "), "N·m");
        for j in joints {
            add_line(p, j, t, command.col(&col::tau(j))?, false);
        }
    }
    Ok(fig)
}

/// Compute time, state age, round trip and cycle period, in µs; peaks kept when thinned.
fn timing_figure(
    state: &Table,
    t: &[f64],
    command: Option<(&Table, &[f64])>,
    diag: Option<(&Table, &[f64])>,
) -> Result<Figure> {
    let us = |a: &[f64]| -> Vec<f64> { a.iter().map(|x| x * 1e-3).collect() };
    let mut fig =
        Figure::new("Timing (CLOCK_MONOTONIC stamps)", "plant time [s]").with_size(1200, 240);
    if let Some((d, dt)) = diag {
        let p = fig.panel("controller compute: state taken → torque ready", "µs");
        add_line(p, "compute", dt, &us(d.col(col::COMPUTE)?), true);
        let p = fig.panel("state age when the controller took it", "µs");
        add_line(p, "state age", dt, &us(d.col(col::STATE_AGE)?), true);
    }
    if let Some((c, ct)) = command {
        let p = fig.panel("round trip: state published → command published", "µs");
        let rtt: Vec<f64> = c
            .col(col::STAMP)?
            .iter()
            .zip(c.col(col::STATE_STAMP)?)
            .map(|(done, sent)| (done - sent) * 1e-3)
            .collect();
        add_line(p, "round trip", ct, &rtt, true);
    }
    let stamps = state.col(col::STAMP)?;
    let period: Vec<f64> = std::iter::once(f64::NAN)
        .chain(stamps.windows(2).map(|w| (w[1] - w[0]) * 1e-3))
        .collect();
    let p = fig.panel("driver cycle: between consecutive states", "µs");
    add_line(p, "period", t, &period, true);
    Ok(fig)
}

/// The robot at `frames` evenly spaced states (full q: the state carries the base pose).
fn filmstrip_png(
    path: &Path,
    state: &Table,
    t: &[f64],
    model: &Model,
    rec: &Recording,
    frames: usize,
) -> Result<()> {
    let n = state.rows();
    let picks: Vec<usize> = if n <= frames {
        (0..n).collect()
    } else if frames == 1 {
        vec![0]
    } else {
        (0..frames).map(|k| k * (n - 1) / (frames - 1)).collect()
    };
    let mut columns: Vec<&[f64]> = Vec::with_capacity(model.nq);
    if model.is_floating() {
        for c in col::BASE_POSE {
            columns.push(state.col(c)?);
        }
    }
    for j in &model.joint_names {
        columns.push(state.col(&col::q(j))?);
    }
    let qs: Vec<Vec<f64>> = picks
        .iter()
        .map(|&i| columns.iter().map(|c| c[i]).collect())
        .collect();
    let poses: Vec<Pose> = picks
        .iter()
        .zip(&qs)
        .map(|(&i, q)| Pose {
            q,
            label: format!("t = {:.3} s", t[i]),
            target: None,
        })
        .collect();
    filmstrip(
        path,
        &format!("{} (domain {})", rec.robot.robot, rec.domain),
        model,
        &poses,
        STICK_FRAMES,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Table> {
        Table::parse(Path::new("x.csv"), text)
    }

    #[test]
    fn csv_columns_and_empty_fields() {
        let t = parse("a,b\n1,2.5\n3,\n").unwrap();
        assert_eq!(t.rows(), 2);
        assert_eq!(t.col("a").unwrap(), &[1.0, 3.0]);
        assert!(t.col("b").unwrap()[1].is_nan());
        let e = t.col("c").unwrap_err().to_string();
        assert!(e.contains("no column 'c'"), "{e}");
        assert_eq!(parse("").unwrap().rows(), 0);
    }

    #[test]
    fn corrupt_csv_names_line_and_column() {
        let e = parse("a,b\n1,2\n3\n").unwrap_err().to_string();
        assert!(e.contains("x.csv:3: 1 fields, the header has 2"), "{e}");
        let e = format!("{:#}", parse("a,b\n1,zz\n").unwrap_err());
        assert!(
            e.contains("x.csv:2: column 'b': 'zz' is not a number"),
            "{e}"
        );
    }

    #[test]
    fn thinning_keeps_peaks_when_asked() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let mut y = vec![0.0; 10];
        y[7] = 5.0;
        let (tx, ty) = thin(&x, &y, 2, true);
        assert_eq!(tx.len(), 2);
        assert_eq!(ty, vec![0.0, 5.0]);
        let (_, ty) = thin(&x, &y, 2, false);
        assert_eq!(ty, vec![0.0, 0.0]);
        let (tx, _) = thin(&x, &y, 100, true);
        assert_eq!(tx, x);
    }

    #[test]
    fn times_come_from_states_else_from_the_period() {
        let map = HashMap::from([(3u64, 0.5)]);
        assert_eq!(times(&[3.0, 4.0], &map, 0.001), vec![0.5, 0.004]);
    }
}
