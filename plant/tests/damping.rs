//! A driver's safe damping −kd·q̇. Held over the period as a torque (`safe_damping`) it is
//! stable only while kd < 2 / (h λ_max) for the joint-space mobility G (2 I / h for a single
//! mode I), so it pumps a fallen humanoid's light modes (a lifted foot, a spinning arm)
//! until the state diverges. Applied implicitly (`Plant::step_damped`) it takes energy out
//! at any gain; at gain 0 it is bit-identical to `Plant::step`.

mod common;

use common::{all_knobs, bits, held_humanoid, weightless_arm};
use controller::model::{dynamics, Data};
use plant::{Plant, PlantConfig, PlantError};

/// The explicit bound 2 / (h λ_max(A⁻¹)) of the weightless fixed-base arm at `q`, N·m·s/rad.
fn explicit_bound(plant: &Plant, q: &[f64]) -> f64 {
    let model = plant.model();
    let a = dynamics::crba(model, &mut Data::new(model), q).clone();
    let mobility = a.try_inverse().expect("A is invertible");
    let lmax = mobility
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .fold(0.0f64, |m, &x| m.max(x));
    let h = plant.dt() / plant.config().substeps as f64;
    2.0 / (h * lmax)
}

/// Kinetic energy of the weightless arm per cycle over `cycles`, damped at `kd` explicitly
/// (the torque −kd·q̇ of the measured velocity) or implicitly, from a slow swing.
fn arm_energies(kd: f64, implicit: bool, cycles: usize) -> Vec<f64> {
    let (model, mid) = weightless_arm();
    let mut plant = Plant::new(&model, PlantConfig::default()).unwrap();
    let v0: Vec<f64> = (0..model.nv)
        .map(|i| 0.01 * if i % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    plant.reset(&mid, &v0).unwrap();
    let mut tau = vec![0.0; plant.na()];
    let mut e = vec![plant.energy()];
    for _ in 0..cycles {
        let stepped = if implicit {
            plant.step_damped(&vec![0.0; plant.na()], kd)
        } else {
            plant::safe_damping(plant.measured_joint_velocities(), kd, &mut tau).unwrap();
            plant.step(&tau)
        };
        if stepped.is_err() {
            e.push(f64::INFINITY);
            break;
        }
        e.push(plant.energy());
    }
    e
}

/// The bound in a unit: on the weightless arm (energy = kinetic), explicit damping below
/// 2 / (h λ_max) decays, above it the fastest mode's velocity is scaled by |1 − h kd λ| > 1
/// a cycle and grows by orders of magnitude; implicit damping at 1.5× and 100× the bound
/// loses energy every cycle.
#[test]
fn explicit_damping_is_bounded_by_2_over_h_lambda_and_implicit_is_not() {
    let (model, mid) = weightless_arm();
    let plant = Plant::new(&model, PlantConfig::default()).unwrap();
    let bound = explicit_bound(&plant, &mid);
    println!("arm: explicit damping bound {bound:.3} N·m·s/rad");
    let stable = arm_energies(0.9 * bound, false, 300);
    let pumped = arm_energies(1.5 * bound, false, 300);
    let (e0, e_stable, e_pumped) = (stable[0], stable[300], pumped[pumped.len() - 1]);
    println!("explicit: 0.9× bound {e0:.3e} → {e_stable:.3e} J, 1.5× bound → {e_pumped:.3e} J");
    assert!(e_stable < e0, "explicit below the bound damps");
    assert!(e_pumped > 1e6 * e0, "explicit above the bound pumps");
    for factor in [1.5, 100.0] {
        let e = arm_energies(factor * bound, true, 300);
        println!("implicit {factor}× bound: {e0:.3e} → {:.3e} J", e[300]);
        for (k, w) in e.windows(2).enumerate() {
            assert!(w[1] <= w[0], "implicit {factor}×: energy rose at cycle {k}");
        }
        assert!(e[300] < 0.5 * e0, "implicit {factor}×: did not damp");
    }
}

/// Gain 0 is [`Plant::step`], bit for bit, on the floor with every knob on; a bad gain is
/// refused and changes nothing.
#[test]
fn zero_damping_is_step_and_bad_gains_are_refused() {
    let (_, mut a, _, tau) = held_humanoid(all_knobs(7));
    let mut b = a.clone();
    for _ in 0..300 {
        a.step(&tau).unwrap();
        b.step_damped(&tau, 0.0).unwrap();
    }
    assert_eq!(bits(a.q()), bits(b.q()));
    assert_eq!(bits(a.v()), bits(b.v()));
    assert_eq!(bits(a.applied_torque()), bits(b.applied_torque()));
    for kd in [-1.0, f64::NAN, f64::INFINITY] {
        let err = b.step_damped(&tau, kd).unwrap_err();
        assert!(matches!(err, PlantError::InvalidDamping { .. }), "{err}");
    }
    assert_eq!(b.cycle(), 300);
    assert_eq!(bits(a.q()), bits(b.q()));
}

/// How one fallen run went: the cycle it fell at, its energy then, the largest and the last
/// energy after it, and the first step error (with its cycle).
struct Fallen {
    fell: u64,
    at_fall: f64,
    most: f64,
    last: f64,
    /// The largest rise of the energy in one cycle after the fall, J.
    rise: f64,
    failed: Option<(u64, PlantError)>,
}

/// The humanoid limp from the crouch until it is fallen, then damped at `kd` (explicitly or
/// implicitly) for `seconds`, on the rigid floor.
fn fallen_damped(kd: f64, implicit: bool, seconds: f64) -> Fallen {
    let (_, mut plant, _, _) = held_humanoid(PlantConfig::default());
    let zero = vec![0.0; plant.na()];
    while plant.fell_at().is_none() {
        plant.step(&zero).unwrap();
        assert!(plant.cycle() < 5000, "the limp humanoid falls");
    }
    let fell = plant.cycle();
    let at_fall = plant.energy();
    let (mut most, mut last, mut rise) = (at_fall, at_fall, f64::MIN);
    let mut tau = zero.clone();
    let end = fell + (seconds / plant.dt()).round() as u64;
    while plant.cycle() < end {
        let stepped = if implicit {
            plant.step_damped(&zero, kd)
        } else {
            plant::safe_damping(plant.measured_joint_velocities(), kd, &mut tau).unwrap();
            plant.step(&tau)
        };
        if let Err(e) = stepped {
            return Fallen {
                fell,
                at_fall,
                most,
                last,
                rise,
                failed: Some((plant.cycle(), e)),
            };
        }
        let e = plant.energy();
        rise = rise.max(e - last);
        last = e;
        most = most.max(last);
    }
    Fallen {
        fell,
        at_fall,
        most,
        last,
        rise,
        failed: None,
    }
}

/// Fallen, then damped for 6 s: explicitly at 5 and 20 N·m·s/rad the state diverges (the
/// reason for the implicit damping); implicitly at 2, 5 and 20 every step succeeds and the
/// energy falls in every cycle.
#[test]
fn a_fallen_humanoid_under_implicit_damping_stays_finite_and_loses_energy() {
    let r = fallen_damped(2.0, false, 6.0);
    println!("explicit kd 2: up to {:.3e} J; {:?}", r.most, r.failed);
    for kd in [5.0, 20.0] {
        let r = fallen_damped(kd, false, 6.0);
        println!(
            "explicit kd {kd}: fell at {}, {:.1} J, then up to {:.3e} J; {:?}",
            r.fell, r.at_fall, r.most, r.failed
        );
        let diverged = r.failed.is_some() || r.most > r.at_fall + 1e3;
        assert!(
            diverged,
            "explicit kd {kd} no longer diverges: update this test"
        );
    }
    for kd in [2.0, 5.0, 20.0] {
        let r = fallen_damped(kd, true, 6.0);
        println!(
            "implicit kd {kd}: fell at {}, {:.2} J, at most {:.2} J after it, {:.2} J 6 s \
             later; largest one-cycle rise {:.3e} J",
            r.fell, r.at_fall, r.most, r.last, r.rise
        );
        if let Some((k, e)) = r.failed {
            panic!("implicit kd {kd}: step {k} failed: {e}");
        }
        assert!(
            r.rise <= 1e-9,
            "implicit kd {kd}: the energy rose in a cycle"
        );
        assert!(r.last < r.at_fall, "implicit kd {kd}: did not damp");
    }
}
