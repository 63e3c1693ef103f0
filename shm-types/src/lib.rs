//! The wire contract between `wbc-controller` and a plant or hardware driver.
//!
//! Fixed-size `#[repr(C)]` messages exchanged over iceoryx2 publish-subscribe, the names
//! and quality-of-service settings of the services that carry them, the protocol version
//! and the checks both sides run on what they receive. A driver author depends on this
//! crate (plus iceoryx2) only; `README.md` documents every field with units and offsets.

pub mod layout;
mod text;
mod validate;

pub use text::{decode_name, encode_name, joint_names_hash, NameError};
pub use validate::{HandshakeMismatch, InvalidMessage, Plausibility, PERIOD_NS_MAX, PERIOD_NS_MIN};

use iceoryx2::prelude::ZeroCopySend;

/// Bumped on any change of a message layout or of the timing contract.
pub const PROTOCOL_VERSION: u32 = 1;
/// Largest number of actuated joints a message can carry.
pub const MAX_DOF: usize = 64;
/// Bytes of a joint name (UTF-8, NUL-padded, no NUL inside).
pub const JOINT_NAME_LEN: usize = 32;
/// Bytes of the robot name.
pub const ROBOT_NAME_LEN: usize = 64;
/// Number of feet (support contacts) reported in [`State::feet`]: left, right.
pub const MAX_FEET: usize = 2;
/// Largest number of primitives reported in [`Diagnostics`].
pub const MAX_TASKS: usize = 32;
/// Largest number of priority levels reported in [`Diagnostics`].
pub const MAX_LEVELS: usize = 16;
/// Bytes of a primitive name in [`BehaviorCommand`].
pub const PRIMITIVE_NAME_LEN: usize = 32;
/// Values a [`BehaviorCommand`] can carry (a goal of up to 16 numbers).
pub const MAX_BEHAVIOR_VALUES: usize = 16;
/// Bytes of a file path in [`BehaviorCommand`].
pub const BEHAVIOR_PATH_LEN: usize = 256;
/// Bytes of text in a [`BehaviorReply`].
pub const REPLY_TEXT_LEN: usize = 4096;

/// iceoryx2 service names (all under the domain's `global.prefix`).
pub mod service {
    /// Publish-subscribe of [`crate::State`], driver → controller.
    pub const STATE: &str = "wbc/state";
    /// Event: the driver notifies after publishing each [`crate::State`].
    pub const STATE_WAKE: &str = "wbc/state/wake";
    /// Publish-subscribe of [`crate::Command`], controller → driver.
    pub const COMMAND: &str = "wbc/command";
    /// Event: the controller notifies after publishing each [`crate::Command`].
    pub const COMMAND_WAKE: &str = "wbc/command/wake";
    /// Publish-subscribe of the driver's [`crate::Handshake`].
    pub const DRIVER_HANDSHAKE: &str = "wbc/handshake/driver";
    /// Publish-subscribe of the controller's [`crate::Handshake`].
    pub const CONTROLLER_HANDSHAKE: &str = "wbc/handshake/controller";
    /// Publish-subscribe of [`crate::Diagnostics`], controller → tools.
    pub const DIAGNOSTICS: &str = "wbc/diagnostics";
    /// Publish-subscribe of [`crate::BehaviorCommand`], tools → controller.
    pub const BEHAVIOR: &str = "wbc/behavior";
    /// Publish-subscribe of [`crate::BehaviorReply`], controller → tools.
    pub const BEHAVIOR_REPLY: &str = "wbc/behavior/reply";
}

/// Quality-of-service settings every participant opens the services with. iceoryx2 treats
/// them as minimum requirements when a service exists, and the event deadline must match
/// exactly, so a driver must use these values.
pub mod qos {
    /// Publishers per publish-subscribe service (a restarted peer may overlap its dead
    /// predecessor until the dead node is cleaned up).
    pub const MAX_PUBLISHERS: usize = 4;
    /// Subscribers per service (peer, recorders, monitors).
    pub const MAX_SUBSCRIBERS: usize = 8;
    /// Nodes per service.
    pub const MAX_NODES: usize = 16;
    /// Subscriber queue depth for state/command; safe overflow keeps the newest.
    pub const BUFFER: usize = 4;
    /// History of the handshake services: a late subscriber gets the last handshake.
    pub const HANDSHAKE_HISTORY: usize = 1;
    /// Notifiers and listeners per event service.
    pub const MAX_EVENT_PORTS: usize = 8;
    /// Maximum gap between two notifications on a wake service (iceoryx2 event deadline).
    pub const WAKE_DEADLINE_MS: u64 = 50;
}

/// Bits of [`FootContact::flags`].
pub mod foot {
    /// The ground bears on the foot this cycle (a bolted foot: always).
    pub const IN_CONTACT: u32 = 1;
    /// The ground would have to pull the foot (bolted), or the foot lifted off after
    /// bearing load the cycle before (a real floor).
    pub const NEGATIVE_NORMAL: u32 = 1 << 1;
    /// The centre of pressure lies outside the sole (bolted), or on its edge: the foot
    /// pivots about an edge or a corner (a real floor).
    pub const COP_OUTSIDE: u32 = 1 << 2;
    /// The tangential force exceeds the friction cone (bolted), or a loaded corner slides
    /// (a real floor).
    pub const FRICTION_EXCEEDED: u32 = 1 << 3;
}

/// Bits of [`State::status`].
pub mod status {
    /// The driver holds the last good torque (a command was missed).
    pub const HOLDING: u32 = 1;
    /// The driver applies its safe damping torque (commands missing or a safe command).
    pub const DAMPING: u32 = 1 << 1;
    /// The driver is shutting down; no more states after a few of these.
    pub const SHUTTING_DOWN: u32 = 1 << 2;
    /// The state comes from a simulator.
    pub const SIMULATED: u32 = 1 << 3;
    /// The state was deliberately corrupted for a test (fault injection).
    pub const FAULT_INJECTED: u32 = 1 << 4;
    /// The robot is down: its base fell below the driver's fall height or a sole tipped
    /// past its fall angle (a simulator's floor; a hardware driver sets it from its own
    /// fall detection, or never).
    pub const FALLEN: u32 = 1 << 5;
}

/// [`Command::mode`] values.
pub mod mode {
    /// Apply [`crate::Command::tau`].
    pub const NORMAL: u32 = 0;
    /// The controller has no trustworthy state: ignore `tau`, apply the driver's safe damping.
    pub const SAFE: u32 = 1;
}

/// Bits of [`Handshake::flags`].
pub mod handshake_flags {
    /// The robot has a floating base (`State::base_*` are measured); must match.
    pub const FLOATING_BASE: u32 = 1;
    /// The driver runs lockstep: it steps only when the command for its state arrives, so
    /// state age says nothing and the controller must not call a state stale.
    pub const LOCKSTEP: u32 = 1 << 1;
}

/// The iceoryx2 `global.prefix` of a domain: every participant of one robot instance uses
/// the same domain, and different domains never see each other.
pub fn domain_prefix(domain: &str) -> String {
    format!("wbc_{domain}_")
}

/// [`Handshake::role`] values.
pub mod role {
    pub const DRIVER: u32 = 1;
    pub const CONTROLLER: u32 = 2;
}

/// Measured wrench at one foot and what a real foot would not survive.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("wbc::FootContact/v1")]
pub struct FootContact {
    /// Force (N) then moment (N·m) the ground exerts on the foot, about the sole frame
    /// origin, world axes.
    pub wrench: [f64; 6],
    /// [`foot`] bits.
    pub flags: u32,
    pub _reserved: u32,
}

/// The robot's state at one cycle, driver → controller.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("wbc::State/v1")]
pub struct State {
    /// Cycle number k, from 0 at the driver's start, +1 per cycle.
    pub seq: u64,
    /// The driver's session (from its handshake); changes when the driver restarts.
    pub session: u64,
    /// CLOCK_MONOTONIC (ns) right before publishing.
    pub stamp_ns: u64,
    /// Plant time (s) of this state: k × period in simulation, the driver's clock otherwise.
    pub time: f64,
    /// Number of actuated joints in `q`, `v`, `tau_applied`.
    pub dof: u32,
    /// [`status`] bits.
    pub status: u32,
    /// Joints resting against a hard stop this cycle.
    pub hard_limit_contacts: u32,
    pub _reserved: u32,
    /// Hard-stop contacts counted since the driver started (joint-cycles).
    pub hard_limit_events: u64,
    /// Commands the driver missed (late, absent or invalid) since it started.
    pub missed_commands: u64,
    /// Floating-base position (m, world) then orientation quaternion x, y, z, w.
    /// Identity for a fixed base.
    pub base_pose: [f64; 7],
    /// Floating-base linear (m/s) then angular (rad/s) velocity, base frame. Zero if fixed.
    pub base_twist: [f64; 6],
    /// Joint positions (rad or m), handshake order; entries past `dof` are zero.
    pub q: [f64; MAX_DOF],
    /// Joint velocities (rad/s or m/s).
    pub v: [f64; MAX_DOF],
    /// Torque (N·m or N) the driver applied over the previous cycle.
    pub tau_applied: [f64; MAX_DOF],
    /// Left then right foot.
    pub feet: [FootContact; MAX_FEET],
}

/// Joint torques for one cycle, controller → driver.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("wbc::Command/v1")]
pub struct Command {
    /// The `seq` of the state this command answers.
    pub seq: u64,
    /// The controller's session (from its handshake).
    pub session: u64,
    /// The `stamp_ns` of the state this command answers.
    pub state_stamp_ns: u64,
    /// CLOCK_MONOTONIC (ns) when the controller took that state.
    pub state_received_ns: u64,
    /// CLOCK_MONOTONIC (ns) right before publishing.
    pub stamp_ns: u64,
    /// Number of torques in `tau`.
    pub dof: u32,
    /// [`mode`] value.
    pub mode: u32,
    /// Joint torques (N·m or N), handshake order.
    pub tau: [f64; MAX_DOF],
}

/// What a participant is, published once at start and repeated until answered.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("wbc::Handshake/v1")]
pub struct Handshake {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub protocol_version: u32,
    /// [`role`] value.
    pub role: u32,
    /// Number of actuated joints.
    pub dof: u32,
    /// [`handshake_flags`] bits.
    pub flags: u32,
    /// Control period (ns) the driver runs at; 0 from a controller that takes the driver's.
    pub period_ns: u64,
    /// Random per start; identifies this process's states or commands.
    pub session: u64,
    /// [`joint_names_hash`] of the names below.
    pub joint_names_hash: u64,
    /// Robot name (UTF-8, NUL-padded).
    pub robot_name: [u8; ROBOT_NAME_LEN],
    /// Joint names in message order (UTF-8, NUL-padded); entries past `dof` are zero.
    pub joint_names: [[u8; JOINT_NAME_LEN]; MAX_DOF],
}

/// Per-cycle diagnostics of the control law, controller → tools.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("wbc::Diagnostics/v2")]
pub struct Diagnostics {
    /// The `seq` of the state this cycle answered.
    pub seq: u64,
    /// CLOCK_MONOTONIC (ns) when published.
    pub stamp_ns: u64,
    /// Time (ns) from taking the state to having the torque.
    pub compute_ns: u64,
    /// Age (ns) of the state when the controller took it.
    pub state_age_ns: u64,
    /// [`mode`] of the command sent.
    pub mode: u32,
    /// Entries used in `task_error`.
    pub n_tasks: u32,
    /// Entries used in the `level_*` arrays.
    pub n_levels: u32,
    pub _reserved: u32,
    /// Norm of each primitive's error (m, rad or mixed, per primitive), behavior order.
    pub task_error: [f64; MAX_TASKS],
    /// Rank kept of each level's Λ⁻¹ (controllable directions).
    pub level_rank: [u32; MAX_LEVELS],
    /// Rows of each level (its task dimension).
    pub level_dim: [u32; MAX_LEVELS],
    /// Condition number of each level's Λ⁻¹ over the kept directions.
    pub level_condition: [f64; MAX_LEVELS],
    /// Smallest eigenvalue of each level's Λ⁻¹.
    pub level_min_eigenvalue: [f64; MAX_LEVELS],
    /// [`contact`] bits of the law's contact step this cycle (0: no step or nothing done).
    pub contact: u32,
    /// Entries used in the `support_*` arrays (the behavior's supports, in its order).
    pub n_supports: u32,
    /// Scale the contact step (or the torque limits) left on each level's motion (1: exact).
    pub level_scale: [f64; MAX_LEVELS],
    /// The ground's wrench on each support as the law plans it (N, N·m about the sole frame,
    /// world axes).
    pub support_wrench: [[f64; 6]; MAX_FEET],
    /// Its normal force along the sole's z, N.
    pub support_normal: [f64; MAX_FEET],
    /// Distance of its centre of pressure inside the nearest sole edge, m (negative outside;
    /// −∞ without a positive normal force).
    pub support_cop_margin: [f64; MAX_FEET],
    /// Tangential over normal force (compare with the behavior's μ; ∞ without a positive
    /// normal force).
    pub support_friction_ratio: [f64; MAX_FEET],
}

/// [`Diagnostics::contact`] bits.
pub mod contact {
    /// Internal forces were added (the motion is unchanged).
    pub const INTERNAL: u32 = 1 << 0;
    /// Some level's motion was scaled down to keep the wrenches in their cones.
    pub const SCALED: u32 = 1 << 1;
    /// No scaling sufficed: the wrenches are as close to their cones as they could be.
    pub const INFEASIBLE: u32 = 1 << 2;
    /// A support the driver reports out of contact (its planned wrench is held at zero).
    pub const SUPPORT_LOST: u32 = 1 << 3;
}

/// [`BehaviorCommand::kind`] values.
pub mod behavior {
    /// Set the goal of `primitive` to `values[..n_values]`.
    pub const SET_GOAL: u32 = 1;
    /// Set `kp`, `kd`, `v_max` of `primitive`.
    pub const SET_GAINS: u32 = 2;
    pub const ENABLE: u32 = 3;
    pub const DISABLE: u32 = 4;
    /// Move `primitive` to priority level `level`.
    pub const MOVE_TO_LEVEL: u32 = 5;
    /// Load the behavior file `path` (or a built-in behavior's name).
    pub const LOAD: u32 = 6;
    /// Move `primitive` into a new level inserted at `level` (0 = top).
    pub const INSERT_LEVEL: u32 = 7;
    /// Describe the running hierarchy and each level's feasibility (a reply, no change).
    pub const SHOW: u32 = 8;
}

/// A run-time change of the behavior, tools → controller; applied at a cycle boundary.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("wbc::BehaviorCommand/v1")]
pub struct BehaviorCommand {
    /// Increases by one per command from a sender.
    pub seq: u64,
    /// [`behavior`] value.
    pub kind: u32,
    /// Target level for [`behavior::MOVE_TO_LEVEL`].
    pub level: u32,
    /// Entries used in `values`.
    pub n_values: u32,
    pub _reserved: u32,
    /// Proportional gain (1/s²).
    pub kp: f64,
    /// Derivative gain (1/s).
    pub kd: f64,
    /// Velocity saturation (units of the primitive per s).
    pub v_max: f64,
    /// Goal values.
    pub values: [f64; MAX_BEHAVIOR_VALUES],
    /// Primitive name (UTF-8, NUL-padded).
    pub primitive: [u8; PRIMITIVE_NAME_LEN],
    /// Behavior file path (UTF-8, NUL-padded).
    pub path: [u8; BEHAVIOR_PATH_LEN],
}

impl FootContact {
    pub const ZERO: FootContact = FootContact {
        wrench: [0.0; 6],
        flags: 0,
        _reserved: 0,
    };
}

impl State {
    /// All zero, identity base orientation.
    pub const ZERO: State = State {
        seq: 0,
        session: 0,
        stamp_ns: 0,
        time: 0.0,
        dof: 0,
        status: 0,
        hard_limit_contacts: 0,
        _reserved: 0,
        hard_limit_events: 0,
        missed_commands: 0,
        base_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        base_twist: [0.0; 6],
        q: [0.0; MAX_DOF],
        v: [0.0; MAX_DOF],
        tau_applied: [0.0; MAX_DOF],
        feet: [FootContact::ZERO; MAX_FEET],
    };
}

impl Command {
    pub const ZERO: Command = Command {
        seq: 0,
        session: 0,
        state_stamp_ns: 0,
        state_received_ns: 0,
        stamp_ns: 0,
        dof: 0,
        mode: mode::NORMAL,
        tau: [0.0; MAX_DOF],
    };
}

impl Handshake {
    pub const ZERO: Handshake = Handshake {
        protocol_version: 0,
        role: 0,
        dof: 0,
        flags: 0,
        period_ns: 0,
        session: 0,
        joint_names_hash: 0,
        robot_name: [0; ROBOT_NAME_LEN],
        joint_names: [[0; JOINT_NAME_LEN]; MAX_DOF],
    };

    /// A handshake of this protocol version for the given robot and joint order.
    pub fn new<S: AsRef<str>>(
        role: u32,
        robot_name: &str,
        joint_names: &[S],
        flags: u32,
        period_ns: u64,
        session: u64,
    ) -> Result<Handshake, NameError> {
        if joint_names.len() > MAX_DOF {
            return Err(NameError::TooManyJoints(joint_names.len()));
        }
        let mut h = Handshake::ZERO;
        h.protocol_version = PROTOCOL_VERSION;
        h.role = role;
        h.dof = joint_names.len() as u32;
        h.flags = flags;
        h.period_ns = period_ns;
        h.session = session;
        h.robot_name = encode_name(robot_name)?;
        for (slot, name) in h.joint_names.iter_mut().zip(joint_names) {
            *slot = encode_name(name.as_ref())?;
        }
        h.joint_names_hash = joint_names_hash(&h.joint_names[..joint_names.len()]);
        Ok(h)
    }
}

impl Diagnostics {
    pub const ZERO: Diagnostics = Diagnostics {
        seq: 0,
        stamp_ns: 0,
        compute_ns: 0,
        state_age_ns: 0,
        mode: mode::NORMAL,
        n_tasks: 0,
        n_levels: 0,
        _reserved: 0,
        task_error: [0.0; MAX_TASKS],
        level_rank: [0; MAX_LEVELS],
        level_dim: [0; MAX_LEVELS],
        level_condition: [0.0; MAX_LEVELS],
        level_min_eigenvalue: [0.0; MAX_LEVELS],
        contact: 0,
        n_supports: 0,
        level_scale: [1.0; MAX_LEVELS],
        support_wrench: [[0.0; 6]; MAX_FEET],
        support_normal: [0.0; MAX_FEET],
        support_cop_margin: [0.0; MAX_FEET],
        support_friction_ratio: [0.0; MAX_FEET],
    };
}

/// The controller's answer to one [`BehaviorCommand`], controller → tools.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("wbc::BehaviorReply/v1")]
pub struct BehaviorReply {
    /// The `seq` of the command answered.
    pub seq: u64,
    /// 1: applied (or shown); 0: refused, the running behavior is untouched.
    pub ok: u32,
    pub _reserved: u32,
    /// What was done or why not; for [`behavior::SHOW`], the hierarchy (UTF-8, NUL-padded).
    pub text: [u8; REPLY_TEXT_LEN],
}

impl BehaviorReply {
    pub const ZERO: BehaviorReply = BehaviorReply {
        seq: 0,
        ok: 0,
        _reserved: 0,
        text: [0; REPLY_TEXT_LEN],
    };
}

impl BehaviorCommand {
    pub const ZERO: BehaviorCommand = BehaviorCommand {
        seq: 0,
        kind: 0,
        level: 0,
        n_values: 0,
        _reserved: 0,
        kp: 0.0,
        kd: 0.0,
        v_max: 0.0,
        values: [0.0; MAX_BEHAVIOR_VALUES],
        primitive: [0; PRIMITIVE_NAME_LEN],
        path: [0; BEHAVIOR_PATH_LEN],
    };
}
