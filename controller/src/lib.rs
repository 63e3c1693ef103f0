//! Whole-body control of a humanoid after Sentis & Khatib, "Synthesis of whole-body
//! behaviors through hierarchical control of behavioral primitives".
//!
//! Layers, each using only those before it: [`linalg`] (dense kernels), [`model`] (the robot
//! model and its rigid-body dynamics, Model/Data split), [`control`] (the law), [`rt`] (the
//! loop around it).

// Numerical loops index several parallel arrays with one index; iterator chains read worse.
#![allow(clippy::needless_range_loop)]

pub mod control;
pub mod linalg;
pub mod model;
pub mod rt;
