//! The real-time loop around the control law: iceoryx2 ports, clocks, RT options,
//! signals, statistics, and the controller's loop itself.

pub mod alloc_count;
pub mod behavior_server;
pub mod clock;
pub mod controller;
pub mod default_behavior;
pub mod input;
pub mod ipc;
pub mod options;
pub mod signal;
pub mod stats;
