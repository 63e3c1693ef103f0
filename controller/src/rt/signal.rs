//! SIGINT/SIGTERM as a flag the loops poll: the driver library's, shared by the controller.

pub use wbc_driver::signal::*;
