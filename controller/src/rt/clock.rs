//! CLOCK_MONOTONIC and absolute sleeps: the driver library's, shared by the controller.

pub use wbc_driver::clock::*;
