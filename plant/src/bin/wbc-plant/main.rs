//! wbc-plant: the simulator standing in for a robot's hardware driver. It publishes
//! State[k] over iceoryx2, waits for Command[k] and steps the physics with it (or with its
//! fallback), in lockstep (no wall clock, bit-identical runs) or realtime (absolute-time
//! pacing, a per-cycle deadline budget, misses counted).

mod log;
mod stats;

use anyhow::{bail, Context};
use clap::{Parser, ValueEnum};
use controller::model::Model;
use controller::rt::clock::{now_ns, Pacer};
use controller::rt::input;
use controller::rt::ipc::{self, DeadNodeMonitor, Domain, DriverLink};
use controller::rt::options::CommonArgs;
use controller::rt::signal::{install_termination_handler, stop_requested};
use log::StateLog;
use plant::{GroundArgs, JointFriction, Knobs, Payload, Plant, PlantConfig, SensorNoise};
use shm_types::{
    decode_name, foot, handshake_flags, mode, role, status, Command, Handshake, State, MAX_FEET,
    PERIOD_NS_MAX, PERIOD_NS_MIN,
};
use stats::Counters;
use std::path::PathBuf;
use std::time::Duration;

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
    /// Safe damping torque −kd·q̇ of the fallback and of safe commands (N·m·s/rad).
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

/// What the plant applies over one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Applied {
    Command,
    Hold,
    Damping,
}

/// The driver: plant, ports, torque buffers, and what it knows of its controller.
struct Driver {
    plant: Plant,
    link: DriverLink,
    own: Handshake,
    state: State,
    cmd: Command,
    tau: Vec<f64>,
    last_good: Vec<f64>,
    controller: Option<u64>,
    refused: Option<u64>,
    last_handshake_ns: u64,
    floating: bool,
    damping: f64,
    /// Per joint, the largest |τ| applied from a command: its URDF effort, or
    /// [`EFFORT_WITHOUT_LIMIT`] when the URDF gives none.
    effort: Vec<f64>,
    hard_stops_before: u64,
    n: Counters,
}

/// Own handshake re-published this often.
const HANDSHAKE_EVERY_NS: u64 = 200_000_000;
/// Lockstep: wait slice for a command, and the silence after which State[k] is re-sent.
const LOCKSTEP_SLICE: Duration = Duration::from_millis(10);
const LOCKSTEP_RESEND_NS: u64 = 100_000_000;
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

impl Driver {
    /// Fills `self.state` from the plant's measured state for cycle `seq`.
    fn fill_state(&mut self, seq: u64, extra_status: u32) {
        let p = &self.plant;
        let (q, v, na) = (p.measured_q(), p.measured_v(), p.na());
        let s = &mut self.state;
        s.seq = seq;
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
        s.missed_commands = self.n.misses;
        s.status = status::SIMULATED | extra_status | if p.fallen() { status::FALLEN } else { 0 };
    }

    fn publish(&mut self) -> anyhow::Result<()> {
        self.state.stamp_ns = now_ns();
        self.link.send(&self.state)?;
        Ok(())
    }

    /// Reads controller handshakes: accepts a matching one, refuses (and reports) others;
    /// re-publishes ours periodically.
    fn handshakes(&mut self) -> anyhow::Result<()> {
        let mut hs = Handshake::ZERO;
        while self.link.receive_handshake(&mut hs)? {
            if Some(hs.session) == self.controller || Some(hs.session) == self.refused {
                continue;
            }
            match self.own.check_peer(&hs) {
                Ok(()) => {
                    self.controller = Some(hs.session);
                    self.n.controllers += 1;
                    eprintln!(
                        "{WHO}: accepted controller '{}' session {:016x}",
                        decode_name(&hs.robot_name).unwrap_or("?"),
                        hs.session
                    );
                    self.link.publish_handshake(&self.own)?;
                }
                Err(mismatch) => {
                    self.refused = Some(hs.session);
                    eprintln!(
                        "{WHO}: error: refusing controller '{}' (session {:016x}): {mismatch}",
                        decode_name(&hs.robot_name).unwrap_or("?"),
                        hs.session
                    );
                }
            }
        }
        let now = now_ns();
        if now - self.last_handshake_ns > HANDSHAKE_EVERY_NS {
            self.link.publish_handshake(&self.own)?;
            self.last_handshake_ns = now;
        }
        Ok(())
    }

    /// Takes queued commands; true when one answers the current state (it is in `self.cmd`).
    fn take_command(&mut self) -> anyhow::Result<bool> {
        let mut c = Command::ZERO;
        let n = self.link.receive_latest(&mut c)? as u64;
        if n == 0 {
            return Ok(false);
        }
        self.n.overtaken_commands += n - 1;
        if Some(c.session) != self.controller {
            // A new controller's first command can overtake our reading of its handshake.
            self.handshakes()?;
            if Some(c.session) != self.controller {
                self.n.foreign_commands += 1;
                return Ok(false);
            }
        }
        if c.seq != self.state.seq || c.state_stamp_ns != self.state.stamp_ns {
            self.n.stale(c.seq, self.state.seq);
            return Ok(false);
        }
        if let Err(e) = c.validate(self.state.dof) {
            self.n.invalid_commands += 1;
            eprintln!("{WHO}: error: invalid command for state seq {}: {e}", c.seq);
            return Ok(false);
        }
        let seen = now_ns();
        let rtt = seen.saturating_sub(c.state_stamp_ns);
        let compute = c.stamp_ns.saturating_sub(c.state_received_ns);
        self.n.answer(c.seq, rtt, compute);
        self.cmd = c;
        Ok(true)
    }

    /// Realtime: waits until `deadline_ns` at most for Command[k].
    fn await_until(&mut self, deadline_ns: u64, spin: bool) -> anyhow::Result<bool> {
        loop {
            if self.take_command()? {
                return Ok(true);
            }
            let now = now_ns();
            if now >= deadline_ns || stop_requested() {
                return Ok(false);
            }
            if spin {
                std::hint::spin_loop();
            } else {
                self.link
                    .wait_wakeup(Duration::from_nanos(deadline_ns - now))?;
            }
        }
    }

    /// Lockstep: waits for Command[k] however long it takes, re-sending State[k] when the
    /// controller is silent (a restarted controller has not seen it). False only on stop.
    fn await_lockstep(&mut self, spin: bool) -> anyhow::Result<bool> {
        let mut last_send = now_ns();
        let mut reported = false;
        loop {
            self.handshakes()?;
            if self.controller.is_some() && self.take_command()? {
                return Ok(true);
            }
            if stop_requested() {
                return Ok(false);
            }
            if spin {
                std::hint::spin_loop();
            } else {
                self.link.wait_wakeup(LOCKSTEP_SLICE)?;
            }
            let now = now_ns();
            if now - last_send > LOCKSTEP_RESEND_NS {
                if !reported && self.controller.is_some() {
                    eprintln!(
                        "{WHO}: no command for state seq {} in 100 ms; re-sending it until a controller answers",
                        self.state.seq
                    );
                    reported = true;
                }
                self.link.send(&self.state)?;
                self.n.resends += 1;
                last_send = now;
            }
        }
    }

    /// The torque for this cycle from what arrived (or did not), into `self.tau`.
    fn choose(&mut self, got: bool, realtime: bool, hold_cycles: u32) -> Applied {
        let na = self.tau.len();
        let applied = if got && self.cmd.mode == mode::NORMAL {
            if self.n.consecutive_misses > 0 {
                eprintln!(
                    "{WHO}: commands back at state seq {} after {} missed",
                    self.state.seq, self.n.consecutive_misses
                );
            }
            self.n.consecutive_misses = 0;
            self.tau.copy_from_slice(&self.cmd.tau[..na]);
            if saturate(&mut self.tau, &self.effort) {
                self.n.saturated_commands += 1;
                if self.n.saturated_commands == 1 {
                    eprintln!(
                        "{WHO}: command for state seq {} exceeds the effort limits: applied saturated (counted in saturated_commands)",
                        self.state.seq
                    );
                }
            }
            self.last_good.copy_from_slice(&self.tau);
            Applied::Command
        } else if got {
            self.n.consecutive_misses = 0;
            Applied::Damping
        } else if realtime && self.controller.is_some() {
            self.n.misses += 1;
            self.n.consecutive_misses += 1;
            if self.n.consecutive_misses == 1 {
                eprintln!(
                    "{WHO}: deadline miss at state seq {}: holding the last torque",
                    self.state.seq
                );
            }
            if self.n.consecutive_misses <= u64::from(hold_cycles) {
                self.tau.copy_from_slice(&self.last_good);
                Applied::Hold
            } else {
                if self.n.consecutive_misses == u64::from(hold_cycles) + 1 {
                    eprintln!("{WHO}: fallback: safe damping after {hold_cycles} held cycles");
                }
                Applied::Damping
            }
        } else {
            self.n.no_controller += 1;
            Applied::Damping
        };
        if applied == Applied::Damping {
            self.damp();
        }
        applied
    }

    /// Safe damping τ = −kd·q̇ into `self.tau`.
    fn damp(&mut self) {
        let v = self.plant.measured_joint_velocities();
        for (t, qd) in self.tau.iter_mut().zip(v) {
            *t = -self.damping * qd;
        }
    }

    /// Steps the plant with `self.tau`. When the physics refuses that torque (the plant is
    /// left unchanged) the cycle is stepped with safe damping instead: no command can end
    /// the driver. Only a failing damped step is an error. Returns the status to report.
    fn step(&mut self, k: u64, applied_status: u32) -> anyhow::Result<u32> {
        let Err(e) = self.plant.step(&self.tau) else {
            return Ok(applied_status);
        };
        self.n.failed_steps += 1;
        if self.n.failed_steps == 1 {
            eprintln!(
                "{WHO}: error: stepping the plant at cycle {k} failed ({e}): stepped with safe damping instead (counted in failed_steps)"
            );
        }
        self.damp();
        self.plant
            .step(&self.tau)
            .with_context(|| format!("stepping the plant at cycle {k} with safe damping"))?;
        Ok(status::DAMPING)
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
    let link = DriverLink::driver(&domain, WHO)?;
    link.publish_handshake(&own)?;
    let _monitor = DeadNodeMonitor::start(&domain, WHO, Duration::from_millis(100));
    let na = plant.na();
    let mut d = Driver {
        state: State {
            session: own.session,
            dof: na as u32,
            ..State::ZERO
        },
        plant,
        link,
        own,
        cmd: Command::ZERO,
        tau: vec![0.0; na],
        last_good: vec![0.0; na],
        controller: None,
        refused: None,
        last_handshake_ns: now_ns(),
        floating,
        damping: args.damping,
        effort: intake_efforts(&model),
        hard_stops_before: 0,
        n: Counters::new(period_ns, budget_ns),
    };
    let mut log = args
        .log
        .as_ref()
        .map(|_| StateLog::new(&column_names(d.plant.model()), args.log_max_cycles));
    eprintln!(
        "{WHO}: robot '{}' ({na} joints) on {}, {} at {} us (budget {} us), domain '{}'",
        model.name,
        d.plant.ground_name(),
        if realtime { "realtime" } else { "lockstep" },
        args.period_us,
        budget_ns / 1000,
        domain.name()
    );

    let mut pacer = Pacer::new(period_ns);
    let mut k = 0u64;
    let mut applied_status = 0;
    while !stop_requested() && args.cycles.is_none_or(|n| k < n) {
        d.fill_state(k, applied_status);
        if args.inject_nan_at == Some(k) {
            d.state.q[0] = f64::NAN;
            d.state.status |= status::FAULT_INJECTED;
            eprintln!("{WHO}: fault injection: State[{k}] carries q[0] = NaN");
        }
        let got = if realtime {
            let tick = pacer.wait();
            d.n.wake(tick.release_ns, tick.woke_ns, tick.skipped);
            if tick.skipped > 0 {
                eprintln!(
                    "{WHO}: overrun: woke {:.1} ms late at state seq {k}, skipped {} periods",
                    (tick.woke_ns - tick.release_ns + tick.skipped * period_ns) as f64 / 1e6,
                    tick.skipped
                );
            }
            d.handshakes()?;
            d.publish()?;
            d.n.states += 1;
            d.await_until(tick.release_ns + budget_ns, args.common.rt.poll_replies())?
        } else {
            d.handshakes()?;
            d.publish()?;
            d.n.states += 1;
            d.await_lockstep(args.common.rt.poll_replies())?
        };
        if stop_requested() && !got {
            d.n.unanswered_at_stop += 1;
            break;
        }
        let applied = d.choose(got, realtime, args.hold_cycles);
        applied_status = match applied {
            Applied::Command => 0,
            Applied::Hold => status::HOLDING,
            Applied::Damping => status::DAMPING,
        };
        let t0 = now_ns();
        applied_status = d.step(k, applied_status)?;
        d.n.physics_step.record(now_ns() - t0);
        k += 1;
        d.n.cycles = k;
        if let Some(log) = log.as_mut() {
            let p = &d.plant;
            log.push(
                [k as f64, p.time()]
                    .into_iter()
                    .chain(p.q().iter().copied())
                    .chain(p.v().iter().copied())
                    .chain(p.applied_torque().iter().copied())
                    .chain([f64::from(applied_status)]),
            );
        }
    }

    // Last word: the final state says we are going; the plant holds damping meanwhile. Its
    // seq is the next unused one (states 0..n were sent; a stop while waiting for the answer
    // to state k leaves k unstepped), so that no controller takes it for a repeat of k.
    d.fill_state(d.n.states, status::SHUTTING_DOWN | status::DAMPING);
    d.publish()?;
    eprintln!("{WHO}: stopping after {k} cycles: holding safe damping, final state sent");
    if let (Some(path), Some(log)) = (&args.log, &log) {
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
    let (hard, wake_misses) = (
        d.plant.joint_counters().total_hard_stops(),
        d.link.missed_wake_deadlines(),
    );
    for line in d.n.report(hard, wake_misses) {
        eprintln!("{WHO}: {line}");
    }
    if let Some(path) = &args.stats_out {
        d.n.dump(path, &setup.report, hard, wake_misses)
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
                let damped: Vec<f64> = plant
                    .measured_joint_velocities()
                    .iter()
                    .map(|v| -2.0 * v)
                    .collect();
                plant
                    .step(&damped)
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
