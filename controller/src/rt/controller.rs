//! The controller's loop: wait for State[k], check it, run the law, publish Command[k];
//! go to the safe output when the state is missing, stale or invalid, and come back when
//! good states return. The law is any [`Law`]; the loop knows nothing of it.

// Over 600 lines: the loop with its driver-session handling and the foot watch, and their tests.

use super::clock::{now_ns, sleep_until_ns};
use super::ipc::{self, ControllerLink, DeadNodeMonitor, Domain, Ipc, IpcError};
use super::signal::stop_requested;
use super::stats::Hist;
use crate::control::law::{Law, LawError};
use crate::model::{Data, Model};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use nalgebra::DVector;
use shm_types::{
    decode_name, foot, handshake_flags, mode, role, service, status, Command, Diagnostics,
    Handshake, HandshakeMismatch, InvalidMessage, NameError, Plausibility, State, MAX_FEET,
};
use std::time::Duration;

/// Settings of [`run`].
#[derive(Debug, Clone)]
pub struct ControllerConfig {
    /// Busy-poll instead of waiting on the WaitSet.
    pub spin: bool,
    /// Sleep until this long before the next state is due, then busy-poll (see
    /// [`RtArgs::hybrid_us`](super::options::RtArgs::hybrid_us)).
    pub hybrid_ns: Option<u64>,
    /// Period (ns) the driver must announce; 0 accepts the driver's.
    pub period_ns: u64,
    /// A realtime state older than this when taken is stale (default: one driver period).
    pub stale_ns: Option<u64>,
    /// No state for this long: safe output (default: 10 driver periods, at least 10 ms).
    pub missing_ns: Option<u64>,
    /// Give up when no driver handshake arrives within this time.
    pub handshake_timeout: Duration,
}

/// Counts of one run, and its histograms. Every command sent is counted once:
/// `commands = normal + safe + repeats`, `cycles = normal + invalid + stale + shutdown`
/// (new states answered) and `safe = invalid + stale + shutdown + unprompted`.
#[derive(Debug)]
pub struct ControllerStats {
    /// New states answered (normal or safe).
    pub cycles: u64,
    /// Normal commands, each answering a new state.
    pub normal: u64,
    /// Safe commands, answering a state or unprompted (not counting repeats).
    pub safe: u64,
    /// States that failed validation (NaN, dof, implausible) or a law that failed.
    pub invalid: u64,
    /// Realtime states older than the stale limit.
    pub stale: u64,
    /// States flagged SHUTTING_DOWN (answered safe).
    pub shutdown: u64,
    /// Safe commands sent without a new state: the driver went silent, missed the wake-up
    /// deadline or died, and the final one at stop.
    pub unprompted: u64,
    /// States received again (a lockstep driver re-sends): the previous command re-sent
    /// without recomputing.
    pub repeats: u64,
    /// States that never reached the loop: gaps in the seq of one driver's states.
    pub lost: u64,
    /// States with a seq below the previous one of the same driver (answered as usual).
    pub out_of_order: u64,
    /// Seq of the current driver's first state and of its latest in-order state.
    pub first_seq: u64,
    pub last_seq: u64,
    /// Transitions into the safe output.
    pub safe_episodes: u64,
    /// Driver handshakes accepted (1 + restarts).
    pub drivers: u64,
    /// Taking the state → command published.
    pub compute: Hist,
    /// State stamp → taken, when the law starts.
    pub state_age: Hist,
    /// State stamp (when the state is due to wake the controller) → the controller's
    /// thread running after its wait (busy-poll: the poll that found it). 0 when the
    /// thread was already awake.
    pub wake_lateness: Hist,
    /// Wake-up to wake-up for consecutive states (seq k−1 then k).
    pub cycle_period: Hist,
    /// |cycle_period − the driver's period|.
    pub period_jitter: Hist,
    /// Driver session of `first_seq`/`last_seq`, and the wake-up of `last_seq`.
    seq_session: Option<u64>,
    last_woke_ns: u64,
}

impl ControllerStats {
    fn new() -> Self {
        ControllerStats {
            cycles: 0,
            normal: 0,
            safe: 0,
            invalid: 0,
            stale: 0,
            shutdown: 0,
            unprompted: 0,
            repeats: 0,
            lost: 0,
            out_of_order: 0,
            first_seq: 0,
            last_seq: 0,
            safe_episodes: 0,
            drivers: 0,
            compute: Hist::new("compute"),
            state_age: Hist::new("state_age"),
            wake_lateness: Hist::new("wake_lateness"),
            cycle_period: Hist::new("cycle_period"),
            period_jitter: Hist::new("period_jitter"),
            seq_session: None,
            last_woke_ns: 0,
        }
    }

    /// Summary lines printed at exit.
    pub fn report(&self) -> Vec<String> {
        vec![
            format!(
                "summary cycles={} normal={} safe={} invalid={} stale={} shutdown={} unprompted={} repeats={} commands={} lost={} out_of_order={} safe_episodes={} drivers={}",
                self.cycles, self.normal, self.safe, self.invalid, self.stale, self.shutdown,
                self.unprompted, self.repeats, self.commands(), self.lost, self.out_of_order,
                self.safe_episodes, self.drivers
            ),
            self.compute.summary(),
            self.state_age.summary(),
            self.wake_lateness.summary(),
            self.cycle_period.summary(),
            self.period_jitter.summary(),
        ]
    }

    /// Commands sent: `normal + safe + repeats`.
    pub fn commands(&self) -> u64 {
        self.normal + self.safe + self.repeats
    }

    /// Every counter by name, as dumped for `wbc latency` (`duplicated` = repeats).
    pub fn counters(&self) -> [(&'static str, u64); 15] {
        [
            ("cycles", self.cycles),
            ("normal", self.normal),
            ("safe", self.safe),
            ("invalid", self.invalid),
            ("stale", self.stale),
            ("shutdown", self.shutdown),
            ("unprompted", self.unprompted),
            ("commands", self.commands()),
            ("duplicated", self.repeats),
            ("lost", self.lost),
            ("out_of_order", self.out_of_order),
            ("first_seq", self.first_seq),
            ("last_seq", self.last_seq),
            ("safe_episodes", self.safe_episodes),
            ("drivers", self.drivers),
        ]
    }

    /// Every histogram, as dumped for `wbc latency`.
    pub fn histograms(&self) -> [&Hist; 5] {
        [
            &self.compute,
            &self.state_age,
            &self.wake_lateness,
            &self.cycle_period,
            &self.period_jitter,
        ]
    }

    /// Accounts for a new (not repeated) state `seq` of driver `session` woken at
    /// `woke_ns`; `period_ns` is the driver's period.
    fn sequence(&mut self, session: u64, seq: u64, woke_ns: u64, period_ns: u64) {
        if self.seq_session != Some(session) {
            self.seq_session = Some(session);
            self.first_seq = seq;
        } else if seq <= self.last_seq {
            self.out_of_order += 1;
            return;
        } else {
            self.lost += seq - self.last_seq - 1;
            if seq == self.last_seq + 1 {
                let interval = woke_ns.saturating_sub(self.last_woke_ns);
                self.cycle_period.record(interval);
                self.period_jitter.record(interval.abs_diff(period_ns));
            }
        }
        self.last_seq = seq;
        self.last_woke_ns = woke_ns;
    }
}

/// Why the controller stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("refusing driver '{robot}' (session {session:016x}): {mismatch}")]
    Refused {
        robot: String,
        session: u64,
        mismatch: HandshakeMismatch,
    },
    #[error("no driver handshake within {0:?} (is a driver running in this --domain?)")]
    NoDriver(Duration),
    #[error("the model cannot go on the wire: {0}")]
    Name(#[from] NameError),
}

/// The driver we accepted.
#[derive(Debug, Clone, Copy)]
struct Peer {
    session: u64,
    dof: u32,
    period_ns: u64,
    lockstep: bool,
    stale_ns: u64,
    missing_ns: u64,
}

/// Why a cycle's output is the safe one.
#[derive(Debug, Clone)]
enum SafeReason {
    Invalid(InvalidMessage),
    Law(LawError),
    Stale(u64),
    Missing(u64),
    WakeDeadline,
    PeerDied,
    Shutdown,
}

impl std::fmt::Display for SafeReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SafeReason::Invalid(e) => write!(f, "error: invalid state: {e}"),
            SafeReason::Law(e) => write!(f, "error: {e}"),
            SafeReason::Stale(age) => write!(f, "stale state ({:.3} ms old)", *age as f64 / 1e6),
            SafeReason::Missing(gap) => write!(f, "no state for {:.1} ms", *gap as f64 / 1e6),
            SafeReason::WakeDeadline => write!(f, "driver missed the iceoryx2 wake deadline"),
            SafeReason::PeerDied => write!(f, "a peer node died"),
            SafeReason::Shutdown => write!(f, "driver is shutting down"),
        }
    }
}

/// Longest blocking wait of one loop turn (handshakes and the stop flag are checked between).
const POLL: Duration = Duration::from_millis(5);
/// The controller's handshake is re-published this often (a restarted driver may have
/// missed it).
const HANDSHAKE_EVERY_NS: u64 = 200_000_000;
/// Handshake re-publications (50 ms apart) before exiting on a refused driver.
const REFUSAL_LINGER_ROUNDS: usize = 6;
/// Dead-node scan interval of the monitor thread.
const MONITOR_EVERY: Duration = Duration::from_millis(100);

const WHO: &str = "wbc-controller";

/// The controller's own handshake for `model`.
pub fn controller_handshake(
    model: &Model,
    period_ns: u64,
    session: u64,
) -> Result<Handshake, NameError> {
    let flags = if model.is_floating() {
        handshake_flags::FLOATING_BASE
    } else {
        0
    };
    Handshake::new(
        role::CONTROLLER,
        &model.name,
        &model.joint_names,
        flags,
        period_ns,
        session,
    )
}

/// Reads driver handshakes: returns the newly accepted driver, if one arrived whose
/// session differs from `current`'s; a mismatching one is refused with an error.
fn poll_handshakes(
    link: &ControllerLink,
    own: &Handshake,
    cfg: &ControllerConfig,
    current: Option<Peer>,
    hs: &mut Handshake,
) -> Result<Option<Peer>, ControllerError> {
    let mut accepted = None;
    while link.receive_handshake(hs)? {
        if current.is_some_and(|d| d.session == hs.session)
            || accepted.is_some_and(|d: Peer| d.session == hs.session)
        {
            continue;
        }
        let robot = decode_name(&hs.robot_name).unwrap_or("?").to_string();
        if let Err(mismatch) = own.check_peer(hs) {
            // Linger so the driver still reads our handshake and reports its side too
            // (a dead publisher's samples vanish with it).
            for _ in 0..REFUSAL_LINGER_ROUNDS {
                link.publish_handshake(own)?;
                std::thread::sleep(Duration::from_millis(50));
            }
            return Err(ControllerError::Refused {
                robot,
                session: hs.session,
                mismatch,
            });
        }
        // check_peer keeps a driver's period within PERIOD_NS_MIN..=PERIOD_NS_MAX.
        let period = hs.period_ns.max(1);
        let lockstep = hs.flags & handshake_flags::LOCKSTEP != 0;
        accepted = Some(Peer {
            session: hs.session,
            dof: hs.dof,
            period_ns: hs.period_ns,
            lockstep,
            stale_ns: cfg.stale_ns.unwrap_or(period),
            missing_ns: cfg
                .missing_ns
                .unwrap_or(period.saturating_mul(10).max(10_000_000)),
        });
        eprintln!(
            "{WHO}: accepted driver '{robot}' session {:016x} (dof {}, period {} us, {})",
            hs.session,
            hs.dof,
            hs.period_ns / 1000,
            if lockstep { "lockstep" } else { "realtime" }
        );
        link.publish_handshake(own)?;
    }
    Ok(accepted)
}

/// Mutable state of the loop besides the ports.
struct Cycle<'a> {
    model: &'a Model,
    data: Data,
    q: DVector<f64>,
    v: DVector<f64>,
    tau: Vec<f64>,
    cmd: Command,
    diag: Diagnostics,
    safe: Option<SafeReason>,
    stats: ControllerStats,
    feet: FeetWatch,
}

/// The driver's IN_CONTACT bits per foot, debounced: a foot is lost after
/// [`FeetWatch::OFF_CYCLES`] cycles without contact, once the driver has reported contact
/// for it in this session (a driver that never sets the bit has no foot sensing: nothing is
/// ever lost).
#[derive(Default)]
struct FeetWatch {
    session: u64,
    seen: [bool; MAX_FEET],
    off: [u32; MAX_FEET],
    lost: [bool; MAX_FEET],
}

impl FeetWatch {
    const OFF_CYCLES: u32 = 3;

    /// Whether the lost set changed with this state.
    fn observe(&mut self, s: &State) -> bool {
        let before = self.lost;
        if s.session != self.session {
            *self = FeetWatch {
                session: s.session,
                ..FeetWatch::default()
            };
        }
        for (i, f) in s.feet.iter().enumerate() {
            let touch = f.flags & foot::IN_CONTACT != 0;
            self.seen[i] |= touch;
            self.off[i] = if touch {
                0
            } else {
                self.off[i].saturating_add(1)
            };
            self.lost[i] = self.seen[i] && self.off[i] >= Self::OFF_CYCLES;
        }
        self.lost != before
    }
}

impl Cycle<'_> {
    /// Copies the state into the model's (q, v) layout.
    fn load(&mut self, s: &State) {
        let na = self.tau.len();
        let (bq, bv) = (self.model.nq - na, self.model.base_nv());
        if self.model.is_floating() {
            self.q.as_mut_slice()[..7].copy_from_slice(&s.base_pose);
            self.v.as_mut_slice()[..6].copy_from_slice(&s.base_twist);
        }
        self.q.as_mut_slice()[bq..].copy_from_slice(&s.q[..na]);
        self.v.as_mut_slice()[bv..].copy_from_slice(&s.v[..na]);
    }

    /// Enters (or stays in) the safe output; prints on the transition, and on the first
    /// invalid state of an episode that began for another reason.
    fn go_safe(&mut self, reason: SafeReason, seq: Option<u64>) {
        let invalid = |r: &SafeReason| matches!(r, SafeReason::Invalid(_) | SafeReason::Law(_));
        let report = match &self.safe {
            None => {
                self.stats.safe_episodes += 1;
                true
            }
            Some(was) => invalid(&reason) && !invalid(was),
        };
        if report {
            match seq {
                Some(k) => eprintln!("{WHO}: SAFE at state seq {k}: {reason}"),
                None => eprintln!("{WHO}: SAFE: {reason}"),
            }
        }
        self.safe = Some(reason);
        self.cmd.mode = mode::SAFE;
        self.cmd.tau.fill(0.0);
    }

    fn go_normal(&mut self, seq: u64) {
        if let Some(was) = self.safe.take() {
            eprintln!("{WHO}: resumed normal control at state seq {seq} (was safe: {was})");
        }
        self.cmd.mode = mode::NORMAL;
        let na = self.tau.len();
        self.cmd.tau[..na].copy_from_slice(&self.tau);
    }
}

/// Runs the controller until SIGINT/SIGTERM (then sends a final safe command), a refused
/// driver, or an iceoryx2 failure.
pub fn run(
    domain: &Domain,
    model: &Model,
    law: &mut dyn Law,
    cfg: &ControllerConfig,
) -> Result<ControllerStats, ControllerError> {
    for node in domain.clean_dead_nodes() {
        eprintln!("{WHO}: removed stale resources of dead node {node}");
    }
    let link = ControllerLink::controller(domain, WHO)?;
    let diag_tx: Publisher<Ipc, Diagnostics, ()> =
        ipc::publisher(link.node(), service::DIAGNOSTICS)?;
    let session = ipc::new_session();
    let own = controller_handshake(model, cfg.period_ns, session)?;
    link.publish_handshake(&own)?;
    let monitor = DeadNodeMonitor::start(domain, WHO, MONITOR_EVERY);
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| IpcError::Transfer {
            what: "create WaitSet",
            detail: format!("{e:?}"),
        })?;
    let guard = waitset
        .attach_deadline(link.listener(), link.wake_deadline())
        .map_err(|e| IpcError::Transfer {
            what: "attach to WaitSet",
            detail: format!("{e:?}"),
        })?;

    let na = model.joint_names.len();
    let (lower, upper): (Vec<f64>, Vec<f64>) =
        model.limits.iter().map(|l| (l.lower, l.upper)).unzip();
    let plausible = Plausibility::with_joint_limits(&lower, &upper);
    let mut c = Cycle {
        model,
        data: Data::new(model),
        q: DVector::from_vec(crate::model::configuration::neutral(model)),
        v: DVector::zeros(model.nv),
        tau: vec![0.0; na],
        cmd: Command::ZERO,
        diag: Diagnostics::ZERO,
        safe: None,
        stats: ControllerStats::new(),
        feet: FeetWatch::default(),
    };
    c.cmd.session = session;
    c.cmd.dof = na as u32;
    c.cmd.mode = mode::SAFE;

    let start = now_ns();
    let mut driver: Option<Peer> = None;
    let mut last_handshake = start;
    let mut last_state = start;
    let mut last_stamp = 0;
    let mut have_state = false;
    let mut last_answered: Option<(u64, u64)> = None;
    let mut dead_seen = monitor.cleaned();
    let mut hs = Handshake::ZERO;
    let mut state = State::ZERO;
    // Whether the last turn ran a cycle of the law; if not, the law is told (Law::idle).
    let mut law_ran = true;

    while !stop_requested() {
        if !law_ran {
            law.idle(model);
        }
        law_ran = false;
        if let Some(p) = poll_handshakes(&link, &own, cfg, driver, &mut hs)? {
            driver = Some(p);
            law.set_period(p.period_ns as f64 * 1e-9);
            c.stats.drivers += 1;
            last_state = now_ns();
            have_state = false;
        }
        let now = now_ns();
        if driver.is_none() && now - start > cfg.handshake_timeout.as_nanos() as u64 {
            return Err(ControllerError::NoDriver(cfg.handshake_timeout));
        }
        if now - last_handshake > HANDSHAKE_EVERY_NS {
            link.publish_handshake(&own)?;
            last_handshake = now;
        }

        let mut deadline_missed = false;
        let mut woke = None;
        let mut early = 0;
        // Hybrid: while the driver keeps its schedule, sleep on the clock until just before
        // the next state is due and busy-poll from there until a period past it. A state
        // that did not come by then (a stalled or restarted driver) sends the loop back to
        // the event until states flow again.
        let hybrid = match (cfg.hybrid_ns, driver) {
            (Some(margin), Some(d)) if have_state && !d.lockstep => {
                let due = last_stamp + d.period_ns;
                (now_ns() < due + d.period_ns).then_some((margin, due, d.period_ns))
            }
            _ => None,
        };
        if let Some((margin, due, period)) = hybrid {
            // The event's wake-ups are not waited on: drop the last cycle's, off the
            // critical path (before the sleep).
            link.drain_wakeups()?;
            let wake_at = due.saturating_sub(margin);
            if now_ns() < wake_at {
                sleep_until_ns(wake_at);
            }
            let give_up = due + period;
            loop {
                early = link.receive_latest(&mut state)?;
                if early > 0 || now_ns() >= give_up || stop_requested() {
                    break;
                }
                std::hint::spin_loop();
            }
            woke = Some(now_ns());
        } else if !cfg.spin {
            let r = waitset
                .wait_and_process_once_with_timeout(
                    |id| {
                        if id.has_missed_deadline(&guard) {
                            deadline_missed = true;
                        }
                        CallbackProgression::Continue
                    },
                    POLL,
                )
                .map_err(|e| IpcError::Transfer {
                    what: "WaitSet wait",
                    detail: format!("{e:?}"),
                })?;
            woke = Some(now_ns());
            if matches!(
                r,
                WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest
            ) {
                continue;
            }
            link.drain_wakeups()?;
        }
        let got = early + link.receive_latest(&mut state)?;
        let taken = now_ns();
        let woke = woke.unwrap_or(taken);

        if monitor.cleaned() != dead_seen {
            dead_seen = monitor.cleaned();
            // Only the driver's death: a recorder or `wbc ctl` may die without a glitch.
            // Its ports are gone once the monitor has cleaned it up.
            if c.safe.is_none() && driver.is_some() && link.peer_publishers() == 0 {
                c.go_safe(SafeReason::PeerDied, None);
                send_safe(&link, &mut c)?;
            }
        }
        if got > 0 && driver.is_none_or(|d| d.session != state.session) {
            // A (re)started driver's first state can overtake our reading of its
            // handshake: read handshakes now rather than drop the state.
            if let Some(p) = poll_handshakes(&link, &own, cfg, driver, &mut hs)? {
                driver = Some(p);
                law.set_period(p.period_ns as f64 * 1e-9);
                c.stats.drivers += 1;
                have_state = false;
            }
        }
        let Some(peer) = driver else { continue };
        if got == 0 || state.session != peer.session {
            // Before the first state of a driver, silence is not a failure, nor from a
            // lockstep driver (it has no clock; its next state comes when it comes).
            deadline_missed &= have_state && !peer.lockstep;
            let gap = taken.saturating_sub(last_state);
            let missing = have_state && gap > peer.missing_ns && !peer.lockstep;
            if c.safe.is_none() && (deadline_missed || missing) {
                let reason = if deadline_missed {
                    SafeReason::WakeDeadline
                } else {
                    SafeReason::Missing(gap)
                };
                c.go_safe(reason, None);
                send_safe(&link, &mut c)?;
            }
            continue;
        }
        last_state = taken;
        last_stamp = state.stamp_ns;
        have_state = true;
        let shutdown = state.status & status::SHUTTING_DOWN != 0;
        if last_answered == Some((state.session, state.seq)) && !shutdown {
            // A lockstep driver re-sent the state: answer it again, do not run the law twice.
            c.stats.repeats += 1;
            c.cmd.stamp_ns = now_ns();
            link.send(&c.cmd)?;
            continue;
        }

        let age = taken.saturating_sub(state.stamp_ns);
        let verdict = if shutdown {
            c.stats.shutdown += 1;
            Err(SafeReason::Shutdown)
        } else if let Err(e) = state
            .validate(peer.dof)
            .and_then(|()| state.check_plausible(&plausible, taken, model.is_floating()))
        {
            c.stats.invalid += 1;
            Err(SafeReason::Invalid(e))
        } else if !peer.lockstep && age > peer.stale_ns {
            c.stats.stale += 1;
            Err(SafeReason::Stale(age))
        } else {
            c.load(&state);
            if c.feet.observe(&state) {
                law.set_supports_lost(&c.feet.lost);
                eprintln!(
                    "{WHO}: feet out of contact (left, right): {:?}; their planned wrench is held at zero",
                    c.feet.lost
                );
            }
            let Cycle {
                model,
                data,
                q,
                v,
                tau,
                ..
            } = &mut c;
            law_ran = true;
            law.update(model, data, q, v, tau).map_err(SafeReason::Law)
        };
        match verdict {
            Ok(()) => {
                c.go_normal(state.seq);
                c.stats.normal += 1;
            }
            Err(reason) => {
                if matches!(reason, SafeReason::Law(_)) {
                    c.stats.invalid += 1;
                }
                c.go_safe(reason, Some(state.seq));
                c.stats.safe += 1;
            }
        }
        c.stats.cycles += 1;
        c.cmd.seq = state.seq;
        c.cmd.state_stamp_ns = state.stamp_ns;
        c.cmd.state_received_ns = taken;
        let done = now_ns();
        c.cmd.stamp_ns = done;
        link.send(&c.cmd)?;
        c.stats
            .sequence(state.session, state.seq, woke, peer.period_ns);
        last_answered = Some((state.session, state.seq));
        c.stats.compute.record(done - taken);
        c.stats.state_age.record(age);
        c.stats
            .wake_lateness
            .record(woke.saturating_sub(state.stamp_ns));

        c.diag.seq = state.seq;
        c.diag.compute_ns = done - taken;
        c.diag.state_age_ns = age;
        c.diag.mode = c.cmd.mode;
        law.diagnostics(&mut c.diag);
        c.diag.stamp_ns = now_ns();
        // Diagnostics are best effort: a full or absent recorder never stops the loop.
        if let Ok(sample) = diag_tx.loan_uninit() {
            let _ = sample.write_payload(c.diag).send();
        }
    }

    send_safe(&link, &mut c)?;
    eprintln!("{WHO}: stopping: sent a final safe command");
    Ok(c.stats)
}

/// Publishes an unprompted safe command, echoing the last state answered.
fn send_safe(link: &ControllerLink, c: &mut Cycle) -> Result<(), IpcError> {
    c.stats.safe += 1;
    c.stats.unprompted += 1;
    c.cmd.mode = mode::SAFE;
    c.cmd.tau.fill(0.0);
    c.cmd.stamp_ns = now_ns();
    link.send(&c.cmd)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A foot is lost after 3 states without contact, only once contact was reported in the
    /// session; contact again restores it; a new session starts over.
    #[test]
    fn feet_watch_debounces_and_needs_sensing() {
        let mut w = FeetWatch::default();
        let mut s = State::ZERO;
        s.session = 7;
        // No foot sensing: never lost.
        for _ in 0..10 {
            assert!(!w.observe(&s));
        }
        s.feet[0].flags = foot::IN_CONTACT;
        s.feet[1].flags = foot::IN_CONTACT;
        assert!(!w.observe(&s));
        s.feet[1].flags = 0;
        assert!(!w.observe(&s));
        assert!(!w.observe(&s));
        assert!(w.observe(&s), "third state without contact");
        assert_eq!(w.lost, [false, true]);
        assert!(!w.observe(&s));
        s.feet[1].flags = foot::IN_CONTACT;
        assert!(w.observe(&s));
        assert_eq!(w.lost, [false, false]);
        s.feet[1].flags = 0;
        for _ in 0..3 {
            w.observe(&s);
        }
        assert_eq!(w.lost, [false, true]);
        s.session = 8;
        assert!(w.observe(&s), "a new session forgets the lost foot");
        assert_eq!(w.lost, [false, false]);
    }

    #[test]
    fn sequence_accounting() {
        let mut s = ControllerStats::new();
        let ms = 1_000_000;
        // Driver A: 5, 6, 9 (7 and 8 lost), 8 (out of order), 10.
        for (seq, t) in [
            (5, 0),
            (6, ms),
            (9, 4 * ms),
            (8, 5 * ms),
            (10, 5 * ms + ms / 2),
        ] {
            s.sequence(1, seq, t, ms);
        }
        assert_eq!(
            (s.first_seq, s.last_seq, s.lost, s.out_of_order),
            (5, 10, 2, 1)
        );
        // Periods only between consecutive seqs: 5→6 (1 ms) and 9→10 (1.5 ms).
        assert_eq!(s.cycle_period.len(), 2);
        assert_eq!(s.period_jitter.len(), 2);
        assert!(s.period_jitter.quantile(1.0).abs_diff(ms / 2) < 1000);
        // A restarted driver starts a new span; no period across the restart.
        s.sequence(2, 0, 10 * ms, ms);
        s.sequence(2, 1, 11 * ms, ms);
        assert_eq!((s.first_seq, s.last_seq, s.lost), (0, 1, 2));
        assert_eq!(s.cycle_period.len(), 3);
    }
}
