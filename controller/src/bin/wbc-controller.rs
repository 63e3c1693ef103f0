//! wbc-controller: waits for State[k] from a plant or hardware driver over iceoryx2, runs
//! the control law, publishes Command[k]; safe output when the state is missing, stale or
//! invalid. Exit codes: 0 stopped by SIGINT/SIGTERM, 2 driver refused, 1 other errors.

use anyhow::Context;
use clap::Parser;
use controller::control::gravity_pd::GravityPd;
use controller::control::law::Law;
use controller::control::WholeBody;
use controller::rt::behavior_server::{load_behavior, Served};
use controller::rt::controller::{run, ControllerConfig, ControllerError};
use controller::rt::default_behavior::default_behavior;
use controller::rt::options::CommonArgs;
use controller::rt::stats::{write_dump, Dump};
use controller::rt::{input, ipc, signal};
use shm_types::{PERIOD_NS_MAX, PERIOD_NS_MIN};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(
    name = "wbc-controller",
    version,
    about = "Whole-body controller process: State in, Command out, over iceoryx2",
    after_help = "At exit (SIGINT/SIGTERM) the `summary` line counts every command sent once: \
commands = normal + safe + repeats; every new state answered once: cycles = normal + \
invalid + stale + shutdown; and every safe command by its cause: safe = invalid + stale + \
shutdown + unprompted, where unprompted are the safe commands sent without a new state (the \
driver went silent, missed the wake-up deadline or died, and the final one at stop). \
safe_episodes counts entries into the safe output, repeats the lockstep re-sends answered \
with the previous command (shm-types/README.md, \"Counts at exit\").\n\n\
Exit codes: 0 stopped by SIGINT/SIGTERM, 2 driver refused, 1 other errors."
)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// The behavior to run: a built-in one (paper-eq31: joint limits | COG | right hand |
    /// posture, and paper-eq29: COG and hand share a level, both for the humanoid on its
    /// feet; hold: joint limits | posture held where it started, for a fixed base only) or
    /// a TOML behavior file. Default, to fit the model: paper-eq31 when it has the paper's
    /// frames, hold on a fixed base, else joint limits | posture hold standing on its sole
    /// frames (links named *sole*) as supports; printed at start.
    /// `wbc ctl` changes it while it runs.
    #[arg(long, value_name = "NAME|FILE")]
    behavior: Option<String>,
    /// Run the stand-in law instead of a behavior: gravity compensation and a joint PD
    /// toward the neutral posture (exact for a fixed base only).
    #[arg(long)]
    gravity_pd: bool,
    /// Joint PD stiffness of the stand-in law (1/s², scaled by the joint-space inertia).
    #[arg(long, default_value_t = 1000.0, value_parser = input::f64_in(0.0, 1e9))]
    kp: f64,
    /// Joint PD damping of the stand-in law (1/s).
    #[arg(long, default_value_t = 60.0, value_parser = input::f64_in(0.0, 1e9))]
    kd: f64,
    /// Refuse a driver whose period differs from this (µs, 10..=1000000); 0 takes the
    /// driver's period.
    #[arg(long, default_value_t = 0, value_name = "US",
          value_parser = input::u64_in(PERIOD_NS_MIN / 1000, PERIOD_NS_MAX / 1000, true))]
    period_us: u64,
    /// A realtime state older than this when taken is stale → safe output (µs; default:
    /// one driver period; 1..=60000000).
    #[arg(long, value_name = "US", value_parser = input::u64_in(1, 60_000_000, false))]
    stale_us: Option<u64>,
    /// No state for this long → safe output (ms; default: 10 driver periods, at least 10;
    /// 1..=3600000).
    #[arg(long, value_name = "MS", value_parser = input::u64_in(1, 3_600_000, false))]
    missing_ms: Option<u64>,
    /// Give up when no driver handshake arrives within this many seconds (0..=1000000).
    #[arg(long, default_value_t = 30.0, value_name = "S",
          value_parser = input::f64_in(0.0, 1e6))]
    handshake_timeout_s: f64,
    /// At exit, write the counters and lossless histograms (compute, state age, wake-up
    /// lateness, cycle period, period jitter; ns) to this JSON file, as `wbc latency` reads.
    #[arg(long, value_name = "FILE")]
    stats_out: Option<PathBuf>,
}

fn main() -> std::process::ExitCode {
    match real_main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wbc-controller: error: {e:#}");
            let refused = e
                .downcast_ref::<ControllerError>()
                .is_some_and(|c| matches!(c, ControllerError::Refused { .. }));
            std::process::ExitCode::from(if refused { 2 } else { 1 })
        }
    }
}

fn real_main() -> anyhow::Result<()> {
    let args = Args::parse();
    ipc::init_logging();
    signal::install_termination_handler().context("installing the SIGINT/SIGTERM handler")?;
    let model = args.common.model().context("loading the robot model")?;
    let domain = ipc::Domain::new(&args.common.domain)?;
    let setup = args.common.rt.apply();
    for line in &setup.report {
        eprintln!("wbc-controller: {line}");
    }
    let mut law: Box<dyn Law> = if args.gravity_pd {
        Box::new(GravityPd::new(&model, args.kp, args.kd))
    } else {
        let behavior = match args.behavior.as_deref() {
            Some(name) => load_behavior(&model, name)?,
            None => {
                let (behavior, why) = default_behavior(&model)?;
                eprintln!("wbc-controller: no --behavior given: running {why}");
                behavior
            }
        };
        eprintln!(
            "wbc-controller: behavior '{}' ({} levels), live changes on the behavior service",
            behavior.name,
            behavior.hierarchy.levels.len()
        );
        // The blend window is counted in cycles of the expected period until the driver's
        // handshake gives the real one (Law::activate).
        let period = if args.period_us > 0 {
            args.period_us as f64 * 1e-6
        } else {
            1e-3
        };
        Box::new(Served::start(
            &domain,
            &model,
            WholeBody::new(&model, behavior, period),
        )?)
    };
    let cfg = ControllerConfig {
        spin: args.common.rt.spin,
        hybrid_ns: args.common.rt.hybrid_ns(),
        period_ns: args.period_us * 1000,
        stale_ns: args.stale_us.map(|us| us * 1000),
        missing_ns: args.missing_ms.map(|ms| ms * 1_000_000),
        handshake_timeout: Duration::try_from_secs_f64(args.handshake_timeout_s)
            .context("--handshake-timeout-s")?,
    };
    eprintln!(
        "wbc-controller: robot '{}' ({} joints), domain '{}', waiting for a driver",
        model.name,
        model.joint_names.len(),
        domain.name()
    );
    let stats = run(&domain, &model, law.as_mut(), &cfg)?;
    for line in stats.report() {
        eprintln!("wbc-controller: {line}");
    }
    if let Some(path) = &args.stats_out {
        let dump = Dump {
            process: "wbc-controller",
            rt_setup: &setup.report,
            counters: &stats.counters(),
            hists: &stats.histograms(),
        };
        write_dump(path, &dump)
            .with_context(|| format!("writing the statistics to {}", path.display()))?;
    }
    Ok(())
}
