//! `wbc latency --domain D`: measure a loop that is already running, from its messages
//! alone. Every message carries CLOCK_MONOTONIC stamps (the state's publication, and in
//! the command the state's stamp echoed, when the controller took the state and when it
//! published the command), so an observer that subscribes to State and Command reads
//! transport, compute and age without touching either process. What only the processes
//! see (when the plant received the command, its own wake-up against its release) is not
//! on the wire: for those, start the loop with `wbc latency` itself.
//!
//! The observer adds one subscriber to each service (the publisher's send delivers one more
//! sample) and no wake-up listener (the publishers' notify costs no more): it polls every
//! [`POLL_NS`] under the default scheduler, and counts the states it missed itself (the
//! plant's seq never skips).

use super::floor::histogram;
use super::report::Report;
use super::{supervise, LatencyArgs};
use anyhow::{anyhow, bail, Context, Result};
use controller::rt::clock::{now_ns, sleep_until_ns};
use controller::rt::ipc::{self, Domain};
use controller::rt::signal::stop_requested;
use hdrhistogram::Histogram;
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{PortFactory, ServiceName, ZeroCopySend};
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use shm_types::{decode_name, handshake_flags, qos, service, Command, Handshake, State};
use std::collections::BTreeMap;
use std::fmt::Debug;
use std::time::Duration;

/// Polling interval: the subscribers queue 4 samples, so at 1 kHz the observer may stall
/// about 3 ms before it misses one (and counts it).
pub const POLL_NS: u64 = 500_000;
/// How long to wait for the running driver's handshake.
const HANDSHAKE_WAIT_NS: u64 = 15_000_000_000;
/// Recent states remembered to match the commands that answer them.
const RING: usize = 64;

/// What the observer measured.
#[derive(Debug)]
pub struct Observed {
    /// "wire.*" histograms, ns.
    pub histograms: Vec<(String, Histogram<u64>)>,
    pub counters: BTreeMap<String, u64>,
    /// The running driver as its handshake describes it.
    pub driver: String,
}

/// Message accounting and histograms from the stamps.
struct Wire {
    period_ns: u64,
    state_to_command: Histogram<u64>,
    compute: Histogram<u64>,
    state_age: Histogram<u64>,
    state_period: Histogram<u64>,
    state_period_jitter: Histogram<u64>,
    recent: [(u64, u64); RING],
    last_state: Option<(u64, u64, u64)>,
    last_command: Option<(u64, u64)>,
    missed_commands: Option<(u64, u64)>,
    n: BTreeMap<&'static str, u64>,
}

impl Wire {
    fn new(period_ns: u64) -> Self {
        Wire {
            period_ns,
            state_to_command: histogram(),
            compute: histogram(),
            state_age: histogram(),
            state_period: histogram(),
            state_period_jitter: histogram(),
            recent: [(u64::MAX, 0); RING],
            last_state: None,
            last_command: None,
            missed_commands: None,
            n: BTreeMap::new(),
        }
    }

    fn count(&mut self, key: &'static str, by: u64) {
        *self.n.entry(key).or_insert(0) += by;
    }

    fn state(&mut self, s: &State) {
        self.count("states_seen", 1);
        self.recent[s.seq as usize % RING] = (s.seq, s.stamp_ns);
        match self.last_state {
            Some((session, seq, stamp)) if session == s.session => {
                if s.seq <= seq {
                    // A lockstep re-send, or the final state re-using the last seq.
                    self.count("states_repeated", 1);
                    return;
                }
                self.count("observer_missed_states", s.seq - seq - 1);
                if s.seq == seq + 1 {
                    let dt = s.stamp_ns.saturating_sub(stamp);
                    self.state_period.saturating_record(dt.max(1));
                    self.state_period_jitter
                        .saturating_record(dt.abs_diff(self.period_ns).max(1));
                }
            }
            _ => {
                self.count("driver_sessions", 1);
                self.missed_commands = None;
            }
        }
        self.last_state = Some((s.session, s.seq, s.stamp_ns));
        let first = self.missed_commands.map_or(s.missed_commands, |m| m.0);
        self.missed_commands = Some((first, s.missed_commands));
    }

    fn command(&mut self, c: &Command) {
        self.count("commands_seen", 1);
        if self.last_command == Some((c.session, c.seq)) {
            // Answered again (a re-sent state, or the final safe command).
            self.count("commands_repeated", 1);
            return;
        }
        self.last_command = Some((c.session, c.seq));
        let record = |h: &mut Histogram<u64>, later: u64, earlier: u64| {
            h.saturating_record(later.saturating_sub(earlier).max(1));
        };
        record(&mut self.state_to_command, c.stamp_ns, c.state_stamp_ns);
        record(&mut self.compute, c.stamp_ns, c.state_received_ns);
        record(&mut self.state_age, c.state_received_ns, c.state_stamp_ns);
        if self.recent[c.seq as usize % RING] == (c.seq, c.state_stamp_ns) {
            self.count("commands_for_states_seen", 1);
        }
    }

    fn finish(mut self, driver: String) -> Observed {
        if let Some((first, last)) = self.missed_commands {
            self.count("deadline_misses", last.saturating_sub(first));
        }
        let mut counters: BTreeMap<String, u64> = self
            .n
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
        for key in [
            "states_seen",
            "states_repeated",
            "observer_missed_states",
            "driver_sessions",
            "deadline_misses",
            "commands_seen",
            "commands_repeated",
            "commands_for_states_seen",
        ] {
            counters.entry(key.to_string()).or_insert(0);
        }
        let histograms = [
            ("wire.state_to_command", self.state_to_command),
            ("wire.controller_compute", self.compute),
            ("wire.state_age", self.state_age),
            ("wire.state_period", self.state_period),
            ("wire.state_period_jitter", self.state_period_jitter),
        ]
        .into_iter()
        .map(|(n, h)| (n.to_string(), h))
        .collect();
        Observed {
            histograms,
            counters,
            driver,
        }
    }
}

/// Everything queued on `sub`, oldest first, into `f`.
fn drain<T: Debug + ZeroCopySend + Copy + 'static>(
    sub: &Subscriber<ipc::Ipc, T, ()>,
    mut f: impl FnMut(&T),
) -> Result<()> {
    while let Some(sample) = sub
        .receive()
        .map_err(|e| anyhow::anyhow!("receiving: {e:?}"))?
    {
        f(sample.payload());
    }
    Ok(())
}

/// A subscriber to the existing service `name` as the loop created it, or None while it
/// does not exist. Never creates a service: one created here with other attributes would
/// make the loop's own open fail.
fn open<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<ipc::Ipc>,
    name: &str,
) -> Result<Option<Subscriber<ipc::Ipc, T, ()>>> {
    let service_name = ServiceName::new(name).map_err(|e| anyhow!("service '{name}': {e:?}"))?;
    let factory = match node
        .service_builder(&service_name)
        .publish_subscribe::<T>()
        .open()
    {
        Ok(f) => f,
        Err(PublishSubscribeOpenError::DoesNotExist) => return Ok(None),
        Err(e) => bail!("cannot open service '{name}': {e:?}"),
    };
    let depth = factory.static_config().subscriber_max_buffer_size();
    let sub = factory
        .subscriber_builder()
        .buffer_size(depth.min(qos::BUFFER))
        .create()
        .map_err(|e| anyhow!("cannot subscribe to '{name}': {e:?}"))?;
    Ok(Some(sub))
}

/// The loop's ports seen from outside: handshakes of the driver, its states, the commands.
struct Ports {
    handshakes: Subscriber<ipc::Ipc, Handshake, ()>,
    states: Subscriber<ipc::Ipc, State, ()>,
    commands: Subscriber<ipc::Ipc, Command, ()>,
}

/// The ports and the running driver's handshake, waiting for both a few seconds, or an
/// error naming the domain.
fn connect(node: &Node<ipc::Ipc>, domain: &str) -> Result<(Ports, Handshake)> {
    let give_up = now_ns() + HANDSHAKE_WAIT_NS;
    let mut ports = None;
    while now_ns() < give_up && !stop_requested() {
        if ports.is_none() {
            if let (Some(handshakes), Some(states), Some(commands)) = (
                open(node, service::DRIVER_HANDSHAKE)?,
                open(node, service::STATE)?,
                open(node, service::COMMAND)?,
            ) {
                ports = Some(Ports {
                    handshakes,
                    states,
                    commands,
                });
            }
        }
        if let Some(p) = &ports {
            let mut latest = None;
            drain(&p.handshakes, |h| latest = Some(*h))?;
            if let (Some(h), Some(p)) = (latest, ports.take()) {
                return Ok((p, h));
            }
        }
        sleep_until_ns(now_ns() + 10_000_000);
    }
    bail!(
        "no running loop in domain '{domain}' within {} s (are wbc-plant and wbc-controller \
         running with --domain {domain}?)",
        HANDSHAKE_WAIT_NS / 1_000_000_000
    )
}

/// Observe the loop running in `args.domain` for `--duration` (or until Ctrl-C) with a
/// progress line, into `report` (histograms "wire.*", counters "wire").
pub fn measure(args: &LatencyArgs, domain: &str, report: &mut Report) -> Result<()> {
    let name = domain.to_string();
    let duration_ns = args.duration.as_nanos() as u64;
    let observer = std::thread::Builder::new()
        .name("observer".into())
        .spawn(move || observe(&name, duration_ns))
        .context("cannot start the observer thread")?;
    supervise(
        &format!("observing domain '{domain}'"),
        args.duration + Duration::from_secs(5),
        || observer.is_finished(),
    );
    let o = observer
        .join()
        .map_err(|_| anyhow::anyhow!("the observer thread panicked"))??;
    report.commands.insert(
        "ours".into(),
        format!("attached to the running driver {}", o.driver),
    );
    report.histograms.extend(o.histograms);
    report.counters.insert("wire".into(), o.counters);
    Ok(())
}

/// Observe domain `name` for `duration_ns` (or until Ctrl-C), on the calling thread.
fn observe(name: &str, duration_ns: u64) -> Result<Observed> {
    let domain = Domain::new(name)?;
    let node = domain.node("wbc-latency-observer")?;
    let (ports, hs) = connect(&node, name)?;
    let lockstep = hs.flags & handshake_flags::LOCKSTEP != 0;
    let driver = format!(
        "'{}' ({} joints, period {} us, {}) in domain '{name}'",
        decode_name(&hs.robot_name).unwrap_or("?"),
        hs.dof,
        hs.period_ns / 1000,
        if lockstep { "lockstep" } else { "realtime" }
    );
    let mut wire = Wire::new(hs.period_ns.max(1));
    let end = now_ns().saturating_add(duration_ns);
    let mut next = now_ns();
    while !stop_requested() && now_ns() < end {
        next = (next + POLL_NS).max(now_ns());
        sleep_until_ns(next);
        drain(&ports.states, |s| wire.state(s)).context("observing states")?;
        drain(&ports.commands, |c| wire.command(c)).context("observing commands")?;
    }
    Ok(wire.finish(driver))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn state(seq: u64, stamp: u64, missed: u64) -> State {
        State {
            seq,
            session: 7,
            stamp_ns: stamp,
            missed_commands: missed,
            ..State::ZERO
        }
    }

    fn command(seq: u64, state_stamp: u64, received: u64, stamp: u64) -> Command {
        Command {
            seq,
            session: 9,
            state_stamp_ns: state_stamp,
            state_received_ns: received,
            stamp_ns: stamp,
            ..Command::ZERO
        }
    }

    #[test]
    fn stamps_and_sequences_are_accounted() {
        let mut w = Wire::new(MS);
        w.state(&state(10, 100 * MS, 5));
        w.command(&command(10, 100 * MS, 100 * MS + 20_000, 100 * MS + 70_000));
        w.command(&command(10, 100 * MS, 100 * MS + 20_000, 100 * MS + 70_000));
        // 11 and 12 missed by the observer; 13 comes 3 periods after 10.
        w.state(&state(13, 103 * MS, 6));
        w.state(&state(14, 106 * MS, 8)); // an overrun of 2 periods
        w.state(&state(14, 106 * MS + 10, 8)); // the final state re-uses the seq
        w.command(&command(12, 102 * MS, 102 * MS + 1000, 102 * MS + 2000));
        let Observed {
            histograms: hists,
            counters: n,
            ..
        } = w.finish(String::new());
        assert_eq!(n["states_seen"], 4);
        assert_eq!(n["states_repeated"], 1);
        assert_eq!(n["observer_missed_states"], 2);
        assert_eq!(n["deadline_misses"], 3);
        assert_eq!(n["commands_seen"], 3);
        assert_eq!(n["commands_repeated"], 1);
        assert_eq!(n["commands_for_states_seen"], 1, "state 12 was not seen");
        let h = |name: &str| &hists.iter().find(|(n, _)| n == name).unwrap().1;
        assert_eq!(h("wire.state_to_command").len(), 2);
        assert!(h("wire.state_to_command").equivalent(h("wire.state_to_command").max(), 70_000));
        assert!(h("wire.controller_compute").equivalent(h("wire.controller_compute").max(), 50_000));
        assert!(h("wire.state_age").equivalent(h("wire.state_age").max(), 20_000));
        assert_eq!(
            h("wire.state_period").len(),
            1,
            "only 13 -> 14 is consecutive"
        );
        assert!(
            h("wire.state_period_jitter").equivalent(h("wire.state_period_jitter").max(), 2 * MS)
        );
    }
}
