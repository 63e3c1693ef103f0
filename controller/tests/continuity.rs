//! Continuity of the law in the state (issue: continuous torques). Sweep one joint across
//! the edge of its joint-limit zone, the rest of the state fixed, and take the largest
//! torque change between neighbouring samples at step h and h/4: a continuous (Lipschitz)
//! law shrinks it about 4×, a row switched on at once does not shrink it at all.

mod common;

use controller::control::behavior::{paper_sec5, PaperOrder};
use controller::model::{builtin, dynamics, BaseKind, Data, Model};

/// Largest |Δτ| between samples `h` apart on q_j ∈ [a, b], with and without contact cones.
fn sweep(
    model: &Model,
    order: PaperOrder,
    cones: bool,
    joint: usize,
    a: f64,
    b: f64,
    h: f64,
) -> f64 {
    let mut behavior = paper_sec5(model, order).unwrap();
    if !cones {
        behavior.hierarchy.contact = None;
    }
    let hier = &mut behavior.hierarchy;
    hier.limit_to_efforts(model);
    let mut data = Data::new(model);
    let mut q = builtin::humanoid_stance(model);
    let v = vec![0.0; model.nv];
    let base_q = model.nq - model.joint_names.len();
    let n = ((b - a) / h).round() as usize;
    let mut prev: Option<Vec<f64>> = None;
    let mut worst = 0.0f64;
    for k in 0..=n {
        q[base_q + joint] = a + k as f64 * h;
        dynamics::compute_all_terms(model, &mut data, &q, &v);
        let tau = hier.update(model, &data, &q, &v).as_slice().to_vec();
        if let Some(p) = &prev {
            worst = worst.max(common::max_diff(&tau, p));
        }
        prev = Some(tau);
    }
    worst
}

#[test]
fn joint_limit_engagement_is_continuous() {
    let model = builtin::humanoid(BaseKind::Floating);
    for name in ["r_elbow", "torso_pitch", "r_knee"] {
        let j = model.joint_names.iter().position(|n| n == name).unwrap();
        let l = model.limits[j];
        // Across the lower zone's edge (activation 0.12 rad in the paper's files).
        let edge = l.lower + 0.12;
        let (a, b) = (edge - 0.02, edge + 0.02);
        for order in [PaperOrder::CogFirst, PaperOrder::Shared] {
            for cones in [false, true] {
                let coarse = sweep(&model, order, cones, j, a, b, 1e-3);
                let fine = sweep(&model, order, cones, j, a, b, 2.5e-4);
                println!("{name} {order:?} cones {cones}: {coarse:.4} -> {fine:.4} N·m");
                assert!(
                    fine < 0.4 * coarse || coarse < 1e-6,
                    "{name} {order:?} cones {cones}: max step {coarse} at h, {fine} at h/4"
                );
            }
        }
    }
}
