//! wbc-driver: the driver side of the wbc wire protocol as a library, and the plumbing
//! both sides share: [`link`] (domains, ports, dead-node cleanup), [`clock`]
//! (CLOCK_MONOTONIC, absolute sleeps, the [`clock::Pacer`]) and [`signal`] (SIGINT/SIGTERM
//! as a flag).

pub mod clock;
pub mod link;
pub mod signal;
