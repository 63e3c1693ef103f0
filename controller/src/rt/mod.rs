//! The real-time loop around the control law: iceoryx2 ports, clocks, RT options, statistics.

pub mod law;
