//! `wbc scenario paper-sec5`: the paper's Section 5 experiment, both hierarchies, in lockstep
//! with the plant in-process. The right hand is sent low in front of the robot and beyond
//! its reach, so that hip, knee and elbow limits engage; the COG is held over the feet
//! centre; a symmetry posture; joint limits on top. Writes a per-cycle CSV, Fig. 4/5-style
//! PNG plots, a filmstrip, `summary.json`, and prints a table.

// Over 600 lines: the three scenarios share their lockstep run, summary, CSV and report code.

use crate::plot::{filmstrip, Figure, Pose, STICK_FRAMES};
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use controller::control::behavior::PaperOrder;
use controller::control::law::Law;
use controller::control::spec::paper_sec5;
use controller::control::{Change, PrimitiveKind, WholeBody};
use controller::model::{builtin, kinematics, BaseKind, Data, FrameId, Model};
use nalgebra::{DVector, Vector3};
use plant::{GroundArgs, Plant, PlantConfig};
use serde::Serialize;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub struct ScenarioArgs {
    #[command(subcommand)]
    scenario: Scenario,
}

#[derive(Subcommand)]
enum Scenario {
    /// The paper's Section 5: Eq. 29 (COG and hand share a level) against Eq. 31 (COG
    /// first), on the built-in humanoid standing on both feet, in lockstep with the plant.
    PaperSec5(PaperArgs),
    /// Right-hand reaches from standing, both hierarchies, on the floor: targets inside and
    /// far outside the workspace (high, low, lateral, behind, across the body).
    Reach(ReachArgs),
    /// The built-in humanoid with zero torque, from the same standing pose: on the floor it
    /// must collapse (`fell: true`), the proof that the floor is real.
    Passive(PassiveArgs),
}

#[derive(Args)]
struct ReachArgs {
    /// Directory for the per-run CSVs, the filmstrip and summary.json (created if missing).
    #[arg(long, default_value = "out/reach")]
    out: PathBuf,
    /// Simulated seconds per target and hierarchy.
    #[arg(long, default_value_t = 3.0, value_parser = controller::rt::input::f64_in(1e-3, 1e4))]
    duration: f64,
    /// Control period and plant step, s.
    #[arg(long, default_value_t = 1e-3, value_parser = controller::rt::input::f64_in(1e-5, 1e-2))]
    dt: f64,
    /// Right-hand targets in world coordinates, m, instead of the built-in set (repeat).
    #[arg(long, value_parser = parse_point, value_name = "X,Y,Z", allow_hyphen_values = true)]
    target: Vec<[f64; 3]>,
    /// Instead of one run per target: one run per hierarchy that starts towards the first
    /// target and moves the hand's goal to the next every TOUR seconds, through the live
    /// change `wbc ctl goal` makes (its blend included); `--duration` is then the time
    /// after the last change.
    #[arg(long, value_name = "SECONDS", value_parser = controller::rt::input::f64_in(1e-3, 1e4))]
    tour: Option<f64>,
    #[command(flatten)]
    ground: GroundArgs,
}

/// The built-in reach set: (name, right-hand target in world coordinates, m). The robot
/// stands at the origin facing +x, its right hand on the −y side.
const REACH_TARGETS: [(&str, [f64; 3]); 14] = [
    ("front", [0.35, -0.2, 0.9]),
    ("front_far", [1.0, -0.2, 0.9]),
    ("high", [0.2, -0.2, 1.5]),
    ("high_far", [0.3, -0.3, 2.3]),
    ("low_front", [0.55, -0.25, 0.25]),
    ("floor", [0.3, -0.2, 0.0]),
    ("lateral", [0.0, -0.6, 0.9]),
    ("lateral_far", [0.0, -1.3, 0.9]),
    ("low_lateral", [0.0, -0.6, 0.2]),
    ("behind", [-0.4, -0.2, 0.9]),
    ("behind_far", [-1.0, -0.3, 0.8]),
    ("behind_high", [-0.3, -0.1, 1.5]),
    ("across", [0.3, 0.3, 0.9]),
    ("across_far", [0.2, 0.9, 0.6]),
];

/// One reach: which target, and the run's summary.
#[derive(Serialize)]
struct ReachSummary {
    target_name: String,
    target: [f64; 3],
    #[serde(flatten)]
    run: RunSummary,
}

fn reach(a: ReachArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output directory {}", a.out.display()))?;
    let model = builtin::humanoid(BaseKind::Floating);
    let targets: Vec<(String, [f64; 3])> = if a.target.is_empty() {
        REACH_TARGETS
            .iter()
            .map(|(n, t)| (n.to_string(), *t))
            .collect()
    } else {
        a.target
            .iter()
            .enumerate()
            .map(|(i, t)| (format!("target{i}"), *t))
            .collect()
    };
    // A tour: one run through every target in turn, the goal changed live.
    let runs: Vec<(String, [f64; 3], Goals, f64)> = match a.tour {
        None => targets
            .iter()
            .map(|(n, t)| (n.clone(), *t, Vec::new(), a.duration))
            .collect(),
        Some(every) => {
            let goals = targets
                .iter()
                .enumerate()
                .skip(1)
                .map(|(i, (_, t))| (i as f64 * every, *t))
                .collect();
            let total = every * (targets.len() - 1) as f64 + a.duration;
            vec![("tour".to_string(), targets[0].1, goals, total)]
        }
    };
    let mut out = Vec::new();
    let mut finals = Vec::new();
    for (name, t, goals, duration) in &runs {
        for (h, order) in [("eq29", PaperOrder::Shared), ("eq31", PaperOrder::CogFirst)] {
            let run = PaperArgs {
                out: a.out.clone(),
                duration: *duration,
                target: Some(*t),
                goals: goals.clone(),
                dt: a.dt,
                ground: a.ground.clone(),
                cones: true,
            };
            let (summary, trace, target) = run_one(&model, &format!("{h}_{name}"), order, &run)?;
            if h == "eq31" {
                if let Some(q) = trace.q.last() {
                    finals.push((q.clone(), name.clone(), target));
                }
            }
            out.push(ReachSummary {
                target_name: name.clone(),
                target: target.into(),
                run: summary,
            });
        }
    }
    let json = serde_json::to_string_pretty(&out)?;
    std::fs::write(a.out.join("summary.json"), json + "\n")?;
    let poses: Vec<Pose> = finals
        .iter()
        .map(|(q, name, target)| Pose {
            q,
            label: name.clone(),
            target: Some(*target),
        })
        .collect();
    filmstrip(
        &a.out.join("eq31_final_poses.png"),
        "Eq. 31 (COG first): final pose per target",
        &model,
        &poses,
        STICK_FRAMES,
    )?;
    println!(
        "{:<14} {:<5} {:>5} {:>12} {:>12} {:>11} {:>12} {:>10}",
        "target",
        "hier.",
        "fell",
        "hand err (m)",
        "COG max (mm)",
        "min Fn (N)",
        "min CoP (mm)",
        "slip (mm)"
    );
    for r in &out {
        let (s, c) = (&r.run, &r.run.contact);
        println!(
            "{:<14} {:<5} {:>5} {:>12.3} {:>12.2} {:>11.1} {:>12.1} {:>10.3}",
            r.target_name,
            &s.hierarchy[..4],
            if c.fell { "YES" } else { "no" },
            s.hand_distance_final_m,
            s.cog_error_max_x_m.max(s.cog_error_max_y_m) * 1e3,
            c.min_normal_force_n,
            c.min_cop_margin_m * 1e3,
            c.max_slip_m * 1e3
        );
    }
    let fell = out.iter().filter(|r| r.run.contact.fell).count();
    println!(
        "{fell} of {} runs fell; wrote {}",
        out.len(),
        a.out.display()
    );
    Ok(())
}

#[derive(Args)]
struct PassiveArgs {
    /// Directory for passive.csv and summary.json (created if missing).
    #[arg(long, default_value = "out/passive")]
    out: PathBuf,
    /// Simulated seconds.
    #[arg(long, default_value_t = 3.0, value_parser = controller::rt::input::f64_in(1e-3, 1e4))]
    duration: f64,
    /// Plant step, s.
    #[arg(long, default_value_t = 1e-3, value_parser = controller::rt::input::f64_in(1e-5, 1e-2))]
    dt: f64,
    #[command(flatten)]
    ground: GroundArgs,
}

#[derive(Args)]
struct PaperArgs {
    /// Directory for the CSVs, plots and summary.json (created if missing).
    #[arg(long, default_value = "out/paper-sec5")]
    out: PathBuf,
    /// Simulated seconds per hierarchy.
    #[arg(long, default_value_t = 4.0, value_parser = controller::rt::input::f64_in(1e-3, 1e4))]
    duration: f64,
    /// Right-hand target in world coordinates, m (default: the behavior files' target,
    /// low in front of the robot and beyond its reach).
    #[arg(long, value_parser = parse_point, value_name = "X,Y,Z", allow_hyphen_values = true)]
    target: Option<[f64; 3]>,
    /// Live goal changes of the hand, in order (`reach --tour`).
    #[arg(skip)]
    goals: Goals,
    /// Control period and plant step, s.
    #[arg(long, default_value_t = 1e-3, value_parser = controller::rt::input::f64_in(1e-5, 1e-2))]
    dt: f64,
    #[command(flatten)]
    ground: GroundArgs,
    /// Keep every contact wrench in its cone (the law's contact step); `false` runs the
    /// paper's law as published, which treats the soles as bolted.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set, value_name = "BOOL")]
    cones: bool,
}

/// Live goal changes of the hand: (time s, target).
type Goals = Vec<(f64, [f64; 3])>;

/// "x,y,z" → three finite numbers.
pub fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("'{x}': {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        _ => Err(format!("expected three finite numbers X,Y,Z, got '{s}'")),
    }
}

pub fn run(args: ScenarioArgs) -> Result<()> {
    match args.scenario {
        Scenario::PaperSec5(a) => paper(a),
        Scenario::Passive(a) => passive(a),
        Scenario::Reach(a) => reach(a),
    }
}

/// What one run measured, as written to summary.json.
#[derive(Serialize)]
struct RunSummary {
    hierarchy: String,
    behavior: String,
    cycles: u64,
    simulated_s: f64,
    cog_error_max_x_m: f64,
    cog_error_max_y_m: f64,
    cog_error_final_x_m: f64,
    cog_error_final_y_m: f64,
    hand_distance_start_m: f64,
    hand_distance_final_m: f64,
    /// The largest change of one joint's torque between two cycles after the first 50 ms,
    /// N·m, which joint and when (s).
    max_torque_step_nm: f64,
    max_torque_step_joint: String,
    max_torque_step_at_s: f64,
    /// Per joint, in the model's order.
    max_torque_step_per_joint_nm: Vec<f64>,
    /// The largest step of the torque before the contact step (the levels and the torque
    /// limits only), N·m, and when (s): a step here and not above comes from the contact
    /// step.
    max_hierarchy_step_nm: f64,
    max_hierarchy_step_at_s: f64,
    /// Joints that entered their activation zone: when first, and the closest approach to
    /// the hard limit (m or rad, negative = inside the limit).
    joint_limits_engaged: Vec<Engaged>,
    hard_limit_contacts: u64,
    hard_limit_max_penetration: f64,
    torque_limited_cycles: u64,
    /// Cycles where even the top levels needed more than the efforts: the sum was clipped.
    torque_clipped_cycles: u64,
    /// Cycles with some level not fully feasible, per level name.
    infeasible_cycles: Vec<(String, u64)>,
    #[serde(flatten)]
    contact: ContactSummary,
    support_flags: SupportSummary,
    max_support_drift_m: f64,
    /// Largest angle a sole turned on the floor (about z) from where it started, rad.
    max_sole_turn_rad: f64,
    /// Each sole at the end: its move (x, y, m) and turn (rad, counter-clockwise) from
    /// where it started.
    sole_moved_m: Vec<[f64; 2]>,
    sole_turned_rad: Vec<f64>,
    compute_us_median: f64,
    compute_us_max: f64,
    nan: bool,
}

#[derive(Serialize)]
struct Engaged {
    joint: String,
    first_s: f64,
    lower: f64,
    upper: f64,
    closest_to_limit: f64,
}

/// What the soles and the floor did over a run.
#[derive(Serialize)]
struct ContactSummary {
    /// "floor" (unilateral contact, Coulomb friction) or "anchored" (soles bolted).
    contact_model: &'static str,
    /// The base fell below the fall height or a sole tipped past the fall angle.
    fell: bool,
    /// The simulation became non-finite here (counted as a fall).
    diverged_at_s: Option<f64>,
    /// When it first did, s.
    fell_at_s: Option<f64>,
    /// Largest distance a loaded sole slid over the floor, m.
    max_slip_m: f64,
    /// Largest angle between a sole and the floor, rad.
    max_sole_tilt_rad: f64,
    /// Smallest normal force on a sole in any cycle, N (floor: 0 when a foot lifted off;
    /// anchored: negative when the ground had to pull).
    min_normal_force_n: f64,
    /// Deepest penetration of a sole corner into the floor, m.
    max_penetration_m: f64,
    /// Sole-cycles with the centre of pressure on a sole's edge (floor) or outside it
    /// (anchored).
    cop_outside_cycles: u64,
    /// Smallest distance of a loaded sole's centre of pressure inside its edges, m
    /// (negative: outside).
    min_cop_margin_m: f64,
}

/// The smallest CoP margin of the loaded soles this cycle (+∞ when none is loaded).
fn cop_margin(plant: &Plant) -> f64 {
    plant
        .supports()
        .iter()
        .filter_map(|s| Some(s.sole()?.edge_margin(s.state().cop?)))
        .fold(f64::INFINITY, f64::min)
}

impl ContactSummary {
    /// From the plant's extremes and the smallest CoP margin seen.
    fn of(plant: &Plant, min_cop_margin_m: f64, diverged_at_s: Option<f64>) -> Self {
        let ext = || plant.supports().iter().map(|s| s.extremes());
        let max = |f: &dyn Fn(&plant::SupportExtremes) -> f64| ext().map(f).fold(0.0, f64::max);
        Self {
            contact_model: plant.ground_name(),
            fell: plant.fell_at().is_some() || diverged_at_s.is_some(),
            fell_at_s: plant
                .fell_at()
                .map(|k| k as f64 * plant.dt())
                .or(diverged_at_s),
            diverged_at_s,
            max_slip_m: max(&|e| e.slip),
            max_sole_tilt_rad: max(&|e| e.tilt),
            min_normal_force_n: ext().map(|e| e.normal_force).fold(f64::INFINITY, f64::min),
            max_penetration_m: max(&|e| e.penetration),
            cop_outside_cycles: plant
                .supports()
                .iter()
                .map(|s| s.counters().cop_outside)
                .sum(),
            min_cop_margin_m,
        }
    }
}

#[derive(Serialize, Default)]
struct SupportSummary {
    unilateral_cycles: u64,
    cop_outside_cycles: u64,
    friction_cycles: u64,
}

/// Per-cycle trace kept for the plots.
#[derive(Default)]
struct Trace {
    t: Vec<f64>,
    cog_err: [Vec<f64>; 2],
    hand_dist: Vec<f64>,
    q: Vec<Vec<f64>>,
}

fn paper(a: PaperArgs) -> Result<()> {
    if !(a.duration > 0.0 && a.duration.is_finite()) {
        bail!("--duration must be a positive number of seconds");
    }
    if !(a.dt > 0.0 && a.dt <= 0.01) {
        bail!("--dt must be in (0, 0.01] s");
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output directory {}", a.out.display()))?;
    let model = builtin::humanoid(BaseKind::Floating);
    let mut runs = Vec::new();
    for (tag, order) in [("eq29", PaperOrder::Shared), ("eq31", PaperOrder::CogFirst)] {
        let (summary, trace, target) = run_one(&model, tag, order, &a)?;
        plots(&model, tag, &summary, &trace, target, &a.out)?;
        runs.push((summary, trace));
    }
    compare_plot(&runs, &a.out)?;
    let summaries: Vec<&RunSummary> = runs.iter().map(|(s, _)| s).collect();
    let json = serde_json::to_string_pretty(&summaries)?;
    std::fs::write(a.out.join("summary.json"), json + "\n")?;
    print!("{}", table(&summaries));
    println!("wrote {}", a.out.display());
    for f in [
        "summary.json",
        "eq29.csv",
        "eq31.csv",
        "eq29.png",
        "eq31.png",
        "cog_error.png",
        "eq29_filmstrip.png",
        "eq31_filmstrip.png",
    ] {
        println!("  {}", a.out.join(f).display());
    }
    Ok(())
}

/// The paper behavior set up for one run: the law and what the run reads of it.
struct Run {
    law: WholeBody,
    name: String,
    hand_frame: FrameId,
    target: Vector3<f64>,
    cog: usize,
    jlc: usize,
    /// Each level's primitives, joined by '+'.
    levels: Vec<String>,
}

impl Run {
    fn new(model: &Model, order: PaperOrder, a: &PaperArgs) -> Result<Self> {
        let mut behavior = paper_sec5(model, order)?;
        let h = &mut behavior.hierarchy;
        if !a.cones {
            h.contact = None;
        }
        let hand = h
            .find("hand")
            .context("the paper behavior has a 'hand' primitive")?;
        let cog = h
            .find("cog")
            .context("the paper behavior has a 'cog' primitive")?;
        let jlc = h
            .find("jlc")
            .context("the paper behavior has a 'jlc' primitive")?;
        if let Some(t) = &a.target {
            h.primitives[hand].goal.copy_from_slice(t);
        }
        let hand_frame = match h.primitives[hand].kind {
            PrimitiveKind::FramePosition { frame } => frame,
            _ => bail!("the 'hand' primitive is not a frame position"),
        };
        let target = Vector3::from_column_slice(&h.primitives[hand].goal);
        let levels = h
            .levels
            .iter()
            .map(|l| {
                l.iter()
                    .map(|&p| h.primitives[p].name.as_str())
                    .collect::<Vec<_>>()
                    .join("+")
            })
            .collect();
        let name = behavior.name.clone();
        Ok(Run {
            law: WholeBody::new(model, behavior, a.dt),
            name,
            hand_frame,
            target,
            cog,
            jlc,
            levels,
        })
    }

    /// The per-cycle CSV's header: time, COG error, hand, each level's rank, q, τ, the
    /// plant's flags and the contact step (when on).
    fn header(&self, model: &Model) -> Result<String> {
        let mut header = String::from(
            "t_s,cog_err_x_m,cog_err_y_m,hand_x_m,hand_y_m,hand_z_m,hand_dist_m,jlc_rows",
        );
        for l in &self.levels {
            write!(header, ",rank_{l}")?;
        }
        for j in &model.joint_names {
            write!(header, ",q_{j}_rad")?;
        }
        for j in &model.joint_names {
            write!(header, ",tau_{j}_Nm")?;
        }
        header.push_str(",support_flags,hard_stops,compute_us");
        if self.law.hierarchy().contact.is_some() {
            header.push_str(
                ",contact_internal,contact_infeasible,contact_min_normal_n,contact_min_cop_m",
            );
            for l in &self.levels {
                write!(header, ",contact_scale_{l}")?;
            }
        }
        Ok(header)
    }
}

/// What a run gathers cycle by cycle for its summary and plots.
struct Tally {
    trace: Trace,
    first_engaged: Vec<f64>,
    closest: Vec<f64>,
    infeasible: Vec<u64>,
    compute: Vec<f64>,
    cog_max: [f64; 2],
    nan: bool,
    limited: u64,
    clipped: u64,
    hand_start: f64,
    cog_final: [f64; 2],
    hand_final: f64,
    min_cop: f64,
    diverged: Option<f64>,
    tau_prev: Vec<f64>,
    step_max: Vec<f64>,
    /// The largest torque step after 50 ms: size, joint, time.
    step_at: (f64, usize, f64),
    /// The same before the contact step: the last such torque, the largest step and when.
    law_prev: Vec<f64>,
    law_step: (f64, f64),
}

impl Tally {
    fn new(na: usize, levels: usize, cycles: u64) -> Self {
        Tally {
            trace: Trace::default(),
            first_engaged: vec![f64::NAN; na],
            closest: vec![f64::INFINITY; na],
            infeasible: vec![0; levels],
            compute: Vec::with_capacity(cycles as usize),
            cog_max: [0.0; 2],
            nan: false,
            limited: 0,
            clipped: 0,
            hand_start: f64::NAN,
            cog_final: [0.0; 2],
            hand_final: 0.0,
            min_cop: f64::INFINITY,
            diverged: None,
            tau_prev: vec![0.0; na],
            step_max: vec![0.0; na],
            step_at: (0.0, 0, 0.0),
            law_prev: vec![0.0; na],
            law_step: (0.0, 0.0),
        }
    }

    /// Each joint's torque change since the last cycle, counted from 50 ms on; `law`: the
    /// torque before the contact step.
    fn torque_step(&mut self, t: f64, tau: &[f64], law: &[f64]) {
        if t >= 0.05 {
            let d = law
                .iter()
                .zip(&self.law_prev)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            if d > self.law_step.0 {
                self.law_step = (d, t);
            }
            for (j, (a, b)) in tau.iter().zip(&self.tau_prev).enumerate() {
                let d = (a - b).abs();
                self.step_max[j] = self.step_max[j].max(d);
                if d > self.step_at.0 {
                    self.step_at = (d, j, t);
                }
            }
        }
        self.tau_prev.copy_from_slice(tau);
        self.law_prev.copy_from_slice(law);
    }

    /// The law's view this cycle: COG error and hand distance (first, largest, last), the
    /// levels' feasibility, torque limits, joint limits engaged and their closest approach.
    #[allow(clippy::too_many_arguments)]
    fn observe(
        &mut self,
        model: &Model,
        run: &Run,
        k: u64,
        t: f64,
        q: &DVector<f64>,
        cog_err: [f64; 2],
        dist: f64,
    ) {
        let h = run.law.hierarchy();
        if k == 0 {
            self.hand_start = dist;
        }
        for (m, e) in self.cog_max.iter_mut().zip(cog_err) {
            *m = m.max(e.abs());
        }
        self.cog_final = cog_err;
        self.hand_final = dist;
        for (l, r) in h.reports.iter().enumerate() {
            self.infeasible[l] += r.infeasible as u64;
        }
        self.limited += (h.saturation.joints_over > 0) as u64;
        self.clipped += h.saturation.clipped as u64;
        let jlc = &h.primitives[run.jlc];
        let base_q = model.nq - model.joint_names.len();
        for j in 0..model.joint_names.len() {
            if jlc.active(j) && self.first_engaged[j].is_nan() {
                self.first_engaged[j] = t;
            }
            let l = model.limits[j];
            let x = q[base_q + j];
            self.closest[j] = self.closest[j].min(x - l.lower).min(l.upper - x);
        }
    }

    fn summary(mut self, model: &Model, tag: &str, run: Run, plant: &Plant) -> RunSummary {
        let counters = plant.joint_counters();
        let mut supports = SupportSummary::default();
        for s in plant.supports() {
            let c = s.counters();
            supports.unilateral_cycles += c.unilateral;
            supports.cop_outside_cycles += c.cop_outside;
            supports.friction_cycles += c.friction;
        }
        self.compute.sort_by(f64::total_cmp);
        let first = &self.first_engaged;
        let engaged = (0..model.joint_names.len())
            .filter(|&j| !first[j].is_nan())
            .map(|j| Engaged {
                joint: model.joint_names[j].clone(),
                first_s: first[j],
                lower: model.limits[j].lower,
                upper: model.limits[j].upper,
                closest_to_limit: self.closest[j],
            })
            .collect();
        let compute = &self.compute;
        RunSummary {
            hierarchy: tag.to_string(),
            behavior: run.name,
            cycles: plant.cycle(),
            simulated_s: plant.time(),
            cog_error_max_x_m: self.cog_max[0],
            cog_error_max_y_m: self.cog_max[1],
            cog_error_final_x_m: self.cog_final[0],
            cog_error_final_y_m: self.cog_final[1],
            hand_distance_start_m: self.hand_start,
            hand_distance_final_m: self.hand_final,
            max_torque_step_nm: self.step_at.0,
            max_torque_step_joint: model.joint_names[self.step_at.1].clone(),
            max_torque_step_at_s: self.step_at.2,
            max_torque_step_per_joint_nm: self.step_max,
            max_hierarchy_step_nm: self.law_step.0,
            max_hierarchy_step_at_s: self.law_step.1,
            joint_limits_engaged: engaged,
            contact: ContactSummary::of(plant, self.min_cop, self.diverged),
            hard_limit_contacts: counters.total_hard_stops(),
            hard_limit_max_penetration: counters.max_overshoot.iter().copied().fold(0.0, f64::max),
            torque_limited_cycles: self.limited,
            torque_clipped_cycles: self.clipped,
            infeasible_cycles: run.levels.into_iter().zip(self.infeasible).collect(),
            support_flags: supports,
            max_support_drift_m: plant.max_support_drift(),
            max_sole_turn_rad: plant.max_support_turn(),
            sole_moved_m: plant
                .supports()
                .iter()
                .map(|s| [s.state().moved[0], s.state().moved[1]])
                .collect(),
            sole_turned_rad: plant.supports().iter().map(|s| s.state().turn).collect(),
            compute_us_median: compute.get(compute.len() / 2).copied().unwrap_or(0.0),
            compute_us_max: compute.last().copied().unwrap_or(0.0),
            nan: self.nan,
        }
    }
}

/// One CSV row, after the plant's step (its flags and hard stops are this cycle's).
#[allow(clippy::too_many_arguments)]
fn csv_row(
    row: &mut String,
    run: &Run,
    plant: &Plant,
    t: f64,
    q: &DVector<f64>,
    tau: &[f64],
    cog_err: [f64; 2],
    hand: Vector3<f64>,
    dist: f64,
    compute_us: f64,
) -> std::fmt::Result {
    let h = run.law.hierarchy();
    let na = tau.len();
    let base_q = q.len() - na;
    row.clear();
    write!(
        row,
        "{t:.4},{:.6e},{:.6e},{:.6},{:.6},{:.6},{:.6},{}",
        cog_err[0], cog_err[1], hand.x, hand.y, hand.z, dist, h.reports[0].rows
    )?;
    for r in &h.reports {
        write!(row, ",{}", r.rank)?;
    }
    for j in 0..na {
        write!(row, ",{:.6}", q[base_q + j])?;
    }
    for x in tau {
        write!(row, ",{x:.4}")?;
    }
    write!(
        row,
        ",{},{},{:.1}",
        plant.any_support_flag() as u8,
        plant.joint_counters().total_hard_stops(),
        compute_us
    )?;
    if let Some(c) = &h.contact {
        let r = &c.report;
        let fz = r
            .soles
            .iter()
            .map(|s| s.normal)
            .fold(f64::INFINITY, f64::min);
        let cop = r
            .soles
            .iter()
            .map(|s| s.cop_margin)
            .fold(f64::INFINITY, f64::min);
        write!(
            row,
            ",{},{},{fz:.2},{cop:.4}",
            r.internal as u8, r.infeasible as u8
        )?;
        for s in &r.scale[1..=run.levels.len()] {
            write!(row, ",{s:.4}")?;
        }
    }
    Ok(())
}

/// One hierarchy of the paper scenario in lockstep with the plant: set up, the CSV header,
/// then each cycle the law, the tally, the plant's step and the CSV row; the summary.
fn run_one(
    model: &Model,
    tag: &str,
    order: PaperOrder,
    a: &PaperArgs,
) -> Result<(RunSummary, Trace, Vector3<f64>)> {
    let mut run = Run::new(model, order, a)?;
    let mut plant = standing_plant(model, a.dt, &a.ground)?;
    let na = model.joint_names.len();
    let mut data = Data::new(model);
    let mut tau = vec![0.0; na];
    let mut q = DVector::zeros(model.nq);
    let mut v = DVector::zeros(model.nv);
    let cycles = (a.duration / a.dt).round() as u64;
    let csv_path = a.out.join(format!("{tag}.csv"));
    let mut csv = std::io::BufWriter::new(
        std::fs::File::create(&csv_path)
            .with_context(|| format!("cannot write {}", csv_path.display()))?,
    );
    writeln!(csv, "{}", run.header(model)?)?;
    let mut tally = Tally::new(na, run.levels.len(), cycles);
    let mut row = String::new();
    let stride = ((0.01 / a.dt).round() as usize).max(1);
    let progress = (cycles / 10).max(1);
    let mut goals = a.goals.iter().peekable();
    for k in 0..cycles {
        if let Some((_, g)) = goals.next_if(|(at, _)| k as f64 * a.dt >= *at - 0.5 * a.dt) {
            let mut change = Change::Goal {
                primitive: "hand".into(),
                goal: g.to_vec(),
            };
            run.law.apply(model, &mut change).with_context(|| {
                format!("{tag}: the hand's goal change at {:.3} s", k as f64 * a.dt)
            })?;
            run.target = Vector3::from_column_slice(g);
        }
        q.copy_from_slice(plant.measured_q());
        v.copy_from_slice(plant.measured_v());
        let t0 = Instant::now();
        let ok = run.law.update(model, &mut data, &q, &v, &mut tau);
        tally.compute.push(t0.elapsed().as_secs_f64() * 1e6);
        if let Err(e) = ok {
            tally.nan = true;
            eprintln!("{tag}: cycle {k}: {e}; the run stops here");
            break;
        }
        let t = plant.time();
        let law = run.law.hierarchy().before_contact.as_slice();
        tally.torque_step(t, &tau, law);
        let cog_goal = &run.law.hierarchy().primitives[run.cog].goal;
        let cog_err = [cog_goal[0] - data.com[0], cog_goal[1] - data.com[1]];
        let hand = kinematics::frame_placement(model, &data, run.hand_frame).trans;
        let dist = (run.target - hand).norm();
        tally.observe(model, &run, k, t, &q, cog_err, dist);
        if k % stride as u64 == 0 {
            let trace = &mut tally.trace;
            trace.t.push(t);
            trace.cog_err[0].push(cog_err[0]);
            trace.cog_err[1].push(cog_err[1]);
            trace.hand_dist.push(dist);
            trace.q.push(q.as_slice().to_vec());
        }
        if let Err(e) = plant.step(&tau) {
            eprintln!("\n{tag}: {e}; counted as a fall");
            tally.diverged = Some(t);
            break;
        }
        tally.min_cop = tally.min_cop.min(cop_margin(&plant));
        let compute_us = tally.compute[tally.compute.len() - 1];
        csv_row(
            &mut row, &run, &plant, t, &q, &tau, cog_err, hand, dist, compute_us,
        )?;
        writeln!(csv, "{row}")?;
        if (k + 1) % progress == 0 {
            eprint!(
                "\r{tag}: t = {:5.2} s of {:.2} s, COG error ({:+.2}, {:+.2}) mm, hand {:.3} m from target   ",
                plant.time(),
                a.duration,
                cog_err[0] * 1e3,
                cog_err[1] * 1e3,
                dist
            );
        }
    }
    eprintln!();
    csv.flush()?;
    let (target, trace) = (run.target, std::mem::take(&mut tally.trace));
    Ok((tally.summary(model, tag, run, &plant), trace, target))
}

/// The plant of `ground` at step `dt`, the humanoid at rest in its stance on the floor.
/// The (q, v) the law saw, cycle by cycle, running `order` on the built-in humanoid on the
/// floor at 1 kHz for `seconds` (the paper's target): a workload for benchmarks.
pub fn recorded_states(
    model: &Model,
    order: PaperOrder,
    seconds: f64,
) -> Result<Vec<(Vec<f64>, Vec<f64>)>> {
    let dt = 1e-3;
    let mut law = WholeBody::new(model, paper_sec5(model, order)?, dt);
    let mut plant = standing_plant(model, dt, &GroundArgs::default())?;
    let mut data = Data::new(model);
    let mut tau = vec![0.0; model.joint_names.len()];
    let mut states = Vec::new();
    for _ in 0..(seconds / dt).round() as usize {
        let q = DVector::from_column_slice(plant.measured_q());
        let v = DVector::from_column_slice(plant.measured_v());
        law.update(model, &mut data, &q, &v, &mut tau)?;
        states.push((q.as_slice().to_vec(), v.as_slice().to_vec()));
        plant.step(&tau)?;
    }
    Ok(states)
}

pub(crate) fn standing_plant(model: &Model, dt: f64, ground: &GroundArgs) -> Result<Plant> {
    let config = ground.apply(PlantConfig {
        dt,
        ..PlantConfig::default()
    });
    let mut plant = Plant::new(model, config).context("building the plant")?;
    let mut q0 = builtin::humanoid_stance(model);
    plant.place_on_floor(&mut q0)?;
    plant
        .reset(&q0, &vec![0.0; model.nv])
        .context("starting from the stance")?;
    Ok(plant)
}

/// What `wbc scenario passive` measured.
#[derive(Serialize)]
struct PassiveSummary {
    hierarchy: &'static str,
    cycles: u64,
    simulated_s: f64,
    base_height_start_m: f64,
    base_height_final_m: f64,
    #[serde(flatten)]
    contact: ContactSummary,
}

fn passive(a: PassiveArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output directory {}", a.out.display()))?;
    let model = builtin::humanoid(BaseKind::Floating);
    let mut plant = standing_plant(&model, a.dt, &a.ground)?;
    let tau = vec![0.0; plant.na()];
    let cycles = (a.duration / a.dt).round() as u64;
    let csv_path = a.out.join("passive.csv");
    let mut csv = std::io::BufWriter::new(
        std::fs::File::create(&csv_path)
            .with_context(|| format!("cannot write {}", csv_path.display()))?,
    );
    writeln!(csv, "t_s,base_z_m,fallen")?;
    let z0 = plant.q()[2];
    let progress = (cycles / 10).max(1);
    let mut min_cop = f64::INFINITY;
    for k in 0..cycles {
        plant.step(&tau)?;
        min_cop = min_cop.min(cop_margin(&plant));
        writeln!(
            csv,
            "{:.4},{:.6},{}",
            plant.time(),
            plant.q()[2],
            plant.fallen() as u8
        )?;
        if (k + 1) % progress == 0 {
            eprint!(
                "\rpassive: t = {:5.2} s of {:.2} s, base at {:.3} m   ",
                plant.time(),
                a.duration,
                plant.q()[2]
            );
        }
    }
    eprintln!();
    csv.flush()?;
    let summary = PassiveSummary {
        hierarchy: "passive",
        cycles: plant.cycle(),
        simulated_s: plant.time(),
        base_height_start_m: z0,
        base_height_final_m: plant.q()[2],
        contact: ContactSummary::of(&plant, min_cop, None),
    };
    let json = serde_json::to_string_pretty(&[&summary])?;
    std::fs::write(a.out.join("summary.json"), json + "\n")?;
    let c = &summary.contact;
    println!(
        "passive, soles on the {} model: base {:.3} m -> {:.3} m, fell: {}{}",
        c.contact_model,
        z0,
        summary.base_height_final_m,
        c.fell,
        c.fell_at_s
            .map_or(String::new(), |t| format!(" (at {t:.3} s)"))
    );
    println!("wrote {}", a.out.display());
    Ok(())
}

fn plots(
    model: &Model,
    tag: &str,
    s: &RunSummary,
    tr: &Trace,
    target: Vector3<f64>,
    out: &Path,
) -> Result<()> {
    let title = match tag {
        "eq29" => "Eq. 29: COG and hand share a level",
        _ => "Eq. 31: COG above the hand",
    };
    let mut fig = Figure::new(title, "time (s)");
    let mm = |x: &[f64]| x.iter().map(|v| v * 1e3).collect::<Vec<_>>();
    fig.panel("COG error", "mm")
        .line("x", &tr.t, &mm(&tr.cog_err[0]))
        .line("y", &tr.t, &mm(&tr.cog_err[1]));
    fig.panel("right hand distance to target", "m")
        .line("distance", &tr.t, &tr.hand_dist);
    let base_q = model.nq - model.joint_names.len();
    for e in &s.joint_limits_engaged {
        let Some(j) = model.joint_index(&e.joint) else {
            continue;
        };
        let x: Vec<f64> = tr.q.iter().map(|q| q[base_q + j]).collect();
        fig.panel(
            format!("{} (engaged at {:.2} s)", e.joint, e.first_s),
            "rad",
        )
        .line(e.joint.as_str(), &tr.t, &x)
        .reference("lower limit", e.lower)
        .reference("upper limit", e.upper);
    }
    fig.save_png(&out.join(format!("{tag}.png")))?;
    let n = tr.t.len();
    let picks: Vec<usize> = (0..5).map(|i| i * (n.max(1) - 1) / 4).collect();
    let poses: Vec<Pose> = picks
        .iter()
        .filter(|&&i| i < n)
        .map(|&i| Pose {
            q: &tr.q[i],
            label: format!("t = {:.2} s", tr.t[i]),
            target: Some(target),
        })
        .collect();
    filmstrip(
        &out.join(format!("{tag}_filmstrip.png")),
        title,
        model,
        &poses,
        STICK_FRAMES,
    )
}

fn compare_plot(runs: &[(RunSummary, Trace)], out: &Path) -> Result<()> {
    let mut fig = Figure::new(
        "COG error: shared level (Eq. 29) vs COG first (Eq. 31)",
        "time (s)",
    );
    for axis in 0..2 {
        let p = fig.panel(format!("COG error {}", ["x", "y"][axis]), "mm");
        for (s, tr) in runs {
            let y: Vec<f64> = tr.cog_err[axis].iter().map(|v| v * 1e3).collect();
            p.line(s.hierarchy.as_str(), &tr.t, &y);
        }
    }
    let p = fig.panel("right hand distance to target", "m");
    for (s, tr) in runs {
        p.line(s.hierarchy.as_str(), &tr.t, &tr.hand_dist);
    }
    fig.save_png(&out.join("cog_error.png"))
}

fn table(runs: &[&RunSummary]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{:<44} {:>14} {:>14}",
        "", runs[0].hierarchy, runs[1].hierarchy
    );
    let row = |t: &mut String, name: &str, f: &dyn Fn(&RunSummary) -> String| {
        let _ = writeln!(t, "{:<44} {:>14} {:>14}", name, f(runs[0]), f(runs[1]));
    };
    row(&mut t, "COG error max x (mm)", &|s| {
        format!("{:.3}", s.cog_error_max_x_m * 1e3)
    });
    row(&mut t, "COG error max y (mm)", &|s| {
        format!("{:.3}", s.cog_error_max_y_m * 1e3)
    });
    row(&mut t, "COG error final x (mm)", &|s| {
        format!("{:.3}", s.cog_error_final_x_m * 1e3)
    });
    row(&mut t, "COG error final y (mm)", &|s| {
        format!("{:.3}", s.cog_error_final_y_m * 1e3)
    });
    row(&mut t, "hand distance to target, start (m)", &|s| {
        format!("{:.3}", s.hand_distance_start_m)
    });
    row(&mut t, "hand distance to target, final (m)", &|s| {
        format!("{:.3}", s.hand_distance_final_m)
    });
    row(&mut t, "hard-limit contacts (cycles)", &|s| {
        s.hard_limit_contacts.to_string()
    });
    row(&mut t, "largest hard-limit penetration", &|s| {
        format!("{:.2e}", s.hard_limit_max_penetration)
    });
    row(&mut t, "contact model", &|s| {
        s.contact.contact_model.to_string()
    });
    row(&mut t, "fell (at s)", &|s| match s.contact.fell_at_s {
        Some(t) => format!("yes ({t:.2})"),
        None => "no".into(),
    });
    row(&mut t, "max sole slip (mm) / tilt (rad)", &|s| {
        format!(
            "{:.3}/{:.3}",
            s.contact.max_slip_m * 1e3,
            s.contact.max_sole_tilt_rad
        )
    });
    row(&mut t, "min normal force (N)", &|s| {
        format!("{:.1}", s.contact.min_normal_force_n)
    });
    row(&mut t, "support flags: unilateral/CoP/friction", &|s| {
        let f = &s.support_flags;
        format!(
            "{}/{}/{}",
            f.unilateral_cycles, f.cop_outside_cycles, f.friction_cycles
        )
    });
    row(&mut t, "torque-limited / clipped cycles", &|s| {
        format!("{}/{}", s.torque_limited_cycles, s.torque_clipped_cycles)
    });
    row(&mut t, "compute median / max (µs)", &|s| {
        format!("{:.0}/{:.0}", s.compute_us_median, s.compute_us_max)
    });
    for r in runs {
        let _ = writeln!(t, "{}: joint limits engaged", r.hierarchy);
        if r.joint_limits_engaged.is_empty() {
            let _ = writeln!(t, "    none");
        }
        for e in &r.joint_limits_engaged {
            let _ = writeln!(
                t,
                "    {:<18} at {:5.2} s, closest to a hard limit {:.3}",
                e.joint, e.first_s, e.closest_to_limit
            );
        }
        for (l, n) in &r.infeasible_cycles {
            if *n > 0 {
                let _ = writeln!(t, "    level {l}: not fully feasible in {n} cycles");
            }
        }
    }
    t
}
