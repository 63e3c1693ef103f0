//! The humanoid standing on its anchored (rigid bilateral) supports: held still by the static torque (and a
//! light joint PD that stabilises the otherwise unstable equilibrium), the supports carry
//! exactly its weight and the soles do not drift.

mod common;

use common::{crouch, static_torque};
use controller::model::{builtin, com, BaseKind, Data, GRAVITY};
use nalgebra::Vector3;
use plant::{Plant, PlantConfig};

#[test]
fn static_torque_holds_the_robot_and_the_supports_carry_its_weight() {
    let model = builtin::humanoid(BaseKind::Floating);
    let mut plant = Plant::new(&model, common::anchored()).unwrap();
    let q0 = crouch(&model);
    plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
    let tau0 = static_torque(&model, &q0, &["l_sole", "r_sole"]);
    let na = plant.na();
    let (iq, iv) = (model.nq - na, model.nv - na);
    let mut tau = tau0.clone();
    for _ in 0..1000 {
        for j in 0..na {
            let (q, v) = (plant.measured_q()[iq + j], plant.measured_v()[iv + j]);
            tau[j] = tau0[j] - 100.0 * (q - q0[iq + j]) - 10.0 * v;
        }
        plant.step(&tau).unwrap();
    }
    assert_eq!(plant.cycle(), 1000);
    assert!((plant.time() - 1.0).abs() < 1e-15);
    let drift = plant.max_support_drift();
    assert!(drift < 1e-6, "sole drift {drift} m over 1 s");
    let vmax = plant.v().iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(
        vmax < 1e-6,
        "the static torque lets the robot move: |v| {vmax}"
    );

    // Newton and Euler at rest: Σ f = m g ẑ and Σ (p × f + n) = c × m g ẑ about the origin.
    let weight = model.total_mass * GRAVITY;
    let mut force = Vector3::zeros();
    let mut moment = Vector3::zeros();
    for s in plant.supports() {
        let st = s.state();
        let f = Vector3::from(st.force);
        force += f;
        moment += s.anchor().trans.cross(&f) + Vector3::from(st.moment);
        assert!(!st.flags.any(), "{}: {:?}", s.name(), st);
        assert_eq!(
            s.counters().unilateral + s.counters().cop_outside + s.counters().friction,
            0
        );
        let cop = st.cop.expect("positive normal force");
        let sole = s.sole().expect("corner frames");
        assert!(
            sole.x[0] < cop[0] && cop[0] < sole.x[1] && sole.y[0] < cop[1] && cop[1] < sole.y[1]
        );
    }
    let normal: f64 = plant
        .supports()
        .iter()
        .map(|s| s.state().normal_force)
        .sum();
    assert!(
        (normal - weight).abs() < 1e-6 * weight,
        "Σ f_n = {normal}, m g = {weight}"
    );
    assert!(
        (force - Vector3::new(0.0, 0.0, weight)).norm() < 1e-6 * weight,
        "{force}"
    );
    let mut data = Data::new(&model);
    let c = *com::center_of_mass(&model, &mut data, plant.q());
    let expected = c.cross(&Vector3::new(0.0, 0.0, weight));
    assert!(
        (moment - expected).norm() < 1e-6 * weight,
        "{moment} vs {expected}"
    );
    assert_eq!(plant.joint_counters().total_hard_stops(), 0);
}

/// Baumgarte feedback is what keeps the feet in place while the robot moves hard: without
/// it the integration error of the constraint accumulates.
#[test]
fn baumgarte_correction_bounds_the_sole_drift() {
    let model = builtin::humanoid(BaseKind::Floating);
    let q0 = crouch(&model);
    let drift = |baumgarte: plant::Baumgarte| {
        let config = PlantConfig {
            baumgarte,
            ..common::anchored()
        };
        let mut plant = Plant::new(&model, config).unwrap();
        plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
        let tau = vec![0.0; plant.na()]; // it collapses onto its stops
        for _ in 0..1000 {
            plant.step(&tau).unwrap();
        }
        plant.max_support_drift()
    };
    let with = drift(plant::Baumgarte::default());
    let without = drift(plant::Baumgarte { kp: 0.0, kd: 0.0 });
    println!(
        "max sole drift over a 1 s collapse: {with:e} m with Baumgarte, {without:e} m without"
    );
    assert!(with < 5e-4 && with < 0.15 * without, "{with} vs {without}");
}
