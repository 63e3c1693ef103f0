//! Bad input is refused with a clear error and leaves the plant exactly as it was.

mod common;

use common::{bits, crouch};
use controller::model::{builtin, BaseKind};
use plant::{Payload, Plant, PlantConfig, PlantError};

fn stepped_plant() -> Plant {
    let model = builtin::humanoid(BaseKind::Floating);
    let mut plant = Plant::new(&model, PlantConfig::default()).unwrap();
    plant.reset(&crouch(&model), &vec![0.0; model.nv]).unwrap();
    let tau = vec![1.0; plant.na()];
    for _ in 0..5 {
        plant.step(&tau).unwrap();
    }
    plant
}

/// Everything observable about the state, bit for bit.
fn snapshot(p: &Plant) -> (Vec<u64>, Vec<u64>, Vec<u64>, u64, Vec<u64>, String) {
    (
        bits(p.q()),
        bits(p.v()),
        bits(p.measured_q()),
        p.cycle(),
        bits(p.applied_torque()),
        format!("{:?} {:?}", p.joint_counters(), p.supports()),
    )
}

#[test]
fn bad_torque_commands_change_nothing() {
    let mut plant = stepped_plant();
    let before = snapshot(&plant);
    let na = plant.na();
    let e = plant.step(&vec![0.0; na - 1]).unwrap_err();
    assert_eq!(
        e,
        PlantError::TorqueLength {
            got: na - 1,
            expected: na
        }
    );
    assert!(e.to_string().contains("23 entries"), "{e}");
    let mut tau = vec![0.0; na];
    tau[5] = f64::NAN;
    assert_eq!(
        plant.step(&tau).unwrap_err(),
        PlantError::TorqueNotFinite { index: 5 }
    );
    tau[5] = f64::INFINITY;
    assert_eq!(
        plant.step(&tau).unwrap_err(),
        PlantError::TorqueNotFinite { index: 5 }
    );
    assert_eq!(snapshot(&plant), before);
    // And it still steps.
    tau[5] = 0.0;
    plant.step(&tau).unwrap();
    assert_eq!(plant.cycle(), 6);
}

#[test]
fn bad_initial_states_change_nothing() {
    let mut plant = stepped_plant();
    let model = plant.model().clone();
    let before = snapshot(&plant);
    let v = vec![0.0; model.nv];
    let mut q = crouch(&model);
    assert!(matches!(
        plant.reset(&q[1..], &v),
        Err(PlantError::State(_))
    ));
    assert!(matches!(
        plant.reset(&q, &v[1..]),
        Err(PlantError::State(_))
    ));
    q[3] = 0.5; // not a unit quaternion
    assert!(matches!(plant.reset(&q, &v), Err(PlantError::State(_))));
    let mut q = crouch(&model);
    let knee = model.joint_index("l_knee").unwrap();
    q[7 + knee] = -0.1;
    let e = plant.reset(&q, &v).unwrap_err();
    assert!(
        matches!(e, PlantError::OutsideLimits { ref joint, .. } if joint == "l_knee"),
        "{e}"
    );
    let mut vn = v.clone();
    vn[0] = f64::NAN;
    assert!(matches!(
        plant.reset(&crouch(&model), &vn),
        Err(PlantError::State(_))
    ));
    assert_eq!(snapshot(&plant), before);
}

#[test]
fn bad_configurations_are_refused() {
    let model = builtin::humanoid(BaseKind::Floating);
    let with = |f: &dyn Fn(&mut PlantConfig)| {
        let mut c = PlantConfig::default();
        f(&mut c);
        Plant::new(&model, c).map(|_| ()).unwrap_err()
    };
    let e = with(&|c| c.supports = Some(vec!["l_sole".into(), "left_toe".into()]));
    assert_eq!(e, PlantError::UnknownContactFrame("left_toe".into()));
    assert!(e.to_string().contains("left_toe"));
    let e = with(&|c| c.supports = Some(vec!["l_sole".into(), "l_sole".into()]));
    assert_eq!(e, PlantError::DuplicateContactFrame("l_sole".into()));
    let e = with(&|c| {
        c.knobs.payload = Some(Payload {
            link: "backpack".into(),
            mass: 2.0,
            offset: [0.0; 3],
        })
    });
    assert_eq!(e, PlantError::UnknownPayloadLink("backpack".into()));
    for e in [
        with(&|c| c.dt = 0.0),
        with(&|c| c.dt = f64::NAN),
        with(&|c| c.substeps = 0),
        with(&|c| c.baumgarte.kp = -1.0),
        with(&|c| c.friction_coefficient = -0.1),
        with(&|c| c.knobs.mass_scale = 0.0),
        with(&|c| c.knobs.noise.joint_velocity = -1e-3),
        with(&|c| c.knobs.friction.coulomb = -1.0),
        with(&|c| c.knobs.friction.coulomb_velocity = f64::NAN),
    ] {
        assert!(matches!(e, PlantError::InvalidConfig { .. }), "{e}");
    }
    // A floating model without the default soles must name its supports.
    let arm_floating = controller::model::Model::from_urdf_str(
        controller::model::builtin::ARM7_URDF,
        BaseKind::Floating,
    )
    .unwrap();
    let e = Plant::new(&arm_floating, PlantConfig::default()).unwrap_err();
    assert_eq!(e, PlantError::NoDefaultSupports("l_sole".into()));
}

#[test]
fn safe_damping_checks_its_buffer() {
    let mut out = [0.0; 2];
    plant::safe_damping(&[1.0, -2.0], 3.0, &mut out).unwrap();
    assert_eq!(out, [-3.0, 6.0]);
    assert!(matches!(
        plant::safe_damping(&[1.0], 3.0, &mut out),
        Err(PlantError::Length { .. })
    ));
}
