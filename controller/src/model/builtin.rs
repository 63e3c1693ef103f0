//! Robots shipped inside the binaries, so they run from any directory.

use super::{BaseKind, Model};

/// The 24-DOF humanoid of the paper's Section 5 (1.65 m, 71 kg; de Leva 1996 segments).
pub const HUMANOID24_URDF: &str = include_str!("../../robots/humanoid24.urdf");
/// A Panda-like 7-DOF fixed-base arm for control-law tests.
pub const ARM7_URDF: &str = include_str!("../../robots/arm7.urdf");

pub fn humanoid(base: BaseKind) -> Model {
    Model::from_urdf_str(HUMANOID24_URDF, base).expect("the built-in humanoid URDF is valid")
}

pub fn arm7() -> Model {
    Model::from_urdf_str(ARM7_URDF, BaseKind::Fixed).expect("the built-in arm URDF is valid")
}
