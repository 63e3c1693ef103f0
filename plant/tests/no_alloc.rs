//! After construction, `Plant::step` never touches the heap, with every knob on, with
//! supports and without, on a creeping floor, through hard stops, and on its error paths;
//! nor does the driver library's per-cycle choice of the torque.

mod common;

use common::{all_knobs, crouch};
use controller::model::{builtin, BaseKind};
use controller::rt::alloc_count::{allocations, CountingAllocator};
use plant::{Plant, PlantConfig};
use shm_types::{mode, Command, State};
use wbc_driver::policy::{classify, Fallback, Intake};
use wbc_driver::{Counters, Hardware, Output};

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
        let mut results = Vec::with_capacity(1020);
        let n = count(|| {
            for _ in 0..1000 {
                results.push(plant.step(&tau).is_ok());
            }
            results.push(plant.step(&bad).is_err());
            results.push(plant.step(&tau[1..]).is_err());
            results.push(
                plant::safe_damping(plant.measured_joint_velocities(), 2.0, &mut fallback).is_ok(),
            );
            for _ in 0..10 {
                results.push(plant.step_damped(&tau, 5.0).is_ok());
            }
            results.push(plant.step_damped(&tau, f64::NAN).is_err());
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
fn stepping_on_a_creeping_floor_allocates_nothing() {
    let model = builtin::humanoid(BaseKind::Floating);
    let config = PlantConfig {
        ground: plant::Ground::Floor(plant::FloorConfig {
            creep: 1e-3,
            ..plant::FloorConfig::default()
        }),
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&model, config).unwrap();
    plant.reset(&crouch(&model), &vec![0.0; model.nv]).unwrap();
    // Zero torque: the robot folds onto its stops and its soles creep and slide.
    let tau = vec![0.0; plant.na()];
    let n = count(|| {
        for _ in 0..1000 {
            let _ = std::hint::black_box(plant.step(&tau));
        }
    });
    assert_eq!(n, 0, "{n} heap allocations in 1000 steps");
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

/// The plant behind the driver's fallback, as wbc-plant uses it: damping implicitly.
struct Damped(Plant);

impl Hardware for Damped {
    type Error = plant::PlantError;
    fn read(&mut self, _: u64, _: &mut State) -> Result<(), Self::Error> {
        Ok(())
    }
    fn write(&mut self, _: u64, tau: &[f64], out: Output) -> Result<Output, Self::Error> {
        match out {
            Output::Damp => self.0.step_damped(tau, 2.0),
            _ => self.0.step(tau),
        }
        .map(|()| out)
    }
    fn damp(&mut self, tau: &mut [f64]) {
        tau.fill(0.0);
    }
    fn limit(&mut self, _: u64, tau: &mut [f64]) {
        tau.iter_mut().for_each(|t| *t = t.clamp(-50.0, 50.0));
    }
}

/// Cycle `k` of the driver's choice: classify `cmd` against State[k], choose, step.
fn cycle(k: u64, cmd: &Command, f: &mut Fallback, n: &mut Counters, hw: &mut Damped) -> Output {
    let state = State {
        seq: k,
        stamp_ns: 1000 + k,
        dof: cmd.dof,
        ..State::ZERO
    };
    let answers = classify(cmd, &state, Some(9)) == Intake::Answer;
    let out = f.choose(k, answers.then_some(cmd), true, hw, n);
    match hw.write(k, f.tau(), out) {
        Ok(applied) => applied,
        Err(e) => panic!("cycle {k}: {e}"),
    }
}

#[test]
fn the_drivers_choice_of_torque_allocates_nothing() {
    let model = builtin::arm7();
    let mut hw = Damped(Plant::new(&model, PlantConfig::default()).unwrap());
    let dof = hw.0.na();
    let (mut f, mut n) = (
        Fallback::new("test", dof, 3),
        Counters::new(1_000_000, 500_000),
    );
    let command = |k: u64, tau0: f64, mode: u32| {
        let mut c = Command {
            seq: k,
            session: 9,
            state_stamp_ns: 1000 + k,
            dof: dof as u32,
            mode,
            ..Command::ZERO
        };
        c.tau[..dof].fill(80.0);
        c.tau[0] = tau0;
        c
    };
    let mut outputs = Vec::with_capacity(400);
    // The transitions print a line (which the test harness captures on the heap): they
    // run outside the counted stretches.
    let mut run = |ks: std::ops::Range<u64>, tau0: f64, mode: u32, seq_off: u64| {
        for k in ks {
            let c = command(k + seq_off, tau0, mode);
            outputs.push(cycle(k, &c, &mut f, &mut n, &mut hw));
        }
    };
    run(0..1, 80.0, mode::NORMAL, 0);
    let mut allocs = count(|| run(1..100, 80.0, mode::NORMAL, 0));
    run(100..101, 80.0, mode::NORMAL, 1); // a command for another state: first miss
    allocs += count(|| run(101..103, f64::NAN, mode::NORMAL, 0)); // NaN: held
    run(103..104, 80.0, mode::NORMAL, 1); // damping from now on
    allocs += count(|| run(104..200, f64::NAN, mode::NORMAL, 0));
    run(200..201, 80.0, mode::NORMAL, 0); // back
    allocs += count(|| run(201..300, 80.0, mode::SAFE, 0));
    assert_eq!(allocs, 0, "{allocs} heap allocations");
    let damped = |r: std::ops::Range<usize>| outputs[r].iter().all(|&o| o == Output::Damp);
    assert!(outputs[..100].iter().all(|&o| o == Output::Command));
    assert!(outputs[100..103].iter().all(|&o| o == Output::Hold));
    assert!(damped(103..200) && damped(201..300));
    assert_eq!(n.misses, 100);
}
