//! A second, independent driver for `wbc-controller`, and the smallest hardware on
//! wbc-driver: a kinematic "mirror" that only integrates what it is told. Each joint is a
//! unit inertia, q̈ = τ / I, nothing else; the base (if any) stays at the origin. It takes
//! the joint list from the controller's own handshake, so it mirrors any robot. Start a
//! real driver from it: replace [`Mirror`]'s `read` and `write` with your bus.
//!
//! ```text
//! cargo run --release -p wbc-driver --example mirror_driver -- --domain demo --cycles 2000
//! ```

use shm_types::{handshake_flags, role, status, Handshake, State, MAX_DOF};
use std::convert::Infallible;
use std::time::Duration;
use wbc_driver::link::{self, Domain, DriverLink};
use wbc_driver::signal::{install_termination_handler, stop_requested};
use wbc_driver::{Config, Driver, Hardware, Output};

const WHO: &str = "mirror-driver";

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

/// The hardware: `dof` unit-inertia double integrators.
struct Mirror {
    dof: usize,
    dt: f64,
    inertia: f64,
    q: [f64; MAX_DOF],
    v: [f64; MAX_DOF],
    tau: [f64; MAX_DOF],
    commands: u64,
}

impl Hardware for Mirror {
    type Error = Infallible;

    fn read(&mut self, seq: u64, s: &mut State) -> Result<(), Infallible> {
        let n = self.dof;
        s.time = seq as f64 * self.dt;
        s.q[..n].copy_from_slice(&self.q[..n]);
        s.v[..n].copy_from_slice(&self.v[..n]);
        s.tau_applied[..n].copy_from_slice(&self.tau[..n]);
        s.status |= status::SIMULATED;
        Ok(())
    }

    fn write(&mut self, _seq: u64, tau: &[f64], output: Output) -> Result<Output, Infallible> {
        if output == Output::Command {
            self.commands += 1;
        }
        // The mirror's only physics.
        for ((q, v), t) in self.q.iter_mut().zip(self.v.iter_mut()).zip(tau) {
            *v += self.dt * t / self.inertia;
            *q += self.dt * *v;
        }
        self.tau[..tau.len()].copy_from_slice(tau);
        Ok(output)
    }

    /// Nothing to damp in a mirror: its safe torque is zero.
    fn damp(&mut self, tau: &mut [f64]) {
        tau.fill(0.0);
    }
}

fn main() {
    if let Err(e) = run() {
        eprintln!("{WHO}: error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let o = parse_options()?;
    link::init_logging();
    install_termination_handler()?;
    let domain = Domain::new(&o.domain)?;
    let link = DriverLink::driver(&domain, WHO)?;

    // Mirror the controller's joints: wait for its handshake.
    eprintln!("{WHO}: waiting for a controller in domain '{}'", o.domain);
    let mut controller = Handshake::ZERO;
    while !link.receive_handshake(&mut controller)? {
        if stop_requested() {
            return Err("interrupted while waiting for a controller".into());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let period_ns = o.period_us * 1000;
    let own = Handshake {
        role: role::DRIVER,
        period_ns,
        session: link::new_session(),
        flags: controller.flags & handshake_flags::FLOATING_BASE,
        ..controller
    };
    own.check_peer(&controller)?;
    let cfg = Config {
        who: WHO,
        budget_ns: period_ns / 2,
        hold_cycles: 3,
        spin: false,
    };
    let mut driver = Driver::with_link(&domain, link, own, cfg)?;
    let dof = own.dof as usize;
    eprintln!("{WHO}: mirroring {dof} joints at {} us", o.period_us);
    let mut mirror = Mirror {
        dof,
        dt: period_ns as f64 * 1e-9,
        inertia: o.inertia,
        q: [0.0; MAX_DOF],
        v: [0.0; MAX_DOF],
        tau: [0.0; MAX_DOF],
        commands: 0,
    };
    let cycles = (o.cycles > 0).then_some(o.cycles);
    let k = driver.run(&mut mirror, cycles, stop_requested)?;
    eprintln!(
        "{WHO}: summary cycles={k} commands={} misses={}",
        mirror.commands,
        driver.counters().misses
    );
    Ok(())
}
