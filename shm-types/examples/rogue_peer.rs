//! A deliberately broken peer, for the end-to-end tests of issue 20: it speaks the
//! contract's protocol correctly but sends what a buggy or hostile peer might.
//!
//! ```text
//! rogue_peer controller --domain D [--torque T]
//!     answers every state of the driver with finite torques of ±T (default 1e9), the
//!     right seq, session and stamps; ends when the driver shuts down.
//! rogue_peer driver --domain D --fault F [--cycles N] [--from K] [--count M]
//!     a lockstep driver that mirrors the controller's joints (all at 0, base at rest) and
//!     sends states N (default 300); states K..K+M (default 100, 10) carry fault F:
//!       future-stamp  stamp_ns 10 s ahead of CLOCK_MONOTONIC
//!       huge-q        1e300 in every q
//!       huge-base     1e300 base position and twist
//!       none          no fault
//!     or the handshake does: period-zero, period-max (2^64 - 1), bad-name (not UTF-8).
//!     Prints a summary: cycles, normal and safe answers, and the safe ones among the
//!     faulty states (safe_faulty) and among the others (safe_good).
//! ```

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_types::{handshake_flags, mode, qos, role, service, status, Command, Handshake, State};
use std::time::Duration;

type Ipc = ipc::Service;
type Error = Box<dyn std::error::Error>;

/// CLOCK_MONOTONIC in ns: the time base of every stamp on the wire.
fn now_ns() -> u64 {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_MONOTONIC: i32 = 1;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid out-pointer; CLOCK_MONOTONIC exists on Linux (64-bit time_t).
    unsafe { clock_gettime(CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

struct Options {
    side: String,
    domain: String,
    torque: f64,
    fault: String,
    cycles: u64,
    from: u64,
    count: u64,
}

fn parse_options() -> Result<Options, String> {
    let mut args = std::env::args().skip(1);
    let side = args.next().unwrap_or_default();
    if side != "controller" && side != "driver" {
        return Err("rogue_peer controller|driver [flags] (see the source's header)".into());
    }
    let mut o = Options {
        side,
        domain: "default".into(),
        torque: 1e9,
        fault: "none".into(),
        cycles: 300,
        from: 100,
        count: 10,
    };
    while let Some(flag) = args.next() {
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        let bad = format!("{flag}: '{value}' is not a number");
        match flag.as_str() {
            "--domain" => o.domain = value.clone(),
            "--torque" => o.torque = value.parse().map_err(|_| bad.clone())?,
            "--fault" => o.fault = value.clone(),
            "--cycles" => o.cycles = value.parse().map_err(|_| bad.clone())?,
            "--from" => o.from = value.parse().map_err(|_| bad.clone())?,
            "--count" => o.count = value.parse().map_err(|_| bad.clone())?,
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    Ok(o)
}

fn pubsub<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<Ipc>,
    name: &str,
    history: usize,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>, Error> {
    Ok(node
        .service_builder(&name.try_into()?)
        .publish_subscribe::<T>()
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .subscriber_max_buffer_size(qos::BUFFER)
        .history_size(history)
        .enable_safe_overflow(true)
        .open_or_create()?)
}

fn notifier(
    node: &Node<Ipc>,
    name: &str,
) -> Result<iceoryx2::port::notifier::Notifier<Ipc>, Error> {
    Ok(node
        .service_builder(&name.try_into()?)
        .event()
        .max_notifiers(qos::MAX_EVENT_PORTS)
        .max_listeners(qos::MAX_EVENT_PORTS)
        .max_nodes(qos::MAX_NODES)
        .deadline(Duration::from_millis(qos::WAKE_DEADLINE_MS))
        .open_or_create()?
        .notifier_builder()
        .create()?)
}

/// The ports of one side: its own handshake and message out, the peer's in.
struct Ports<
    Out: std::fmt::Debug + ZeroCopySend + 'static,
    In: std::fmt::Debug + ZeroCopySend + 'static,
> {
    node: Node<Ipc>,
    hs_tx: Publisher<Ipc, Handshake, ()>,
    hs_rx: Subscriber<Ipc, Handshake, ()>,
    tx: Publisher<Ipc, Out, ()>,
    rx: Subscriber<Ipc, In, ()>,
    wake: iceoryx2::port::notifier::Notifier<Ipc>,
}

fn open<Out, In>(o: &Options, driver: bool) -> Result<Ports<Out, In>, Error>
where
    Out: std::fmt::Debug + ZeroCopySend + 'static,
    In: std::fmt::Debug + ZeroCopySend + 'static,
{
    set_log_level_from_env_or(LogLevel::Error);
    let mut config = Config::default();
    config.global.prefix = FileName::new(shm_types::domain_prefix(&o.domain).as_bytes())?;
    let node = NodeBuilder::new()
        .name(&"rogue-peer".try_into()?)
        .config(&config)
        .create::<Ipc>()?;
    let (own_hs, peer_hs, out, inp, wake) = if driver {
        (
            service::DRIVER_HANDSHAKE,
            service::CONTROLLER_HANDSHAKE,
            service::STATE,
            service::COMMAND,
            service::STATE_WAKE,
        )
    } else {
        (
            service::CONTROLLER_HANDSHAKE,
            service::DRIVER_HANDSHAKE,
            service::COMMAND,
            service::STATE,
            service::COMMAND_WAKE,
        )
    };
    let hs_tx = pubsub(&node, own_hs, qos::HANDSHAKE_HISTORY)?
        .publisher_builder()
        .create()?;
    let hs_rx = pubsub(&node, peer_hs, qos::HANDSHAKE_HISTORY)?
        .subscriber_builder()
        .create()?;
    let tx = pubsub(&node, out, 0)?.publisher_builder().create()?;
    let rx = pubsub(&node, inp, 0)?
        .subscriber_builder()
        .buffer_size(qos::BUFFER)
        .create()?;
    let wake = notifier(&node, wake)?;
    Ok(Ports {
        node,
        hs_tx,
        hs_rx,
        tx,
        rx,
        wake,
    })
}

fn peer_handshake<O, I>(p: &Ports<O, I>) -> Result<Handshake, Error>
where
    O: std::fmt::Debug + ZeroCopySend + 'static,
    I: std::fmt::Debug + ZeroCopySend + 'static,
{
    let start = now_ns();
    loop {
        if let Some(s) = p.hs_rx.receive()? {
            return Ok(*s.payload());
        }
        if now_ns() - start > 20_000_000_000 {
            return Err("no peer handshake within 20 s".into());
        }
        p.node.wait(Duration::from_millis(5))?;
    }
}

fn main() {
    let result = parse_options().map_err(Error::from).and_then(|o| {
        if o.side == "controller" {
            controller(&o)
        } else {
            driver(&o)
        }
    });
    if let Err(e) = result {
        eprintln!("rogue-peer: error: {e}");
        std::process::exit(1);
    }
}

/// Answers every new state with ±torque until the driver shuts down.
fn controller(o: &Options) -> Result<(), Error> {
    let p = open::<Command, State>(o, false)?;
    let drv = peer_handshake(&p)?;
    let mut own = drv;
    own.role = role::CONTROLLER;
    own.period_ns = 0;
    own.session = now_ns() | 1;
    own.flags = drv.flags & handshake_flags::FLOATING_BASE;
    own.check_peer(&drv)?;
    p.hs_tx.send_copy(own)?;
    eprintln!(
        "rogue-peer: controller answering with torques of ±{:e}",
        o.torque
    );
    let mut last = None;
    let mut answered = 0u64;
    let mut last_handshake = now_ns();
    loop {
        if now_ns() - last_handshake > 200_000_000 {
            p.hs_tx.send_copy(own)?;
            last_handshake = now_ns();
        }
        let Some(s) = p.rx.receive()? else {
            if p.node.wait(Duration::from_micros(100)).is_err() {
                break;
            }
            continue;
        };
        let state = *s.payload();
        if state.status & status::SHUTTING_DOWN != 0 {
            break;
        }
        if last == Some((state.seq, state.stamp_ns)) {
            continue;
        }
        last = Some((state.seq, state.stamp_ns));
        let mut c = Command::ZERO;
        c.seq = state.seq;
        c.session = own.session;
        c.state_stamp_ns = state.stamp_ns;
        c.state_received_ns = now_ns();
        c.dof = state.dof;
        c.mode = mode::NORMAL;
        let sign = if state.seq % 2 == 0 { 1.0 } else { -1.0 };
        for (j, t) in c.tau.iter_mut().take(state.dof as usize).enumerate() {
            *t = if j % 3 == 0 {
                -sign * o.torque
            } else {
                sign * o.torque
            };
        }
        c.stamp_ns = now_ns();
        p.tx.send_copy(c)?;
        let _ = p.wake.notify();
        answered += 1;
    }
    eprintln!("rogue-peer: summary answered={answered}");
    Ok(())
}

/// A lockstep driver whose handshake or states carry `o.fault`.
fn driver(o: &Options) -> Result<(), Error> {
    let p = open::<State, Command>(o, true)?;
    let ctl = peer_handshake(&p)?;
    let dof = ctl.dof as usize;
    let mut own = ctl;
    own.role = role::DRIVER;
    own.period_ns = 1_000_000;
    own.session = now_ns() | 1;
    own.flags = (ctl.flags & handshake_flags::FLOATING_BASE) | handshake_flags::LOCKSTEP;
    let handshake_fault = match o.fault.as_str() {
        "period-zero" => {
            own.period_ns = 0;
            true
        }
        "period-max" => {
            own.period_ns = u64::MAX;
            true
        }
        "bad-name" => {
            own.robot_name[0] = 0xff;
            true
        }
        _ => false,
    };
    p.hs_tx.send_copy(own)?;
    if handshake_fault {
        // Keep announcing it for a while; the controller must refuse it.
        for _ in 0..25 {
            p.hs_tx.send_copy(own)?;
            std::thread::sleep(Duration::from_millis(200));
        }
        eprintln!("rogue-peer: handshake fault '{}' announced", o.fault);
        return Ok(());
    }
    let mut state = State {
        session: own.session,
        dof: dof as u32,
        status: status::SIMULATED,
        ..State::ZERO
    };
    state.base_pose[2] = 0.9;
    let (mut normal, mut safe, mut safe_faulty, mut safe_good) = (0u64, 0u64, 0u64, 0u64);
    for k in 0..o.cycles {
        let faulty = (o.from..o.from.saturating_add(o.count)).contains(&k);
        let mut s = state;
        s.seq = k;
        s.time = k as f64 * 1e-3;
        s.stamp_ns = now_ns();
        if faulty {
            match o.fault.as_str() {
                "future-stamp" => s.stamp_ns += 10_000_000_000,
                "huge-q" => s.q[..dof].fill(1e300),
                "huge-base" => {
                    s.base_pose[..3].fill(1e300);
                    s.base_twist.fill(1e300);
                }
                "none" => {}
                f => return Err(format!("unknown fault {f}").into()),
            }
        }
        let sent = now_ns();
        let mut resent = sent;
        p.tx.send_copy(s)?;
        let _ = p.wake.notify(); // a late notification still arrives
        let answer = loop {
            if let Some(c) = p.rx.receive()? {
                let c = *c.payload();
                if c.seq == k && c.state_stamp_ns == s.stamp_ns {
                    break c;
                }
                continue;
            }
            if now_ns() - sent > 20_000_000_000 {
                return Err(format!("no answer to state {k} within 20 s").into());
            }
            // Lockstep: re-send a state that was not answered (as wbc-plant does).
            if now_ns() - resent > 100_000_000 {
                p.tx.send_copy(s)?;
                let _ = p.wake.notify();
                resent = now_ns();
            }
            p.node.wait(Duration::from_micros(200))?;
        };
        if answer.mode == mode::NORMAL {
            normal += 1;
        } else {
            safe += 1;
            if faulty {
                safe_faulty += 1;
            } else {
                safe_good += 1;
            }
        }
    }
    state.seq = o.cycles;
    state.status |= status::SHUTTING_DOWN;
    state.stamp_ns = now_ns();
    p.tx.send_copy(state)?;
    let _ = p.wake.notify();
    eprintln!(
        "rogue-peer: summary cycles={} normal={normal} safe={safe} safe_faulty={safe_faulty} safe_good={safe_good}",
        o.cycles
    );
    Ok(())
}
