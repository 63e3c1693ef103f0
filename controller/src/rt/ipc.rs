//! iceoryx2 plumbing: the driver library's [`wbc_driver::link`], which serves both sides.

pub use wbc_driver::link::*;
