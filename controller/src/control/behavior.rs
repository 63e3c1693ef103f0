//! Behaviors: ordered levels of primitives, read from TOML files ([`super::spec`]). The two
//! hierarchies of the paper's Section 5 ship as files (`controller/behaviors/`), for a
//! humanoid standing on both feet (supports above everything):
//!
//! * Eq. 29, shared priority: JLC | {COG, hand} | posture
//! * Eq. 31, COG first:       JLC | COG | hand | posture
//!
//! Reading them is [`spec`](super::spec)'s job (`Behavior::from_file` and the others).

use super::Hierarchy;
use crate::model::Model;

/// A behavior ready to run: its hierarchy and how it is switched and limited.
pub struct Behavior {
    pub name: String,
    pub description: String,
    pub hierarchy: Hierarchy,
    /// Seconds over which a live change is blended: a goal or gains change in the task's
    /// reference (`Primitive::carry_change`), a structural change in the torque.
    pub blend: f64,
    /// Keep the torque inside the URDF efforts by scaling the lowest levels first.
    pub torque_limits: bool,
}

impl Behavior {
    /// Blend window when a file does not say (s).
    pub const DEFAULT_BLEND: f64 = 0.05;
}

/// Which of the paper's two orderings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaperOrder {
    /// Eq. 29: COG and hand share a level.
    Shared,
    /// Eq. 31: COG above hand.
    CogFirst,
}

/// The paper's Eq. 29 hierarchy as a file.
pub const PAPER_EQ29: &str = include_str!("../../behaviors/paper_eq29.toml");
/// The paper's Eq. 31 hierarchy as a file.
pub const PAPER_EQ31: &str = include_str!("../../behaviors/paper_eq31.toml");

/// Joint limits above a posture holding the first cycle's configuration (fixed base).
pub const HOLD: &str = include_str!("../../behaviors/hold.toml");

/// Built-in behaviors by name.
pub const BUILTIN: [(&str, &str); 3] = [
    ("paper-eq29", PAPER_EQ29),
    ("paper-eq31", PAPER_EQ31),
    ("hold", HOLD),
];

/// The behavior a controller runs when none is named: the paper's Eq. 31 on a floating
/// base, holding still on a fixed base.
pub fn default_name(model: &Model) -> &'static str {
    if model.is_floating() {
        "paper-eq31"
    } else {
        "hold"
    }
}
