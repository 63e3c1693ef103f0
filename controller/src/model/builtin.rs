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
/// 0.4 rad, elbows 0.3 rad, hips and ankles pitched so the soles stay flat (foot pitch =
/// −hip + knee − ankle with the URDF's axes) and the centre of mass lies over the middle of
/// the soles (x and y), the soles on z = 0. Every joint is outside the paper behavior's
/// joint-limit activation zones. Fixed base: the same joint angles.
pub fn humanoid_stance(model: &Model) -> Vec<f64> {
    let mut q = super::configuration::neutral(model);
    let base_q = model.nq - model.joint_names.len();
    let set = |q: &mut [f64], joint: &str, x: f64| {
        for side in ["l_", "r_"] {
            if let Some(j) = model.joint_index(&format!("{side}{joint}")) {
                q[base_q + j] = x;
            }
        }
    };
    set(&mut q, "knee", 0.4);
    set(&mut q, "elbow", 0.3);
    if !model.is_floating() {
        set(&mut q, "hip_pitch", 0.2);
        set(&mut q, "ankle_pitch", 0.2);
        return q;
    }
    let soles: Vec<_> = ["l_sole", "r_sole"]
        .iter()
        .filter_map(|f| model.frame_id(f))
        .collect();
    let mut data = super::Data::new(model);
    // COM x over the soles' centre, by the lean δ: hip 0.2 + δ, ankle 0.2 − δ (soles flat).
    let mut lean = |q: &mut Vec<f64>, delta: f64| -> (f64, f64) {
        set(q, "hip_pitch", 0.2 + delta);
        set(q, "ankle_pitch", 0.2 - delta);
        let com = *super::com::center_of_mass(model, &mut data, q);
        let mut c = nalgebra::Vector3::zeros();
        for &f in &soles {
            c += super::kinematics::frame_placement(model, &data, f).trans;
        }
        c /= soles.len().max(1) as f64;
        (com.x - c.x, c.z)
    };
    let mut delta = 0.0;
    for _ in 0..20 {
        let (e, _) = lean(&mut q, delta);
        let (e2, _) = lean(&mut q, delta + 1e-6);
        let slope = (e2 - e) / 1e-6;
        if e.abs() < 1e-12 || slope == 0.0 {
            break;
        }
        delta -= e / slope;
    }
    let (_, z) = lean(&mut q, delta);
    q[2] -= z;
    q
}
