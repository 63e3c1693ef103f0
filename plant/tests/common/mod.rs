//! Shared helpers of the plant tests: the standing pose and its static torque.
#![allow(dead_code)] // each test file uses its own subset

use controller::model::{configuration, dynamics, kinematics, Data, Model};
use nalgebra::{DMatrix, DVector};

/// The built-in arm with gravity off, and the middle of its joint ranges.
pub fn weightless_arm() -> (Model, Vec<f64>) {
    let mut model = controller::model::builtin::arm7();
    model.gravity = nalgebra::Vector3::zeros();
    let mid = controller::control::Primitive::mid_range(&model);
    (model, mid)
}

/// The built-in humanoid in a plant of `config`, at rest in [`crouch`] on its feet, with
/// that pose and its [`static_torque`] on both soles.
pub fn held_humanoid(config: plant::PlantConfig) -> (Model, plant::Plant, Vec<f64>, Vec<f64>) {
    let model = controller::model::builtin::humanoid(controller::model::BaseKind::Floating);
    let mut plant = plant::Plant::new(&model, config).unwrap();
    let q0 = crouch(&model);
    plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
    let tau0 = static_torque(&model, &q0, &["l_sole", "r_sole"]);
    (model, plant, q0, tau0)
}

/// A standing pose with bent knees and flat feet on z = 0 (hip, knee and ankle pitch
/// axes are −y, +y, −y), every joint strictly inside its limits.
pub fn crouch(model: &Model) -> Vec<f64> {
    let mut q = configuration::neutral(model);
    let na = model.joint_names.len();
    for (name, x) in [
        ("l_hip_pitch", 0.3),
        ("r_hip_pitch", 0.3),
        ("l_knee", 0.6),
        ("r_knee", 0.6),
        ("l_ankle_pitch", 0.3),
        ("r_ankle_pitch", 0.3),
        ("l_elbow", 0.3),
        ("r_elbow", 0.3),
    ] {
        let j = model.joint_index(name).expect("humanoid joint");
        q[model.nq - na + j] = x;
    }
    let mut data = Data::new(model);
    kinematics::forward_kinematics(model, &mut data, &q);
    let sole = model.frame_id("l_sole").expect("humanoid sole");
    q[2] -= kinematics::frame_placement(model, &data, sole).trans.z;
    q
}

/// The anchored supports (the law's own ground), otherwise the defaults.
pub fn anchored() -> plant::PlantConfig {
    plant::PlantConfig {
        ground: plant::Ground::Anchored,
        ..plant::PlantConfig::default()
    }
}

/// Actuated torque that holds `q` at rest on the given supports: the minimum-norm
/// (τ, λ) of `Sᵀ τ + J_sᵀ λ = g(q)`.
pub fn static_torque(model: &Model, q: &[f64], supports: &[&str]) -> Vec<f64> {
    let nv = model.nv;
    let na = model.joint_names.len();
    let mut data = Data::new(model);
    let g = DVector::from_column_slice(dynamics::gravity(model, &mut data, q));
    kinematics::joint_jacobians(model, &mut data, q);
    let m = 6 * supports.len();
    let mut a = DMatrix::zeros(nv, na + m);
    for j in 0..na {
        a[(nv - na + j, j)] = 1.0;
    }
    let mut js = DMatrix::zeros(m, nv);
    for (c, s) in supports.iter().enumerate() {
        let f = model.frame_id(s).expect("support frame");
        kinematics::frame_jacobian(model, &data, f, js.view_mut((6 * c, 0), (6, nv)));
    }
    a.view_mut((0, na), (nv, m)).copy_from(&js.transpose());
    let x = a.svd(true, true).solve(&g, 1e-12).expect("svd solve");
    x.rows(0, na).iter().copied().collect()
}

/// Bit patterns of a slice, for exact comparisons.
pub fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|e| e.to_bits()).collect()
}

/// A configuration with every realism knob on (and 2 substeps).
pub fn all_knobs(seed: u64) -> plant::PlantConfig {
    use plant::{JointFriction, Knobs, Payload, PlantConfig, SensorNoise};
    PlantConfig {
        substeps: 2,
        knobs: Knobs {
            seed,
            mass_scale: 1.05,
            payload: Some(Payload {
                link: "chest".into(),
                mass: 3.0,
                offset: [0.1, 0.0, 0.05],
            }),
            friction: JointFriction {
                viscous: 0.05,
                coulomb: 0.2,
                coulomb_velocity: 0.0,
            },
            noise: SensorNoise {
                joint_position: 1e-3,
                joint_velocity: 1e-2,
                base_position: 1e-3,
                base_orientation: 1e-3,
                base_linear_velocity: 1e-2,
                base_angular_velocity: 1e-2,
            },
            delay_cycles: 2,
            torque_limits: true,
        },
        ..PlantConfig::default()
    }
}

/// Static torque plus a joint PD on the measured state about `q_ref`. Its damping
/// (10 N·m·s/rad, explicit at the period) is stable only with the feet on the floor: a
/// lifted foot's ankle roll needs less than 2 I / h ≈ 2.2 at 1 ms.
pub fn pd_torque(p: &plant::Plant, tau0: &[f64], q_ref: &[f64], out: &mut [f64]) {
    let model = p.model();
    let na = p.na();
    let (iq, iv) = (model.nq - na, model.nv - na);
    for j in 0..na {
        let (q, v) = (p.measured_q()[iq + j], p.measured_v()[iv + j]);
        out[j] = tau0[j] - 100.0 * (q - q_ref[iq + j]) - 10.0 * v;
    }
}
