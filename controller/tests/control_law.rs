//! The properties that certify the control law (docs/architecture.md, "Properties that
//! certify the law"), on random states and
//! references, in the model's own (constrained) forward dynamics: decoupling, strict
//! priority, supports held, and feasibility reported without blow-up near singularity.

mod common;

use common::Rng;
use controller::control::{Gains, Hierarchy, Primitive, PrimitiveKind, SupportSpace};
use controller::model::{
    builtin, configuration, contact, dynamics, kinematics, BaseKind, Data, Model,
};
use nalgebra::DVector;

/// Full-rank levels reach ẍ_ref to this (relative to max(1, |ẍ_ref|)).
const DECOUPLING_TOL: f64 = 1e-8;
/// A higher level's ẍ moves by less than this when lower levels change.
const PRIORITY_TOL: f64 = 1e-9;

fn gains(rng: &mut Rng) -> Gains {
    Gains {
        kp: 50.0 + 400.0 * rng.uniform(),
        kv: 10.0 + 30.0 * rng.uniform(),
        v_max: 0.2 + rng.uniform(),
    }
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    let scale = common::max_abs(want).max(1.0);
    let err = common::max_diff(got, want);
    assert!(
        err <= tol * scale,
        "{what}: error {err:.3e} (scale {scale:.2e})\n got  {got:?}\n want {want:?}"
    );
}

/// The arm: tool position, then tool orientation, then posture.
fn arm_hierarchy(
    model: &Model,
    rng: &mut Rng,
    with_orientation: bool,
    posture_goal: f64,
) -> Hierarchy {
    let tool = model.frame_id("tool").unwrap();
    let mut prims = vec![Primitive::new(
        model,
        "tool",
        PrimitiveKind::FramePosition { frame: tool },
        gains(rng),
        vec![
            0.4 * rng.normal(),
            0.4 * rng.normal(),
            0.5 + 0.2 * rng.normal(),
        ],
    )];
    let goal_rot = nalgebra::Rotation3::from_scaled_axis(nalgebra::Vector3::new(
        rng.normal(),
        rng.normal(),
        rng.normal(),
    ));
    prims.push(Primitive::new(
        model,
        "tool_orientation",
        PrimitiveKind::FrameOrientation { frame: tool },
        gains(rng),
        goal_rot.matrix().transpose().as_slice().to_vec(),
    ));
    let mut posture = Primitive::new(model, "posture", PrimitiveKind::Posture, gains(rng), vec![]);
    for g in &mut posture.goal {
        *g += posture_goal;
    }
    prims.push(posture);
    let levels = if with_orientation {
        vec![vec![0], vec![1], vec![2]]
    } else {
        vec![vec![0], vec![2]]
    };
    Hierarchy::new(model, prims, levels, None)
}

#[test]
fn fixed_base_arm_decoupling_and_strict_priority() {
    let model = builtin::arm7();
    let mut data = Data::new(&model);
    let mut rng = Rng::new(7);
    let mut full_rank = 0;
    for trial in 0..80 {
        let q = configuration::random_configuration(&model, || rng.uniform());
        let v: Vec<f64> = rng.normals(model.nv);
        let seed = rng.next_u64();
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let mut h = arm_hierarchy(&model, &mut Rng::new(seed), true, 0.0);
        let tau = h.update(&model, &data, &q, &v).clone();
        let ddq =
            dynamics::forward_dynamics(&model, &mut Data::new(&model), &q, &v, tau.as_slice())
                .to_vec();
        for l in 0..2 {
            // A random arm pose can be near a wrist singularity: then the level is faded,
            // and the levels below it are only decoupled from its controlled directions.
            if (0..=l).any(|k| h.reports[k].rank < 3) {
                continue;
            }
            full_rank += 1;
            let want: Vec<f64> = h.tasks[l].xddot_ref.as_slice()[..3].to_vec();
            assert_close(
                &format!("trial {trial} level {l} decoupling"),
                &common::level_acc(&h, l, &ddq),
                &want,
                DECOUPLING_TOL,
            );
        }
        // The posture has 7 rows in what the 6 task rows leave: reported infeasible.
        let residual = 7 - h.reports[0].rank - h.reports[1].rank;
        assert!(
            h.reports[2].infeasible && h.reports[2].rank <= residual,
            "trial {trial}: {:?}",
            h.reports[2]
        );
        let top = common::level_acc(&h, 0, &ddq);

        // Strict priority: another posture goal, or no orientation level, leaves level 0 alone.
        for (with_orientation, shift) in [(true, 0.3), (false, 0.0), (false, -0.5)] {
            let mut h2 = arm_hierarchy(&model, &mut Rng::new(seed), with_orientation, shift);
            let tau2 = h2.update(&model, &data, &q, &v).clone();
            let ddq2 =
                dynamics::forward_dynamics(&model, &mut Data::new(&model), &q, &v, tau2.as_slice())
                    .to_vec();
            if h.reports[0].rank == 3 {
                assert_close(
                    &format!("trial {trial} priority"),
                    &common::level_acc(&h2, 0, &ddq2),
                    &top,
                    PRIORITY_TOL,
                );
            }
            // A level inside the fade band is partly free by design, and its partial null
            // space no longer separates the levels below it: check under full-rank ones.
            if with_orientation && h.reports[0].rank == 3 && h.reports[1].rank == 3 {
                let second = common::level_acc(&h, 1, &ddq);
                assert_close(
                    &format!("trial {trial} priority level 1"),
                    &common::level_acc(&h2, 1, &ddq2),
                    &second,
                    PRIORITY_TOL,
                );
            }
        }
    }
    assert!(
        full_rank >= 90,
        "only {full_rank} of 160 levels were full rank"
    );
}

/// Random standing-like state: joints inside their limits, random base, and a velocity
/// that respects the supports (J_s v = 0).
fn support_state(model: &Model, rng: &mut Rng, feet: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let q = configuration::random_configuration(model, || rng.uniform());
    let mut data = Data::new(model);
    kinematics::joint_jacobians(model, &mut data, &q);
    let nv = model.nv;
    let mut js = nalgebra::DMatrix::zeros(6 * feet.len(), nv);
    for (i, &f) in feet.iter().enumerate() {
        kinematics::frame_jacobian(model, &data, f, js.view_mut((6 * i, 0), (6, nv)));
    }
    let v0 = DVector::from_vec(rng.normals(nv));
    // v = (I − J⁺J) v0
    let jjt = &js * js.transpose();
    let corr = js.transpose() * jjt.cholesky().unwrap().solve(&(&js * &v0));
    ((q), (v0 - corr).as_slice().to_vec())
}

/// The built-in humanoid with a floating base, and its two soles.
fn humanoid_on_both_feet() -> (Model, [usize; 2]) {
    let model = builtin::humanoid(BaseKind::Floating);
    let feet = [
        model.frame_id("l_sole").unwrap(),
        model.frame_id("r_sole").unwrap(),
    ];
    (model, feet)
}

/// The humanoid on both feet: COG, then right hand, then posture.
fn humanoid_hierarchy(
    model: &Model,
    rng: &mut Rng,
    feet: &[usize],
    shared: bool,
    with_hand: bool,
    posture_shift: f64,
) -> Hierarchy {
    let hand = model.frame_id("r_palm").unwrap();
    let mut posture = Primitive::new(model, "posture", PrimitiveKind::Posture, gains(rng), vec![]);
    let cog = Primitive::new(
        model,
        "cog",
        PrimitiveKind::Cog { horizontal: false },
        gains(rng),
        vec![
            0.1 * rng.normal(),
            0.1 * rng.normal(),
            0.8 + 0.1 * rng.normal(),
        ],
    );
    let hand = Primitive::new(
        model,
        "hand",
        PrimitiveKind::FramePosition { frame: hand },
        gains(rng),
        vec![
            0.3 + 0.2 * rng.normal(),
            -0.2 + 0.2 * rng.normal(),
            0.6 + 0.2 * rng.normal(),
        ],
    );
    for g in &mut posture.goal {
        *g += posture_shift;
    }
    let levels = match (shared, with_hand) {
        (true, _) => vec![vec![0, 1], vec![2]],
        (false, true) => vec![vec![0], vec![1], vec![2]],
        (false, false) => vec![vec![0], vec![2]],
    };
    let support = SupportSpace::new(model, feet.to_vec());
    let mut h = Hierarchy::new(model, vec![cog, hand, posture], levels, Some(support));
    h.damping = 0.5;
    h
}

/// Plant: rigid contacts at the feet, torque on the actuated joints only.
fn plant_ddq(
    model: &Model,
    q: &[f64],
    v: &[f64],
    tau_a: &DVector<f64>,
    feet: &[usize],
) -> Vec<f64> {
    let mut data = Data::new(model);
    let mut cd = contact::ContactData::new(model, feet.len());
    let mut tau = vec![0.0; model.nv];
    tau[model.base_nv()..].copy_from_slice(tau_a.as_slice());
    contact::constrained_forward_dynamics(model, &mut data, &mut cd, q, v, &tau, feet, None)
        .unwrap();
    // Supports held: J_s q̈ + J̇_s v = 0 (the plant's own constraint, checked independently).
    kinematics::kinematics(model, &mut data, q, v);
    let mut j = nalgebra::DMatrix::zeros(6, model.nv);
    for &f in feet {
        kinematics::frame_jacobian(model, &data, f, j.view_mut((0, 0), (6, model.nv)));
        let d = kinematics::frame_drift(model, &data, f);
        let acc = &j * DVector::from_column_slice(data.ddq.as_slice());
        for k in 0..3 {
            assert!(
                (acc[k] + d.lin[k]).abs() < 1e-9 && (acc[3 + k] + d.ang[k]).abs() < 1e-9,
                "support slips"
            );
        }
    }
    data.ddq.as_slice().to_vec()
}

#[test]
fn floating_humanoid_in_double_support() {
    let (model, feet) = humanoid_on_both_feet();
    let mut data = Data::new(&model);
    let mut rng = Rng::new(11);
    for trial in 0..30 {
        let (q, v) = support_state(&model, &mut rng, &feet);
        let seed = rng.next_u64();
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let mut h = humanoid_hierarchy(&model, &mut Rng::new(seed), &feet, false, true, 0.0);
        let tau = h.update(&model, &data, &q, &v).clone();
        assert_eq!(
            h.support.as_ref().unwrap().rank_null,
            6,
            "double support leaves 6 internal forces"
        );
        assert!(tau.iter().all(|x| x.is_finite()));
        let ddq = plant_ddq(&model, &q, &v, &tau, &feet);
        for l in 0..2 {
            let rows = h.tasks[l].rows;
            assert_eq!(
                h.reports[l].rank, rows,
                "trial {trial}: level {l} {:?}",
                h.reports[l]
            );
            let want = h.tasks[l].xddot_ref.as_slice()[..rows].to_vec();
            assert_close(
                &format!("trial {trial} level {l} decoupling"),
                &common::level_acc(&h, l, &ddq),
                &want,
                DECOUPLING_TOL,
            );
        }
        let top = common::level_acc(&h, 0, &ddq);
        let hand = common::level_acc(&h, 1, &ddq);
        for (with_hand, shift) in [(true, 0.2), (false, 0.0)] {
            let mut h2 =
                humanoid_hierarchy(&model, &mut Rng::new(seed), &feet, false, with_hand, shift);
            let tau2 = h2.update(&model, &data, &q, &v).clone();
            let ddq2 = plant_ddq(&model, &q, &v, &tau2, &feet);
            assert_close(
                &format!("trial {trial} COG priority"),
                &common::level_acc(&h2, 0, &ddq2),
                &top,
                PRIORITY_TOL,
            );
            if with_hand {
                assert_close(
                    &format!("trial {trial} hand priority"),
                    &common::level_acc(&h2, 1, &ddq2),
                    &hand,
                    PRIORITY_TOL,
                );
            }
        }
        // Shared priority (Eq. 29/30): COG and hand stacked, 6 rows, both decoupled.
        let mut hs = humanoid_hierarchy(&model, &mut Rng::new(seed), &feet, true, true, 0.0);
        let taus = hs.update(&model, &data, &q, &v).clone();
        let ddqs = plant_ddq(&model, &q, &v, &taus, &feet);
        assert_eq!(hs.reports[0].rows, 6);
        let want = hs.tasks[0].xddot_ref.as_slice()[..6].to_vec();
        assert_close(
            &format!("trial {trial} shared level"),
            &common::level_acc(&hs, 0, &ddqs),
            &want,
            DECOUPLING_TOL,
        );
    }
}

/// The residual damping of a hierarchy that leaves directions free (COG, then hand, no
/// posture): moves no level, and is the damping it claims to be. With τ_d its torque, Δa
/// the actuated accelerations it causes in the plant (Δa = Φ τ_d, Φ = Pᵀ P) and
/// g_d = P τ_d = −d N P v_a (N the projector onto what no level controls):
/// v_aᵀ Φ τ_d = (P v_a)ᵀ g_d = −‖g_d‖² / d = −τ_dᵀ Φ τ_d / d, i.e. (d v_a + τ_d)ᵀ Δa = 0,
/// with τ_dᵀ Δa > 0 (it dissipates).
#[test]
fn residual_damping_moves_no_level_and_dissipates() {
    let (model, feet) = humanoid_on_both_feet();
    let (nb, na) = (model.base_nv(), model.joint_names.len());
    let mut data = Data::new(&model);
    let mut rng = Rng::new(23);
    for trial in 0..20 {
        let (q, v) = support_state(&model, &mut rng, &feet);
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let full = humanoid_hierarchy(&model, &mut rng, &feet, false, true, 0.0);
        let mut h = Hierarchy::new(
            &model,
            full.primitives,
            vec![vec![0], vec![1]],
            full.support,
        );
        let d = 0.7;
        h.damping = d;
        let tau = h.update(&model, &data, &q, &v).clone();
        for l in 0..2 {
            assert_eq!(
                h.reports[l].rank, h.tasks[l].rows,
                "trial {trial}: level {l}"
            );
        }
        let tau_d = h.parts.column(h.parts.ncols() - 1).into_owned();
        let ddq = plant_ddq(&model, &q, &v, &tau, &feet);
        let ddq_without = plant_ddq(&model, &q, &v, &(&tau - &tau_d), &feet);
        for l in 0..2 {
            assert_close(
                &format!("trial {trial}: damping moves level {l}"),
                &common::level_acc(&h, l, &ddq),
                &common::level_acc(&h, l, &ddq_without),
                PRIORITY_TOL,
            );
        }
        let da: Vec<f64> = (0..na).map(|j| ddq[nb + j] - ddq_without[nb + j]).collect();
        let v_a = &v[nb..];
        let dissipated: f64 = tau_d.iter().zip(&da).map(|(t, a)| t * a).sum();
        let power: f64 = v_a.iter().zip(&da).map(|(x, a)| d * x * a).sum();
        let scale = common::max_abs(&da)
            * (d * common::max_abs(v_a) + common::max_abs(tau_d.as_slice()))
            * na as f64;
        assert!(
            dissipated > 1e-6 * scale,
            "trial {trial}: no damping ({dissipated:e})"
        );
        assert!(
            (power + dissipated).abs() <= 1e-9 * scale,
            "trial {trial}: d v_aᵀ Δa = {power:e}, τ_dᵀ Δa = {dissipated:e}"
        );
    }
}

/// Feasibility (Sec. 4.3): a level that is singular by construction (the tool position
/// twice, 6 rows of rank 3) is reported with its rank and eigenvalues, gives no NaN, and is
/// still decoupled in its controllable directions.
#[test]
fn singular_levels_are_reported_and_faded() {
    let model = builtin::arm7();
    let tool = model.frame_id("tool").unwrap();
    let g = Gains {
        kp: 100.0,
        kv: 20.0,
        v_max: 0.5,
    };
    let target = vec![0.5, 0.1, 0.3];
    let make = |twice: bool| {
        let p = |n: &str| {
            Primitive::new(
                &model,
                n,
                PrimitiveKind::FramePosition { frame: tool },
                g,
                target.clone(),
            )
        };
        let posture = Primitive::new(&model, "posture", PrimitiveKind::Posture, g, vec![]);
        let (prims, levels) = if twice {
            (vec![p("a"), p("b"), posture], vec![vec![0, 1], vec![2]])
        } else {
            (vec![p("a"), posture], vec![vec![0], vec![1]])
        };
        Hierarchy::new(&model, prims, levels, None)
    };
    let mut data = Data::new(&model);
    let q = vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let v = vec![0.1, -0.2, 0.3, 0.1, 0.0, -0.1, 0.2];
    dynamics::compute_all_terms(&model, &mut data, &q, &v);
    let mut twice = make(true);
    let tau2 = twice.update(&model, &data, &q, &v).clone();
    let r = &twice.reports[0];
    assert_eq!((r.rows, r.rank), (6, 3), "{r:?}");
    assert!(
        r.infeasible && r.condition.is_infinite() || r.condition > 1e12,
        "{r:?}"
    );
    assert!(r.eigenvalues[..3].iter().all(|e| e.abs() < 1e-10), "{r:?}");
    let ddq = dynamics::forward_dynamics(&model, &mut Data::new(&model), &q, &v, tau2.as_slice())
        .to_vec();
    let want = twice.tasks[0].xddot_ref.as_slice()[..3].to_vec();
    assert_close(
        "duplicated rows, controllable directions",
        &common::level_acc(&twice, 0, &ddq)[..3],
        &want,
        DECOUPLING_TOL,
    );
    let mut once = make(false);
    let tau1 = once.update(&model, &data, &q, &v).clone();
    assert_close(
        "duplicate rows add nothing",
        tau2.as_slice(),
        tau1.as_slice(),
        1e-8,
    );
}
