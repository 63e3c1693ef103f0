//! Behaviors: ordered levels of primitives. The two hierarchies of the paper's Section 5
//! for a humanoid standing on both feet (supports above everything):
//!
//! * Eq. 29, shared priority: JLC | {COG, hand} | posture
//! * Eq. 31, COG first:       JLC | COG | hand | posture

use super::primitive::{Gains, Primitive, PrimitiveKind};
use super::{Hierarchy, SupportSpace};
use crate::model::{Model, ModelError};

/// Which of the paper's two orderings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaperOrder {
    /// Eq. 29: COG and hand share a level.
    Shared,
    /// Eq. 31: COG above hand.
    CogFirst,
}

/// Names of the frames the paper's behavior uses on the built-in humanoid.
pub const FEET: [&str; 2] = ["l_sole", "r_sole"];
pub const HAND: &str = "r_palm";

/// The paper's Section 5 behavior on `model` (which needs the frames above): the COG held
/// over `cog_goal` (x-y), the right hand sent to `hand_target`, a symmetry posture, joint
/// limits on top, both feet as supports.
pub fn paper_sec5(
    model: &Model,
    order: PaperOrder,
    cog_goal: [f64; 2],
    hand_target: [f64; 3],
) -> Result<Hierarchy, ModelError> {
    let frame = |name: &str| {
        model
            .frame_id(name)
            .ok_or_else(|| ModelError::Xml(format!("the model has no frame '{name}'")))
    };
    let feet = vec![frame(FEET[0])?, frame(FEET[1])?];
    let hand = frame(HAND)?;
    let prims = vec![
        Primitive::new(
            model,
            "jlc",
            PrimitiveKind::JointLimits {
                activation: 0.12,
                hysteresis: 0.02,
            },
            Gains {
                kp: 400.0,
                kv: 40.0,
                v_max: 1.0,
            },
            vec![],
        ),
        Primitive::new(
            model,
            "cog",
            PrimitiveKind::Cog { horizontal: true },
            Gains {
                kp: 100.0,
                kv: 20.0,
                v_max: 0.5,
            },
            cog_goal.to_vec(),
        ),
        Primitive::new(
            model,
            "hand",
            PrimitiveKind::FramePosition { frame: hand },
            Gains {
                kp: 100.0,
                kv: 20.0,
                v_max: 0.3,
            },
            hand_target.to_vec(),
        ),
        Primitive::new(
            model,
            "posture",
            PrimitiveKind::Posture,
            Gains {
                kp: 20.0,
                kv: 10.0,
                v_max: 0.5,
            },
            vec![],
        ),
    ];
    let levels = match order {
        PaperOrder::Shared => vec![vec![0], vec![1, 2], vec![3]],
        PaperOrder::CogFirst => vec![vec![0], vec![1], vec![2], vec![3]],
    };
    let support = SupportSpace::new(model, feet, model.joint_names.len());
    let mut h = Hierarchy::new(model, prims, levels, Some(support));
    h.damping = 2.0;
    Ok(h)
}
