//! Checks a receiver runs before trusting a message.

use crate::{
    decode_name, handshake_flags, mode, role, Command, Handshake, State, MAX_DOF, PROTOCOL_VERSION,
};
use core::fmt;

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

impl Handshake {
    /// Compares a peer's handshake with ours (`self`): protocol version, complementary role,
    /// dof, base kind, joint names in order, and period when both give one.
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
        if peer.period_ns != 0 && self.period_ns != 0 && peer.period_ns != self.period_ns {
            d.push(format!(
                "period: peer {} ns, ours {} ns",
                peer.period_ns, self.period_ns
            ));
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
