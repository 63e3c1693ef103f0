//! The contact step (docs/architecture.md, "Contact feasibility") on random standing states
//! and references of the humanoid, in the model's own constrained dynamics:
//! - no cone violated by today's torque: only the untwist's internal forces are added (q̈
//!   is today's and the soles' tangential forces and normal moments take less friction);
//! - internal forces used: every wrench the plant's constraint solve finds is inside its
//!   cone (checked by the closed form, not the law's rows) and q̈ is today's (so every
//!   decoupling and priority property of today holds unchanged);
//! - levels scaled: lowest first (never the base part; the parts above the first scaled one
//!   exact),
//!   every level above the scaled one still reaches exactly today's acceleration, and the
//!   wrenches are inside their cones;
//! - nothing helps: reported, the torque inside its limits, the violation least.

mod common;

use common::Rng;
use controller::control::contact::{Contact, ContactSpec, Sole, UNTWIST_ARM};
use controller::control::{Gains, Hierarchy, Primitive, PrimitiveKind, SupportSpace};
use controller::model::{builtin, contact, dynamics, kinematics, BaseKind, Data, Model};
use nalgebra::{DMatrix, DVector, Vector3};

const SPEC: ContactSpec = ContactSpec {
    mu: 0.5,
    min_normal: 20.0,
    cop_margin: 0.015,
    anchor_force: 3000.0,
    anchor_moment: 600.0,
};

fn gains(rng: &mut Rng) -> Gains {
    Gains {
        kp: 20.0 + 200.0 * rng.uniform(),
        kv: 5.0 + 20.0 * rng.uniform(),
        v_max: 0.2 + rng.uniform(),
    }
}

/// COG (3-D), right hand, posture: three levels, goals and gains from `seed`.
fn hierarchy(
    model: &Model,
    data: &Data,
    feet: &[usize],
    seed: u64,
    with_contact: bool,
) -> Hierarchy {
    let mut rng = Rng::new(seed);
    // A third of the draws ask gently (near the state), the others hard.
    let reach = [0.02, 0.3, 0.8][(seed % 3) as usize];
    let palm = kinematics::frame_placement(model, data, model.frame_id("r_palm").unwrap()).trans;
    let hand = model.frame_id("r_palm").unwrap();
    let cog = Primitive::new(
        model,
        "cog",
        PrimitiveKind::Cog { horizontal: false },
        gains(&mut rng),
        (0..3)
            .map(|i| data.com[i] + 0.1 * reach * rng.normal())
            .collect(),
    );
    let hand = Primitive::new(
        model,
        "hand",
        PrimitiveKind::FramePosition { frame: hand },
        gains(&mut rng),
        (0..3).map(|i| palm[i] + reach * rng.normal()).collect(),
    );
    let posture = Primitive::new(
        model,
        "posture",
        PrimitiveKind::Posture,
        gains(&mut rng),
        vec![],
    );
    let support = SupportSpace::new(model, feet.to_vec());
    let levels = vec![vec![0], vec![1], vec![2]];
    let mut h = Hierarchy::new(model, vec![cog, hand, posture], levels, Some(support));
    h.damping = 0.5;
    h.limit_to_efforts(model);
    if with_contact {
        let soles = soles(model, feet);
        h.contact = Some(Contact::new(model, soles, SPEC, h.parts.ncols()));
    }
    h
}

/// The stance with random joint offsets and a random velocity that keeps the supports.
fn standing_state(model: &Model, rng: &mut Rng, feet: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let mut q = builtin::humanoid_stance(model);
    let base_q = model.nq - model.joint_names.len();
    for (j, l) in model.limits.iter().enumerate() {
        let x = &mut q[base_q + j];
        *x = (*x + 0.05 * rng.normal()).clamp(l.lower + 0.05, l.upper - 0.05);
    }
    let mut data = Data::new(model);
    kinematics::joint_jacobians(model, &mut data, &q);
    let nv = model.nv;
    let mut js = DMatrix::zeros(6 * feet.len(), nv);
    for (i, &f) in feet.iter().enumerate() {
        kinematics::frame_jacobian(model, &data, f, js.view_mut((6 * i, 0), (6, nv)));
    }
    let v0 = DVector::from_vec(rng.normals(nv)) * 0.1;
    let jjt = &js * js.transpose();
    let corr = js.transpose() * jjt.cholesky().unwrap().solve(&(&js * &v0));
    (q, (v0 - corr).as_slice().to_vec())
}

/// q̈ and the contact wrenches of the rigid-contact plant under the actuated torque.
fn plant(
    model: &Model,
    q: &[f64],
    v: &[f64],
    tau_a: &[f64],
    feet: &[usize],
) -> (Vec<f64>, Vec<f64>) {
    let mut data = Data::new(model);
    let mut cd = contact::ContactData::new(model, feet.len());
    let mut tau = vec![0.0; model.nv];
    tau[model.base_nv()..].copy_from_slice(tau_a);
    contact::constrained_forward_dynamics(model, &mut data, &mut cd, q, v, &tau, feet, None)
        .unwrap();
    (
        data.ddq.as_slice().to_vec(),
        cd.wrench.as_slice()[..6 * feet.len()].to_vec(),
    )
}

/// The worst violation (N or N·m, ≤ 0 inside) of a wrench (world axes, about the sole
/// origin) against the sole's cone, by the closed form: f_z ≥ f_min, |f_t| in the pyramid,
/// the centre of pressure in the shrunk rectangle, τ_min ≤ m_z ≤ τ_max (the whole sole's).
fn cone_violation(model: &Model, data: &Data, sole: &Sole, w: &[f64]) -> f64 {
    let pose = kinematics::frame_placement(model, data, sole.frame);
    let rt = pose.rot.transpose();
    let f = rt * Vector3::new(w[0], w[1], w[2]);
    let c = Vector3::new(sole.center[0], sole.center[1], 0.0);
    let m = rt * Vector3::new(w[3], w[4], w[5]) - c.cross(&f);
    let (mu, x, y) = (
        SPEC.mu,
        sole.half[0] - SPEC.cop_margin,
        sole.half[1] - SPEC.cop_margin,
    );
    let [xf, yf] = sole.half;
    let tmin = -mu * (xf + yf) * f.z + (yf * f.x - mu * m.x).abs() + (xf * f.y - mu * m.y).abs();
    let tmax = mu * (xf + yf) * f.z - (yf * f.x + mu * m.x).abs() - (xf * f.y + mu * m.y).abs();
    [
        SPEC.min_normal - f.z,
        f.x.abs() - mu * f.z,
        f.y.abs() - mu * f.z,
        m.x.abs() - y * f.z,
        m.y.abs() - x * f.z,
        tmin - m.z,
        m.z - tmax,
    ]
    .into_iter()
    .fold(f64::NEG_INFINITY, f64::max)
}

/// What the untwist minimises besides its price: the soles' squared tangential forces and
/// normal moments per UNTWIST_ARM (sole axes, moments about the sole frames).
fn friction(model: &Model, data: &Data, soles: &[Sole], w: &[f64]) -> f64 {
    soles
        .iter()
        .enumerate()
        .map(|(s, sole)| {
            let rt = kinematics::frame_placement(model, data, sole.frame)
                .rot
                .transpose();
            let f = rt * Vector3::new(w[6 * s], w[6 * s + 1], w[6 * s + 2]);
            let m = rt * Vector3::new(w[6 * s + 3], w[6 * s + 4], w[6 * s + 5]);
            f.x * f.x + f.y * f.y + (m.z / UNTWIST_ARM).powi(2)
        })
        .sum()
}

/// The floating humanoid and its two soles' frames.
fn humanoid() -> (Model, [usize; 2]) {
    let model = builtin::humanoid(BaseKind::Floating);
    let feet = [
        model.frame_id("l_sole").unwrap(),
        model.frame_id("r_sole").unwrap(),
    ];
    (model, feet)
}

fn soles(model: &Model, feet: &[usize]) -> Vec<Sole> {
    feet.iter().map(|&f| Sole::of(model, f).unwrap()).collect()
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    let scale = common::max_abs(b).max(1.0);
    common::max_diff(a, b) <= tol * scale
}

#[test]
fn wrenches_stay_in_their_cones_and_the_hierarchy_stays_strict() {
    let (model, feet) = humanoid();
    let soles = soles(&model, &feet);
    let mut data = Data::new(&model);
    let mut rng = Rng::new(2026);
    let (mut untouched, mut internal, mut scaled, mut hopeless) = (0, 0, 0, 0);
    for trial in 0..300 {
        let (q, v) = standing_state(&model, &mut rng, &feet);
        let seed = rng.next_u64();
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let mut today = hierarchy(&model, &data, &feet, seed, false);
        let tau0 = today.update(&model, &data, &q, &v).clone();
        let mut h = hierarchy(&model, &data, &feet, seed, true);
        let tau = h.update(&model, &data, &q, &v).clone();
        let report = h.contact.as_ref().unwrap().report.clone();
        let (ddq0, w0) = plant(&model, &q, &v, tau0.as_slice(), &feet);
        let (ddq, w) = plant(&model, &q, &v, tau.as_slice(), &feet);
        let worst0 = (0..2)
            .map(|s| cone_violation(&model, &data, &soles[s], &w0[6 * s..6 * s + 6]))
            .fold(f64::NEG_INFINITY, f64::max);
        let worst = (0..2)
            .map(|s| cone_violation(&model, &data, &soles[s], &w[6 * s..6 * s + 6]))
            .fold(f64::NEG_INFINITY, f64::max);
        // The law's own report of its wrenches is the plant's.
        for (s, r) in report.soles.iter().enumerate() {
            assert!(
                close(&r.wrench, &w[6 * s..6 * s + 6], 1e-8),
                "trial {trial}: reported wrench"
            );
        }
        if report.infeasible {
            hopeless += 1;
            assert!(
                worst0 > 0.0,
                "trial {trial}: infeasible though today's torque is fine"
            );
            for (j, (t, e)) in tau.iter().zip(&h.effort).enumerate() {
                assert!(t.abs() <= e * (1.0 + 1e-12), "trial {trial}: joint {j}");
            }
            assert!(report.scale.iter().all(|s| (0.0..=1.0).contains(s)));
            continue;
        }
        assert!(
            worst <= 1e-9 * (1.0 + w.iter().fold(0.0f64, |a, x| a.max(x.abs()))),
            "trial {trial}: a wrench leaves its cone by {worst:.3e}"
        );
        for (j, (t, e)) in tau.iter().zip(&h.effort).enumerate() {
            assert!(
                t.abs() <= e * (1.0 + 1e-12),
                "trial {trial}: joint {j} over its effort: {t} vs {e}, scales {:?}",
                report.scale
            );
        }
        if worst0 <= -1e-6 && !report.internal && !report.scaled {
            // Only the untwist: the same motion, less friction taken.
            untouched += 1;
            assert!(report.untwisted, "trial {trial}: not untwisted");
            assert!(
                close(&ddq, &ddq0, 1e-9),
                "trial {trial}: the untwist moved q̈"
            );
            let (f, f0) = (
                friction(&model, &data, &soles, &w),
                friction(&model, &data, &soles, &w0),
            );
            assert!(
                f <= f0 * (1.0 + 1e-12),
                "trial {trial}: friction {f} after the untwist, {f0} before"
            );
        } else if !report.scaled {
            internal += 1;
            assert!(
                close(&ddq, &ddq0, 1e-9),
                "trial {trial}: internal forces moved q̈"
            );
            for l in 0..h.tasks.len() {
                assert!(close(
                    &common::level_acc(&h, l, &ddq),
                    &common::level_acc(&today, l, &ddq0),
                    1e-9
                ));
            }
        } else {
            scaled += 1;
            let sc = &report.scale;
            // Lowest first: the first part scaled (from the top) is a level's or the
            // damping's, never the base part, and every scale is in [0, 1].
            let k = sc.iter().position(|s| *s < 1.0).unwrap();
            assert!(k >= 1, "trial {trial}: the base part was scaled");
            assert!(
                sc.iter().all(|s| (0.0..=1.0).contains(s)),
                "trial {trial}: scales {sc:?}"
            );
            // Levels above part k (levels are parts 1..) keep today's acceleration.
            for l in 0..k - 1 {
                let (a, b) = (
                    common::level_acc(&h, l, &ddq),
                    common::level_acc(&today, l, &ddq0),
                );
                assert!(
                    close(&a, &b, 1e-8),
                    "trial {trial}: level {l} above the scaled part {k} moved"
                );
            }
        }
    }
    println!(
        "untouched {untouched}, internal forces {internal}, scaled {scaled}, infeasible {hopeless}"
    );
    assert!(
        untouched >= 10 && internal >= 10 && scaled >= 10,
        "cases not all exercised: untouched {untouched}, internal {internal}, scaled {scaled}"
    );
}

/// Cones no torque can meet (each foot must push with 100 kN): reported infeasible, the
/// torque inside its limits and the feet pushing at least as hard as under today's law
/// untwisted (the torque the QP starts from): the least violation of the binding rows,
/// f_z ≥ f_min.
#[test]
fn impossible_cones_are_reported_and_violated_least() {
    let (model, feet) = humanoid();
    let mut data = Data::new(&model);
    let mut rng = Rng::new(5);
    let (q, v) = standing_state(&model, &mut rng, &feet);
    dynamics::compute_all_terms(&model, &mut data, &q, &v);
    let soles: Vec<Sole> = feet.iter().map(|&f| Sole::of(&model, f).unwrap()).collect();
    let mut today = hierarchy(&model, &data, &feet, 1, false);
    let mut tau0 = today.update(&model, &data, &q, &v).clone();
    // The torque the QP starts from: today's, untwisted.
    let spec = ContactSpec {
        min_normal: 1e5,
        ..SPEC
    };
    let mut start = Contact::new(&model, soles.clone(), spec, today.parts.ncols());
    let scale = vec![1.0; today.parts.ncols()];
    start.begin(
        &model,
        &data,
        &scale,
        &today.effort,
        tau0.as_mut_slice(),
        true,
    );
    assert!(start.report.untwisted);
    let mut h = hierarchy(&model, &data, &feet, 1, false);
    h.contact = Some(Contact::new(&model, soles, spec, h.parts.ncols()));
    let tau = h.update(&model, &data, &q, &v).clone();
    let report = &h.contact.as_ref().unwrap().report;
    assert!(report.infeasible && report.scaled, "{report:?}");
    for (t, e) in tau.iter().zip(&h.effort) {
        assert!(t.abs() <= e * (1.0 + 1e-12));
    }
    let (_, w0) = plant(&model, &q, &v, tau0.as_slice(), &feet);
    let (_, w) = plant(&model, &q, &v, tau.as_slice(), &feet);
    let least = |w: &[f64]| w[2].min(w[8]);
    assert!(
        least(&w) >= least(&w0) - 1e-6,
        "normal forces {} < today's {}",
        least(&w),
        least(&w0)
    );
}

/// The motion split the second lever scales: the holding part (column 0) accelerates no
/// level (ẍ_k = 0 for every full-rank level), each level's motion part adds its own
/// reference on top of what the levels above leave, and Σ parts is the torque.
#[test]
fn the_holding_part_accelerates_no_level() {
    let (model, feet) = humanoid();
    let mut data = Data::new(&model);
    let mut rng = Rng::new(77);
    for _ in 0..50 {
        let (q, v) = standing_state(&model, &mut rng, &feet);
        let seed = rng.next_u64();
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let mut h = hierarchy(&model, &data, &feet, seed, false);
        h.update(&model, &data, &q, &v);
        // The unsaturated torque.
        let tau: DVector<f64> = h.parts.column_sum();
        h.split_motion(&model, &data);
        let sum: DVector<f64> = h.parts.column_sum();
        assert!(close(sum.as_slice(), tau.as_slice(), 1e-10));
        let hold = h.parts.column(0).clone_owned();
        let (ddq, _) = plant(&model, &q, &v, hold.as_slice(), &feet);
        for l in 0..2 {
            if h.reports[l].rank == h.tasks[l].rows {
                let acc = common::level_acc(&h, l, &ddq);
                assert!(common::max_abs(&acc) < 1e-8, "level {l}: {acc:?}");
            }
        }
        let (ddq_all, _) = plant(&model, &q, &v, tau.as_slice(), &feet);
        // The top level's motion part alone (with the holding part) gives its full ẍ.
        let top: DVector<f64> = &hold + h.parts.column(1);
        let (ddq_top, _) = plant(&model, &q, &v, top.as_slice(), &feet);
        assert!(close(
            &common::level_acc(&h, 0, &ddq_top),
            &common::level_acc(&h, 0, &ddq_all),
            1e-8
        ));
    }
}

/// A support marked out of contact: its planned wrench is held at zero (±1 N, N·m) in the
/// plant's own solve whenever the step finds it feasible, and the case is reported
/// otherwise; the other foot stays inside its cone.
#[test]
fn a_lost_support_carries_no_wrench() {
    let (model, feet) = humanoid();
    let soles = soles(&model, &feet);
    let mut data = Data::new(&model);
    let mut rng = Rng::new(31);
    let (mut held, mut reported) = (0, 0);
    for _ in 0..60 {
        let (q, v) = standing_state(&model, &mut rng, &feet);
        let seed = rng.next_u64();
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let mut h = hierarchy(&model, &data, &feet, seed, true);
        h.contact.as_mut().unwrap().set_lost(1, true);
        let tau = h.update(&model, &data, &q, &v).clone();
        let report = h.contact.as_ref().unwrap().report.clone();
        let (_, w) = plant(&model, &q, &v, tau.as_slice(), &feet);
        if report.infeasible {
            reported += 1;
            continue;
        }
        held += 1;
        assert!(
            w[6..12].iter().all(|x| x.abs() <= 1.0 + 1e-6),
            "lost foot wrench {:?}",
            &w[6..12]
        );
        let left = cone_violation(&model, &data, &soles[0], &w[..6]);
        assert!(left <= 1e-6, "left foot outside its cone by {left}");
    }
    println!("held {held}, reported infeasible {reported}");
    assert!(held > 0, "no case where the lost foot could be unloaded");
}

/// A sole turned on the floor since it was set down (its hip yawed, as creep does) is
/// pushed back by internal forces alone: against a law anchored where the soles are now,
/// its normal moment moves towards k_m θ (the floor's friction opposes the sole's turn
/// back), the untwist's measure from the anchors' aim is smaller, and q̈ is the same.
#[test]
fn a_sole_that_crept_is_pushed_back_by_internal_forces() {
    let (model, feet) = humanoid();
    let soles = soles(&model, &feet);
    let mut data = Data::new(&model);
    let mut rng = Rng::new(2027);
    let yaw = model.nq - model.joint_names.len()
        + model
            .joint_names
            .iter()
            .position(|n| n == "l_hip_yaw")
            .unwrap();
    let mut compared = 0;
    for trial in 0..150 {
        let (q0, v) = standing_state(&model, &mut rng, &feet);
        let seed = rng.next_u64() / 3 * 3; // gentle goals: the cones seldom bind
        let turn = 0.04 * (2.0 * rng.uniform() - 1.0);
        let mut q = q0.clone();
        q[yaw] += turn;
        // Set down at q0 (the anchors of a law that ran there), now at q.
        dynamics::compute_all_terms(&model, &mut data, &q0, &v);
        let mut there = hierarchy(&model, &data, &feet, seed, true);
        there.update(&model, &data, &q0, &v);
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let mut anchored = hierarchy(&model, &data, &feet, seed, true);
        anchored.contact.as_mut().unwrap().anchors = there.contact.unwrap().anchors;
        let tau = anchored.update(&model, &data, &q, &v).clone();
        let mut fresh = hierarchy(&model, &data, &feet, seed, true);
        let tau_fresh = fresh.update(&model, &data, &q, &v).clone();
        let (c, c_fresh) = (
            anchored.contact.as_ref().unwrap(),
            fresh.contact.as_ref().unwrap(),
        );
        let (r, r_fresh) = (&c.report, &c_fresh.report);
        assert!(
            r.untwisted && r_fresh.untwisted,
            "trial {trial}: no untwist"
        );
        if r.internal || r.scaled || r_fresh.internal || r_fresh.scaled {
            continue; // a cone or limit binds: the QP moves both
        }
        compared += 1;
        let aim = c.anchors.wrench().to_vec();
        let (ddq, w) = plant(&model, &q, &v, tau.as_slice(), &feet);
        let (ddq_fresh, w_fresh) = plant(&model, &q, &v, tau_fresh.as_slice(), &feet);
        assert!(close(&ddq, &ddq_fresh, 1e-7), "trial {trial}: q̈ moved");
        let off = |w: &[f64]| w.iter().zip(&aim).map(|(a, b)| a - b).collect::<Vec<_>>();
        let (d, d_fresh) = (
            friction(&model, &data, &soles, &off(&w)),
            friction(&model, &data, &soles, &off(&w_fresh)),
        );
        assert!(
            d < d_fresh,
            "trial {trial}: measure from the aim {d} ≥ {d_fresh}"
        );
        // The left sole turned by θ about its normal n: its moment moves towards k_m θ.
        let n = kinematics::frame_placement(&model, &data, feet[0])
            .rot
            .column(2)
            .into_owned();
        let theta = n.dot(&Vector3::new(aim[3], aim[4], aim[5])) / SPEC.anchor_moment;
        let moved = n.dot(&Vector3::new(
            w[3] - w_fresh[3],
            w[4] - w_fresh[4],
            w[5] - w_fresh[5],
        ));
        assert!(
            theta.abs() > 0.5 * turn.abs() && moved * theta > 0.0,
            "trial {trial}: turned {theta:.4} rad, moment moved {moved:.3} N·m"
        );
        assert!(
            moved.abs() > 0.2 * SPEC.anchor_moment * theta.abs(),
            "trial {trial}: {moved:.3} N·m of k_m θ = {:.3}",
            SPEC.anchor_moment * theta
        );
    }
    println!("compared {compared} of 150");
    assert!(compared >= 30, "only {compared} untouched cases");
}
