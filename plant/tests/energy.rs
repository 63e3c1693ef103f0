//! A fixed-base arm without gravity, supports, friction or torque conserves its energy up
//! to the integrator's error, which shrinks with the step.

mod common;

use common::weightless_arm;
use controller::model::Model;
use plant::{Plant, PlantConfig};

/// Largest relative energy error over 1 s at step `dt`.
fn energy_error(model: &Model, dt: f64) -> f64 {
    let config = PlantConfig {
        dt,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(model, config).unwrap();
    // Mid-range joints, a brisk swing that stays clear of the stops for 1 s.
    let q0: Vec<f64> = model
        .limits
        .iter()
        .map(|l| 0.5 * (l.lower + l.upper))
        .collect();
    let v0: Vec<f64> = (0..model.nv)
        .map(|i| 0.4 * if i % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    plant.reset(&q0, &v0).unwrap();
    let e0 = plant.energy();
    let tau = vec![0.0; plant.na()];
    let mut worst = 0.0f64;
    let steps = (1.0 / dt).round() as usize;
    for _ in 0..steps {
        plant.step(&tau).unwrap();
        worst = worst.max((plant.energy() - e0).abs() / e0);
    }
    assert_eq!(
        plant.joint_counters().total_hard_stops(),
        0,
        "the swing met a stop"
    );
    worst
}

#[test]
fn energy_drift_is_small_and_shrinks_with_dt() {
    let (model, _) = weightless_arm();
    let errors: Vec<f64> = [4e-3, 2e-3, 1e-3, 5e-4]
        .iter()
        .map(|&dt| energy_error(&model, dt))
        .collect();
    println!("relative energy error over 1 s at dt 4, 2, 1, 0.5 ms: {errors:?}");
    for w in errors.windows(2) {
        assert!(
            w[1] < 0.75 * w[0],
            "error does not shrink with dt: {errors:?}"
        );
    }
    assert!(errors[2] < 1e-2, "energy drift at 1 ms: {}", errors[2]);
}

#[test]
fn substeps_are_a_finer_step() {
    let (model, q0) = weightless_arm();
    let v0 = vec![0.3; model.nv];
    let tau = vec![0.5; model.nv];
    let run = |dt: f64, substeps: usize, steps: usize| {
        let config = PlantConfig {
            dt,
            substeps,
            ..PlantConfig::default()
        };
        let mut p = Plant::new(&model, config).unwrap();
        p.reset(&q0, &v0).unwrap();
        for _ in 0..steps {
            p.step(&tau).unwrap();
        }
        (p.q().to_vec(), p.v().to_vec(), p.time())
    };
    let (qa, va, ta) = run(1e-3, 4, 100);
    let (qb, vb, tb) = run(2.5e-4, 1, 400);
    assert!((ta - tb).abs() < 1e-12);
    let diff = qa
        .iter()
        .zip(&qb)
        .chain(va.iter().zip(&vb))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        diff < 1e-12,
        "4 substeps of 0.25 ms differ from 0.25 ms steps by {diff}"
    );
}
