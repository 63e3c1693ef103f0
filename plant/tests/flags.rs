//! What a real robot would not survive is flagged and counted: a large sideways push
//! (both hip rolls torqued the same way) shears the feet beyond the friction cone or
//! moves the centre of pressure off the soles; the quiet stance raises nothing.

mod common;

use common::{held_humanoid, pd_torque};
use plant::PlantConfig;

#[test]
fn a_sideways_push_is_flagged_and_counted() {
    let (model, mut plant, q0, tau0) = held_humanoid(PlantConfig::default());
    let mut tau = vec![0.0; plant.na()];
    for _ in 0..200 {
        pd_torque(&plant, &tau0, &q0, &mut tau);
        plant.step(&tau).unwrap();
        assert!(
            !plant.any_support_flag(),
            "quiet stance flagged: {:?}",
            plant.supports()
        );
    }
    let rolls = ["l_hip_roll", "r_hip_roll"].map(|n| model.joint_index(n).unwrap());
    let mut flagged_cycles = 0;
    for _ in 0..50 {
        pd_torque(&plant, &tau0, &q0, &mut tau);
        for &j in &rolls {
            tau[j] += 120.0;
        }
        plant.step(&tau).unwrap();
        flagged_cycles += u64::from(plant.any_support_flag());
    }
    for s in plant.supports() {
        println!("{}: {:?} {:?}", s.name(), s.state(), s.counters());
    }
    assert!(flagged_cycles > 0, "a 120 N·m sideways push raised no flag");
    // Each flagged cycle is counted on some support, and nothing is counted twice.
    let counted: u64 = plant
        .supports()
        .iter()
        .map(|s| {
            s.counters()
                .friction
                .max(s.counters().cop_outside)
                .max(s.counters().unilateral)
        })
        .max()
        .unwrap();
    assert!(counted > 0 && counted <= flagged_cycles);
    let friction_or_cop: u64 = plant
        .supports()
        .iter()
        .map(|s| s.counters().friction + s.counters().cop_outside)
        .sum();
    assert!(friction_or_cop > 0);
    // Reset clears the counters.
    plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
    assert!(plant
        .supports()
        .iter()
        .all(|s| *s.counters() == Default::default()));
}
