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

/// What [`Loop::wait`] brought: how many new states, when the loop woke and took them, and
/// whether the driver missed the wake-up deadline meanwhile.
struct Wake {
    got: usize,
    woke: u64,
    taken: u64,
    deadline_missed: bool,
}

/// The loop between turns: its ports, the cycle's workspace and what it knows of the driver.
struct Loop<'a> {
    link: &'a ControllerLink,
    own: &'a Handshake,
    cfg: &'a ControllerConfig,
    model: &'a Model,
    plausible: Plausibility,
    c: Cycle<'a>,
    start: u64,
    driver: Option<Peer>,
    last_handshake: u64,
    last_state: u64,
    last_stamp: u64,
    have_state: bool,
    last_answered: Option<(u64, u64)>,
    dead_seen: u64,
    hs: Handshake,
    state: State,
    /// Whether the last turn ran a cycle of the law; if not, the law is told (Law::idle).
    law_ran: bool,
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
    // One blocking wait on the event: (interrupted, the driver missed the wake deadline).
    let mut block = || -> Result<(bool, bool), IpcError> {
        let mut missed = false;
        let r = waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_missed_deadline(&guard) {
                        missed = true;
                    }
                    CallbackProgression::Continue
                },
                POLL,
            )
            .map_err(|e| IpcError::Transfer {
                what: "WaitSet wait",
                detail: format!("{e:?}"),
            })?;
        let interrupted = matches!(
            r,
            WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest
        );
        Ok((interrupted, missed))
    };

    let na = model.joint_names.len();
    let (lower, upper): (Vec<f64>, Vec<f64>) =
        model.limits.iter().map(|l| (l.lower, l.upper)).unzip();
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
    let mut lp = Loop {
        link: &link,
        own: &own,
        cfg,
        model,
        plausible: Plausibility::with_joint_limits(&lower, &upper),
        c,
        start,
        driver: None,
        last_handshake: start,
        last_state: start,
        last_stamp: 0,
        have_state: false,
        last_answered: None,
        dead_seen: monitor.cleaned(),
        hs: Handshake::ZERO,
        state: State::ZERO,
        law_ran: true,
    };
    while !stop_requested() {
        lp.turn(law, &monitor, &mut block, &diag_tx)?;
    }
    send_safe(&link, &mut lp.c)?;
    eprintln!("{WHO}: stopping: sent a final safe command");
    Ok(lp.c.stats)
}

impl Loop<'_> {
    /// One turn, in its named steps: the handshakes, the wait for a state, the watch over
    /// the peers, the state's classification, the law, the answer.
    fn turn(
        &mut self,
        law: &mut dyn Law,
        monitor: &DeadNodeMonitor,
        block: &mut dyn FnMut() -> Result<(bool, bool), IpcError>,
        diag_tx: &Publisher<Ipc, Diagnostics, ()>,
    ) -> Result<(), ControllerError> {
        if !self.law_ran {
            law.idle(self.model);
        }
        self.law_ran = false;
        self.handshakes(law)?;
        let Some(wake) = self.wait(block)? else {
            return Ok(());
        };
        self.watch(law, monitor, &wake)?;
        let Some(peer) = self.classify(&wake)? else {
            return Ok(());
        };
        let age = wake.taken.saturating_sub(self.state.stamp_ns);
        let verdict = self.compute(law, peer, wake.taken, age);
        self.answer(law, peer, verdict, &wake, age, diag_tx)
    }

    /// Accepts a new driver (telling the law its period), re-publishes our handshake,
    /// gives up when no driver came in time.
    fn handshakes(&mut self, law: &mut dyn Law) -> Result<(), ControllerError> {
        if self.accept(law)? {
            self.last_state = now_ns();
        }
        let now = now_ns();
        if self.driver.is_none() && now - self.start > self.cfg.handshake_timeout.as_nanos() as u64
        {
            return Err(ControllerError::NoDriver(self.cfg.handshake_timeout));
        }
        if now - self.last_handshake > HANDSHAKE_EVERY_NS {
            self.link.publish_handshake(self.own)?;
            self.last_handshake = now;
        }
        Ok(())
    }

    /// Reads handshakes; true when a new driver was accepted.
    fn accept(&mut self, law: &mut dyn Law) -> Result<bool, ControllerError> {
        let Some(p) = poll_handshakes(self.link, self.own, self.cfg, self.driver, &mut self.hs)?
        else {
            return Ok(false);
        };
        self.driver = Some(p);
        law.activate(p.period_ns as f64 * 1e-9);
        self.c.stats.drivers += 1;
        self.have_state = false;
        Ok(true)
    }

    /// Waits for the next state: on the clock then spinning (hybrid, while the driver keeps
    /// its schedule), on the event, or spinning; `None` when the wait was interrupted.
    fn wait(
        &mut self,
        block: &mut dyn FnMut() -> Result<(bool, bool), IpcError>,
    ) -> Result<Option<Wake>, ControllerError> {
        let mut deadline_missed = false;
        let mut woke = None;
        let mut early = 0;
        // Hybrid: while the driver keeps its schedule, sleep on the clock until just before
        // the next state is due and busy-poll from there until a period past it. A state
        // that did not come by then (a stalled or restarted driver) sends the loop back to
        // the event until states flow again.
        let hybrid = match (self.cfg.hybrid_ns, self.driver) {
            (Some(margin), Some(d)) if self.have_state && !d.lockstep => {
                let due = self.last_stamp + d.period_ns;
                (now_ns() < due + d.period_ns).then_some((margin, due, d.period_ns))
            }
            _ => None,
        };
        if let Some((margin, due, period)) = hybrid {
            // The event's wake-ups are not waited on: drop the last cycle's, off the
            // critical path (before the sleep).
            self.link.drain_wakeups()?;
            let wake_at = due.saturating_sub(margin);
            if now_ns() < wake_at {
                sleep_until_ns(wake_at);
            }
            let give_up = due + period;
            loop {
                early = self.link.receive_latest(&mut self.state)?;
                if early > 0 || now_ns() >= give_up || stop_requested() {
                    break;
                }
                std::hint::spin_loop();
            }
            woke = Some(now_ns());
        } else if !self.cfg.spin {
            let (interrupted, missed) = block()?;
            deadline_missed = missed;
            woke = Some(now_ns());
            if interrupted {
                return Ok(None);
            }
            self.link.drain_wakeups()?;
        }
        let got = early + self.link.receive_latest(&mut self.state)?;
        let taken = now_ns();
        Ok(Some(Wake {
            got,
            woke: woke.unwrap_or(taken),
            taken,
            deadline_missed,
        }))
    }

    /// A dead driver sends the output safe; a restarted driver's first state may overtake
    /// its handshake, which is then read now rather than the state dropped.
    fn watch(
        &mut self,
        law: &mut dyn Law,
        monitor: &DeadNodeMonitor,
        wake: &Wake,
    ) -> Result<(), ControllerError> {
        if monitor.cleaned() != self.dead_seen {
            self.dead_seen = monitor.cleaned();
            // Only the driver's death: a recorder or `wbc ctl` may die without a glitch.
            // Its ports are gone once the monitor has cleaned it up.
            if self.c.safe.is_none() && self.driver.is_some() && self.link.peer_publishers() == 0 {
                self.c.go_safe(SafeReason::PeerDied, None);
                send_safe(self.link, &mut self.c)?;
            }
        }
        if wake.got > 0 && self.driver.is_none_or(|d| d.session != self.state.session) {
            self.accept(law)?;
        }
        Ok(())
    }

    /// The accepted driver if a new state of its session is to be answered by the law;
    /// otherwise handles the silence (missing state, missed deadline) or the re-sent state.
    fn classify(&mut self, wake: &Wake) -> Result<Option<Peer>, ControllerError> {
        let Some(peer) = self.driver else {
            return Ok(None);
        };
        if wake.got == 0 || self.state.session != peer.session {
            // Before the first state of a driver, silence is not a failure, nor from a
            // lockstep driver (it has no clock; its next state comes when it comes).
            let deadline_missed = wake.deadline_missed && self.have_state && !peer.lockstep;
            let gap = wake.taken.saturating_sub(self.last_state);
            let missing = self.have_state && gap > peer.missing_ns && !peer.lockstep;
            if self.c.safe.is_none() && (deadline_missed || missing) {
                let reason = if deadline_missed {
                    SafeReason::WakeDeadline
                } else {
                    SafeReason::Missing(gap)
                };
                self.c.go_safe(reason, None);
                send_safe(self.link, &mut self.c)?;
            }
            return Ok(None);
        }
        self.last_state = wake.taken;
        self.last_stamp = self.state.stamp_ns;
        self.have_state = true;
        let shutdown = self.state.status & status::SHUTTING_DOWN != 0;
        if self.last_answered == Some((self.state.session, self.state.seq)) && !shutdown {
            // A lockstep driver re-sent the state: answer it again, do not run the law twice.
            self.c.stats.repeats += 1;
            self.c.cmd.stamp_ns = now_ns();
            self.link.send(&self.c.cmd)?;
            return Ok(None);
        }
        Ok(Some(peer))
    }

    /// The state checked (shutdown, validity, plausibility, age) and, if good, the law run.
    fn compute(
        &mut self,
        law: &mut dyn Law,
        peer: Peer,
        taken: u64,
        age: u64,
    ) -> Result<(), SafeReason> {
        let (state, c) = (&self.state, &mut self.c);
        if state.status & status::SHUTTING_DOWN != 0 {
            c.stats.shutdown += 1;
            return Err(SafeReason::Shutdown);
        }
        if let Err(e) = state
            .validate(peer.dof)
            .and_then(|()| state.check_plausible(&self.plausible, taken, self.model.is_floating()))
        {
            c.stats.invalid += 1;
            return Err(SafeReason::Invalid(e));
        }
        if !peer.lockstep && age > peer.stale_ns {
            c.stats.stale += 1;
            return Err(SafeReason::Stale(age));
        }
        c.load(state);
        if c.feet.observe(state) {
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
        } = c;
        self.law_ran = true;
        law.update(model, data, q, v, tau).map_err(SafeReason::Law)
    }

    /// Command[k] sent (normal or safe), the cycle counted and timed, the diagnostics
    /// published (best effort).
    fn answer(
        &mut self,
        law: &mut dyn Law,
        peer: Peer,
        verdict: Result<(), SafeReason>,
        wake: &Wake,
        age: u64,
        diag_tx: &Publisher<Ipc, Diagnostics, ()>,
    ) -> Result<(), ControllerError> {
        let (state, c) = (&self.state, &mut self.c);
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
        c.cmd.state_received_ns = wake.taken;
        let done = now_ns();
        c.cmd.stamp_ns = done;
        self.link.send(&c.cmd)?;
        c.stats
            .sequence(state.session, state.seq, wake.woke, peer.period_ns);
        self.last_answered = Some((state.session, state.seq));
        c.stats.compute.record(done - wake.taken);
        c.stats.state_age.record(age);
        c.stats
            .wake_lateness
            .record(wake.woke.saturating_sub(state.stamp_ns));

        c.diag.seq = state.seq;
        c.diag.compute_ns = done - wake.taken;
        c.diag.state_age_ns = age;
        c.diag.mode = c.cmd.mode;
        law.diagnostics(&mut c.diag);
        c.diag.stamp_ns = now_ns();
        // Diagnostics are best effort: a full or absent recorder never stops the loop.
        if let Ok(sample) = diag_tx.loan_uninit() {
            let _ = sample.write_payload(c.diag).send();
        }
        Ok(())
    }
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
