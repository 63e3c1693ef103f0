//! A second, independent driver for `wbc-controller`: a kinematic "mirror" that only
//! integrates what it is told. Each joint is a unit inertia, q̈ = τ / I, nothing else; the
//! base (if any) stays at the origin. It takes the joint list from the controller's own
//! handshake, so it mirrors any robot. It uses this crate and iceoryx2 only, which is all a
//! hardware driver needs (see README.md, "Writing a driver").
//!
//! ```text
//! cargo run --release -p shm-types --example mirror_driver -- --domain demo --cycles 2000
//! ```

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_types::{handshake_flags, mode, qos, role, service, status, Command, Handshake, State};
use std::time::Duration;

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
    domain: String,
    period_us: u64,
    cycles: u64,
    inertia: f64,
}

fn parse_options() -> Result<Options, String> {
    let mut o = Options {
        domain: "default".into(),
        period_us: 1000,
        cycles: 0,
        inertia: 1.0,
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        if flag == "--help" || flag == "-h" {
            return Err(
                "mirror_driver [--domain NAME] [--period-us US] [--cycles N (0: until SIGINT)] \
                        [--inertia KG_M2]"
                    .into(),
            );
        }
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        let bad = format!("{flag}: '{value}' is not a number");
        match flag.as_str() {
            "--domain" => o.domain = value.clone(),
            "--period-us" => o.period_us = value.parse().map_err(|_| bad.clone())?,
            "--cycles" => o.cycles = value.parse().map_err(|_| bad.clone())?,
            "--inertia" => o.inertia = value.parse().map_err(|_| bad.clone())?,
            _ => return Err(format!("unknown flag {flag} (see --help)")),
        }
    }
    if o.period_us == 0 || o.inertia <= 0.0 {
        return Err("--period-us and --inertia must be positive".into());
    }
    Ok(o)
}

type Ipc = ipc::Service;

fn pubsub<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<Ipc>,
    name: &str,
    history: usize,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
    Box<dyn std::error::Error>,
> {
    // The contract's QoS: iceoryx2 refuses to open a service with incompatible settings.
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

fn main() {
    if let Err(e) = run() {
        eprintln!("mirror-driver: error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let o = parse_options()?;
    set_log_level_from_env_or(LogLevel::Error);
    let mut config = Config::default();
    config.global.prefix = FileName::new(shm_types::domain_prefix(&o.domain).as_bytes())?;
    let node = NodeBuilder::new()
        .name(&"mirror-driver".try_into()?)
        .config(&config)
        .create::<Ipc>()?;

    let state_tx: Publisher<Ipc, State, ()> = pubsub(&node, service::STATE, 0)?
        .publisher_builder()
        .create()?;
    let cmd_rx: Subscriber<Ipc, Command, ()> = pubsub(&node, service::COMMAND, 0)?
        .subscriber_builder()
        .buffer_size(qos::BUFFER)
        .create()?;
    let hs_tx: Publisher<Ipc, Handshake, ()> =
        pubsub(&node, service::DRIVER_HANDSHAKE, qos::HANDSHAKE_HISTORY)?
            .publisher_builder()
            .create()?;
    let hs_rx: Subscriber<Ipc, Handshake, ()> =
        pubsub(&node, service::CONTROLLER_HANDSHAKE, qos::HANDSHAKE_HISTORY)?
            .subscriber_builder()
            .create()?;
    let wake = node
        .service_builder(&service::STATE_WAKE.try_into()?)
        .event()
        .max_notifiers(qos::MAX_EVENT_PORTS)
        .max_listeners(qos::MAX_EVENT_PORTS)
        .max_nodes(qos::MAX_NODES)
        .deadline(Duration::from_millis(qos::WAKE_DEADLINE_MS))
        .open_or_create()?
        .notifier_builder()
        .create()?;

    // Mirror the controller's joints: wait for its handshake.
    eprintln!(
        "mirror-driver: waiting for a controller in domain '{}'",
        o.domain
    );
    let controller = loop {
        if let Some(s) = hs_rx.receive()? {
            break *s.payload();
        }
        node.wait(Duration::from_millis(10))?;
    };
    let dof = controller.dof as usize;
    let period_ns = o.period_us * 1000;
    let mut own = controller;
    own.role = role::DRIVER;
    own.period_ns = period_ns;
    own.session = now_ns() | 1;
    own.flags = controller.flags & handshake_flags::FLOATING_BASE;
    own.check_peer(&controller)?;
    hs_tx.send_copy(own)?;
    eprintln!(
        "mirror-driver: mirroring {dof} joints at {} us",
        o.period_us
    );

    let dt = period_ns as f64 * 1e-9;
    let mut state = State {
        session: own.session,
        dof: dof as u32,
        status: status::SIMULATED,
        ..State::ZERO
    };
    let mut tau = [0.0; shm_types::MAX_DOF];
    let (mut commands, mut misses, mut consecutive) = (0u64, 0u64, 0u32);
    let mut next = now_ns() + period_ns;
    let mut last_handshake = now_ns();
    let mut k = 0u64;
    while o.cycles == 0 || k < o.cycles {
        // Pace on absolute times; node.wait also returns Err on SIGINT/SIGTERM.
        if node
            .wait(Duration::from_nanos(next.saturating_sub(now_ns())))
            .is_err()
        {
            break;
        }
        let release = next;
        next += period_ns;
        if now_ns() - last_handshake > 200_000_000 {
            hs_tx.send_copy(own)?;
            last_handshake = now_ns();
        }
        state.seq = k;
        state.time = k as f64 * dt;
        state.missed_commands = misses;
        state.stamp_ns = now_ns();
        state_tx.send_copy(state)?;
        let _ = wake.notify(); // a late notification still arrives

        // Command[k] must arrive within half a period.
        let deadline = release + period_ns / 2;
        let mut got = None;
        while got.is_none() && now_ns() < deadline {
            while let Some(s) = cmd_rx.receive()? {
                let c = *s.payload();
                let answers = c.seq == k && c.state_stamp_ns == state.stamp_ns;
                if answers && c.validate(state.dof).is_ok() {
                    got = Some(c);
                }
            }
            std::thread::sleep(Duration::from_micros(20));
        }
        match got {
            Some(c) if c.mode == mode::NORMAL => {
                tau[..dof].copy_from_slice(&c.tau[..dof]);
                commands += 1;
                consecutive = 0;
            }
            Some(_) => tau.fill(0.0),
            None => {
                misses += 1;
                consecutive += 1;
                if consecutive > 3 {
                    tau.fill(0.0);
                }
            }
        }
        // The mirror's only physics: unit-inertia double integrators.
        for ((q, v), t) in state
            .q
            .iter_mut()
            .zip(state.v.iter_mut())
            .zip(&tau)
            .take(dof)
        {
            *v += dt * t / o.inertia;
            *q += dt * *v;
        }
        state.tau_applied[..dof].copy_from_slice(&tau[..dof]);
        k += 1;
    }
    state.seq = k;
    state.status |= status::SHUTTING_DOWN;
    state.stamp_ns = now_ns();
    state_tx.send_copy(state)?;
    let _ = wake.notify();
    eprintln!("mirror-driver: summary cycles={k} commands={commands} misses={misses}");
    Ok(())
}
