//! The driver's loop: publish State[k], take Command[k] (lockstep: however long it takes;
//! realtime: by t_k + budget), choose the torque, let the hardware apply it.

use crate::clock::{now_ns, Pacer};
use crate::counters::Counters;
use crate::hardware::Hardware;
use crate::link::{DeadNodeMonitor, Domain, DriverLink, IpcError};
use crate::policy::{classify, Fallback, Intake, Output};
use shm_types::{decode_name, handshake_flags, status, Command, Handshake, State};
use std::fmt::{Debug, Display};
use std::time::Duration;

/// Own handshake re-published this often.
const HANDSHAKE_EVERY_NS: u64 = 200_000_000;
/// Lockstep: wait slice for a command, and the silence after which State[k] is re-sent.
const LOCKSTEP_SLICE: Duration = Duration::from_millis(10);
const LOCKSTEP_RESEND_NS: u64 = 100_000_000;
/// Dead nodes of the domain are looked for this often, off the RT path.
const DEAD_NODE_SCAN: Duration = Duration::from_millis(100);

/// How the driver runs; the mode and the period are its handshake's.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    /// Node name and prefix of every line the driver prints.
    pub who: &'static str,
    /// Realtime: `Command[k]` must arrive this many ns after the release of `State[k]`.
    pub budget_ns: u64,
    /// After a miss, hold the last good torque this many cycles, then damp.
    pub hold_cycles: u32,
    /// Busy-poll for commands instead of blocking on their wake-up event.
    pub spin: bool,
}

/// Why the driver could not start.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error(transparent)]
    Link(#[from] IpcError),
    #[error("budget: {budget_ns} ns must be positive and below the period ({period_ns} ns)")]
    Budget { budget_ns: u64, period_ns: u64 },
}

/// Why a run ended early: the ports, or the hardware's own error.
#[derive(Debug, thiserror::Error)]
pub enum RunError<E: Debug + Display> {
    #[error(transparent)]
    Link(#[from] IpcError),
    #[error("{0}")]
    Hardware(E),
}

/// The driver side of one robot: its ports, the protocol state, the fallback.
pub struct Driver {
    cfg: Config,
    link: DriverLink,
    p: Peering,
    fallback: Fallback,
    _monitor: DeadNodeMonitor,
}

/// What the driver knows of the exchange: its handshake and state, the controller it
/// accepted (or refused), the command taken, and the counters.
struct Peering {
    who: &'static str,
    own: Handshake,
    state: State,
    cmd: Command,
    controller: Option<u64>,
    refused: Option<u64>,
    last_handshake_ns: u64,
    n: Counters,
}

impl Driver {
    /// Opens the driver's services in `domain` as node `cfg.who` and publishes `own`
    /// (role DRIVER; its flags say lockstep or realtime, its period the cycle).
    pub fn open(domain: &Domain, own: Handshake, cfg: Config) -> Result<Driver, DriverError> {
        Driver::with_link(domain, DriverLink::driver(domain, cfg.who)?, own, cfg)
    }

    /// As [`Driver::open`] on a link already open (e.g. one that read the controller's
    /// handshake first, to mirror its joints).
    pub fn with_link(
        domain: &Domain,
        link: DriverLink,
        own: Handshake,
        cfg: Config,
    ) -> Result<Driver, DriverError> {
        if cfg.budget_ns == 0 || cfg.budget_ns >= own.period_ns {
            return Err(DriverError::Budget {
                budget_ns: cfg.budget_ns,
                period_ns: own.period_ns,
            });
        }
        link.publish_handshake(&own)?;
        let monitor = DeadNodeMonitor::start(domain, cfg.who, DEAD_NODE_SCAN);
        Ok(Driver {
            fallback: Fallback::new(cfg.who, own.dof as usize, cfg.hold_cycles),
            p: Peering {
                who: cfg.who,
                state: State {
                    session: own.session,
                    dof: own.dof,
                    ..State::ZERO
                },
                cmd: Command::ZERO,
                controller: None,
                refused: None,
                last_handshake_ns: now_ns(),
                n: Counters::new(own.period_ns, cfg.budget_ns),
                own,
            },
            cfg,
            link,
            _monitor: monitor,
        })
    }

    /// Paced on the clock with a deadline budget (else lockstep).
    pub fn realtime(&self) -> bool {
        self.p.own.flags & handshake_flags::LOCKSTEP == 0
    }

    pub fn counters(&self) -> &Counters {
        &self.p.n
    }

    /// Our wake-up notifications later than the service deadline after the previous one.
    pub fn wake_deadline_misses(&self) -> u64 {
        self.link.missed_wake_deadlines()
    }

    /// Runs `cycles` cycles (None: until `stop`), then publishes a last state flagged
    /// SHUTTING_DOWN and DAMPING. Returns the cycles stepped.
    pub fn run<H: Hardware>(
        &mut self,
        hw: &mut H,
        cycles: Option<u64>,
        stop: impl Fn() -> bool,
    ) -> Result<u64, RunError<H::Error>> {
        let realtime = self.realtime();
        let period_ns = self.p.own.period_ns;
        let mut pacer = Pacer::new(period_ns);
        let mut k = 0u64;
        let mut applied = Output::Command;
        while !stop() && cycles.is_none_or(|n| k < n) {
            let deadline = if realtime {
                let tick = pacer.wait();
                self.p.n.wake(&tick);
                hw.on_wake(&tick);
                if tick.skipped > 0 {
                    eprintln!(
                        "{}: overrun: woke {:.1} ms late at state seq {k}, skipped {} periods",
                        self.cfg.who,
                        (tick.woke_ns - tick.release_ns + tick.skipped * period_ns) as f64 / 1e6,
                        tick.skipped
                    );
                }
                Some(tick.release_ns + self.cfg.budget_ns)
            } else {
                None
            };
            self.p.read(hw, k, applied.status())?;
            self.p.handshakes(&self.link)?;
            self.p.publish(&self.link)?;
            self.p.n.states += 1;
            let got = match deadline {
                Some(d) => self.link.wait_for(d, self.cfg.spin, &stop, |link| {
                    self.p.take_command(link, hw)
                })?,
                None => self.await_lockstep(hw, &stop)?,
            };
            if stop() && !got {
                self.p.n.unanswered_at_stop += 1;
                break;
            }
            let owed = realtime && self.p.controller.is_some();
            let cmd = got.then_some(&self.p.cmd);
            let output = self.fallback.choose(k, cmd, owed, hw, &mut self.p.n);
            applied = hw
                .write(k, self.fallback.tau(), output)
                .map_err(RunError::Hardware)?;
            k += 1;
            self.p.n.cycles = k;
        }
        // Last word: the final state says we are going. Its seq is the next unused one
        // (a stop while waiting for the answer to state k leaves k unstepped), so that no
        // controller takes it for a repeat of k.
        let seq = self.p.n.states;
        self.p
            .read(hw, seq, status::SHUTTING_DOWN | status::DAMPING)?;
        self.p.publish(&self.link)?;
        eprintln!(
            "{}: stopping after {k} cycles: holding safe damping, final state sent",
            self.cfg.who
        );
        Ok(k)
    }

    /// Lockstep: waits for Command[k] however long it takes, re-sending State[k] when the
    /// controller is silent (a restarted controller has not seen it). False only on stop.
    fn await_lockstep<H: Hardware>(
        &mut self,
        hw: &mut H,
        stop: &impl Fn() -> bool,
    ) -> Result<bool, IpcError> {
        let (link, p) = (&self.link, &mut self.p);
        let mut last_send = now_ns();
        let mut reported = false;
        loop {
            p.handshakes(link)?;
            if p.controller.is_some() && p.take_command(link, hw)? {
                return Ok(true);
            }
            if stop() {
                return Ok(false);
            }
            if self.cfg.spin {
                std::hint::spin_loop();
            } else {
                link.wait_wakeup(LOCKSTEP_SLICE)?;
            }
            let now = now_ns();
            if now - last_send > LOCKSTEP_RESEND_NS {
                if !reported && p.controller.is_some() {
                    eprintln!(
                        "{}: no command for state seq {} in 100 ms; re-sending it until a controller answers",
                        p.who, p.state.seq
                    );
                    reported = true;
                }
                link.send(&p.state)?;
                p.n.resends += 1;
                last_send = now;
            }
        }
    }
}

impl Peering {
    /// The hardware's state for cycle `seq`, with the driver's fields and status bits.
    fn read<H: Hardware>(
        &mut self,
        hw: &mut H,
        seq: u64,
        status: u32,
    ) -> Result<(), RunError<H::Error>> {
        let s = &mut self.state;
        s.seq = seq;
        s.session = self.own.session;
        s.dof = self.own.dof;
        s.missed_commands = self.n.misses;
        s.status = status;
        hw.read(seq, s).map_err(RunError::Hardware)
    }

    fn publish(&mut self, link: &DriverLink) -> Result<(), IpcError> {
        self.state.stamp_ns = now_ns();
        link.send(&self.state)
    }

    /// Reads controller handshakes: accepts a matching one, refuses (and reports) others;
    /// re-publishes ours periodically.
    fn handshakes(&mut self, link: &DriverLink) -> Result<(), IpcError> {
        let mut hs = Handshake::ZERO;
        while link.receive_handshake(&mut hs)? {
            if Some(hs.session) == self.controller || Some(hs.session) == self.refused {
                continue;
            }
            let robot = decode_name(&hs.robot_name).unwrap_or("?");
            match self.own.check_peer(&hs) {
                Ok(()) => {
                    self.controller = Some(hs.session);
                    self.n.controllers += 1;
                    eprintln!(
                        "{}: accepted controller '{robot}' session {:016x}",
                        self.who, hs.session
                    );
                    link.publish_handshake(&self.own)?;
                }
                Err(mismatch) => {
                    self.refused = Some(hs.session);
                    eprintln!(
                        "{}: error: refusing controller '{robot}' (session {:016x}): {mismatch}",
                        self.who, hs.session
                    );
                }
            }
        }
        let now = now_ns();
        if now - self.last_handshake_ns > HANDSHAKE_EVERY_NS {
            link.publish_handshake(&self.own)?;
            self.last_handshake_ns = now;
        }
        Ok(())
    }

    /// Takes queued commands; true when one answers the current state (it is in `self.cmd`).
    fn take_command<H: Hardware>(
        &mut self,
        link: &DriverLink,
        hw: &mut H,
    ) -> Result<bool, IpcError> {
        let mut c = Command::ZERO;
        let n = link.receive_latest(&mut c)? as u64;
        if n == 0 {
            return Ok(false);
        }
        self.n.overtaken_commands += n - 1;
        if Some(c.session) != self.controller {
            // A new controller's first command can overtake our reading of its handshake.
            self.handshakes(link)?;
        }
        match classify(&c, &self.state, self.controller) {
            Intake::Foreign => {
                self.n.foreign_commands += 1;
                Ok(false)
            }
            Intake::Stale => {
                self.n.stale(c.seq, self.state.seq);
                Ok(false)
            }
            Intake::Invalid(e) => {
                self.n.invalid_commands += 1;
                eprintln!(
                    "{}: error: invalid command for state seq {}: {e}",
                    self.who, c.seq
                );
                Ok(false)
            }
            Intake::Answer => {
                let rtt = now_ns().saturating_sub(c.state_stamp_ns);
                self.n.answer(c.seq);
                hw.on_answer(rtt, c.stamp_ns.saturating_sub(c.state_received_ns));
                self.cmd = c;
                Ok(true)
            }
        }
    }
}
