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

/// A relaxed standing configuration of the built-in humanoid on a floating base: knees bent
/// 0.4 rad, hips and ankles 0.2 rad so the soles stay flat (foot pitch = −hip + knee − ankle
/// with the URDF's axes), elbows bent 0.3 rad, the soles on z = 0. Every joint is outside
/// the paper behavior's joint-limit activation zones.
pub fn humanoid_stance(model: &Model) -> Vec<f64> {
    let mut q = super::configuration::neutral(model);
    let base_q = model.nq - model.joint_names.len();
    for (joint, x) in [
        ("hip_pitch", 0.2),
        ("knee", 0.4),
        ("ankle_pitch", 0.2),
        ("elbow", 0.3),
    ] {
        for side in ["l_", "r_"] {
            if let Some(j) = model.joint_index(&format!("{side}{joint}")) {
                q[base_q + j] = x;
            }
        }
    }
    if model.is_floating() {
        let mut data = super::Data::new(model);
        super::kinematics::forward_kinematics(model, &mut data, &q);
        let soles: Vec<f64> = ["l_sole", "r_sole"]
            .iter()
            .filter_map(|f| model.frame_id(f))
            .map(|f| super::kinematics::frame_placement(model, &data, f).trans.z)
            .collect();
        if !soles.is_empty() {
            q[2] -= soles.iter().sum::<f64>() / soles.len() as f64;
        }
    }
    q
}
