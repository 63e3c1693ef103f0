//! Continuity of the law in the state (issue 22) and what the fading joint limits keep:
//! - sweep the state along a path, the rest fixed, and take the largest torque change
//!   between neighbouring samples at step h and h/4: a continuous (Lipschitz) law shrinks it
//!   about 4×, a switch does not shrink it;
//! - a joint limit fading in blends the hierarchy without its row and the one with it by
//!   its activation (the continuous inverse), and the levels above it stay exact.

mod common;

use controller::control::behavior::{Behavior, PaperOrder};
use controller::control::spec::paper_sec5;
use controller::control::{Gains, Hierarchy, Primitive, PrimitiveKind};
use controller::model::{builtin, dynamics, BaseKind, Data, Model};

/// Largest |Δτ| between neighbouring samples of `path` on [0, 1] at step `h`, and where.
fn worst_step(
    model: &Model,
    hier: &mut Hierarchy,
    path: &dyn Fn(f64) -> (Vec<f64>, Vec<f64>),
    h: f64,
) -> (f64, f64) {
    let mut data = Data::new(model);
    let n = (1.0 / h).round() as usize;
    let mut prev: Option<Vec<f64>> = None;
    let (mut worst, mut at) = (0.0f64, 0.0);
    for k in 0..=n {
        let s = k as f64 / n as f64;
        let (q, v) = path(s);
        dynamics::compute_all_terms(model, &mut data, &q, &v);
        let tau = hier.update(model, &data, &q, &v).as_slice().to_vec();
        if let Some(p) = &prev {
            let d = common::max_diff(&tau, p);
            if d > worst {
                (worst, at) = (d, s);
            }
        }
        prev = Some(tau);
    }
    (worst, at)
}

/// The step shrinks with h as a Lipschitz function's does (≈ 4× for h/4).
fn assert_lipschitz(what: &str, coarse: f64, fine: f64) {
    assert!(
        fine < 0.3 * coarse || coarse < 1e-6,
        "{what}: max step {coarse} at h, {fine} at h/4"
    );
}

/// Through the buffer of a joint limit: from inside the zone (activation 0.12 rad in the
/// paper's files) across the buffer (0.2 rad) to beyond it, for joints of the arm, the
/// torso and the leg, both hierarchies, with and without contact cones.
#[test]
fn joint_limits_engage_continuously() {
    let model = builtin::humanoid(BaseKind::Floating);
    let base_q = model.nq - model.joint_names.len();
    for name in ["r_elbow", "torso_pitch", "r_knee", "r_shoulder_pitch"] {
        let j = model.joint_names.iter().position(|n| n == name).unwrap();
        let lower = model.limits[j].lower;
        let path = |s: f64| {
            let mut q = builtin::humanoid_stance(&model);
            q[base_q + j] = lower + 0.10 + 0.24 * s;
            (q, vec![0.0; model.nv])
        };
        for order in [PaperOrder::CogFirst, PaperOrder::Shared] {
            for cones in [false, true] {
                let mut behavior = paper_sec5(&model, order).unwrap();
                if !cones {
                    behavior.hierarchy.contact = None;
                }
                let hier = &mut behavior.hierarchy;
                hier.limit_to_efforts(&model);
                // Steps of 0.6 and 0.15 mrad: coarser, the torso's bend near 0.15 rad (with
                // the bounded hand reference, cones on) still shows as curvature (1.49 →
                // 0.52 N·m at 2.4 / 0.6 mrad, then 0.131 → 0.033: Lipschitz).
                let (coarse, _) = worst_step(&model, hier, &path, 2.5e-3);
                let (fine, at) = worst_step(&model, hier, &path, 6.25e-4);
                println!(
                    "{name} {order:?} cones {cones}: {coarse:.4} -> {fine:.4} N·m (at {:.4} rad)",
                    0.10 + 0.24 * at
                );
                assert_lipschitz(&format!("{name} {order:?} cones {cones}"), coarse, fine);
            }
        }
    }
}

/// Towards and through the rank-5 pose of a 6-D tool task on the 7-DOF arm (the level's
/// smallest row-scaled eigenvalue falls from 4e-2 through the fade band of Eq. 23 to 2e-5 and
/// back). The fade's gain w/σ is steep near the band's top (1/σ = 100 there): the steps are
/// taken fine enough to resolve it (the largest change sits within 1 mrad of σ = hi).
#[test]
fn a_singular_six_d_task_is_crossed_continuously() {
    let model = builtin::arm7();
    let tool = model.frame_id("tool").unwrap();
    let g = Gains {
        kp: 100.0,
        kv: 20.0,
        v_max: 0.5,
    };
    let mut rot = vec![0.0; 9];
    for k in 0..3 {
        rot[4 * k] = 1.0;
    }
    let prims = vec![
        Primitive::new(
            &model,
            "pos",
            PrimitiveKind::FramePosition { frame: tool },
            g,
            vec![0.5, 0.1, 0.3],
        ),
        Primitive::new(
            &model,
            "rot",
            PrimitiveKind::FrameOrientation { frame: tool },
            g,
            rot,
        ),
        Primitive::new(&model, "posture", PrimitiveKind::Posture, g, vec![]),
    ];
    let mut hier = Hierarchy::new(&model, prims, vec![vec![0, 1], vec![2]], None);
    let path = |s: f64| {
        let q = vec![0.0, 0.0, 0.0, -1.5, 0.0, -0.1 - 0.3 * s, 0.0];
        (q, vec![0.1, -0.1, 0.05, 0.1, 0.0, 0.0, 0.1])
    };
    let mut data = Data::new(&model);
    let (q, v) = path(0.3);
    dynamics::compute_all_terms(&model, &mut data, &q, &v);
    hier.update(&model, &data, &q, &v);
    assert!(
        hier.reports[0].eigenvalues[0] < 1e-4,
        "{:?}",
        hier.reports[0]
    );
    let (coarse, at) = worst_step(&model, &mut hier, &path, 1.0 / 1200.0);
    let (fine, _) = worst_step(&model, &mut hier, &path, 1.0 / 4800.0);
    println!(
        "6-D task: {coarse:.4} -> {fine:.4} N·m at q6 = {:.4}",
        -0.1 - 0.3 * at
    );
    assert_lipschitz("6-D task through its singularity", coarse, fine);
    // The posture below sees the fading direction whole or not at all (the hand-over
    // blend): with it scaled by √(1 − w) instead, the step here was 5.7 N·m.
    assert!(coarse < 1.0, "6-D task: {coarse} N·m per step");
}

/// Joint limits | tool position | posture on the arm, as a behavior file.
fn arm_behavior(model: &Model, activation: f64, buffer: f64, above: bool) -> Behavior {
    let jlc = format!(
        "[[level]]\n[[level.primitive]]\nname = \"jlc\"\nkind = \"joint_limits\"\n\
         activation = {activation}\nbuffer = {buffer}\nkp = 400.0\nkv = 40.0\nv_max = 1.0\n"
    );
    let tool = "[[level]]\n[[level.primitive]]\nname = \"tool\"\nkind = \"frame_position\"\n\
                frame = \"tool\"\ngoal = [0.3, 0.4, 0.5]\nkp = 100.0\nkv = 20.0\nv_max = 0.5\n";
    let posture = "[[level]]\n[[level.primitive]]\nname = \"posture\"\nkind = \"posture\"\n\
                   kp = 20.0\nkv = 10.0\nv_max = 0.5\n";
    let levels = if above {
        format!("{tool}{jlc}{posture}")
    } else {
        format!("{jlc}{tool}{posture}")
    };
    let text = format!("name = \"arm\"\ndamping = 1.0\n{levels}");
    Behavior::from_toml_str(model, &text, "arm").unwrap()
}

fn torque(model: &Model, b: &mut Behavior, q: &[f64], v: &[f64]) -> Vec<f64> {
    let mut data = Data::new(model);
    dynamics::compute_all_terms(model, &mut data, q, v);
    b.hierarchy.update(model, &data, q, v).as_slice().to_vec()
}

/// One joint 0.13 rad from its limit (activation 0.12, buffer 0.06: engaged by
/// h = smoothstep(5/6), pushed towards 0.14): the torque is (1 − h) τ(without the row) +
/// h τ(with it, the same reference).
#[test]
fn a_fading_row_blends_the_hierarchies_without_and_with_it() {
    let model = builtin::arm7();
    let mut rng = common::Rng::new(7);
    for trial in 0..20 {
        let j = trial % 7;
        let l = model.limits[j];
        let mut q = Primitive::mid_range(&model);
        for (x, l) in q.iter_mut().zip(&model.limits) {
            *x += 0.2 * (l.upper - l.lower) * (rng.uniform() - 0.5);
        }
        let d = 0.13;
        q[j] = if trial % 2 == 0 {
            l.lower + d
        } else {
            l.upper - d
        };
        let v: Vec<f64> = rng.normals(7).iter().map(|x| 0.3 * x).collect();
        let blended = torque(&model, &mut arm_behavior(&model, 0.12, 0.06, false), &q, &v);
        let mut without = arm_behavior(&model, 0.12, 0.06, false);
        without.hierarchy.primitives[0].enabled = false;
        let without = torque(&model, &mut without, &q, &v);
        // Engaged in full, the same goal (activation + buffer / 3 = 0.14 rad from the limit).
        let with = torque(
            &model,
            &mut arm_behavior(&model, 0.135, 0.015, false),
            &q,
            &v,
        );
        let t: f64 = 5.0 / 6.0;
        let h = t * t * (3.0 - 2.0 * t);
        let want: Vec<f64> = (0..7)
            .map(|i| (1.0 - h) * without[i] + h * with[i])
            .collect();
        let scale = 1.0 + common::max_abs(&want);
        assert!(
            common::max_diff(&blended, &want) < 1e-9 * scale,
            "trial {trial}: {blended:?} vs {want:?}"
        );
        assert!(
            common::max_diff(&with, &without) > 1e-3,
            "trial {trial}: the row did nothing"
        );
    }
}

/// Tool above the joint limits: with rows fading in and engaged, the tool still reaches its
/// ẍ_ref exactly and every engaged joint limit row its own, in the arm's dynamics.
#[test]
fn levels_above_and_engaged_rows_stay_exact_while_rows_fade() {
    let model = builtin::arm7();
    let mut rng = common::Rng::new(11);
    for trial in 0..20 {
        let mut q = Primitive::mid_range(&model);
        for (x, l) in q.iter_mut().zip(&model.limits) {
            *x += 0.2 * (l.upper - l.lower) * (rng.uniform() - 0.5);
        }
        // One joint engaged (0.08 rad from a limit), two fading (0.14, 0.165).
        let joints = [trial % 7, (trial + 2) % 7, (trial + 4) % 7];
        for (&j, d) in joints.iter().zip([0.08, 0.14, 0.165]) {
            let l = model.limits[j];
            q[j] = if rng.uniform() < 0.5 {
                l.lower + d
            } else {
                l.upper - d
            };
        }
        let v: Vec<f64> = rng.normals(7).iter().map(|x| 0.3 * x).collect();
        let mut b = arm_behavior(&model, 0.12, 0.06, true);
        let tau = torque(&model, &mut b, &q, &v);
        let ddq = dynamics::forward_dynamics(&model, &mut Data::new(&model), &q, &v, &tau).to_vec();
        let h = &b.hierarchy;
        let tool = common::level_acc(h, 0, &ddq);
        let want = &h.tasks[0].xddot_ref.as_slice()[..3];
        assert!(
            common::max_diff(&tool, want) < 1e-8 * (1.0 + common::max_abs(want)),
            "trial {trial}: tool {tool:?} vs {want:?}"
        );
        let jlc = &h.tasks[1];
        assert_eq!(jlc.rows, 3, "trial {trial}");
        let acc = common::level_acc(h, 1, &ddq);
        let engaged: Vec<usize> = (0..3).filter(|&r| jlc.activation[r] >= 1.0).collect();
        assert_eq!(engaged.len(), 1, "trial {trial}");
        for r in engaged {
            let want = jlc.xddot_ref[r];
            assert!(
                (acc[r] - want).abs() < 1e-8 * (1.0 + want.abs()),
                "trial {trial}: engaged row {r}: {} vs {want}",
                acc[r]
            );
        }
    }
}

/// Through the contact step's regimes on the humanoid, both hierarchies: the joints' speeds
/// grow along a fixed direction (0 → 2.4 rad/s at most), and the posture's damping, the
/// velocity terms and the joint-limit rows engaging by their lead (`lead`) push the wrenches
/// out of their cones: inside them, then internal forces, then the lowest parts scaled. The
/// internal forces and the scales are one QP (each scale at its price): no switch between
/// problems for the torque to jump at. Three directions: seed 22's, and seeds 2 and 12,
/// where before the step priced the torque it adds the cheapest part, its motion a weak
/// lever on the binding rows, was swung whole (5.5 and 12.9 N·m steps that did not shrink;
/// docs/continuity.md, "Weak levers"). (Faster, from about 2.46 rad/s, the limit rows'
/// braking leaves no feasible wrench: reported infeasible, outside what this test covers.)
#[test]
fn the_contact_step_is_continuous_through_its_levers() {
    let model = builtin::humanoid(BaseKind::Floating);
    let base = model.base_nv();
    let stance = builtin::humanoid_stance(&model);
    for seed in [22, 2, 12] {
        let mut rng = common::Rng::new(seed);
        let mut dir: Vec<f64> = (0..model.nv)
            .map(|i| if i < base { 0.0 } else { rng.normal() })
            .collect();
        let big = common::max_abs(&dir);
        dir.iter_mut().for_each(|x| *x *= 2.4 / big);
        let path = |s: f64| {
            (
                stance.clone(),
                dir.iter().map(|d| d * s).collect::<Vec<f64>>(),
            )
        };
        for order in [PaperOrder::CogFirst, PaperOrder::Shared] {
            let mut behavior = paper_sec5(&model, order).unwrap();
            let hier = &mut behavior.hierarchy;
            hier.limit_to_efforts(&model);
            // Which regimes the path passes through.
            let (mut inside, mut internal, mut scaled) = (false, false, false);
            let mut data = Data::new(&model);
            for k in 0..=400 {
                let (q, v) = path(k as f64 / 400.0);
                dynamics::compute_all_terms(&model, &mut data, &q, &v);
                hier.update(&model, &data, &q, &v);
                let r = &hier.contact.as_ref().unwrap().report;
                assert!(
                    !r.infeasible,
                    "seed {seed} {order:?}: infeasible at s = {}",
                    k as f64 / 400.0
                );
                inside |= !r.internal && !r.scaled;
                internal |= r.internal && !r.scaled;
                scaled |= r.scaled;
            }
            assert!(
                inside && internal && scaled,
                "seed {seed} {order:?}: regimes inside {inside}, internal {internal}, scaled {scaled}"
            );
            let (coarse, at) = worst_step(&model, hier, &path, 1.0 / 2000.0);
            let (fine, _) = worst_step(&model, hier, &path, 1.0 / 8000.0);
            println!(
                "contact step, seed {seed} {order:?}: {coarse:.4} -> {fine:.4} N·m at s = {at:.4}"
            );
            assert_lipschitz(
                &format!("contact step, seed {seed} {order:?}"),
                coarse,
                fine,
            );
        }
    }
}

/// The contact step's steepest sampled case (docs/continuity.md, "Weak levers"): seed 6's
/// direction, COG first, near s = 0.924, where 11 rows are active on the QP's 11 unknowns
/// (two joints at their effort, seven cone rows, a scale bound) 2–3 % short of where no
/// wrench is feasible. At the other test's steps (1/2000 → 1/8000 of the path) it does not
/// shrink (6.60 → 6.12 N·m): the vertex moves within less than those steps. Resolved
/// (1/32000 → 1/128000, on s ∈ [0.90, 0.95]: 1.68 → 0.42 N·m) it does, as a Lipschitz
/// map's: continuous, and steep (≈ 2·10⁴ N·m per rad/s of joint speed there).
#[test]
fn the_contact_step_is_lipschitz_at_a_vertex_near_infeasibility() {
    let model = builtin::humanoid(BaseKind::Floating);
    let base = model.base_nv();
    let stance = builtin::humanoid_stance(&model);
    let mut rng = common::Rng::new(6);
    let mut dir: Vec<f64> = (0..model.nv)
        .map(|i| if i < base { 0.0 } else { rng.normal() })
        .collect();
    let big = common::max_abs(&dir);
    dir.iter_mut().for_each(|x| *x *= 2.4 / big);
    let (from, span) = (0.90, 0.05);
    let path = |t: f64| {
        let s = from + span * t;
        (
            stance.clone(),
            dir.iter().map(|d| d * s).collect::<Vec<f64>>(),
        )
    };
    let mut behavior = paper_sec5(&model, PaperOrder::CogFirst).unwrap();
    let hier = &mut behavior.hierarchy;
    hier.limit_to_efforts(&model);
    // Steps of 1/32000 and 1/128000 of the whole path.
    let (coarse, at) = worst_step(&model, hier, &path, 1.0 / 1600.0);
    let (fine, _) = worst_step(&model, hier, &path, 1.0 / 6400.0);
    let dv = 2.4 * span / 6400.0;
    println!(
        "contact step at the vertex: {coarse:.4} -> {fine:.4} N·m at s = {:.4} \
         ({:.1e} N·m per rad/s)",
        from + span * at,
        fine / dv
    );
    assert_lipschitz("contact step at the vertex", coarse, fine);
}

/// Two states one cycle apart of a MuJoCo tour (seed 23's goals every 1 s, Eq. 31, at
/// 25.103 s, the hand's goal (0.98, 0.20, 0.69); docs/continuity.md, "Which pairs are
/// dependent"): sixteen rows fade, the two hip rolls (dependent through the feet's closed
/// chain) are within a near tie, and the neck pitch's key passes between them. Their
/// blend must not end when they stop being neighbours (it did: 11 N·m in that cycle).
#[test]
fn a_row_between_a_dependent_pair_keeps_their_blend() {
    #[rustfmt::skip]
    let (q0, q1, v0, v1): ([f64; 31], [f64; 31], [f64; 30], [f64; 30]) = (
        [-0.11884204384589818, 0.005521118037139547, 0.8301161250885241, 0.020437373342072105,
         0.30248137716421736, -0.06976100605065123, 0.9503792570729417, -0.3998717520522676,
         0.3573440623022033, 0.7970897247517252, 0.37968826413671236, 0.1441308854719133,
         -0.07672129814910253, 0.381877022451853, -0.3568700303407908, 0.8315239784069905,
         0.23394897326656133, -0.02728574699726272, 0.08963877672754929, 0.3561163810647009,
         -0.02056865995882909, -0.7478244071389333, 0.679726204317504, 0.012056567948668512,
         0.24946486621563985, -0.32101553732877003, 0.05583095960966829, 1.0126746592334814,
         1.6704977602703395, -0.7337090023226631, -0.2578794533683363],
        [-0.11884597633317207, 0.0055457089316436605, 0.830118571467917, 0.02047124950332803,
         0.3025599780882389, -0.06977734919448314, 0.9503523079060778, -0.399936348418755,
         0.35742632480647857, 0.7972270925207511, 0.3796578326386684, 0.144110603094193,
         -0.07672741570177928, 0.38187600391698634, -0.35706888189158575, 0.8316262832137575,
         0.23389124775988165, -0.027306303472881804, 0.08971090263018945, 0.35606073290972257,
         -0.020557609715611484, -0.7481560568517103, 0.6790465332808681, 0.010574505472320906,
         0.24937236453654574, -0.32239562364852464, 0.055722875919610754, 1.0126842616493974,
         1.670514846298681, -0.7335943317844908, -0.2579341939887104],
        [-0.007653443563458652, 0.023934910019939488, -0.0021297096830876533, 0.0662290702927576,
         0.16951681461137189, -0.017797880338670163, -0.06169539019898952, 0.07824300559932836,
         0.13566907211875426, -0.03692534316173061, -0.023670277026030598, -0.004253470263462855,
         0.0005183427811749921, -0.20156572341304688, 0.10149775778211596, -0.056813847258153125,
         -0.02041331694227154, 0.07202679240112864, -0.054770606780648934, 0.011209926935455581,
         -0.3379566046619464, -0.6662487991211403, -1.4516062414595352, -0.09071922997219402,
         -1.3766708298307022, -0.10748157917866516, 0.009688285344422301, 0.01702078267586224,
         0.11468244630358404, -0.05406871458165339],
        [-0.007544833704785859, 0.023752452163407045, -0.0022489600703237637, 0.0644123766264218,
         0.1697630663184717, -0.017543348835101596, -0.06459636648742938, 0.08226250427530284,
         0.13736776902588715, -0.030431498043916514, -0.020282377720304057, -0.006117552676751967,
         -0.0010185348666456977, -0.19885155079497538, 0.10230480676702741, -0.05772550667967654,
         -0.02055647561908499, 0.07212590264016291, -0.05564815497833092, 0.011050243217605792,
         -0.3316497127769733, -0.679671036635932, -1.482062476347606, -0.09250167909410262,
         -1.3800863197546172, -0.10808369005753611, 0.009602415915981106, 0.017086028341468582,
         0.11467053817222846, -0.054740620374138876],
    );
    let model = builtin::humanoid(BaseKind::Floating);
    let lerp = |a: &[f64], b: &[f64], s: f64| -> Vec<f64> {
        a.iter().zip(b).map(|(a, b)| a + s * (b - a)).collect()
    };
    let path = |s: f64| {
        let mut q = lerp(&q0, &q1, s);
        let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        q[3..7].iter_mut().for_each(|x| *x /= n);
        (q, lerp(&v0, &v1, s))
    };
    let mut behavior = paper_sec5(&model, PaperOrder::CogFirst).unwrap();
    let hier = &mut behavior.hierarchy;
    hier.limit_to_efforts(&model);
    let hand = hier.find("hand").unwrap();
    hier.primitives[hand]
        .goal
        .copy_from_slice(&[0.98, 0.20, 0.69]);
    // The path crosses a near tie that is blended.
    let mut data = Data::new(&model);
    let blended = (0..=50).any(|k| {
        let (q, v) = path(k as f64 / 50.0);
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        hier.update(&model, &data, &q, &v);
        hier.reports[0].ties > 0
    });
    assert!(blended, "no near tie blended on the path");
    let (coarse, at) = worst_step(&model, hier, &path, 1.0 / 50.0);
    let (fine, _) = worst_step(&model, hier, &path, 1.0 / 200.0);
    println!("a tour's dependent pair: {coarse:.4} -> {fine:.4} N·m at s = {at:.3}");
    assert_lipschitz("a tour's dependent pair", coarse, fine);
}

/// The right shoulder at gimbal lock (roll near −π/2: pitch and yaw axes in line, their
/// self-motion moving only the 0.1 kg link between them), pitch and yaw inside their zones
/// and the arm turning towards both limits, elbow and torso as where a ten-minute tour on
/// the creeping floor walked into both stops. Scaled by Λ⁻¹_jj, which that light
/// self-motion makes huge, the second row looked dependent on the first (row-scaled
/// eigenvalue 0.0025, weight 0.07: rank 8 of 9); every limit row must be held in full.
#[test]
fn a_shoulder_at_gimbal_lock_keeps_both_limit_rows() {
    let model = builtin::humanoid(BaseKind::Floating);
    let (base_q, base_v) = (model.nq - model.joint_names.len(), model.base_nv());
    let joint = |n: &str| model.joint_names.iter().position(|x| x == n).unwrap();
    let mut q = builtin::humanoid_stance(&model);
    let mut v = vec![0.0; model.nv];
    let (pitch, roll, yaw) = (
        joint("r_shoulder_pitch"),
        joint("r_shoulder_roll"),
        joint("r_shoulder_yaw"),
    );
    q[base_q + pitch] = model.limits[pitch].lower + 0.03;
    q[base_q + roll] = -1.54;
    q[base_q + yaw] = model.limits[yaw].upper - 0.03;
    for (n, x) in [
        ("r_elbow", 1.674),
        ("torso_pitch", 0.416),
        ("torso_yaw", -0.368),
    ] {
        q[base_q + joint(n)] = x;
    }
    v[base_v + pitch] = -0.28;
    v[base_v + yaw] = 0.28;
    let mut data = Data::new(&model);
    dynamics::compute_all_terms(&model, &mut data, &q, &v);
    for order in [PaperOrder::CogFirst, PaperOrder::Shared] {
        let mut behavior = paper_sec5(&model, order).unwrap();
        let hier = &mut behavior.hierarchy;
        hier.update(&model, &data, &q, &v);
        let jlc = &hier.reports[0];
        assert!(jlc.rows >= 2, "{order:?}: {} limit rows", jlc.rows);
        assert_eq!(jlc.rank, jlc.rows, "{order:?}: a limit row faded");
    }
}

/// `release` (the paper files: 0.1 s): a limit row engaged by its joint's speed hands the
/// motion back to the levels below over that time when the joint brakes, not in the cycles
/// the braking takes. The torso's yaw from 0.8 of its velocity limit (its row fully engaged)
/// down to 0.6 in 10 cycles of 1 ms (the state's engagement 1 → 0 with it): the largest
/// torque change a cycle, the law as a function of the state against the law with its
/// period, both hierarchies (3.41 → 0.29 N·m: the row released 0.01 a cycle, ≈ 0.23 N·m).
#[test]
fn a_braking_joint_releases_its_limit_row_gently() {
    let model = builtin::humanoid(BaseKind::Floating);
    let base_v = model.base_nv();
    let joint = model.joint_index("torso_yaw").unwrap();
    let vmax = model.limits[joint].velocity;
    let q = builtin::humanoid_stance(&model);
    let mut data = Data::new(&model);
    for order in [PaperOrder::CogFirst, PaperOrder::Shared] {
        let mut worst = [0.0f64; 2];
        for (with_period, worst) in [false, true].into_iter().zip(worst.iter_mut()) {
            let mut behavior = paper_sec5(&model, order).unwrap();
            let hier = &mut behavior.hierarchy;
            hier.limit_to_efforts(&model);
            if with_period {
                hier.set_period(1e-3);
            }
            let mut prev: Option<Vec<f64>> = None;
            for k in 0..150 {
                let mut v = vec![0.0; model.nv];
                v[base_v + joint] = (0.8 - 0.02 * k as f64).max(0.6) * vmax;
                dynamics::compute_all_terms(&model, &mut data, &q, &v);
                let tau = hier.update(&model, &data, &q, &v).as_slice().to_vec();
                if let Some(p) = &prev {
                    *worst = worst.max(common::max_diff(&tau, p));
                }
                prev = Some(tau);
            }
            let jlc = hier
                .primitives
                .iter()
                .find(|p| matches!(p.kind, PrimitiveKind::JointLimits { .. }))
                .unwrap();
            assert!(
                !jlc.active(joint),
                "{order:?}: still engaged after 150 cycles"
            );
        }
        println!(
            "{order:?}: largest step {:.3} -> {:.3} N·m",
            worst[0], worst[1]
        );
        assert!(
            worst[1] < 0.3 * worst[0],
            "{order:?}: {} with its release, {} without",
            worst[1],
            worst[0]
        );
    }
}
