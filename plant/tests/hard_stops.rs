//! Hard stops: a joint driven into its limit stops exactly there, every cycle of contact is
//! counted, the prevented overshoot is bounded by one step of travel, and the stop impulse
//! leaves the supports and the robot's momentum alone.

mod common;

use common::crouch;
use controller::model::{builtin, kinematics, BaseKind, Data, Model, WorldInertia};
use nalgebra::Vector3;
use plant::{Plant, PlantConfig};

fn joint_q(model: &Model, name: &str) -> usize {
    model.nq - model.joint_names.len() + model.joint_index(name).unwrap()
}

#[test]
fn a_driven_joint_stops_at_its_limit_and_every_contact_cycle_is_counted() {
    let mut model = builtin::arm7();
    model.gravity = Vector3::zeros(); // only the driven joint goes anywhere (nearly)
    let mut plant = Plant::new(&model, PlantConfig::default()).unwrap();
    let mid: Vec<f64> = model
        .limits
        .iter()
        .map(|l| 0.5 * (l.lower + l.upper))
        .collect();
    plant.reset(&mid, &vec![0.0; model.nv]).unwrap();
    // The flange: spinning it about its own axis barely disturbs the rest of the arm.
    let j = 6;
    let upper = model.limits[j].upper;
    let mut tau = vec![0.0; plant.na()];
    tau[j] = 0.05;
    let mut at_limit = 0u64;
    let mut max_speed = 0.0f64;
    for _ in 0..3000 {
        let before = plant.q()[j];
        plant.step(&tau).unwrap();
        max_speed = max_speed.max(plant.v()[j].abs());
        assert!(plant.q()[j] <= upper, "crossed the stop: {}", plant.q()[j]);
        if plant.q()[j] == upper {
            at_limit += 1;
            assert!(
                plant.v()[j] <= 1e-9 || before < upper,
                "still moving into the stop: {}",
                plant.v()[j]
            );
        }
    }
    let c = plant.joint_counters();
    assert!(at_limit > 100, "the joint never reached its stop");
    assert_eq!(
        c.hard_stop_cycles[j], at_limit,
        "a contact cycle is one at the limit"
    );
    assert_eq!(
        c.total_hard_stops(),
        at_limit,
        "other joints met stops: {c:?}"
    );
    assert!(c.max_overshoot[j] > 0.0);
    // One step of travel at most: dt × (top speed + one step of acceleration).
    assert!(
        c.max_overshoot[j] <= 1e-3 * (max_speed + 1.0),
        "overshoot {}",
        c.max_overshoot[j]
    );
    // Pulled back, it leaves the stop and the count stops growing.
    tau[j] = -0.05;
    for _ in 0..20 {
        plant.step(&tau).unwrap();
    }
    let after = plant.joint_counters().hard_stop_cycles[j];
    for _ in 0..20 {
        plant.step(&tau).unwrap();
    }
    assert_eq!(plant.joint_counters().hard_stop_cycles[j], after);
    assert!(plant.q()[j] < upper);
    plant.reset(&mid, &vec![0.0; model.nv]).unwrap();
    assert_eq!(plant.joint_counters().total_hard_stops(), 0);
}

/// Spatial momentum about the world origin, Σ I_i v_i (linear, angular).
fn momentum(p: &Plant) -> (Vector3<f64>, Vector3<f64>) {
    let model = p.model();
    let mut data = Data::new(model);
    kinematics::kinematics(model, &mut data, p.q(), p.v());
    let mut h = (Vector3::zeros(), Vector3::zeros());
    for (i, b) in model.bodies.iter().enumerate() {
        let f = WorldInertia::from_body(&b.inertia, &data.omi[i]).mul(&data.ov[i]);
        h.0 += f.lin;
        h.1 += f.ang;
    }
    h
}

/// Momentum error after 0.6 s of a free-floating robot whose knee is driven into its stop.
fn momentum_error(dt: f64) -> f64 {
    let mut model = builtin::humanoid(BaseKind::Floating);
    model.gravity = Vector3::zeros();
    let config = PlantConfig {
        dt,
        supports: Some(Vec::new()),
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&model, config).unwrap();
    let knee = model.joint_index("l_knee").unwrap();
    let mut v0 = vec![0.0; model.nv];
    v0[0] = 0.5; // some momentum to keep
    plant.reset(&crouch(&model), &v0).unwrap();
    let h0 = momentum(&plant);
    // An internal torque drives the knee into its 1.6 rad stop and holds it there.
    let mut tau = vec![0.0; plant.na()];
    tau[knee] = 20.0;
    for _ in 0..(0.6 / dt).round() as usize {
        plant.step(&tau).unwrap();
    }
    assert!(
        plant.joint_counters().hard_stop_cycles[knee] > 0,
        "the knee missed its stop"
    );
    assert!(plant.q()[joint_q(&model, "l_knee")] <= model.limits[knee].upper);
    let h1 = momentum(&plant);
    (h1.0 - h0.0).norm().max((h1.1 - h0.1).norm())
}

/// The stop is an internal impulse: the momentum changes only by the integrator's error,
/// which vanishes with dt (zeroing the knee velocity alone would cost ~1 kg·m/s at once).
#[test]
fn a_free_floating_robot_keeps_its_momentum_through_a_stop() {
    let coarse = momentum_error(1e-3);
    let fine = momentum_error(2.5e-4);
    println!("momentum error after the stop: {coarse:e} at 1 ms, {fine:e} at 0.25 ms");
    assert!(coarse < 5e-2, "{coarse}");
    assert!(
        fine < 0.35 * coarse,
        "momentum error does not vanish with dt: {coarse} {fine}"
    );
}

#[test]
fn collapsing_on_its_stops_the_robot_keeps_its_feet() {
    // Anchored: the stop impulses keep the bilateral supports (the floor's collapse is in
    // floor.rs).
    let model = builtin::humanoid(BaseKind::Floating);
    let mut plant = Plant::new(&model, common::anchored()).unwrap();
    let q0 = crouch(&model);
    plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
    let tau = vec![0.0; plant.na()];
    for _ in 0..2000 {
        plant.step(&tau).unwrap();
    }
    let c = plant.joint_counters();
    assert!(
        c.total_hard_stops() > 0,
        "zero torque should fold the robot onto its stops"
    );
    let drift = plant.max_support_drift();
    println!(
        "pelvis height {} m, max sole drift {drift:e} m",
        plant.q()[2]
    );
    assert!(drift < 1e-3, "sole drift {drift} m");
    assert!(plant.q().iter().chain(plant.v()).all(|x| x.is_finite()));
}
