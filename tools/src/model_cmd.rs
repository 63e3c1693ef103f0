//! `wbc model info | dynamics | bench`.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use controller::model::{
    builtin, cholesky, com, configuration, dynamics, kinematics, BaseKind, ComConvention, Data,
    JointKind, Model,
};
use serde_json::{json, Value};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct ModelArgs {
    #[command(subcommand)]
    command: ModelCommand,
}

/// Which robot: a URDF file, or the built-in 24-DOF humanoid.
#[derive(Args, Clone)]
pub struct RobotArgs {
    /// URDF file to load (default: the built-in 24-DOF humanoid).
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// Give the robot a floating base (Pinocchio's free-flyer: q = [p, quat xyzw, joints]).
    #[arg(long)]
    floating: bool,
    /// Which links the centre of mass counts on a fixed base (a floating base counts all):
    /// whole-robot, the links welded to the world too (the controller's COG); or
    /// moving-bodies, only the links that move, as Pinocchio's centerOfMass.
    #[arg(long, value_enum, default_value_t = Com::WholeRobot, value_name = "WHICH")]
    com: Com,
}

/// [`ComConvention`] on the command line.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Com {
    WholeRobot,
    MovingBodies,
}

impl RobotArgs {
    pub fn load(&self) -> Result<Model> {
        let base = if self.floating {
            BaseKind::Floating
        } else {
            BaseKind::Fixed
        };
        let mut model = match &self.urdf {
            Some(p) => Model::from_urdf_file(p, base)
                .with_context(|| format!("loading {}", p.display()))?,
            None => builtin::humanoid(base),
        };
        for w in &model.warnings {
            eprintln!("warning: {w}");
        }
        model.com_convention = match self.com {
            Com::WholeRobot => ComConvention::WholeRobot,
            Com::MovingBodies => ComConvention::MovingBodies,
        };
        Ok(model)
    }
}

/// The `--com` value that names the model's COM convention.
fn com_name(model: &Model) -> &'static str {
    match model.com_convention {
        ComConvention::WholeRobot => "whole-robot",
        ComConvention::MovingBodies => "moving-bodies",
    }
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Degrees of freedom, joints with limits in coordinate order, links, mass, height, frames.
    Info {
        #[command(flatten)]
        robot: RobotArgs,
    },
    /// One JSON object with A(q), h, g, RNEA, COM and its Jacobian, and frame placements and
    /// Jacobians (LOCAL_WORLD_ALIGNED) at the given state: an oracle to diff against another library.
    Dynamics {
        #[command(flatten)]
        robot: RobotArgs,
        /// Configuration, comma-separated (nq values; default: neutral).
        #[arg(long, allow_hyphen_values = true)]
        q: Option<String>,
        /// Velocity, comma-separated (nv values; default: zero).
        #[arg(long, allow_hyphen_values = true)]
        v: Option<String>,
        /// Acceleration, comma-separated (nv values); adds `rnea` to the output.
        #[arg(long, allow_hyphen_values = true)]
        a: Option<String>,
        /// Frames to report, comma-separated names.
        #[arg(long, value_delimiter = ',')]
        frames: Vec<String>,
    },
    /// Nanoseconds per call of every algorithm on random states (median of repetitions),
    /// with Pinocchio's figures beside ours when its benchmark output is given.
    Bench {
        #[command(flatten)]
        robot: RobotArgs,
        /// Frame whose Jacobian is timed (default: the last frame of the model).
        #[arg(long)]
        frame: Option<String>,
        /// Calls per repetition, each on its own random sample.
        #[arg(long, default_value_t = 10_000,
              value_parser = controller::rt::input::usize_in(1, 100_000_000))]
        calls: usize,
        /// Timed repetitions (after one warm-up); the median is reported.
        #[arg(long, default_value_t = 7, value_parser = controller::rt::input::usize_in(1, 1000))]
        reps: usize,
        /// Output of Pinocchio's pin_bench for the same model (RESULT lines), for ratios.
        #[arg(long, value_name = "FILE")]
        pinocchio: Option<PathBuf>,
    },
}

pub fn run(args: ModelArgs) -> Result<()> {
    match args.command {
        ModelCommand::Info { robot } => info(&robot.load()?),
        ModelCommand::Dynamics {
            robot,
            q,
            v,
            a,
            frames,
        } => {
            let model = robot.load()?;
            let out = dynamics_json(&model, q.as_deref(), v.as_deref(), a.as_deref(), &frames)?;
            println!("{}", serde_json::to_string_pretty(&out)?);
            Ok(())
        }
        ModelCommand::Bench {
            robot,
            frame,
            calls,
            reps,
            pinocchio,
        } => bench(
            &robot.load()?,
            frame.as_deref(),
            calls.max(1),
            reps.max(1),
            pinocchio,
        ),
    }
}

fn info(model: &Model) -> Result<()> {
    println!("robot      {}", model.name);
    println!(
        "base       {}",
        if model.is_floating() {
            "floating (free-flyer)"
        } else {
            "fixed"
        }
    );
    println!(
        "dof        nq = {}, nv = {}, actuated joints = {}",
        model.nq,
        model.nv,
        model.joint_names.len()
    );
    println!("mass       {:.3} kg", model.total_mass);
    let mut data = Data::new(model);
    let q = configuration::neutral(model);
    kinematics::forward_kinematics(model, &mut data, &q);
    let z: Vec<f64> = (0..model.frames.len())
        .map(|f| kinematics::frame_placement(model, &data, f).trans.z)
        .collect();
    let (lo, hi) = z
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    println!(
        "height     {:.3} m (vertical extent of the frames at q = neutral)",
        hi - lo
    );
    let c = com::center_of_mass(model, &mut data, &q);
    println!(
        "com        [{:.4}, {:.4}, {:.4}] m at q = neutral ({})",
        c.x,
        c.y,
        c.z,
        com_name(model)
    );
    println!("\njoints (coordinate order; limits in rad or m, rad/s or m/s, N·m or N)");
    println!(
        "  {:>3}  {:<22} {:>9} {:>9} {:>9} {:>9}",
        "#", "name", "lower", "upper", "velocity", "effort"
    );
    for (j, (name, l)) in model.joint_names.iter().zip(&model.limits).enumerate() {
        println!(
            "  {:>3}  {:<22} {:>9.3} {:>9.3} {:>9.3} {:>9.1}",
            j, name, l.lower, l.upper, l.velocity, l.effort
        );
    }
    println!("\nbodies (moving links, fixed children merged)");
    for (i, b) in model.bodies.iter().enumerate() {
        let kind = match b.joint {
            JointKind::Fixed => "fixed root",
            JointKind::FreeFlyer => "free-flyer",
            JointKind::Revolute { .. } => "revolute",
            JointKind::Prismatic { .. } => "prismatic",
        };
        println!(
            "  {:>3}  {:<22} {:<11} {:>8.3} kg",
            i, b.name, kind, b.inertia.mass
        );
    }
    println!("\nframes (link frames; position at q = neutral)");
    for f in 0..model.frames.len() {
        let p = kinematics::frame_placement(model, &data, f).trans;
        let fr = &model.frames[f];
        println!(
            "  {:<22} on {:<18} [{:>7.3}, {:>7.3}, {:>7.3}]",
            fr.name, model.bodies[fr.body].name, p.x, p.y, p.z
        );
    }
    Ok(())
}

fn parse_list(what: &str, s: Option<&str>, default: Vec<f64>) -> Result<Vec<f64>> {
    let Some(s) = s else { return Ok(default) };
    s.split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .with_context(|| format!("--{what}: '{}' is not a number", x.trim()))
        })
        .collect()
}

fn matrix_rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn dynamics_json(
    model: &Model,
    q: Option<&str>,
    v: Option<&str>,
    a: Option<&str>,
    frames: &[String],
) -> Result<Value> {
    let nv = model.nv;
    let q = parse_list("q", q, configuration::neutral(model))?;
    let v = parse_list("v", v, vec![0.0; nv])?;
    configuration::check_configuration(model, &q).context("--q")?;
    configuration::check_vector("v", &v, nv).context("--v")?;
    let a = match a {
        Some(s) => {
            let a = parse_list("a", Some(s), vec![])?;
            configuration::check_vector("a", &a, nv).context("--a")?;
            Some(a)
        }
        None => None,
    };
    let ids: Vec<usize> = frames
        .iter()
        .map(|f| match model.frame_id(f) {
            Some(i) => Ok(i),
            None => bail!("--frames: no frame named '{f}' (see `wbc model info`)"),
        })
        .collect::<Result<_>>()?;

    let mut data = Data::new(model);
    let rnea = a
        .as_ref()
        .map(|a| dynamics::rnea(model, &mut data, &q, &v, a).to_vec());
    dynamics::compute_all_terms(model, &mut data, &q, &v);
    let mut out = json!({
        "robot": model.name,
        "floating": model.is_floating(),
        "nq": model.nq,
        "nv": nv,
        "joint_names": model.joint_names,
        "q": q,
        "v": v,
        "mass_matrix": matrix_rows(&data.mass_matrix),
        "nonlinear_effects": data.nle.as_slice(),
        "gravity": data.gravity.as_slice(),
        "total_mass": model.total_mass,
        "com_convention": com_name(model),
        "com": data.com.as_slice(),
        "com_velocity": data.com_velocity.as_slice(),
        "com_drift": data.com_drift.as_slice(),
        "com_jacobian": data.com_jacobian.row_iter().map(|r| r.iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
    });
    if let (Some(a), Some(r)) = (a, rnea) {
        out["a"] = json!(a);
        out["rnea"] = json!(r);
    }
    let mut jac = nalgebra::DMatrix::zeros(6, nv);
    let mut fr = serde_json::Map::new();
    for (name, &id) in frames.iter().zip(&ids) {
        let x = kinematics::frame_placement(model, &data, id);
        kinematics::frame_jacobian(model, &data, id, jac.view_mut((0, 0), (6, nv)));
        let d = kinematics::frame_drift(model, &data, id);
        fr.insert(
            name.clone(),
            json!({
                "position": x.trans.as_slice(),
                "rotation": (0..3).map(|r| (0..3).map(|c| x.rot[(r, c)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                "jacobian": matrix_rows(&jac),
                "drift": d.lin.iter().chain(d.ang.iter()).copied().collect::<Vec<_>>(),
            }),
        );
    }
    out["frames"] = Value::Object(fr);
    Ok(out)
}

/// Random states for the benchmark (deterministic: seeded SplitMix64).
struct Samples {
    q: Vec<Vec<f64>>,
    v: Vec<Vec<f64>>,
    a: Vec<Vec<f64>>,
}

fn samples(model: &Model, n: usize) -> Samples {
    let mut rng = configuration::SplitMix64::new(0x5EED);
    let mut uniform = move || rng.uniform();
    let mut q = Vec::with_capacity(n);
    let mut v = Vec::with_capacity(n);
    let mut a = Vec::with_capacity(n);
    for _ in 0..n {
        q.push(configuration::random_configuration(model, &mut uniform));
        v.push((0..model.nv).map(|_| 2.0 * uniform() - 1.0).collect());
        a.push((0..model.nv).map(|_| 2.0 * uniform() - 1.0).collect());
    }
    Samples { q, v, a }
}

/// Median ns per call over `reps` repetitions of `calls` calls (one untimed warm-up),
/// each call on its own sample, as Pinocchio's pin_bench does.
fn time(calls: usize, reps: usize, mut f: impl FnMut(usize)) -> f64 {
    for i in 0..calls {
        f(i);
    }
    let mut per_call: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            for i in 0..calls {
                f(i);
            }
            t.elapsed().as_nanos() as f64 / calls as f64
        })
        .collect();
    per_call.sort_by(f64::total_cmp);
    let n = per_call.len();
    if n.is_multiple_of(2) {
        0.5 * (per_call[n / 2 - 1] + per_call[n / 2])
    } else {
        per_call[n / 2]
    }
}

/// Pinocchio's `RESULT tag variant algorithm median_ns=...` lines: algorithm → median ns.
pub fn read_pinocchio(path: &PathBuf) -> Result<Vec<(String, f64)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for line in text.lines().filter(|l| l.starts_with("RESULT")) {
        let cols: Vec<&str> = line.split('\t').collect();
        if cols.len() < 5 {
            continue;
        }
        let median = cols[4]
            .trim()
            .trim_start_matches("median_ns=")
            .trim()
            .parse::<f64>();
        if let Ok(m) = median {
            out.push((cols[3].trim().to_string(), m));
        }
    }
    if out.is_empty() {
        bail!(
            "{}: no RESULT lines (is it pin_bench output?)",
            path.display()
        );
    }
    Ok(out)
}

fn bench(
    model: &Model,
    frame: Option<&str>,
    calls: usize,
    reps: usize,
    pin: Option<PathBuf>,
) -> Result<()> {
    let fid = match frame {
        Some(f) => model
            .frame_id(f)
            .with_context(|| format!("--frame: no frame named '{f}'"))?,
        None => model.frames.len() - 1,
    };
    let pin = pin.as_ref().map(read_pinocchio).transpose()?;
    let s = samples(model, calls);
    let nv = model.nv;
    let mut d = Data::new(model);
    let mut jac = nalgebra::DMatrix::zeros(6, nv);
    let mut x = vec![0.0; nv];
    println!(
        "{} ({} base), nq = {}, nv = {}, frame '{}'; ns per call, median of {} x {} calls",
        model.name,
        if model.is_floating() {
            "floating"
        } else {
            "fixed"
        },
        model.nq,
        nv,
        model.frames[fid].name,
        reps,
        calls
    );
    // (our algorithm, Pinocchio's benchmark row it compares with, ns)
    let mut rows: Vec<(&str, &str, f64)> = Vec::new();
    let mut add =
        |name: &'static str, pin_name: &'static str, ns: f64| rows.push((name, pin_name, ns));
    add(
        "forward_kinematics",
        "forwardKinematics(q)",
        time(calls, reps, |i| {
            kinematics::forward_kinematics(model, &mut d, black_box(&s.q[i]));
        }),
    );
    add(
        "rnea",
        "rnea(q,v,a)",
        time(calls, reps, |i| {
            black_box(dynamics::rnea(model, &mut d, &s.q[i], &s.v[i], &s.a[i]));
        }),
    );
    add(
        "nonlinear_effects",
        "nonLinearEffects(q,v)",
        time(calls, reps, |i| {
            black_box(dynamics::nonlinear_effects(model, &mut d, &s.q[i], &s.v[i]));
        }),
    );
    add(
        "gravity",
        "computeGeneralizedGravity(q)",
        time(calls, reps, |i| {
            black_box(dynamics::gravity(model, &mut d, &s.q[i]));
        }),
    );
    add(
        "crba (full symmetric)",
        "crba(q) LOCAL + symmetrize",
        time(calls, reps, |i| {
            black_box(dynamics::crba(model, &mut d, &s.q[i]));
        }),
    );
    add(
        "forward_dynamics (crba+h+chol)",
        "aba(q,v,tau) WORLD",
        time(calls, reps, |i| {
            black_box(dynamics::forward_dynamics(
                model, &mut d, &s.q[i], &s.v[i], &s.a[i],
            ));
        }),
    );
    add(
        "joint_jacobians + frame_jacobian",
        "computeJointJacobians+getFrameJac(LWA)",
        time(calls, reps, |i| {
            kinematics::joint_jacobians(model, &mut d, &s.q[i]);
            kinematics::frame_jacobian(model, &d, fid, jac.view_mut((0, 0), (6, nv)));
            black_box(&jac);
        }),
    );
    add(
        "com_jacobian (com + J_com)",
        "centerOfMass+jacobianCenterOfMass",
        time(calls, reps, |i| {
            com::com_jacobian(model, &mut d, &s.q[i]);
            black_box(&d.com_jacobian);
        }),
    );
    dynamics::crba(model, &mut d, &s.q[0]);
    add(
        "cholesky decompose + solve",
        "cholesky::decompose+solve (M given)",
        time(calls, reps, |i| {
            cholesky::decompose(model, &mut d);
            x.copy_from_slice(&s.a[i]);
            cholesky::solve(model, &d.chol_u, &mut x);
            black_box(&x);
        }),
    );
    add(
        "cholesky solve",
        "cholesky::solve only",
        time(calls, reps, |i| {
            x.copy_from_slice(&s.a[i]);
            cholesky::solve(model, &d.chol_u, &mut x);
            black_box(&x);
        }),
    );
    add(
        "compute_all_terms (+chol, COM drift)",
        "computeAllTerms(q,v)",
        time(calls, reps, |i| {
            dynamics::compute_all_terms(model, &mut d, &s.q[i], &s.v[i]);
            black_box(&d.mass_matrix);
        }),
    );
    match &pin {
        None => {
            println!("  {:<38} {:>10}", "algorithm", "ns/call");
            for (name, _, ns) in &rows {
                println!("  {:<38} {:>10.0}", name, ns);
            }
        }
        Some(p) => {
            println!(
                "  {:<38} {:>10} {:>10} {:>8}   (pinocchio row)",
                "algorithm", "ours", "pinocchio", "ratio"
            );
            for (name, pin_name, ns) in &rows {
                match p.iter().find(|(n, _)| n == pin_name) {
                    Some((_, pns)) => println!(
                        "  {:<38} {:>10.0} {:>10.0} {:>8.2}   {}",
                        name,
                        ns,
                        pns,
                        ns / pns,
                        pin_name
                    ),
                    None => println!(
                        "  {:<38} {:>10.0} {:>10} {:>8}   {}",
                        name, ns, "-", "-", pin_name
                    ),
                }
            }
        }
    }
    Ok(())
}
