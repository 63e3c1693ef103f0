//! wbc-driver: the driver side of the wbc wire protocol as a library, after ros2_control's
//! `hardware_interface`. The hardware implements [`Hardware`] (read the state, write a
//! torque, its safe damping); a [`Driver`] does the rest: the iceoryx2 services, the
//! handshake, lockstep or realtime pacing on absolute times, the per-cycle deadline budget,
//! hold-then-damp on misses, controller restarts, and the counters. Nothing in a cycle
//! allocates.
//!
//! Also home of the plumbing both sides share: [`link`] (domains, ports, dead-node
//! cleanup), [`clock`] (CLOCK_MONOTONIC, absolute sleeps, the [`clock::Pacer`]) and
//! [`signal`] (SIGINT/SIGTERM as a flag).

pub mod clock;
pub mod counters;
mod driver;
mod hardware;
pub mod link;
pub mod policy;
pub mod signal;

pub use counters::Counters;
pub use driver::{Config, Driver, DriverError, RunError};
pub use hardware::Hardware;
pub use policy::Output;

/// The README's example, compiled as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
