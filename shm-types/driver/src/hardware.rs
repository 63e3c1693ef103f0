//! What the hardware implements: the driver calls it once per cycle, from its own thread.

use crate::clock::Tick;
use crate::policy::Output;
use shm_types::State;

/// A robot (or a simulator) behind the driver. Called from the driver's loop: no
/// allocation, lock or blocking call in any method but the I/O the hardware itself needs.
pub trait Hardware {
    /// What a failed read or write reports; it ends the driver's run.
    type Error: std::fmt::Debug + std::fmt::Display;

    /// Fills `state` for cycle `seq`: time, base, q, v, tau_applied, feet, hard-limit
    /// fields, and adds its own `status` bits (SIMULATED, FALLEN, ...) to the driver's
    /// (HOLDING, DAMPING, SHUTTING_DOWN), already set, as are seq, session, dof and
    /// missed_commands; the driver stamps it when it publishes.
    fn read(&mut self, seq: u64, state: &mut State) -> Result<(), Self::Error>;

    /// Applies `tau` (one per joint) for the period of cycle `seq`; `output` says where it
    /// comes from. Returns what was applied: a hardware that had to fall back on its own
    /// returns [`Output::Damp`], reported in the next state's status.
    fn write(&mut self, seq: u64, tau: &[f64], output: Output) -> Result<Output, Self::Error>;

    /// The safe torque (joint damping, −kd·q̇) into `tau`: for SAFE commands, after the
    /// hold cycles of a miss, and while no controller is accepted.
    fn damp(&mut self, tau: &mut [f64]);

    /// Adjusts a good command's torque in place before it is applied and kept for holding
    /// (e.g. saturates it to the drives' limits).
    fn limit(&mut self, _seq: u64, _tau: &mut [f64]) {}

    /// Realtime: cycle release and wake-up, for the hardware's statistics.
    fn on_wake(&mut self, _tick: &Tick) {}

    /// A command answered its state in time: State stamp to receipt, and the controller's
    /// compute in it (its `stamp_ns − state_received_ns`).
    fn on_answer(&mut self, _round_trip_ns: u64, _compute_ns: u64) {}
}
