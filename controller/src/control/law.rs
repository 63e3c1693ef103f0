//! The seam between the RT loop and whatever computes torques: the loop knows nothing of
//! the hierarchy, the hierarchy nothing of the loop (ros2_control's boundary).

use crate::model::{Data, Model};
use nalgebra::DVector;

/// Why a control law produced no torque this cycle; the loop then goes to its safe output.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum LawError {
    #[error("control law produced a non-finite torque at actuated joint {0}")]
    NonFinite(usize),
    #[error("control law failed: {0}")]
    Failed(&'static str),
}

/// A control law run once per cycle by the loop.
pub trait Law {
    /// Computes the actuated joint torques `tau` (length `model.nv - model.base_nv()`) from
    /// the full configuration `q` (length `nq`) and velocity `v` (length `nv`).
    /// Must not allocate.
    fn update(
        &mut self,
        model: &Model,
        data: &mut Data,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &mut [f64],
    ) -> Result<(), LawError>;

    /// Fills the per-cycle diagnostics (task errors, level feasibility) of the last
    /// [`update`](Law::update); the loop fills seq, timings and mode. The loop calls it
    /// after sending the torque, so work needed only for the report belongs here. Must not
    /// allocate.
    fn diagnostics(&mut self, _out: &mut shm_types::Diagnostics) {}

    /// A driver session begins (ros2_control's `on_activate`): the loop calls it whenever
    /// it accepts a driver, before that driver's first cycle, with the period (s) the driver
    /// announced. Laws that count time in cycles (blend windows) take the period from here;
    /// what a law takes from the state (goals held where they are) it takes again from the
    /// new session's first state. Must not allocate.
    fn activate(&mut self, _period: f64) {}

    /// Which supports (in the behavior's order, = [`shm_types::State::feet`]) the driver
    /// reports out of contact; the loop calls it when that changes. Must not allocate.
    fn set_supports_lost(&mut self, _lost: &[bool]) {}

    /// The loop calls it on a turn after one that ran no cycle of the law (no driver yet, a
    /// silent driver, a state answered SAFE or re-sent), between cycles: a law that serves
    /// requests at cycle boundaries (live behavior changes) serves them here too, so they
    /// are answered while the output is safe. Allocates no more than such a change does at
    /// a cycle boundary.
    fn idle(&mut self, _model: &Model) {}
}
