//! Behaviors: ordered levels of primitives, read from TOML files ([`super::spec`]). The two
//! hierarchies of the paper's Section 5 ship as files (`controller/behaviors/`), for a
//! humanoid standing on both feet (supports above everything):
//!
//! * Eq. 29, shared priority: JLC | {COG, hand} | posture
//! * Eq. 31, COG first:       JLC | COG | hand | posture

use super::spec::{self, SpecError};
use super::Hierarchy;
use crate::model::Model;

/// A behavior ready to run: its hierarchy and how it is switched and limited.
pub struct Behavior {
    pub name: String,
    pub description: String,
    pub hierarchy: Hierarchy,
    /// Seconds over which a live change blends the torque from the old to the new behavior.
    pub blend: f64,
    /// Keep the torque inside the URDF efforts by scaling the lowest levels first.
    pub torque_limits: bool,
}

impl Behavior {
    /// Blend window when a file does not say (s).
    pub const DEFAULT_BLEND: f64 = 0.05;

    /// Parse a behavior file's text for `model` (`origin` names it in errors).
    pub fn from_toml_str(model: &Model, text: &str, origin: &str) -> Result<Self, SpecError> {
        spec::parse(model, text, origin)
    }

    /// Read a behavior file for `model`.
    pub fn from_file(model: &Model, path: &std::path::Path) -> Result<Self, SpecError> {
        spec::load(model, path)
    }

    /// A built-in behavior by name (see [`BUILTIN`]) or else a file path.
    pub fn builtin_or_file(model: &Model, name_or_path: &str) -> Result<Self, SpecError> {
        match BUILTIN.iter().find(|(name, _)| *name == name_or_path) {
            Some((name, text)) => spec::parse(model, text, name),
            None => spec::load(model, std::path::Path::new(name_or_path)),
        }
    }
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

/// The paper's Section 5 behavior on `model` (which needs the frames `l_sole`, `r_sole` and
/// `r_palm`): joint limits on top, the COG over the feet centre, the right hand to the
/// file's target, a symmetry posture, both feet as supports.
pub fn paper_sec5(model: &Model, order: PaperOrder) -> Result<Behavior, SpecError> {
    match order {
        PaperOrder::Shared => spec::parse(model, PAPER_EQ29, "paper-eq29"),
        PaperOrder::CogFirst => spec::parse(model, PAPER_EQ31, "paper-eq31"),
    }
}
