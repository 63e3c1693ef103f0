//! `wbc demo`: the main job in one command. Starts `wbc-plant` (realtime, 1 kHz, the
//! built-in humanoid on both feet) and `wbc-controller` (the paper's COG-first behavior) as
//! separate processes in a private iceoryx2 domain, records the run (`wbc record`), drives
//! the right-hand goal along a scripted path (low and forward until the joint limits stop
//! it, then back) through the controller's behavior service, shows a live status line,
//! stops both processes cleanly (also on Ctrl-C), plots the recording (`wbc plot`) and
//! writes `summary.json`.

use crate::ctl::{Client, RequestSpec};
use anyhow::{bail, Context, Result};
use clap::Args;
use controller::model::{builtin, kinematics, BaseKind, Data};
use controller::rt::ipc::{self, Domain, Ipc};
use controller::rt::signal::{install_termination_handler, stop_requested};
use hdrhistogram::Histogram;
use iceoryx2::port::subscriber::Subscriber;
use nalgebra::Vector3;
use serde::Serialize;
use shm_types::{service, Command, Diagnostics, State};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct DemoArgs {
    /// How long the demo runs (s); the hand path is stretched to fit.
    #[arg(long, default_value_t = 12.0, value_name = "S")]
    duration: f64,
    /// Control period (µs).
    #[arg(long, default_value_t = 1000, value_name = "US")]
    period_us: u64,
    /// Behavior of the controller: paper-eq31 (COG first), paper-eq29 (shared level) or a
    /// TOML file with a `hand` frame-position primitive.
    #[arg(long, default_value = "paper-eq31", value_name = "NAME|FILE")]
    behavior: String,
    /// Where the logs, recording, plots and summary go.
    #[arg(long, default_value = "out/demo", value_name = "DIR")]
    out: PathBuf,
    /// iceoryx2 domain of the run (default: a private one, demo-<pid>).
    #[arg(long, value_name = "NAME")]
    domain: Option<String>,
    /// Pin the plant to this core.
    #[arg(long, value_name = "N")]
    cpu_plant: Option<usize>,
    /// Pin the controller to this core.
    #[arg(long, value_name = "N")]
    cpu_controller: Option<usize>,
    /// Run both loops under SCHED_FIFO at this priority (reported when not permitted).
    #[arg(long, value_name = "PRIO")]
    fifo: Option<u8>,
    /// Busy-poll instead of event-driven waits (lowest latency; each loop burns a core).
    #[arg(long)]
    spin: bool,
}

/// The right-hand goal over the run: from where it is, low and forward past reach, hold,
/// back, hold (fractions of the duration).
fn hand_goal(start: Vector3<f64>, far: Vector3<f64>, s: f64) -> Vector3<f64> {
    let smooth = |t: f64| {
        let t = t.clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    let w = if s < 0.1 {
        0.0
    } else if s < 0.45 {
        smooth((s - 0.1) / 0.35)
    } else if s < 0.6 {
        1.0
    } else {
        1.0 - smooth((s - 0.6) / 0.3)
    };
    start + (far - start) * w
}

/// What the demo saw, as written to summary.json.
#[derive(Serialize, Default)]
struct Summary {
    behavior: String,
    domain: String,
    duration_s: f64,
    period_us: u64,
    interrupted: bool,
    states_seen: u64,
    commands_seen: u64,
    safe_commands: u64,
    last_plant_seq: u64,
    plant_missed_commands: u64,
    hard_limit_events: u64,
    nan_seen: bool,
    /// The plant reported the robot fallen (`status::FALLEN`), and first when (plant s).
    fell: bool,
    fell_at_s: Option<f64>,
    cog_error_max_m: f64,
    /// Distance of the right palm from the far end of its path (the behavior's target).
    hand_to_target_start_m: f64,
    hand_to_target_min_m: f64,
    hand_to_target_final_m: f64,
    /// Largest distance of the palm from the goal it was given at the time.
    hand_tracking_error_max_m: f64,
    joint_limits_active_max: u32,
    state_to_command_us_p50: f64,
    state_to_command_us_p99: f64,
    controller_compute_us_p50: f64,
    controller_compute_us_p99: f64,
    child_pids: Vec<u32>,
    children_exited: bool,
    plant_log: String,
    controller_log: String,
    recording: String,
    plots: String,
}

/// SIGINT and wait up to `grace`; SIGKILL after (said on stderr). True when it exited by
/// itself.
fn stop(child: &mut supervise::Child, grace: Duration) -> bool {
    let exited = child
        .stop(libc::SIGINT, grace)
        .is_ok_and(|(_, by_itself)| by_itself);
    if !exited {
        eprintln!(
            "wbc demo: {} did not stop within {grace:?}: killed",
            child.name()
        );
    }
    exited
}

/// `name` next to the running `wbc`; built with cargo when run through `cargo run`.
fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the wbc executable")?;
    let dir = exe
        .parent()
        .context("the wbc executable has no directory")?;
    let path = dir.join(name);
    if path.exists() {
        return Ok(path);
    }
    if let Ok(cargo) = std::env::var("CARGO") {
        eprintln!("wbc demo: {name} is not built yet: building it with cargo (once)");
        let release = dir.ends_with("release");
        let mut cmd = std::process::Command::new(cargo);
        cmd.args(["build", "--bin", "wbc-plant", "--bin", "wbc-controller"]);
        if release {
            cmd.arg("--release");
        }
        let status = cmd.status().context("cannot run cargo build")?;
        if status.success() && path.exists() {
            return Ok(path);
        }
    }
    bail!(
        "{} not found next to {}: build everything with `cargo build --release --workspace`",
        name,
        exe.display()
    )
}

fn spawn(name: &str, path: &Path, args: &[String], log: &Path) -> Result<supervise::Child> {
    let mut cmd = std::process::Command::new(path);
    cmd.args(args).env("IOX2_LOG_LEVEL", "Error");
    supervise::Child::spawn_logged(name, &mut cmd, log)
        .with_context(|| format!("cannot start {}", path.display()))
}

fn rt_args(a: &DemoArgs, cpu: Option<usize>) -> Vec<String> {
    let mut v = Vec::new();
    if let Some(c) = cpu {
        v.push(format!("--cpu={c}"));
    }
    if let Some(p) = a.fifo {
        v.push(format!("--fifo={p}"));
    }
    if a.spin {
        v.push("--spin".into());
    }
    v
}

fn percentile(h: &Histogram<u64>, p: f64) -> f64 {
    if h.is_empty() {
        0.0
    } else {
        h.value_at_quantile(p) as f64 / 1e3
    }
}

pub fn run(a: DemoArgs) -> Result<()> {
    if !(a.duration > 0.0 && a.duration.is_finite()) {
        bail!("--duration must be a positive number of seconds");
    }
    if !(100..=100_000).contains(&a.period_us) {
        bail!("--period-us must be between 100 and 100000");
    }
    install_termination_handler().context("installing the Ctrl-C handler")?;
    ipc::init_logging();
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let out = std::fs::canonicalize(&a.out)?;
    let domain_name = a
        .domain
        .clone()
        .unwrap_or_else(|| format!("demo-{}", std::process::id()));
    let domain = Domain::new(&domain_name)?;
    let plant_bin = sibling("wbc-plant")?;
    let controller_bin = sibling("wbc-controller")?;
    let wbc = std::env::current_exe()?;

    // The hand's path: from the stance's hand position to the behavior's far target.
    let model = builtin::humanoid(BaseKind::Floating);
    let behavior = controller::control::Behavior::builtin_or_file(&model, &a.behavior)?;
    let h = &behavior.hierarchy;
    let hand_i = h
        .find("hand")
        .context("the behavior needs a primitive named 'hand' (the right-hand position)")?;
    let cog_i = h.find("cog");
    let far = Vector3::from_column_slice(&h.primitives[hand_i].goal);
    let stance = builtin::humanoid_stance(&model);
    let mut data = Data::new(&model);
    kinematics::forward_kinematics(&model, &mut data, &stance);
    let palm = model
        .frame_id("r_palm")
        .context("the built-in humanoid has r_palm")?;
    let start = kinematics::frame_placement(&model, &data, palm).trans;

    let d = ["--domain".to_string(), domain_name.clone()];
    let mut plant_args: Vec<String> = d.to_vec();
    plant_args.extend([
        "--mode".into(),
        "realtime".into(),
        "--period-us".into(),
        a.period_us.to_string(),
    ]);
    plant_args.extend(rt_args(&a, a.cpu_plant));
    let mut ctl_args: Vec<String> = d.to_vec();
    ctl_args.extend([
        "--behavior".into(),
        a.behavior.clone(),
        "--period-us".into(),
        a.period_us.to_string(),
    ]);
    ctl_args.extend(rt_args(&a, a.cpu_controller));
    let recording = out.join("recording");
    let record_args: Vec<String> = [
        "record",
        "--domain",
        &domain_name,
        "--out",
        &recording.display().to_string(),
        "--timeout",
        "20",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();

    // Recorder first (it must see the first state), then controller, then plant.
    let plant_log = out.join("plant.log");
    let controller_log = out.join("controller.log");
    let record_log = out.join("record.log");
    let mut recorder = spawn("wbc record", &wbc, &record_args, &record_log)?;
    // Its subscribers must exist before the first state: it says so when they do.
    let t = Instant::now();
    loop {
        let log = std::fs::read_to_string(&record_log).unwrap_or_default();
        if log.contains("waiting for a driver") {
            break;
        }
        if !recorder.running() || t.elapsed() > Duration::from_secs(20) {
            bail!("the recorder did not start: see {}", record_log.display());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut controller = spawn(
        "wbc-controller",
        &controller_bin,
        &ctl_args,
        &controller_log,
    )?;
    let mut plant = spawn("wbc-plant", &plant_bin, &plant_args, &plant_log)?;
    let pids = vec![recorder.pid(), controller.pid(), plant.pid()];

    let node = domain.node(&format!("wbc-demo-{}", std::process::id()))?;
    let states: Subscriber<Ipc, State, ()> = ipc::subscriber(&node, service::STATE)?;
    let commands: Subscriber<Ipc, Command, ()> = ipc::subscriber(&node, service::COMMAND)?;
    let diags: Subscriber<Ipc, Diagnostics, ()> = ipc::subscriber(&node, service::DIAGNOSTICS)?;
    let client = Client::new(&domain_name)?;
    let mut rtt = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3)?;
    let mut compute = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3)?;

    let mut s = Summary {
        behavior: behavior.name.clone(),
        domain: domain_name.clone(),
        period_us: a.period_us,
        hand_to_target_min_m: f64::INFINITY,
        hand_to_target_start_m: f64::NAN,
        child_pids: pids,
        plant_log: plant_log.display().to_string(),
        controller_log: controller_log.display().to_string(),
        recording: recording.display().to_string(),
        plots: recording.join("plots").display().to_string(),
        ..Default::default()
    };
    println!(
        "wbc demo: plant and controller in domain '{domain_name}', behavior '{}', {} s; Ctrl-C stops",
        behavior.name, a.duration
    );
    let t0 = Instant::now();
    let mut started: Option<Instant> = None;
    let (mut last_goal, mut last_status) = (Instant::now(), Instant::now());
    let mut hand_err = f64::NAN;
    let na = model.joint_names.len();
    let mut q = stance.clone();
    let mut cog_err = 0.0;
    let mut limits = 0;
    let mut plant_time = 0.0;
    let tty = atty_stderr();
    loop {
        if stop_requested() {
            s.interrupted = true;
            break;
        }
        if let Some(t) = started {
            if t.elapsed().as_secs_f64() >= a.duration {
                break;
            }
        } else if t0.elapsed() > Duration::from_secs(20) {
            bail!(
                "the loop did not start within 20 s: see {} and {}",
                plant_log.display(),
                controller_log.display()
            );
        }
        if !plant.running() || !controller.running() {
            bail!(
                "a process of the loop ended early: see {} and {}",
                plant_log.display(),
                controller_log.display()
            );
        }
        while let Ok(Some(x)) = states.receive() {
            let st = x.payload();
            s.states_seen += 1;
            s.last_plant_seq = st.seq;
            s.plant_missed_commands = st.missed_commands;
            s.hard_limit_events = st.hard_limit_events;
            if st.status & shm_types::status::FALLEN != 0 && !s.fell {
                s.fell = true;
                s.fell_at_s = Some(st.time);
            }
            plant_time = st.time;
            s.nan_seen |= st.q.iter().chain(&st.v).any(|v| !v.is_finite());
            if !s.nan_seen {
                q[..7].copy_from_slice(&st.base_pose);
                q[7..].copy_from_slice(&st.q[..na]);
                kinematics::forward_kinematics(&model, &mut data, &q);
                let d = (kinematics::frame_placement(&model, &data, palm).trans - far).norm();
                if s.hand_to_target_start_m.is_nan() {
                    s.hand_to_target_start_m = d;
                }
                s.hand_to_target_min_m = s.hand_to_target_min_m.min(d);
                s.hand_to_target_final_m = d;
            }
            started.get_or_insert_with(Instant::now);
        }
        while let Ok(Some(x)) = commands.receive() {
            let c = x.payload();
            s.commands_seen += 1;
            s.safe_commands += (c.mode != shm_types::mode::NORMAL) as u64;
            s.nan_seen |= c.tau.iter().any(|v| !v.is_finite());
            let _ = rtt.record(c.stamp_ns.saturating_sub(c.state_stamp_ns).max(1));
        }
        while let Ok(Some(x)) = diags.receive() {
            let g = x.payload();
            let _ = compute.record(g.compute_ns.max(1));
            hand_err = g.task_error[hand_i];
            if let Some(c) = cog_i {
                cog_err = g.task_error[c];
            }
            limits = if g.n_levels > 0 { g.level_dim[0] } else { 0 };
            if g.seq > 100 {
                // After the first goal of the path has been taken.
                s.hand_tracking_error_max_m = s.hand_tracking_error_max_m.max(hand_err);
            }
            s.cog_error_max_m = s.cog_error_max_m.max(cog_err);
            s.joint_limits_active_max = s.joint_limits_active_max.max(limits);
        }
        if let Some(t) = started {
            // A new hand goal every 50 ms along the path.
            if last_goal.elapsed() > Duration::from_millis(50) {
                last_goal = Instant::now();
                let g = hand_goal(start, far, t.elapsed().as_secs_f64() / a.duration);
                let spec = RequestSpec::set_goal("hand", g.as_slice());
                if let Err(e) = client.request(&spec, Duration::from_millis(500)) {
                    eprintln!("\nwbc demo: goal not taken: {e:#}");
                }
            }
        }
        if last_status.elapsed() > Duration::from_millis(200) {
            last_status = Instant::now();
            let line = format!(
                "t {plant_time:6.2} s | cycles {:6} | misses {:4} | COG err {:6.2} mm | hand err {:5.3} m | limits {:2} | state→cmd p99 {:6.0} µs",
                s.last_plant_seq,
                s.plant_missed_commands,
                cog_err * 1e3,
                hand_err,
                limits,
                percentile(&rtt, 0.99)
            );
            if tty {
                eprint!("\r{line}");
            } else {
                eprintln!("{line}");
            }
            let _ = std::io::stderr().flush();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    eprintln!();
    s.duration_s = started.map_or(0.0, |t| t.elapsed().as_secs_f64());
    s.state_to_command_us_p50 = percentile(&rtt, 0.5);
    s.state_to_command_us_p99 = percentile(&rtt, 0.99);
    s.controller_compute_us_p50 = percentile(&compute, 0.5);
    s.controller_compute_us_p99 = percentile(&compute, 0.99);
    // Controller first (it sends a final safe command), then the plant (holds damping),
    // then the recorder (it flushes what it has).
    let grace = Duration::from_secs(5);
    let exited = [stop(&mut controller, grace), stop(&mut plant, grace)];
    std::thread::sleep(Duration::from_millis(200));
    let rec_exited = stop(&mut recorder, grace);
    s.children_exited = exited.iter().all(|&e| e) && rec_exited;
    drop((states, commands, diags, node, client));
    if a.domain.is_none() {
        // Our private domain: leave nothing of it in /dev/shm.
        domain.remove_files();
    } else {
        let _ = domain.clean_dead_nodes();
    }

    let plot = std::process::Command::new(&wbc)
        .args(["plot", "--behavior", &a.behavior])
        .arg(&recording)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .context("cannot run wbc plot")?;
    if !plot.status.success() {
        eprintln!(
            "wbc demo: plotting failed: {}",
            String::from_utf8_lossy(&plot.stderr).trim()
        );
    }
    let json = serde_json::to_string_pretty(&s)?;
    std::fs::write(out.join("summary.json"), json + "\n")?;
    println!(
        "{} cycles, {} missed commands; {}; right hand {:.3} m from the far target at the start, {:.3} m at the closest, {:.3} m at the end; COG error ≤ {:.2} mm; up to {} joint limits active; state→command p50 {:.0} µs p99 {:.0} µs",
        s.last_plant_seq,
        s.plant_missed_commands,
        match s.fell_at_s {
            Some(t) => format!("FELL at {t:.2} s"),
            None => "stood throughout".into(),
        },
        s.hand_to_target_start_m,
        s.hand_to_target_min_m,
        s.hand_to_target_final_m,
        s.cog_error_max_m * 1e3,
        s.joint_limits_active_max,
        s.state_to_command_us_p50,
        s.state_to_command_us_p99
    );
    println!("summary:    {}", out.join("summary.json").display());
    println!("recording:  {}", recording.display());
    println!("plots:      {}", recording.join("plots").display());
    println!(
        "logs:       {}, {}",
        plant_log.display(),
        controller_log.display()
    );
    if s.interrupted {
        println!("(stopped early by Ctrl-C; everything recorded so far is written)");
    }
    Ok(())
}

fn atty_stderr() -> bool {
    // SAFETY: isatty on a standard descriptor.
    unsafe { libc::isatty(2) == 1 }
}
