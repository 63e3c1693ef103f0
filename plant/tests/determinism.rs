//! Same seed and knobs: bit-identical runs. Another seed: another run.

mod common;

use common::{all_knobs, bits, crouch, held_humanoid, pd_torque};
use controller::model::{builtin, BaseKind};
use plant::Plant;

/// Every cycle's true and measured state and support wrenches, as bits.
fn run(seed: u64) -> Vec<Vec<u64>> {
    let (_, mut plant, q0, tau0) = held_humanoid(all_knobs(seed));
    let mut tau = vec![0.0; plant.na()];
    let mut trace = Vec::new();
    for _ in 0..300 {
        pd_torque(&plant, &tau0, &q0, &mut tau);
        plant.step(&tau).unwrap();
        let mut row = bits(plant.q());
        row.extend(bits(plant.v()));
        row.extend(bits(plant.measured_q()));
        row.extend(bits(plant.measured_v()));
        for s in plant.supports() {
            row.extend(bits(&s.state().force));
            row.extend(bits(&s.state().moment));
        }
        trace.push(row);
    }
    trace
}

#[test]
fn same_seed_same_bits_other_seed_other_run() {
    let a = run(42);
    let b = run(42);
    assert!(a == b, "two runs with the same seed differ");
    let c = run(43);
    assert_ne!(a[0], c[0], "another seed gave the same noise");
    assert_ne!(a.last(), c.last(), "another seed gave the same trajectory");
}

#[test]
fn reset_replays_the_same_run() {
    let model = builtin::humanoid(BaseKind::Floating);
    let mut plant = Plant::new(&model, all_knobs(7)).unwrap();
    let q0 = crouch(&model);
    let tau = vec![2.0; plant.na()];
    let mut runs = Vec::new();
    for _ in 0..2 {
        plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
        for _ in 0..50 {
            plant.step(&tau).unwrap();
        }
        runs.push((
            bits(plant.q()),
            bits(plant.measured_v()),
            format!("{:?}", plant.joint_counters()),
        ));
    }
    assert_eq!(runs[0], runs[1]);
}
