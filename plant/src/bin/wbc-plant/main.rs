//! wbc-plant: the simulator standing in for a robot's hardware driver. It publishes
//! State[k] over iceoryx2, waits for Command[k] and steps the physics with it (or with its
//! fallback), in lockstep (no wall clock, bit-identical runs) or realtime (absolute-time
//! pacing, a per-cycle deadline budget, misses counted).

mod log;
mod stats;

use anyhow::{bail, Context};
use clap::{Parser, ValueEnum};
use controller::model::Model;
use controller::rt::input;
use controller::rt::options::CommonArgs;
use log::StateLog;
use plant::{GroundArgs, JointFriction, Knobs, Payload, Plant, PlantConfig, SensorNoise};
use shm_types::{
    foot, handshake_flags, role, status, Handshake, State, MAX_FEET, PERIOD_NS_MAX, PERIOD_NS_MIN,
};
use stats::Stats;
use std::path::PathBuf;
use wbc_driver::clock::{now_ns, Tick};
use wbc_driver::link::{self as ipc, Domain};
use wbc_driver::signal::{install_termination_handler, stop_requested};
use wbc_driver::{Config, Driver, Hardware, Output, RunError};

const WHO: &str = "wbc-plant";

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Step only when Command[k] arrives; no wall clock; bit-identical runs.
    Lockstep,
    /// Pace on CLOCK_MONOTONIC; Command[k] must arrive within the budget.
    Realtime,
}

#[derive(Debug, Parser)]
#[command(
    name = "wbc-plant",
    version,
    about = "Rigid-body simulator standing in for the robot's hardware driver, over iceoryx2"
)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    #[command(flatten)]
    ground: GroundArgs,
    /// Timing mode.
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    mode: Mode,
    /// Control period (µs, 10..=1000000); also the simulation step.
    #[arg(long, default_value_t = 1000, value_name = "US",
          value_parser = input::u64_in(PERIOD_NS_MIN / 1000, PERIOD_NS_MAX / 1000, false))]
    period_us: u64,
    /// Realtime: Command[k] must arrive within this many µs after State[k] (default: half
    /// the period); later is a deadline miss.
    #[arg(long, value_name = "US", value_parser = input::u64_in(1, PERIOD_NS_MAX / 1000, false))]
    budget_us: Option<u64>,
    /// Realtime: after a miss hold the last good torque this many cycles, then damp.
    #[arg(long, default_value_t = 3, value_name = "N")]
    hold_cycles: u32,
    /// Safe damping −kd·q̇ of the fallback and of safe commands (N·m·s/rad), applied as a
    /// drive's damping mode: implicitly, stable at any gain (Plant::step_damped).
    #[arg(long, default_value_t = 2.0, value_name = "KD", value_parser = input::f64_in(0.0, 1e6))]
    damping: f64,
    /// Stop after this many cycles (default: run until SIGINT/SIGTERM).
    #[arg(long, value_name = "N")]
    cycles: Option<u64>,
    /// Write the per-cycle true state (q, v, applied torque, status) as CSV at exit.
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Rows the log keeps (preallocated, at most 1000000); later cycles are not logged.
    #[arg(long, default_value_t = 20_000, value_name = "N",
          value_parser = input::usize_in(0, 1_000_000))]
    log_max_cycles: usize,
    /// Integration substeps per period (1..=1000).
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = input::usize_in(1, 1000))]
    substeps: usize,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Model mismatch: scale every link's mass and inertia.
    #[arg(long, default_value_t = 1.0, value_name = "S", value_parser = input::f64_in(1e-6, 1e6))]
    mass_scale: f64,
    /// Model mismatch: a point mass on a link, as LINK:KG.
    #[arg(long, value_name = "LINK:KG")]
    payload: Option<String>,
    /// Viscous joint friction (N·m·s/rad).
    #[arg(long, default_value_t = 0.0, value_parser = input::f64_in(0.0, 1e6))]
    friction_viscous: f64,
    /// Coulomb joint friction (N·m), regularised below 0.01 rad/s.
    #[arg(long, default_value_t = 0.0, value_parser = input::f64_in(0.0, 1e6))]
    friction_coulomb: f64,
    /// Std of the noise on measured joint positions (rad).
    #[arg(long, default_value_t = 0.0, value_parser = input::f64_in(0.0, 1e3))]
    noise_q: f64,
    /// Std of the noise on measured joint velocities (rad/s).
    #[arg(long, default_value_t = 0.0, value_parser = input::f64_in(0.0, 1e3))]
    noise_v: f64,
    /// Apply each command this many cycles late (at most 10000).
    #[arg(long, default_value_t = 0, value_name = "N", value_parser = input::usize_in(0, 10_000))]
    delay_cycles: usize,
    /// Clip torques to the URDF effort limits.
    #[arg(long)]
    torque_limits: bool,
    /// Fault injection for tests: State[K] carries a NaN joint position.
    #[arg(long, value_name = "K")]
    inject_nan_at: Option<u64>,
    /// At exit, write the counters (states, answered, deadline misses, late/lost/duplicated
    /// commands, skipped periods, schedule error, ...) and lossless histograms (round trip,
    /// round trip minus the controller's compute, wake-up lateness, cycle period, period
    /// jitter, physics step; ns) to this JSON file, as `wbc latency` reads.
    #[arg(long, value_name = "FILE")]
    stats_out: Option<PathBuf>,
}

/// The simulator as the driver library's hardware: the plant, its torque intake and the
/// per-cycle log and statistics.
struct SimHardware {
    plant: Plant,
    floating: bool,
    damping: f64,
    /// Per joint, the largest |τ| applied from a command: its URDF effort, or
    /// [`EFFORT_WITHOUT_LIMIT`] when the URDF gives none.
    effort: Vec<f64>,
    /// Zero torque, for the damped step of a cycle whose commanded step the physics refused.
    zero: Vec<f64>,
    hard_stops_before: u64,
    inject_nan_at: Option<u64>,
    log: Option<StateLog>,
    stats: Stats,
}

/// Saturation (N·m or N) of a joint whose URDF gives no positive effort limit.
const EFFORT_WITHOUT_LIMIT: f64 = 1e4;

/// Command intake's saturation bound per joint, as a drive's current limit: the URDF
/// effort where it is positive and finite, else [`EFFORT_WITHOUT_LIMIT`].
fn intake_efforts(model: &Model) -> Vec<f64> {
    model
        .limits
        .iter()
        .map(|l| {
            if l.effort.is_finite() && l.effort > 0.0 {
                l.effort
            } else {
                EFFORT_WITHOUT_LIMIT
            }
        })
        .collect()
}

/// Clamps every torque to ±its bound; true when any was beyond it.
fn saturate(tau: &mut [f64], effort: &[f64]) -> bool {
    let mut saturated = false;
    for (t, &e) in tau.iter_mut().zip(effort) {
        if t.abs() > e {
            *t = t.clamp(-e, e);
            saturated = true;
        }
    }
    saturated
}

fn knobs(a: &Args) -> anyhow::Result<Knobs> {
    let payload = match &a.payload {
        None => None,
        Some(spec) => {
            let (link, kg) = spec
                .split_once(':')
                .context("--payload takes LINK:KG, e.g. torso:2.5")?;
            Some(Payload {
                link: link.to_string(),
                mass: input::f64_in(0.0, 1e6)(kg)
                    .map_err(anyhow::Error::msg)
                    .context("--payload mass")?,
                offset: [0.0; 3],
            })
        }
    };
    Ok(Knobs {
        seed: a.seed,
        mass_scale: a.mass_scale,
        payload,
        friction: JointFriction {
            viscous: a.friction_viscous,
            coulomb: a.friction_coulomb,
            coulomb_velocity: 0.01,
        },
        noise: SensorNoise {
            joint_position: a.noise_q,
            joint_velocity: a.noise_v,
            ..SensorNoise::default()
        },
        delay_cycles: a.delay_cycles,
        torque_limits: a.torque_limits,
    })
}

impl Hardware for SimHardware {
    type Error = anyhow::Error;

    fn read(&mut self, seq: u64, s: &mut State) -> anyhow::Result<()> {
        let p = &self.plant;
        let (q, v, na) = (p.measured_q(), p.measured_v(), p.na());
        s.time = p.time();
        if self.floating {
            s.base_pose.copy_from_slice(&q[..7]);
            s.base_twist.copy_from_slice(&v[..6]);
        }
        s.q[..na].copy_from_slice(&q[q.len() - na..]);
        s.v[..na].copy_from_slice(&v[v.len() - na..]);
        s.tau_applied[..na].copy_from_slice(p.applied_torque());
        for (f, sup) in s.feet.iter_mut().zip(p.supports().iter().take(MAX_FEET)) {
            let st = sup.state();
            f.wrench[..3].copy_from_slice(&st.force);
            f.wrench[3..].copy_from_slice(&st.moment);
            let bit = |on: bool, b: u32| if on { b } else { 0 };
            f.flags = bit(st.in_contact, foot::IN_CONTACT)
                | bit(st.flags.unilateral, foot::NEGATIVE_NORMAL)
                | bit(st.flags.cop_outside, foot::COP_OUTSIDE)
                | bit(st.flags.friction, foot::FRICTION_EXCEEDED);
        }
        let hard = p.joint_counters().total_hard_stops();
        s.hard_limit_contacts = (hard - self.hard_stops_before) as u32;
        self.hard_stops_before = hard;
        s.hard_limit_events = hard;
        s.status |= status::SIMULATED | if p.fallen() { status::FALLEN } else { 0 };
        if self.inject_nan_at == Some(seq) && s.status & status::SHUTTING_DOWN == 0 {
            s.q[0] = f64::NAN;
            s.status |= status::FAULT_INJECTED;
            eprintln!("{WHO}: fault injection: State[{seq}] carries q[0] = NaN");
        }
        Ok(())
    }

    /// Steps the plant with `tau`, with the safe damping on top for [`Output::Damp`]
    /// (implicit, as a drive's local loop applies it). When the physics refuses that step
    /// (the plant is left unchanged) the cycle is stepped with safe damping alone instead:
    /// no command can end the driver. Only a failing damped step is an error.
    fn write(&mut self, seq: u64, tau: &[f64], output: Output) -> anyhow::Result<Output> {
        let t0 = now_ns();
        let stepped = if output == Output::Damp {
            self.plant.step_damped(tau, self.damping)
        } else {
            self.plant.step(tau)
        };
        let applied = match stepped {
            Ok(()) => output,
            Err(e) => {
                self.stats.failed_steps += 1;
                if self.stats.failed_steps == 1 {
                    eprintln!(
                        "{WHO}: error: stepping the plant at cycle {seq} failed ({e}): stepped with safe damping instead (counted in failed_steps)"
                    );
                }
                self.plant
                    .step_damped(&self.zero, self.damping)
                    .with_context(|| {
                        format!("stepping the plant at cycle {seq} with safe damping")
                    })?;
                Output::Damp
            }
        };
        self.stats.physics_step.record(now_ns() - t0);
        if let Some(log) = self.log.as_mut() {
            let p = &self.plant;
            log.push(
                [(seq + 1) as f64, p.time()]
                    .into_iter()
                    .chain(p.q().iter().copied())
                    .chain(p.v().iter().copied())
                    .chain(p.applied_torque().iter().copied())
                    .chain([f64::from(applied.status())]),
            );
        }
        Ok(applied)
    }

    /// No torque of its own: [`write`](Self::write) steps [`Output::Damp`] with the plant's
    /// implicit damping, which a torque −kd·q̇ held over the period could not match (it
    /// pumps a light joint mode once kd > 2 I / h).
    fn damp(&mut self, tau: &mut [f64]) {
        tau.fill(0.0);
    }

    fn limit(&mut self, seq: u64, tau: &mut [f64]) {
        if saturate(tau, &self.effort) {
            self.stats.saturated_commands += 1;
            if self.stats.saturated_commands == 1 {
                eprintln!(
                    "{WHO}: command for state seq {seq} exceeds the effort limits: applied saturated (counted in saturated_commands)"
                );
            }
        }
    }

    fn on_wake(&mut self, tick: &Tick) {
        self.stats.wake(tick);
    }

    fn on_answer(&mut self, round_trip_ns: u64, compute_ns: u64) {
        self.stats.answer(round_trip_ns, compute_ns);
    }
}

/// Resets the plant at rest in pose `q`, its lowest sole corner on the floor.
fn stand(plant: &mut Plant, mut q: Vec<f64>) -> Result<(), plant::PlantError> {
    plant.place_on_floor(&mut q)?;
    let v = vec![0.0; plant.model().nv];
    plant.reset(&q, &v)
}

fn column_names(model: &Model) -> Vec<String> {
    let mut c = vec!["k".to_string(), "time".to_string()];
    c.extend((0..model.nq).map(|i| format!("q{i}")));
    c.extend((0..model.nv).map(|i| format!("v{i}")));
    c.extend(model.joint_names.iter().map(|j| format!("tau_{j}")));
    c.push("status".to_string());
    c
}

fn main() -> std::process::ExitCode {
    match real_main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{WHO}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn real_main() -> anyhow::Result<()> {
    let args = Args::parse();
    ipc::init_logging();
    install_termination_handler().context("installing the SIGINT/SIGTERM handler")?;
    if args.period_us == 0 {
        bail!("--period-us must be positive");
    }
    let period_ns = args.period_us * 1000;
    let budget_ns = args.budget_us.map_or(period_ns / 2, |b| b * 1000);
    if budget_ns == 0 || budget_ns >= period_ns {
        bail!("--budget-us must be positive and below the period");
    }
    let model = args.common.model().context("loading the robot model")?;
    let config = args.ground.apply(PlantConfig {
        dt: period_ns as f64 * 1e-9,
        substeps: args.substeps,
        knobs: knobs(&args)?,
        ..PlantConfig::default()
    });
    let mut plant = Plant::new(&model, config).context("building the plant")?;
    if model.is_floating() {
        // Stand relaxed (knees bent, COM over the soles) rather than on the knee stops,
        // the soles flat on the floor; a robot the stance does not fit starts from neutral.
        let stance = controller::model::builtin::humanoid_stance(&model);
        if let Err(e) = stand(&mut plant, stance) {
            eprintln!("{WHO}: starting from the neutral pose: the stance is not usable: {e}");
            stand(
                &mut plant,
                controller::model::configuration::neutral(&model),
            )
            .context("starting from the neutral pose")?;
        }
    }
    let domain = Domain::new(&args.common.domain)?;
    for node in domain.clean_dead_nodes() {
        eprintln!("{WHO}: removed stale resources of dead node {node}");
    }
    let setup = args.common.rt.apply();
    for line in &setup.report {
        eprintln!("{WHO}: {line}");
    }
    let realtime = args.mode == Mode::Realtime;
    let floating = model.is_floating();
    let flags = if floating {
        handshake_flags::FLOATING_BASE
    } else {
        0
    } | if realtime {
        0
    } else {
        handshake_flags::LOCKSTEP
    };
    let own = Handshake::new(
        role::DRIVER,
        &model.name,
        &model.joint_names,
        flags,
        period_ns,
        ipc::new_session(),
    )?;
    let na = plant.na();
    let cfg = Config {
        who: WHO,
        budget_ns,
        hold_cycles: args.hold_cycles,
        spin: args.common.rt.poll_replies(),
    };
    let mut driver = Driver::open(&domain, own, cfg)?;
    let log = args
        .log
        .as_ref()
        .map(|_| StateLog::new(&column_names(plant.model()), args.log_max_cycles));
    eprintln!(
        "{WHO}: robot '{}' ({na} joints) on {}, {} at {} us (budget {} us), domain '{}'",
        model.name,
        plant.ground_name(),
        if realtime { "realtime" } else { "lockstep" },
        args.period_us,
        budget_ns / 1000,
        domain.name()
    );
    let mut hw = SimHardware {
        plant,
        floating,
        damping: args.damping,
        effort: intake_efforts(&model),
        zero: vec![0.0; na],
        hard_stops_before: 0,
        inject_nan_at: args.inject_nan_at,
        log,
        stats: Stats::new(period_ns),
    };
    driver
        .run(&mut hw, args.cycles, stop_requested)
        .map_err(|e| match e {
            RunError::Hardware(e) => e,
            RunError::Link(e) => e.into(),
        })?;

    if let (Some(path), Some(log)) = (&args.log, &hw.log) {
        log.write(path)
            .with_context(|| format!("writing the log {}", path.display()))?;
        if log.dropped() > 0 {
            eprintln!(
                "{WHO}: log kept {} cycles, {} later ones not logged (--log-max-cycles)",
                args.log_max_cycles,
                log.dropped()
            );
        }
    }
    let n = driver.counters();
    let (hard, wake_misses) = (
        hw.plant.joint_counters().total_hard_stops(),
        driver.wake_deadline_misses(),
    );
    for line in hw.stats.report(n, hard, wake_misses) {
        eprintln!("{WHO}: {line}");
    }
    if let Some(path) = &args.stats_out {
        hw.stats
            .dump(n, path, &setup.report, hard, wake_misses)
            .with_context(|| format!("writing the statistics to {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::model::{builtin, BaseKind};

    /// Issue 20 item 2: a finite 1e9 N·m command is applied saturated to the URDF efforts,
    /// and the humanoid plant keeps stepping under it (before, it failed within 5 cycles).
    #[test]
    fn huge_finite_torques_are_saturated_and_the_plant_survives() {
        let model = builtin::humanoid(BaseKind::Floating);
        let effort = intake_efforts(&model);
        assert_eq!(effort.len(), model.joint_names.len());
        assert!(effort.iter().all(|&e| e > 0.0 && e <= 200.0), "{effort:?}");
        let mut plant = Plant::new(&model, PlantConfig::default()).unwrap();
        let stance = builtin::humanoid_stance(&model);
        plant.reset(&stance, &vec![0.0; model.nv]).unwrap();
        let mut failed = 0;
        for k in 0..500 {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let mut tau: Vec<f64> = (0..effort.len())
                .map(|j| if j % 3 == 0 { -sign * 1e9 } else { sign * 1e9 })
                .collect();
            assert!(saturate(&mut tau, &effort));
            for (t, e) in tau.iter().zip(&effort) {
                assert_eq!(t.abs(), *e);
            }
            if let Err(e) = plant.step(&tau) {
                failed += 1;
                // The driver then steps damping; that must work from where the plant is.
                plant
                    .step_damped(&vec![0.0; effort.len()], 2.0)
                    .unwrap_or_else(|e2| panic!("cycle {k}: {e}, then damping: {e2}"));
            }
            assert!(plant.q().iter().all(|x| x.is_finite()), "cycle {k}");
        }
        println!("500 cycles at the effort limits: {failed} steps refused and damped instead");
        let mut small = vec![1.0, -5.0];
        assert!(!saturate(&mut small, &[10.0, 10.0]));
        assert_eq!(small, [1.0, -5.0]);
    }
}
