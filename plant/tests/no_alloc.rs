//! After construction, `Plant::step` never touches the heap, with every knob on, with
//! supports and without, through hard stops, and on its error paths.

mod common;

use common::{all_knobs, crouch};
use controller::model::{builtin, BaseKind};
use controller::rt::alloc_count::{allocations, CountingAllocator};
use plant::{Plant, PlantConfig};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Heap allocations this thread makes while running `f`.
fn count<R>(f: impl FnOnce() -> R) -> usize {
    allocations(f)
}

#[test]
fn the_counter_counts() {
    assert_eq!(count(|| {}), 0);
    assert!(count(|| drop(std::hint::black_box(vec![1u8; 8]))) >= 1);
}

#[test]
fn stepping_the_humanoid_with_every_knob_allocates_nothing() {
    let model = builtin::humanoid(BaseKind::Floating);
    for config in [PlantConfig::default(), common::anchored(), all_knobs(3)] {
        let mut plant = Plant::new(&model, config).unwrap();
        plant.reset(&crouch(&model), &vec![0.0; model.nv]).unwrap();
        // Zero torque: the robot folds onto its stops, so the stop impulses run too.
        let tau = vec![0.0; plant.na()];
        let mut bad = tau.clone();
        bad[0] = f64::NAN;
        let mut fallback = tau.clone();
        let mut results = Vec::with_capacity(1010);
        let n = count(|| {
            for _ in 0..1000 {
                results.push(plant.step(&tau).is_ok());
            }
            results.push(plant.step(&bad).is_err());
            results.push(plant.step(&tau[1..]).is_err());
            results.push(
                plant::safe_damping(plant.measured_joint_velocities(), 2.0, &mut fallback).is_ok(),
            );
        });
        assert!(results.iter().all(|&ok| ok));
        assert!(
            plant.joint_counters().total_hard_stops() > 0,
            "no stop was exercised"
        );
        assert_eq!(n, 0, "{n} heap allocations in 1000 steps");
    }
}

#[test]
fn stepping_a_fixed_base_arm_allocates_nothing() {
    let model = builtin::arm7();
    let mut plant = Plant::new(&model, PlantConfig::default()).unwrap();
    let tau = vec![5.0; plant.na()];
    let n = count(|| {
        for _ in 0..500 {
            let _ = std::hint::black_box(plant.step(&tau));
        }
    });
    assert_eq!(n, 0);
    assert!(plant.joint_counters().total_hard_stops() > 0);
}
