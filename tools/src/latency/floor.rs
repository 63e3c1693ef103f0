//! The transport floor: a raw iceoryx2 ping-pong between two processes, with the real
//! `State` and `Command` messages over the same ports, QoS and wait strategy as the
//! binaries (`wbc_driver::link::Link`: event listener + notifier, or spin), paced at the
//! control period like the plant, on the same cores, in a domain of its own.
//!
//! The ping side (the plant's role) runs on a thread of `wbc latency`; the pong side (the
//! controller's role, minus the control law) is the child `wbc latency --floor-pong`. The
//! ping publishes State[k] at t_k, waits for the Command echoing k and records the round
//! trip. Nothing in either loop allocates.

use anyhow::{anyhow, bail, Result};
use controller::rt::options::RtArgs;
use hdrhistogram::Histogram;
use shm_types::{Command, State};
use wbc_driver::clock::{now_ns, sleep_until_ns, Pacer};
use wbc_driver::link::{ControllerLink, Domain, DriverLink, Link};
use wbc_driver::signal::stop_requested;

/// Sequence number that tells the pong process to exit.
const STOP_SEQ: u64 = u64::MAX;
/// A reply later than this is counted lost (a host freeze can reach ~200 ms).
const REPLY_TIMEOUT_NS: u64 = 1_000_000_000;
/// How long the ping waits for the pong process to answer at start.
const CONNECT_TIMEOUT_NS: u64 = 10_000_000_000;
/// The pong process exits after this long without a ping (its parent is gone).
const IDLE_TIMEOUT_NS: u64 = 5_000_000_000;

/// What the ping side measured.
#[derive(Debug)]
pub struct FloorResult {
    /// Round trip State → Command, ns.
    pub round_trip: Histogram<u64>,
    /// States sent (the start-up handshake excluded).
    pub sent: u64,
    /// Replies that did not arrive within 1 s.
    pub lost: u64,
    /// Replies for an earlier state (after their timeout), dropped.
    pub stale: u64,
    /// Releases before the end skipped because the ping woke a period or more late
    /// (so `sent + skipped_periods` is the number of periods in the measurement).
    pub skipped_periods: u64,
    /// What the real-time options achieved on the ping thread.
    pub rt_report: Vec<String>,
}

/// A latency histogram in ns, 1 ns to 100 s at 3 significant digits; never resizes.
pub fn histogram() -> Histogram<u64> {
    match Histogram::new_with_bounds(1, 100_000_000_000, 3) {
        Ok(h) => h,
        Err(e) => unreachable!("constant histogram bounds are valid: {e:?}"),
    }
}

/// A message with every field zero (seq 0, dof 0).
fn zeroed<T: Copy>() -> T {
    // SAFETY: only used for State and Command: repr(C) structs of integers, floats and
    // arrays of them, for which all-zero bytes are a valid value.
    unsafe { std::mem::zeroed() }
}

/// Wait until `out` holds a new message accepted by `accept`, or `deadline_ns` passes
/// (false), or a stop is requested (false). Messages refused or overtaken by a newer one
/// are counted in `refused`.
fn receive<Tx, Rx>(
    link: &Link<Tx, Rx>,
    spin: bool,
    out: &mut Rx,
    deadline_ns: u64,
    refused: &mut u64,
    accept: impl Fn(&Rx) -> bool,
) -> Result<bool>
where
    Tx: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static,
    Rx: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static,
{
    link.wait_for(deadline_ns, spin, stop_requested, |link| {
        let n = link.receive_latest(out)? as u64;
        if n > 0 && accept(out) {
            *refused += n - 1;
            return Ok(true);
        }
        *refused += n;
        Ok(false)
    })
}

/// Run the ping side on the calling thread: connect to the pong process, then one State
/// per period until `duration_ns` has passed, `samples` round trips are recorded, or a stop
/// is requested. `rt` applies to this thread.
pub fn ping(
    domain: &Domain,
    rt: &RtArgs,
    period_ns: u64,
    duration_ns: u64,
    samples: Option<u64>,
) -> Result<FloorResult> {
    let setup = rt.apply();
    let link = DriverLink::driver(domain, "wbc-latency-floor-ping")?;
    let mut state: State = zeroed();
    let mut command: Command = zeroed();
    let mut result = FloorResult {
        round_trip: histogram(),
        sent: 0,
        lost: 0,
        stale: 0,
        skipped_periods: 0,
        rt_report: setup.report.clone(),
    };
    connect(&link, rt.poll_replies(), &mut state, &mut command)?;
    let end = now_ns().saturating_add(duration_ns);
    let mut pacer = Pacer::new(period_ns);
    let mut seq = 0;
    let mut beyond_end = 0;
    while !stop_requested() && samples.is_none_or(|n| result.round_trip.len() < n) {
        let tick = pacer.wait();
        if tick.release_ns >= end {
            // Releases skipped past the end are not part of the measurement.
            beyond_end = tick.skipped.min((tick.release_ns - end) / period_ns);
            break;
        }
        seq += 1;
        state.seq = seq;
        state.stamp_ns = now_ns();
        link.send(&state)?;
        result.sent += 1;
        let deadline = state.stamp_ns + REPLY_TIMEOUT_NS;
        if receive(
            &link,
            rt.poll_replies(),
            &mut command,
            deadline,
            &mut result.stale,
            |c| c.seq == seq,
        )? {
            result
                .round_trip
                .saturating_record(now_ns() - state.stamp_ns);
        } else if stop_requested() {
            result.sent -= 1;
        } else {
            result.lost += 1;
        }
    }
    result.skipped_periods = pacer.skipped() - beyond_end;
    state.seq = STOP_SEQ;
    link.send(&state)?;
    drop(setup);
    Ok(result)
}

/// Send seq 0 until the pong process echoes it.
fn connect(link: &DriverLink, spin: bool, state: &mut State, command: &mut Command) -> Result<()> {
    let give_up = now_ns() + CONNECT_TIMEOUT_NS;
    let mut ignored = 0;
    while now_ns() < give_up {
        if stop_requested() {
            bail!("interrupted while connecting to the floor's pong process");
        }
        state.seq = 0;
        link.send(state)?;
        if receive(
            link,
            spin,
            command,
            now_ns() + 20_000_000,
            &mut ignored,
            |c| c.seq == 0,
        )? {
            return Ok(());
        }
    }
    Err(anyhow!(
        "the floor's pong process did not answer within {} s",
        CONNECT_TIMEOUT_NS / 1_000_000_000
    ))
}

/// Run the pong side (the `--floor-pong` child): answer every State with a Command
/// echoing its sequence number and stamp, until told to stop or idle for 5 s. With
/// `--hybrid-us` it waits as the controller does: on the clock until just before the next
/// state is due (one `period_ns` after the last one's stamp), then busy-polling.
pub fn pong(domain: &Domain, rt: &RtArgs, period_ns: u64) -> Result<()> {
    let setup = rt.apply();
    for line in &setup.report {
        eprintln!("rt: {line}");
    }
    let link = ControllerLink::controller(domain, "wbc-latency-floor-pong")?;
    let mut state: State = zeroed();
    let mut command: Command = zeroed();
    let mut refused = 0;
    let mut last_stamp: Option<u64> = None;
    loop {
        let scheduled = rt.hybrid_ns().zip(last_stamp);
        let (spin, deadline) = match scheduled {
            Some((margin, stamp)) => {
                let due = stamp + period_ns;
                let wake = due.saturating_sub(margin);
                if now_ns() < wake {
                    sleep_until_ns(wake);
                }
                (true, due + period_ns)
            }
            None => (rt.spin, now_ns() + IDLE_TIMEOUT_NS),
        };
        if !receive(&link, spin, &mut state, deadline, &mut refused, |_| true)? {
            if stop_requested() {
                break;
            }
            if scheduled.is_some() {
                // Late or lost: wait on the event until the stream is back.
                last_stamp = None;
                continue;
            }
            bail!(
                "no state for {} s: the measuring process is gone",
                IDLE_TIMEOUT_NS / 1_000_000_000
            );
        }
        if state.seq == STOP_SEQ {
            break;
        }
        command.state_received_ns = now_ns();
        command.seq = state.seq;
        command.state_stamp_ns = state.stamp_ns;
        command.stamp_ns = now_ns();
        link.send(&command)?;
        if rt.hybrid_us.is_some() {
            link.drain_wakeups()?;
            last_stamp = Some(state.stamp_ns);
        }
    }
    drop(setup);
    Ok(())
}
