//! The floor is real: a box on a slope sticks exactly when Coulomb says it should and
//! otherwise slides with Coulomb's acceleration; a dropped body comes to rest without
//! gaining energy; the passive humanoid collapses and is reported fallen; the humanoid held
//! still stands without creeping or chattering, solved exactly without sweeping; runs are
//! bit-identical. With compliant friction (`creep`) the sticking box creeps at creep ×
//! its corners' friction force, the sliding one keeps Coulomb's acceleration, and the
//! humanoid under an internal shear creeps, still solved without sweeping. Pushed over, the
//! fallen humanoid stays finite and gains no energy beyond its torque's work.

mod common;

use common::{bits, held_humanoid, pd_torque};
use controller::model::{builtin, BaseKind, Model, GRAVITY};
use nalgebra::Vector3;
use plant::{FloorConfig, Ground, Plant, PlantConfig};

/// A 2 kg box, 0.2 × 0.1 × 0.1 m, floating, with its sole (and corner frames) on its
/// bottom face and a light flywheel on a joint (a floating model needs one).
fn box_model() -> Model {
    let corner = |name: &str, x: f64, y: f64| {
        format!(
            r#"<joint name="{name}_j" type="fixed"><parent link="box"/><child link="{name}"/>
               <origin xyz="{x} {y} -0.05"/></joint><link name="{name}"/>"#
        )
    };
    let corners: String = [
        ("box_sole_fl", 0.1, 0.05),
        ("box_sole_fr", 0.1, -0.05),
        ("box_sole_bl", -0.1, 0.05),
        ("box_sole_br", -0.1, -0.05),
    ]
    .iter()
    .map(|(n, x, y)| corner(n, *x, *y))
    .collect();
    let xml = format!(
        r#"<robot name="box">
          <link name="box"><inertial><mass value="2"/>
            <inertia ixx="0.00333" iyy="0.00833" izz="0.00833" ixy="0" ixz="0" iyz="0"/>
          </inertial></link>
          <joint name="box_sole_j" type="fixed"><parent link="box"/><child link="box_sole"/>
            <origin xyz="0 0 -0.05"/></joint><link name="box_sole"/>
          {corners}
          <joint name="wheel" type="revolute"><parent link="box"/><child link="wheel"/>
            <axis xyz="0 0 1"/><limit lower="-1000" upper="1000" effort="10" velocity="100"/>
          </joint>
          <link name="wheel"><inertial><mass value="0.01"/>
            <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/>
          </inertial></link>
        </robot>"#
    );
    Model::from_urdf_str(&xml, BaseKind::Floating).expect("box URDF")
}

fn box_plant(model: &Model, mu: f64) -> Plant {
    box_plant_creeping(model, mu, 0.0, 1)
}

/// The box at rest on a floor of friction μ and `creep`, stepped in `substeps`.
fn box_plant_creeping(model: &Model, mu: f64, creep: f64, substeps: usize) -> Plant {
    let config = PlantConfig {
        substeps,
        supports: Some(vec!["box_sole".into()]),
        friction_coefficient: mu,
        ground: Ground::Floor(FloorConfig {
            creep,
            ..FloorConfig::default()
        }),
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(model, config).unwrap();
    let mut q = controller::model::configuration::neutral(model);
    plant.place_on_floor(&mut q).unwrap();
    plant.reset(&q, &vec![0.0; model.nv]).unwrap();
    plant
}

/// The box on a slope of angle θ (gravity tilted by θ about y, so "downhill" is +x) for
/// `t` seconds: its x displacement and x velocity, and the cycles flagged sliding.
fn on_slope(theta: f64, mu: f64, t: f64) -> (f64, f64, u64) {
    on_slope_creeping(theta, mu, 0.0, 1, t)
}

/// [`on_slope`] on a floor with `creep`, stepped in `substeps`.
fn on_slope_creeping(theta: f64, mu: f64, creep: f64, substeps: usize, t: f64) -> (f64, f64, u64) {
    let mut model = box_model();
    model.gravity = Vector3::new(GRAVITY * theta.sin(), 0.0, -GRAVITY * theta.cos());
    let mut plant = box_plant_creeping(&model, mu, creep, substeps);
    let x0 = plant.q()[0];
    let tau = [0.0];
    for _ in 0..(t / 1e-3).round() as usize {
        plant.step(&tau).unwrap();
        let st = plant.supports()[0].state();
        assert!(st.penetration <= 1e-3, "penetration {}", st.penetration);
        assert!(!plant.fallen());
    }
    (
        plant.q()[0] - x0,
        plant.v()[0],
        plant.supports()[0].counters().friction,
    )
}

#[test]
fn a_box_on_a_slope_sticks_exactly_when_coulomb_says() {
    let mu: f64 = 0.5;
    for ratio in [0.5, 0.9, 0.99] {
        let theta = (ratio * mu).atan();
        let (dx, vx, sliding) = on_slope(theta, mu, 1.0);
        println!("tan θ = {ratio} μ: moved {dx:e} m, v {vx:e}, sliding cycles {sliding}");
        assert!(
            dx.abs() < 1e-6 && vx.abs() < 1e-6,
            "tan θ = {ratio} μ: {dx} m"
        );
        assert_eq!(sliding, 0);
    }
    for ratio in [1.01, 1.2, 2.0] {
        let theta = (ratio * mu).atan();
        let t = 0.5;
        let (dx, vx, sliding) = on_slope(theta, mu, t);
        let a = GRAVITY * (theta.sin() - mu * theta.cos());
        println!(
            "tan θ = {ratio} μ: v {vx} m/s vs a t = {} m/s, x {dx} vs ½ a t² = {}",
            a * t,
            0.5 * a * t * t
        );
        assert!(
            (vx - a * t).abs() < 1e-6 * (1.0 + a * t),
            "{vx} vs {}",
            a * t
        );
        // Semi-implicit Euler's position lags ½ a t² by ½ a h t.
        assert!((dx - 0.5 * a * t * t).abs() < a * 1e-3 * t, "{dx}");
        assert!(sliding > 400, "sliding cycles {sliding}");
    }
}

/// Compliant friction: inside its cone the box creeps downhill at creep × the friction
/// force of a corner (the four share the downhill pull equally, moving as one), whatever
/// the substep; without creep it does not move. Beyond the cone it slides with Coulomb's
/// acceleration, creep or not.
#[test]
fn a_box_on_a_slope_creeps_at_creep_times_its_corner_force() {
    let mu: f64 = 0.5;
    let creep = 1e-3;
    let mass = box_model().total_mass;
    // Well inside the cone: at 0.8 μ the uphill corners, unloaded by the pull's moment,
    // would reach their cones.
    for ratio in [0.3, 0.6] {
        let theta = (ratio * mu).atan();
        let f_t = mass * GRAVITY * theta.sin() / 4.0;
        let (dx0, vx0, _) = on_slope(theta, mu, 1.0);
        println!("tan θ = {ratio} μ, rigid: moved {dx0:e} m, v {vx0:e}");
        assert!(dx0.abs() < 1e-9 && vx0.abs() < 1e-9, "rigid: {dx0} m");
        for substeps in [1, 2] {
            let (dx, vx, sliding) = on_slope_creeping(theta, mu, creep, substeps, 1.0);
            let v = creep * f_t;
            println!(
                "tan θ = {ratio} μ, creep {creep}, {substeps} substeps: v {vx:e} m/s vs \
                 creep f_t = {v:e}, moved {dx:e} m in 1 s, sliding cycles {sliding}"
            );
            assert!((vx - v).abs() < 0.01 * v, "{vx} vs {v}");
            // The speed is reached within m creep / 4 = 0.5 ms.
            assert!((dx - v).abs() < 0.01 * v, "{dx} vs {v}");
            assert_eq!(sliding, 0);
        }
    }
    for ratio in [1.2, 2.0] {
        let theta = (ratio * mu).atan();
        let a = GRAVITY * (theta.sin() - mu * theta.cos());
        let (_, v1, _) = on_slope_creeping(theta, mu, creep, 1, 0.25);
        let (_, v2, sliding) = on_slope_creeping(theta, mu, creep, 1, 0.5);
        let (_, v_rigid, _) = on_slope(theta, mu, 0.5);
        let accel = (v2 - v1) / 0.25;
        println!(
            "tan θ = {ratio} μ, creep {creep}: acceleration {accel} vs Coulomb's {a} m/s², \
             v {v2} (rigid {v_rigid}) m/s at 0.5 s, sliding cycles {sliding}"
        );
        assert!((accel - a).abs() < 1e-6 * a, "{accel} vs {a}");
        assert!(sliding > 400, "sliding cycles {sliding}");
    }
}

#[test]
fn a_dropped_box_comes_to_rest_without_gaining_energy() {
    let model = box_model();
    let mut plant = box_plant(&model, 0.8);
    // 0.2 m up, tilted, spinning and moving sideways.
    let mut q = plant.q().to_vec();
    q[2] += 0.2;
    let (s, c) = (0.15f64.sin(), 0.15f64.cos());
    q[3..7].copy_from_slice(&[s, 0.0, 0.0, c]); // 0.3 rad about x
    let mut v = vec![0.0; model.nv];
    v[0] = 0.5;
    v[4] = 2.0;
    v[5] = 1.0;
    plant.reset(&q, &v).unwrap();
    let e0 = plant.energy();
    let mut worst = f64::NEG_INFINITY;
    let mut max_pen = 0.0f64;
    for _ in 0..3000 {
        plant.step(&[0.0]).unwrap();
        worst = worst.max(plant.energy() - e0);
        max_pen = max_pen.max(plant.supports()[0].state().penetration);
    }
    // The base (the frictionless flywheel keeps its spin).
    let vmax = plant.v()[..6].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    println!(
        "energy {e0} J → {} J, largest gain {worst:e} J, |v| {vmax:e}, penetration {max_pen:e}",
        plant.energy()
    );
    // Free flight under semi-implicit Euler alone errs by ~ m g h |v| / 2 per step.
    assert!(
        worst < 2.0 * GRAVITY * 1e-3 * 2.5,
        "energy gained: {worst} J"
    );
    assert!(vmax < 1e-6, "not at rest: |v| {vmax}");
    assert!(plant.supports()[0].state().in_contact);
    let rest = plant.supports()[0].state().penetration;
    assert!(rest <= 1e-3, "penetration at rest {rest}");
}

#[test]
fn the_passive_humanoid_collapses_and_is_reported_fallen() {
    let model = builtin::humanoid(BaseKind::Floating);
    let mut plant = Plant::new(&model, PlantConfig::default()).unwrap();
    assert_eq!(plant.ground_name(), "floor");
    let q0 = builtin::humanoid_stance(&model);
    plant.reset(&q0, &vec![0.0; model.nv]).unwrap();
    let tau = vec![0.0; plant.na()];
    for _ in 0..3000 {
        plant.step(&tau).unwrap();
    }
    println!(
        "base {} m after 3 s, fell at cycle {:?}",
        plant.q()[2],
        plant.fell_at()
    );
    assert!(plant.fallen() && plant.fell_at().is_some());
    // The same robot anchored never falls.
    let mut anchored = Plant::new(&model, common::anchored()).unwrap();
    anchored.reset(&q0, &vec![0.0; model.nv]).unwrap();
    for _ in 0..3000 {
        anchored.step(&tau).unwrap();
    }
    assert!(!anchored.fallen());
}

/// Extra torques (joint, N·m) that push the held humanoid over: both hip rolls one way or
/// the other (a sustained sideways push), both hip pitches either way, one knee.
const PUSHES: [&[(&str, f64)]; 6] = [
    &[("l_hip_roll", 20.0), ("r_hip_roll", 20.0)],
    &[("l_hip_roll", -20.0), ("r_hip_roll", -20.0)],
    &[("l_hip_pitch", 40.0), ("r_hip_pitch", 40.0)],
    &[("l_hip_pitch", -40.0), ("r_hip_pitch", -40.0)],
    &[("l_knee", -60.0)],
    &[("torso_yaw", 30.0)],
];

/// One cycle of a pushed run: the energy after it and the work the applied torque did on
/// the joints in it (τ · Δq_joints), J.
struct Cycle {
    energy: f64,
    work: f64,
}

/// What the pushed humanoid gets once fallen.
#[derive(Clone, Copy, Debug, PartialEq)]
enum AfterFall {
    /// Still the held torque and the push.
    Held,
    /// Zero torque.
    Limp,
    /// Zero torque and the plant's implicit damping at this gain, N·m·s/rad.
    Damped(f64),
}

/// The floor with tangential creep `creep` (m/s per N; 0: rigid), the rest default.
fn creeping_floor(creep: f64) -> PlantConfig {
    PlantConfig {
        ground: Ground::Floor(FloorConfig {
            creep,
            ..FloorConfig::default()
        }),
        ..PlantConfig::default()
    }
}

/// The held humanoid (static torque and [`pd_torque`]) on a floor of `creep`, pushed by
/// `push`; once fallen, what `after_fall` says. Steps until `fell_at + after` (or
/// 6 s without a fall) and returns the cycles, the plant, and the energy at reset; stops
/// at the first step error.
fn pushed_over(
    push: &[(&str, f64)],
    creep: f64,
    after_fall: AfterFall,
    after: u64,
) -> (Vec<Cycle>, Result<(), plant::PlantError>, Plant, f64) {
    let (model, mut plant, q0, tau0) = held_humanoid(creeping_floor(creep));
    let push: Vec<(usize, f64)> = push
        .iter()
        .map(|(n, t)| (model.joint_index(n).unwrap(), *t))
        .collect();
    let na = plant.na();
    let iq = model.nq - na;
    let mut tau = vec![0.0; na];
    let e0 = plant.energy();
    let mut cycles = Vec::new();
    while plant
        .fell_at()
        .map_or(plant.cycle() < 6000, |k| plant.cycle() < k + after)
    {
        pd_torque(&plant, &tau0, &q0, &mut tau);
        for &(j, t) in &push {
            tau[j] += t;
        }
        let mut kd = 0.0;
        if after_fall != AfterFall::Held && plant.fell_at().is_some() {
            tau.fill(0.0);
            if let AfterFall::Damped(gain) = after_fall {
                kd = gain;
            }
        }
        let before: Vec<f64> = plant.q()[iq..].to_vec();
        if let Err(e) = plant.step_damped(&tau, kd) {
            return (cycles, Err(e), plant, e0);
        }
        let work = (plant
            .applied_torque()
            .iter()
            .zip(&plant.q()[iq..])
            .zip(&before))
        .map(|((t, q), b)| t * (q - b))
        .sum();
        cycles.push(Cycle {
            energy: plant.energy(),
            work,
        });
    }
    (cycles, Ok(()), plant, e0)
}

/// Pushed over, then limp or given the plant's implicit damping at 2 and 20 N·m·s/rad (a
/// driver's fallback after [`pd_torque`], which pumps the fallen robot, see
/// a_fallen_humanoid_gains_only_the_work_of_its_torque): for 3 s after the fall every step
/// succeeds and the robot gains no energy (limp: within 1 J, the floor's push-out of a
/// penetration; damped: 1e-6 J), on the rigid and the creeping floor.
#[test]
fn a_fallen_humanoid_stays_finite_and_gains_no_energy() {
    let afterwards = [
        (AfterFall::Limp, 1.0),
        (AfterFall::Damped(2.0), 1e-6),
        (AfterFall::Damped(20.0), 1e-6),
    ];
    for creep in [0.0, 1e-3] {
        for push in PUSHES {
            for (after_fall, gain) in afterwards {
                let what = format!("{push:?}, creep {creep}, {after_fall:?}");
                let (cycles, stepped, plant, _) = pushed_over(push, creep, after_fall, 3000);
                let fell = plant.fell_at().expect("the push fells the robot");
                stepped.unwrap_or_else(|e| panic!("{what}: {e} (fell at {fell})"));
                let at_fall = cycles[fell as usize - 1].energy;
                let most = cycles[fell as usize..]
                    .iter()
                    .map(|c| c.energy)
                    .fold(f64::MIN, f64::max);
                println!(
                    "{what}: fell at {fell}, energy {at_fall:.1} J then at most {most:.1} J, \
                     {:.1} J 3 s later",
                    cycles[cycles.len() - 1].energy
                );
                assert!(most <= at_fall + gain, "{what}: gained energy");
            }
        }
    }
}

/// The divergence of a fallen humanoid still held by [`pd_torque`] comes from the torque,
/// not from the plant: up to 100 cycles after the fall, while the energy grows by orders
/// of magnitude, the plant's energy never exceeds what it started with plus the work the
/// applied torque did (floor, stops and integration only dissipate). The torque pumps it:
/// the PD's explicit damping k_d = 10 N·m·s/rad on a lifted foot's ankle roll (effective
/// inertia I ≈ 1.1e-3 kg·m²) scales its velocity by 1 − h k_d / I ≈ −8 a cycle; at 1 ms
/// it is stable only below 2 I / h ≈ 2.2 N·m·s/rad.
#[test]
fn a_fallen_humanoid_gains_only_the_work_of_its_torque() {
    use controller::model::{dynamics, Data};
    let (model, plant, _, _) = held_humanoid(PlantConfig::default());
    let a = dynamics::crba(&model, &mut Data::new(&model), plant.q()).clone();
    let mobility = a.try_inverse().expect("A is invertible");
    let roll = model.nv - plant.na() + model.joint_index("l_ankle_roll").unwrap();
    let inertia = 1.0 / mobility[(roll, roll)];
    let bound = 2.0 * inertia / plant.dt();
    println!("ankle roll: effective inertia {inertia:.3e} kg·m², damping bound {bound:.2}");
    assert!(bound < 10.0 && bound > 1.0);
    let (cycles, _, plant, e0) = pushed_over(PUSHES[0], 0.0, AfterFall::Held, 100);
    let fell = plant.fell_at().expect("the push fells the robot");
    assert_eq!(
        cycles.len() as u64,
        fell + 100,
        "diverged within 100 cycles of the fall"
    );
    let mut work = 0.0;
    let mut excess = f64::MIN;
    for c in &cycles {
        work += c.work;
        excess = excess.max(c.energy - e0 - work);
    }
    let last = cycles[cycles.len() - 1].energy;
    println!(
        "fell at {fell}: energy {e0:.1} J at reset, {last:.1} J 100 cycles after the fall; the \
         torque's work {work:.1} J; largest energy beyond reset + work {excess:.3e} J"
    );
    assert!(
        last > 2.0 * e0,
        "the PD no longer pumps the fallen robot: update this test"
    );
    assert!(excess <= 1e-3, "the plant made energy: {excess} J");
}

/// Held by its static torque and a joint PD for 10 s on the floor: the soles neither creep
/// nor chatter, and the floor carries the weight.
#[test]
fn the_held_humanoid_stands_without_creep_or_chatter() {
    let (model, mut plant, q0, tau0) = held_humanoid(PlantConfig::default());
    let mut tau = vec![0.0; plant.na()];
    let weight = model.total_mass * GRAVITY;
    for _ in 0..10_000 {
        pd_torque(&plant, &tau0, &q0, &mut tau);
        plant.step(&tau).unwrap();
        for s in plant.supports() {
            let st = s.state();
            assert!(st.in_contact && !st.flags.any(), "{}: {st:?}", s.name());
        }
    }
    let normal: f64 = plant
        .supports()
        .iter()
        .map(|s| s.state().normal_force)
        .sum();
    let slip = plant
        .supports()
        .iter()
        .map(|s| s.extremes().slip)
        .fold(0.0, f64::max);
    let pen = plant
        .supports()
        .iter()
        .map(|s| s.extremes().penetration)
        .fold(0.0, f64::max);
    println!(
        "10 s standing: slip {slip:e} m, drift {:e} m, penetration {pen:e} m, Σ f_n {normal} N (m g {weight})",
        plant.max_support_drift()
    );
    assert!(slip < 1e-4 && plant.max_support_drift() < 1e-4, "creep");
    assert!(pen <= 1e-3);
    assert!((normal - weight).abs() < 1e-3 * weight);
    assert!(!plant.fallen());
}

/// Standing still, the exact finish solves the floor from the warm start: after the first
/// step no Gauss–Seidel sweep runs.
#[test]
fn the_held_humanoid_is_solved_without_sweeping() {
    let (_, mut plant, q0, tau0) = held_humanoid(PlantConfig::default());
    let mut tau = vec![0.0; plant.na()];
    let mut swept = 0;
    for k in 0..2000 {
        pd_torque(&plant, &tau0, &q0, &mut tau);
        plant.step(&tau).unwrap();
        if k > 0 && plant.floor_sweeps() > 0 {
            swept += 1;
        }
    }
    assert_eq!(swept, 0, "steps that swept");
}

/// Squeezed sideways by opposite hip-roll torques (an internal shear of the soles), the
/// held humanoid stands still on the rigid floor and its soles creep with compliant
/// friction; either way the exact finish solves the floor without sweeping, and runs are
/// bit-identical.
#[test]
fn the_sheared_humanoid_creeps_solved_without_sweeping() {
    let run = |creep: f64| {
        let (model, mut plant, q0, tau0) = held_humanoid(creeping_floor(creep));
        let rolls = ["l_hip_roll", "r_hip_roll"].map(|n| model.joint_index(n).unwrap());
        let mut tau = vec![0.0; plant.na()];
        let mut swept = 0;
        for k in 0..2000 {
            pd_torque(&plant, &tau0, &q0, &mut tau);
            tau[rolls[0]] += 10.0;
            tau[rolls[1]] -= 10.0;
            plant.step(&tau).unwrap();
            if k > 0 && plant.floor_sweeps() > 0 {
                swept += 1;
            }
            for s in plant.supports() {
                let st = s.state();
                assert!(st.in_contact && !st.flags.any(), "{}: {st:?}", s.name());
            }
        }
        let shear = plant.supports()[0].state().force[1].abs();
        let slip = plant
            .supports()
            .iter()
            .map(|s| s.extremes().slip)
            .fold(0.0, f64::max);
        (swept, shear, slip, bits(plant.q()))
    };
    for creep in [0.0, 1e-4, 1e-3] {
        let (swept, shear, slip, q) = run(creep);
        // A corner's share of the shear, at creep × it, for 2 s.
        let expect = creep * shear / 4.0 * 2.0;
        println!(
            "creep {creep}: shear {shear} N per sole, slip {slip:e} m in 2 s (creep × shear / 4 \
             × 2 s = {expect:e}), steps that swept {swept}"
        );
        assert_eq!(swept, 0, "steps that swept");
        if creep == 0.0 {
            assert!(slip < 1e-9, "rigid floor: slip {slip}");
        } else {
            assert!(slip > 0.5 * expect && slip < 2.0 * expect, "slip {slip}");
        }
        assert_eq!(run(creep).3, q);
    }
}

#[test]
fn floor_runs_are_bit_identical() {
    let model = builtin::humanoid(BaseKind::Floating);
    let run = || {
        let mut plant = Plant::new(&model, PlantConfig::default()).unwrap();
        plant
            .reset(&builtin::humanoid_stance(&model), &vec![0.0; model.nv])
            .unwrap();
        let tau = vec![0.0; plant.na()];
        for _ in 0..800 {
            plant.step(&tau).unwrap();
        }
        (bits(plant.q()), bits(plant.v()), plant.fell_at())
    };
    assert_eq!(run(), run());
}

#[test]
fn bad_floors_are_refused_with_a_clear_error() {
    let model = builtin::humanoid(BaseKind::Floating);
    let q0 = builtin::humanoid_stance(&model);
    let with = |f: &dyn Fn(&mut PlantConfig)| {
        let mut c = PlantConfig::default();
        f(&mut c);
        Plant::new(&model, c).and_then(|mut p| p.reset(&q0, &vec![0.0; model.nv]))
    };
    let negative_mu = with(&|c| c.friction_coefficient = -0.1).unwrap_err();
    println!("{negative_mu}");
    let high = with(&|c| {
        c.ground = Ground::Floor(FloorConfig {
            height: 2.0,
            ..FloorConfig::default()
        })
    })
    .unwrap_err();
    assert!(high.to_string().contains("above the base"), "{high}");
    let sunk = with(&|c| {
        c.ground = Ground::Floor(FloorConfig {
            height: 0.1,
            ..FloorConfig::default()
        })
    })
    .unwrap_err();
    assert!(sunk.to_string().contains("below the floor"), "{sunk}");
    let fallen_already = with(&|c| {
        let mut floor = FloorConfig::default();
        floor.fall.base_height = Some(5.0);
        c.ground = Ground::Floor(floor);
    })
    .unwrap_err();
    assert!(
        fallen_already.to_string().contains("fall height"),
        "{fallen_already}"
    );
    let flat = with(&|c| {
        c.sole_rects = vec![(
            "l_sole".into(),
            plant::SoleRect {
                x: [0.1, 0.1],
                y: [-0.05, 0.05],
            },
        )]
    })
    .unwrap_err();
    assert!(flat.to_string().contains("l_sole"), "{flat}");
    // An arm URDF's frames as soles: no corner frames, no rectangle given.
    let floating_arm = Model::from_urdf_str(
        include_str!("../../controller/robots/arm7.urdf"),
        BaseKind::Floating,
    )
    .unwrap();
    let frame = floating_arm.frames.last().unwrap().name.clone();
    let e = Plant::new(
        &floating_arm,
        PlantConfig {
            supports: Some(vec![frame.clone()]),
            ..PlantConfig::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains(&frame), "{e}");
}

#[test]
fn a_bad_creep_is_refused_with_a_clear_error() {
    let model = builtin::humanoid(BaseKind::Floating);
    for creep in [-1e-3, f64::NAN, f64::INFINITY] {
        let config = PlantConfig {
            ground: Ground::Floor(FloorConfig {
                creep,
                ..FloorConfig::default()
            }),
            ..PlantConfig::default()
        };
        let e = Plant::new(&model, config).unwrap_err();
        println!("{e}");
        assert!(e.to_string().contains("floor.creep"), "{e}");
    }
}
