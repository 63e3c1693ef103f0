//! Checks a receiver runs before trusting a message.

use crate::{
    decode_name, handshake_flags, mode, role, Command, Handshake, State, MAX_DOF, PROTOCOL_VERSION,
};
use core::fmt;

/// Shortest driver period a handshake may announce (ns): 10 µs, 100 kHz.
pub const PERIOD_NS_MIN: u64 = 10_000;
/// Longest driver period a handshake may announce (ns): 1 s, 1 Hz.
pub const PERIOD_NS_MAX: u64 = 1_000_000_000;

/// Why a received state or command cannot be used. Carries no heap data, so an RT loop
/// can produce it without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InvalidMessage {
    /// `dof` differs from the handshake's.
    DofMismatch { got: u32, expected: u32 },
    /// A value is NaN or infinite.
    NotFinite { field: &'static str, index: usize },
    /// The base quaternion is not of unit norm.
    BadQuaternion { norm: f64 },
    /// `mode` is not a [`mode`] value.
    UnknownMode(u32),
    /// `stamp_ns` lies ahead of the receiver's clock by more than the tolerance.
    FromTheFuture { ahead_ns: u64 },
    /// A finite value outside the range a real robot can report (see [`Plausibility`]).
    Implausible {
        field: &'static str,
        index: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
}

impl fmt::Display for InvalidMessage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InvalidMessage::DofMismatch { got, expected } => {
                write!(f, "dof is {got}, the handshake said {expected}")
            }
            InvalidMessage::NotFinite { field, index } => {
                write!(f, "{field}[{index}] is not finite")
            }
            InvalidMessage::BadQuaternion { norm } => {
                write!(f, "base quaternion has norm {norm}, expected 1")
            }
            InvalidMessage::UnknownMode(m) => write!(f, "unknown command mode {m}"),
            InvalidMessage::FromTheFuture { ahead_ns } => write!(
                f,
                "stamp_ns is {:.3} ms in the future of the receiver's CLOCK_MONOTONIC",
                *ahead_ns as f64 / 1e6
            ),
            InvalidMessage::Implausible {
                field,
                index,
                value,
                lower,
                upper,
            } => write!(
                f,
                "{field}[{index}] = {value:e} is outside its plausible range [{lower}, {upper}]"
            ),
        }
    }
}

impl std::error::Error for InvalidMessage {}

/// Tolerance on the base quaternion's norm.
const QUATERNION_TOLERANCE: f64 = 1e-6;

fn check_finite(field: &'static str, x: &[f64]) -> Result<(), InvalidMessage> {
    match x.iter().position(|e| !e.is_finite()) {
        Some(index) => Err(InvalidMessage::NotFinite { field, index }),
        None => Ok(()),
    }
}

fn check_dof(got: u32, expected: u32) -> Result<usize, InvalidMessage> {
    if got != expected || got as usize > MAX_DOF {
        return Err(InvalidMessage::DofMismatch { got, expected });
    }
    Ok(got as usize)
}

impl State {
    /// The state has `dof` joints, finite values and a unit base quaternion.
    pub fn validate(&self, dof: u32) -> Result<(), InvalidMessage> {
        let n = check_dof(self.dof, dof)?;
        check_finite("q", &self.q[..n])?;
        check_finite("v", &self.v[..n])?;
        check_finite("base_pose", &self.base_pose)?;
        check_finite("base_twist", &self.base_twist)?;
        let norm = self.base_pose[3..7]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt();
        if (norm - 1.0).abs() > QUATERNION_TOLERANCE {
            return Err(InvalidMessage::BadQuaternion { norm });
        }
        Ok(())
    }
}

/// What a plausible [`State`] looks like: bounds beyond which a finite value can only be a
/// fault (a driver bug, corrupted memory, a unit error), never a robot. No heap data, so a
/// receiver builds it once and checks every state against it without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    /// Lowest and highest plausible joint position, per joint (handshake order).
    pub q_lower: [f64; MAX_DOF],
    pub q_upper: [f64; MAX_DOF],
    /// Largest plausible |q̇| of any joint (rad/s or m/s).
    pub max_joint_speed: f64,
    /// Largest plausible |coordinate| of the base position (m).
    pub max_base_position: f64,
    /// Largest plausible |component| of the base linear velocity (m/s).
    pub max_base_linear_speed: f64,
    /// Largest plausible |component| of the base angular velocity (rad/s).
    pub max_base_angular_speed: f64,
    /// How far `stamp_ns` may lie ahead of the receiver's clock (ns).
    pub future_tolerance_ns: u64,
}

impl Plausibility {
    /// Joint speed bound of [`Plausibility::with_joint_limits`] (rad/s or m/s).
    pub const MAX_JOINT_SPEED: f64 = 1e3;
    /// Base position bound (m).
    pub const MAX_BASE_POSITION: f64 = 1e4;
    /// Base linear velocity bound (m/s).
    pub const MAX_BASE_LINEAR_SPEED: f64 = 100.0;
    /// Base angular velocity bound (rad/s).
    pub const MAX_BASE_ANGULAR_SPEED: f64 = 100.0;
    /// Stamp tolerance (ns): both clocks are the machine's CLOCK_MONOTONIC.
    pub const FUTURE_TOLERANCE_NS: u64 = 1_000_000;
    /// Bound on |q| of any joint, continuous ones included (rad or m).
    pub const MAX_JOINT_POSITION: f64 = 1e6;
    /// The margin a joint may read beyond its limits: 10 % of its range, at least 0.1
    /// (rad or m).
    pub fn joint_margin(lower: f64, upper: f64) -> f64 {
        (0.1 * (upper - lower)).max(0.1)
    }

    /// The default bounds for joints with position limits `lower`/`upper` (handshake
    /// order; ±infinity for a continuous joint): each joint within its limits widened by
    /// [`Plausibility::joint_margin`] and at most ±[`Plausibility::MAX_JOINT_POSITION`], and
    /// the constants above.
    pub fn with_joint_limits(lower: &[f64], upper: &[f64]) -> Plausibility {
        let mut p = Plausibility {
            q_lower: [-Self::MAX_JOINT_POSITION; MAX_DOF],
            q_upper: [Self::MAX_JOINT_POSITION; MAX_DOF],
            max_joint_speed: Self::MAX_JOINT_SPEED,
            max_base_position: Self::MAX_BASE_POSITION,
            max_base_linear_speed: Self::MAX_BASE_LINEAR_SPEED,
            max_base_angular_speed: Self::MAX_BASE_ANGULAR_SPEED,
            future_tolerance_ns: Self::FUTURE_TOLERANCE_NS,
        };
        for (j, (&lo, &hi)) in lower.iter().zip(upper).take(MAX_DOF).enumerate() {
            let m = Self::joint_margin(lo, hi);
            // A NaN limit (a broken model) leaves the joint at the outer bound (max/min
            // ignore NaN).
            p.q_lower[j] = (lo - m).max(-Self::MAX_JOINT_POSITION);
            p.q_upper[j] = (hi + m).min(Self::MAX_JOINT_POSITION);
        }
        p
    }
}

fn check_range(
    field: &'static str,
    x: &[f64],
    bound: impl Fn(usize) -> (f64, f64),
) -> Result<(), InvalidMessage> {
    for (index, &value) in x.iter().enumerate() {
        let (lower, upper) = bound(index);
        if !(lower..=upper).contains(&value) {
            return Err(InvalidMessage::Implausible {
                field,
                index,
                value,
                lower,
                upper,
            });
        }
    }
    Ok(())
}

impl State {
    /// After [`State::validate`]: the state is plausible by `bounds` when received at
    /// `now_ns` (CLOCK_MONOTONIC): its stamp is not from the future, every joint position
    /// lies in its widened range, and speeds and the base position are within the bounds.
    /// The base is checked only for a floating base (a fixed base sends identity and zero).
    pub fn check_plausible(
        &self,
        bounds: &Plausibility,
        now_ns: u64,
        floating: bool,
    ) -> Result<(), InvalidMessage> {
        let ahead_ns = self.stamp_ns.saturating_sub(now_ns);
        if ahead_ns > bounds.future_tolerance_ns {
            return Err(InvalidMessage::FromTheFuture { ahead_ns });
        }
        let n = (self.dof as usize).min(MAX_DOF);
        check_range("q", &self.q[..n], |j| {
            (bounds.q_lower[j], bounds.q_upper[j])
        })?;
        let v = bounds.max_joint_speed;
        check_range("v", &self.v[..n], |_| (-v, v))?;
        if floating {
            let p = bounds.max_base_position;
            check_range("base_pose", &self.base_pose[..3], |_| (-p, p))?;
            let (l, a) = (bounds.max_base_linear_speed, bounds.max_base_angular_speed);
            check_range("base_twist", &self.base_twist, |i| {
                if i < 3 {
                    (-l, l)
                } else {
                    (-a, a)
                }
            })?;
        }
        Ok(())
    }
}

impl Command {
    /// The command has `dof` torques, a known mode and (in normal mode) finite torques.
    pub fn validate(&self, dof: u32) -> Result<(), InvalidMessage> {
        let n = check_dof(self.dof, dof)?;
        match self.mode {
            mode::NORMAL => check_finite("tau", &self.tau[..n]),
            mode::SAFE => Ok(()),
            m => Err(InvalidMessage::UnknownMode(m)),
        }
    }
}

/// A peer's handshake differs from ours; the message lists every difference.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HandshakeMismatch {
    /// One line per difference, "what: peer X, ours Y".
    pub differences: Vec<String>,
}

impl fmt::Display for HandshakeMismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.differences.join("; "))
    }
}

impl std::error::Error for HandshakeMismatch {}

/// Joint-name differences listed before the rest are summarised.
const MAX_LISTED_JOINTS: usize = 8;

fn role_name(r: u32) -> String {
    match r {
        role::DRIVER => "driver".into(),
        role::CONTROLLER => "controller".into(),
        other => format!("unknown role {other}"),
    }
}

/// A name field as the contract wants it: UTF-8 up to the first NUL, only NULs after it.
fn is_padded_utf8(field: &[u8]) -> bool {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    decode_name(field).is_ok() && field[end..].iter().all(|&b| b == 0)
}

impl Handshake {
    /// Compares a peer's handshake with ours (`self`): protocol version, complementary role,
    /// dof, base kind, known flag bits, a NUL-padded UTF-8 robot name, joint names in order,
    /// a driver period within [`PERIOD_NS_MIN`]..=[`PERIOD_NS_MAX`] (a controller's: 0 or
    /// within), and the period when both give one.
    pub fn check_peer(&self, peer: &Handshake) -> Result<(), HandshakeMismatch> {
        let mut d = Vec::new();
        if peer.protocol_version != PROTOCOL_VERSION || self.protocol_version != PROTOCOL_VERSION {
            d.push(format!(
                "protocol version: peer {}, ours {}",
                peer.protocol_version, self.protocol_version
            ));
        }
        if peer.role == self.role || !matches!(peer.role, role::DRIVER | role::CONTROLLER) {
            d.push(format!(
                "role: peer is {}, we are {}",
                role_name(peer.role),
                role_name(self.role)
            ));
        }
        if peer.dof != self.dof {
            d.push(format!("dof: peer {}, ours {}", peer.dof, self.dof));
        }
        let floating = |h: &Handshake| h.flags & handshake_flags::FLOATING_BASE != 0;
        if floating(peer) != floating(self) {
            let kind = |f: bool| if f { "floating" } else { "fixed" };
            d.push(format!(
                "base: peer {}, ours {}",
                kind(floating(peer)),
                kind(floating(self))
            ));
        }
        let in_range = (PERIOD_NS_MIN..=PERIOD_NS_MAX).contains(&peer.period_ns);
        if peer.role == role::DRIVER && !in_range {
            d.push(format!(
                "period: peer announces {} ns, a driver's must be {PERIOD_NS_MIN}..={PERIOD_NS_MAX} ns",
                peer.period_ns
            ));
        } else if peer.role == role::CONTROLLER && peer.period_ns != 0 && !in_range {
            d.push(format!(
                "period: peer announces {} ns, a controller's must be 0 or {PERIOD_NS_MIN}..={PERIOD_NS_MAX} ns",
                peer.period_ns
            ));
        } else if peer.period_ns != 0 && self.period_ns != 0 && peer.period_ns != self.period_ns {
            d.push(format!(
                "period: peer {} ns, ours {} ns",
                peer.period_ns, self.period_ns
            ));
        }
        let unknown = peer.flags & !(handshake_flags::FLOATING_BASE | handshake_flags::LOCKSTEP);
        if unknown != 0 {
            d.push(format!("flags: peer sets unknown bits {unknown:#x}"));
        }
        if !is_padded_utf8(&peer.robot_name) {
            d.push("robot name: peer's is not NUL-padded UTF-8".to_string());
        }
        let n = (peer.dof.max(self.dof) as usize).min(MAX_DOF);
        let differing: Vec<usize> = (0..n)
            .filter(|&j| peer.joint_names[j] != self.joint_names[j])
            .collect();
        for &j in differing.iter().take(MAX_LISTED_JOINTS) {
            let name = |h: &Handshake| match decode_name(&h.joint_names[j]) {
                Ok("") => "(none)".to_string(),
                Ok(s) => format!("'{s}'"),
                Err(e) => e.to_string(),
            };
            d.push(format!(
                "joint {j}: peer {}, ours {}",
                name(peer),
                name(self)
            ));
        }
        if differing.len() > MAX_LISTED_JOINTS {
            d.push(format!(
                "{} more joint names differ",
                differing.len() - MAX_LISTED_JOINTS
            ));
        }
        if differing.is_empty() && peer.joint_names_hash != self.joint_names_hash {
            d.push(format!(
                "joint name hash: peer {:016x}, ours {:016x}",
                peer.joint_names_hash, self.joint_names_hash
            ));
        }
        if d.is_empty() {
            Ok(())
        } else {
            Err(HandshakeMismatch { differences: d })
        }
    }
}
