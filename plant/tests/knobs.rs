//! The realism knobs do what they say: mismatch changes the true inertias, delay shifts
//! the commands by exactly N cycles, torque limits clip and count, friction dissipates,
//! noise has the configured statistics and touches only the measurement.

mod common;

use common::{bits, crouch, pd_torque, static_torque, weightless_arm};
use controller::model::{builtin, BaseKind, GRAVITY};
use plant::{JointFriction, Payload, Plant, PlantConfig, SensorNoise};

#[test]
fn mismatch_changes_the_true_inertias_and_the_supports_carry_the_true_weight() {
    let model = builtin::humanoid(BaseKind::Floating);
    let mut config = PlantConfig::default();
    config.knobs.mass_scale = 1.1;
    let scaled = Plant::new(&model, config).unwrap();
    assert!((scaled.model().total_mass - 1.1 * model.total_mass).abs() < 1e-9);
    for (t, n) in scaled.model().bodies.iter().zip(&model.bodies) {
        assert!((t.inertia.mass - 1.1 * n.inertia.mass).abs() < 1e-12);
        assert!((t.inertia.inertia_com - n.inertia.inertia_com * 1.1).norm() < 1e-12);
    }

    let mut config = PlantConfig::default();
    config.knobs.payload = Some(Payload {
        link: "chest".into(),
        mass: 5.0,
        offset: [0.15, 0.0, 0.1],
    });
    let mut plant = Plant::new(&model, config).unwrap();
    let truth = plant.model().clone();
    assert!((truth.total_mass - (model.total_mass + 5.0)).abs() < 1e-9);
    let q0 = crouch(&model);
    plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
    // The nominal static torque no longer holds the heavier robot ...
    let nominal = static_torque(&model, &q0, &["l_sole", "r_sole"]);
    for _ in 0..100 {
        plant.step(&nominal).unwrap();
    }
    let vmax = plant.v().iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(vmax > 1e-3, "the payload made no difference: |v| {vmax}");
    // ... the true one does, and the feet carry the true weight.
    plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
    let tau0 = static_torque(&truth, &q0, &["l_sole", "r_sole"]);
    let mut tau = tau0.clone();
    for _ in 0..300 {
        pd_torque(&plant, &tau0, &q0, &mut tau);
        plant.step(&tau).unwrap();
    }
    let normal: f64 = plant
        .supports()
        .iter()
        .map(|s| s.state().normal_force)
        .sum();
    let weight = truth.total_mass * GRAVITY;
    assert!(
        (normal - weight).abs() < 1e-6 * weight,
        "{normal} vs {weight}"
    );
}

#[test]
fn delay_shifts_the_commands_by_exactly_n_cycles() {
    let model = builtin::arm7();
    let n = 3;
    let mut config = PlantConfig::default();
    config.knobs.delay_cycles = n;
    let mut delayed = Plant::new(&model, config).unwrap();
    let mut direct = Plant::new(&model, PlantConfig::default()).unwrap();
    let na = direct.na();
    let commands: Vec<Vec<f64>> = (0..40)
        .map(|k| (0..na).map(|j| ((k * 7 + j) % 5) as f64 - 2.0).collect())
        .collect();
    let zero = vec![0.0; na];
    for (k, c) in commands.iter().enumerate() {
        delayed.step(c).unwrap();
        let expected = if k < n { &zero } else { &commands[k - n] };
        direct.step(expected).unwrap();
        assert_eq!(delayed.applied_torque(), expected.as_slice(), "cycle {k}");
        assert_eq!(bits(delayed.q()), bits(direct.q()), "cycle {k}");
    }
}

#[test]
fn torque_limits_clip_to_the_urdf_efforts_and_count() {
    let model = builtin::arm7();
    let mut config = PlantConfig::default();
    config.knobs.torque_limits = true;
    let mut plant = Plant::new(&model, config).unwrap();
    let efforts: Vec<f64> = model.limits.iter().map(|l| l.effort).collect();
    let mut tau: Vec<f64> = efforts.iter().map(|e| 0.5 * e).collect();
    tau[1] = 2.0 * efforts[1];
    tau[5] = -3.0 * efforts[5];
    for _ in 0..7 {
        plant.step(&tau).unwrap();
    }
    let applied = plant.applied_torque();
    assert_eq!(applied[1], efforts[1]);
    assert_eq!(applied[5], -efforts[5]);
    assert_eq!(applied[0], tau[0]);
    let mut expected = vec![0u64; plant.na()];
    expected[1] = 7;
    expected[5] = 7;
    assert_eq!(plant.joint_counters().torque_clip_cycles, expected);
    assert_eq!(plant.joint_counters().total_torque_clips(), 14);
    // Off by default: nothing is clipped.
    let mut free = Plant::new(&model, PlantConfig::default()).unwrap();
    free.step(&tau).unwrap();
    assert_eq!(free.applied_torque(), tau.as_slice());
    assert_eq!(free.joint_counters().total_torque_clips(), 0);
}

#[test]
fn friction_dissipates_and_stiction_holds_joints_still() {
    let (model, q0) = weightless_arm();
    let v0 = vec![0.5; model.nv];
    let mut config = PlantConfig::default();
    config.knobs.friction = JointFriction {
        viscous: 0.2,
        coulomb: 0.5,
        coulomb_velocity: 0.0,
    };
    let mut plant = Plant::new(&model, config.clone()).unwrap();
    plant.reset(&q0, &v0).unwrap();
    let e0 = plant.energy();
    let tau = vec![0.0; plant.na()];
    for _ in 0..2000 {
        plant.step(&tau).unwrap();
    }
    let e1 = plant.energy();
    assert!(e1 < 1e-3 * e0, "energy {e0} → {e1}");
    // A torque below the Coulomb level: with ideal stiction every joint stays exactly
    // still; with a creep zone the pushed joint creeps forward, slowly.
    let mut push = vec![0.0; model.nv];
    push[0] = 0.25;
    let rest = vec![0.0; model.nv];
    for (creep, expect) in [(0.0, "still"), (0.05, "creeping")] {
        config.knobs.friction.coulomb_velocity = creep;
        let mut plant = Plant::new(&model, config.clone()).unwrap();
        plant.reset(&q0, &rest).unwrap();
        for _ in 0..1000 {
            plant.step(&push).unwrap();
        }
        println!("{expect}: v {:?}", plant.v());
        if creep == 0.0 {
            assert!(
                plant.v().iter().all(|x| x.abs() < 1e-12),
                "{expect}: {:?}",
                plant.v()
            );
            let moved = plant
                .q()
                .iter()
                .zip(&q0)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(moved < 1e-12, "{expect}: moved {moved}");
        } else {
            assert!(
                plant.v()[0] > 0.0 && plant.v()[0] < creep,
                "{expect}: {:?}",
                plant.v()
            );
        }
    }
}

#[test]
fn noise_has_the_configured_statistics_and_leaves_the_truth_alone() {
    let model = builtin::humanoid(BaseKind::Floating);
    let std = SensorNoise {
        joint_position: 1e-3,
        joint_velocity: 2e-2,
        base_position: 5e-3,
        base_orientation: 1e-3,
        base_linear_velocity: 1e-2,
        base_angular_velocity: 3e-2,
    };
    let mut config = PlantConfig::default();
    config.knobs.noise = std;
    config.knobs.seed = 11;
    let mut noisy = Plant::new(&model, config).unwrap();
    let mut exact = Plant::new(&model, PlantConfig::default()).unwrap();
    let q0 = crouch(&model);
    noisy.reset(&q0, &vec![0.0; model.nv]).unwrap();
    exact.reset(&q0, &vec![0.0; model.nv]).unwrap();
    assert_eq!(bits(exact.measured_q()), bits(exact.q()));
    let tau = static_torque(&model, &q0, &["l_sole", "r_sole"]);
    let mut dq = Vec::new();
    let mut dv = Vec::new();
    let mut dbase = Vec::new();
    for _ in 0..400 {
        noisy.step(&tau).unwrap();
        exact.step(&tau).unwrap();
        assert_eq!(
            bits(noisy.q()),
            bits(exact.q()),
            "noise reached the true state"
        );
        let (qm, vm) = (noisy.measured_q(), noisy.measured_v());
        let quat_norm = qm[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((quat_norm - 1.0).abs() < 1e-12);
        dq.extend((7..model.nq).map(|i| qm[i] - noisy.q()[i]));
        dv.extend((6..model.nv).map(|i| vm[i] - noisy.v()[i]));
        dbase.extend((0..3).map(|i| qm[i] - noisy.q()[i]));
    }
    let stats = |x: &[f64]| {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n;
        (mean, var.sqrt())
    };
    for (what, x, s) in [
        ("joint q", &dq, std.joint_position),
        ("joint v", &dv, std.joint_velocity),
        ("base p", &dbase, std.base_position),
    ] {
        let (mean, sd) = stats(x);
        let n = x.len() as f64;
        assert!(mean.abs() < 4.0 * s / n.sqrt(), "{what}: mean {mean}");
        assert!((sd / s - 1.0).abs() < 0.1, "{what}: std {sd} vs {s}");
    }
}
