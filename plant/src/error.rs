//! What the plant refuses, and why.

use controller::model::configuration::ConfigError;
use controller::model::contact::ContactError;

/// A rejected configuration, initial state or command. Whenever a method returns one of
/// these, the plant's state is exactly what it was before the call. The errors of
/// [`Plant::step`](crate::Plant::step) allocate nothing.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlantError {
    /// A configuration value out of its range (`what` names the field).
    #[error("invalid plant configuration: {what} = {value} ({expected})")]
    InvalidConfig {
        /// The offending field.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What the field must be.
        expected: &'static str,
    },
    /// A support names a frame the model does not have.
    #[error("unknown contact frame '{0}' (the model has no frame of that name)")]
    UnknownContactFrame(String),
    /// The same support frame listed twice.
    #[error("contact frame '{0}' is listed twice")]
    DuplicateContactFrame(String),
    /// A sole corner frame sits on another body than its sole.
    #[error("corner frame '{corner}' is not on the same body as its sole '{sole}'")]
    CornerOnOtherBody {
        /// The sole frame.
        sole: String,
        /// The corner frame.
        corner: String,
    },
    /// The default supports of a floating base are missing from the model.
    #[error("a floating-base model needs the default support frames 'l_sole' and 'r_sole' (missing '{0}'); list the supports explicitly")]
    NoDefaultSupports(String),
    /// A sole rectangle with no area (or non-finite bounds).
    #[error(
        "sole '{sole}' has no area: x {x:?}, y {y:?} (need x[0] < x[1] and y[0] < y[1], finite)"
    )]
    SoleWithoutArea {
        /// The sole frame.
        sole: String,
        /// Its x range in the sole frame, m.
        x: [f64; 2],
        /// Its y range, m.
        y: [f64; 2],
    },
    /// The floor needs each sole's rectangle and this one has none.
    #[error("sole '{0}' has no rectangle for the floor: the URDF has no corner frames '{0}_fl', '{0}_fr', '{0}_bl', '{0}_br'; give one (wbc-plant --sole {0}:X0,X1,Y0,Y1)")]
    NoSoleGeometry(String),
    /// The floor lies above the robot's base at reset.
    #[error("the floor (z = {floor} m) is above the base (z = {base} m): lower the floor or lift the robot")]
    FloorAboveBase {
        /// Floor height, m.
        floor: f64,
        /// Base height, m.
        base: f64,
    },
    /// The fall height is at or above the base's height at reset: the robot would count
    /// as fallen while standing.
    #[error("the fall height ({fall} m above the floor) is not below the base's starting height ({base} m above it): lower --fall-height")]
    FallHeightAboveBase {
        /// Fall height above the floor, m.
        fall: f64,
        /// Base height above the floor at reset, m.
        base: f64,
    },
    /// A sole starts inside the floor at reset.
    #[error(
        "a sole corner starts {depth} m below the floor: lift the robot (Plant::place_on_floor)"
    )]
    SoleBelowFloor {
        /// How deep the lowest corner is, m.
        depth: f64,
    },
    /// The payload names a link the model does not have.
    #[error("unknown payload link '{0}' (the model has no link of that name)")]
    UnknownPayloadLink(String),
    /// The torque command does not have one entry per actuated joint.
    #[error("torque command has {got} entries, the plant has {expected} actuated joints")]
    TorqueLength {
        /// Entries given.
        got: usize,
        /// nv − base_nv.
        expected: usize,
    },
    /// A torque entry is NaN or infinite.
    #[error("torque command entry {index} is not finite (entries follow the model's joint order)")]
    TorqueNotFinite {
        /// Index in the torque command.
        index: usize,
    },
    /// The damping gain of [`Plant::step_damped`](crate::Plant::step_damped) is negative
    /// or not finite.
    #[error("damping gain {kd} N·m·s/rad is not finite and ≥ 0")]
    InvalidDamping {
        /// The gain given.
        kd: f64,
    },
    /// An initial q or v is malformed (length, finite, unit quaternion).
    #[error("initial state: {0}")]
    State(#[from] ConfigError),
    /// An initial joint position lies beyond its hard stop.
    #[error(
        "initial position of joint '{joint}' is {value}, outside its limits [{lower}, {upper}]"
    )]
    OutsideLimits {
        /// Name of the joint.
        joint: String,
        /// The position given.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A buffer given to a helper has the wrong length.
    #[error("{what} has {got} entries, expected {expected}")]
    Length {
        /// Which buffer.
        what: &'static str,
        /// Entries given.
        got: usize,
        /// Entries needed.
        expected: usize,
    },
    /// The support constraints could not be solved (redundant or singular supports).
    #[error("support constraints: {0}")]
    Contact(#[from] ContactError),
    /// The integration produced a non-finite state (the step was discarded).
    #[error("the simulation diverged at cycle {cycle}: the state became non-finite")]
    Diverged {
        /// The cycle whose step was discarded.
        cycle: u64,
    },
}
