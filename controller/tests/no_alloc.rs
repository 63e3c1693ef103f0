//! Every model algorithm runs without touching the heap once `Data` (and `ContactData`)
//! exist: a counting global allocator records every allocation made by this thread while
//! a window is open.

mod common;

use common::{test_models, Rng};
use controller::model::contact::{self, ContactData};
use controller::model::{cholesky, com, configuration, dynamics, kinematics, Data, Model};
use controller::rt::alloc_count::{allocations, CountingAllocator};
use nalgebra::DMatrix;
use std::hint::black_box;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Heap allocations this thread makes while running `f`.
fn count<R>(f: impl FnOnce() -> R) -> usize {
    allocations(f)
}

#[test]
fn the_counter_counts() {
    assert_eq!(count(|| 1 + 1), 0);
    assert!(
        count(|| vec![1.0f64; 16]) >= 1,
        "a Vec allocation was not seen"
    );
    assert!(
        count(|| DMatrix::<f64>::zeros(6, 6)) >= 1,
        "a DMatrix allocation was not seen"
    );
    let mut v: Vec<f64> = Vec::with_capacity(1);
    v.push(0.0);
    assert!(
        count(|| {
            v.extend_from_slice(&[1.0; 64]);
            v.len()
        }) >= 1
    );
}

fn run(name: &str, model: &Model) {
    let nv = model.nv;
    let mut rng = Rng::new(7);
    let q = configuration::random_configuration(model, || rng.uniform());
    let v = rng.normals(nv);
    let a = rng.normals(nv);
    let tau = rng.normals(nv);
    let feet: Vec<usize> = ["l_sole", "r_sole", "left_sole_link", "right_sole_link"]
        .iter()
        .filter_map(|n| model.frame_id(n))
        .collect();
    assert_eq!(feet.len(), 2, "{name}: sole frames");
    let frame = feet[0];

    let mut data = Data::new(model);
    let mut cd = ContactData::new(model, 2);
    let mut jac = DMatrix::zeros(6, nv);
    let mut x = vec![0.0; nv];
    let mut q_out = vec![0.0; model.nq];
    // Warm up every path once (lazy statics, first-use initialisation) outside the windows.
    dynamics::compute_all_terms(model, &mut data, &q, &v);

    let mut checks: Vec<(&str, usize)> = Vec::new();
    let mut c = |what: &'static str, n: usize| checks.push((what, n));

    c(
        "forward_kinematics",
        count(|| kinematics::forward_kinematics(model, &mut data, &q)),
    );
    c(
        "joint_jacobians",
        count(|| kinematics::joint_jacobians(model, &mut data, &q)),
    );
    c(
        "kinematics",
        count(|| kinematics::kinematics(model, &mut data, &q, &v)),
    );
    c(
        "frame_jacobian",
        count(|| kinematics::frame_jacobian(model, &data, frame, jac.view_mut((0, 0), (6, nv)))),
    );
    c(
        "frame_jacobian (3 rows)",
        count(|| kinematics::frame_jacobian(model, &data, frame, jac.view_mut((0, 0), (3, nv)))),
    );
    c(
        "frame_drift",
        count(|| kinematics::frame_drift(model, &data, frame)),
    );
    c(
        "frame_velocity",
        count(|| kinematics::frame_velocity(model, &data, frame)),
    );
    c(
        "frame_placement",
        count(|| kinematics::frame_placement(model, &data, frame)),
    );
    c(
        "rnea",
        count(|| dynamics::rnea(model, &mut data, &q, &v, &a).len()),
    );
    c(
        "nonlinear_effects",
        count(|| dynamics::nonlinear_effects(model, &mut data, &q, &v).len()),
    );
    c(
        "gravity",
        count(|| dynamics::gravity(model, &mut data, &q).len()),
    );
    c(
        "crba",
        count(|| dynamics::crba(model, &mut data, &q).nrows()),
    );
    c(
        "cholesky::decompose",
        count(|| cholesky::decompose(model, &mut data)),
    );
    x.copy_from_slice(&tau);
    c(
        "cholesky::solve",
        count(|| cholesky::solve(model, &data.chol_u, &mut x)),
    );
    c(
        "cholesky::solve_u",
        count(|| cholesky::solve_u(model, &data.chol_u, &mut x)),
    );
    c(
        "cholesky::solve_ut",
        count(|| cholesky::solve_ut(model, &data.chol_u, &mut x)),
    );
    c(
        "forward_dynamics",
        count(|| dynamics::forward_dynamics(model, &mut data, &q, &v, &tau).len()),
    );
    c(
        "compute_all_terms",
        count(|| dynamics::compute_all_terms(model, &mut data, &q, &v)),
    );
    c(
        "com::center_of_mass",
        count(|| *com::center_of_mass(model, &mut data, &q)),
    );
    c(
        "com::com_jacobian",
        count(|| com::com_jacobian(model, &mut data, &q)),
    );
    c(
        "com::com_all",
        count(|| com::com_all(model, &mut data, &q, &v)),
    );
    c(
        "configuration::integrate",
        count(|| configuration::integrate(model, &q, &v, 1e-3, &mut q_out)),
    );
    let mut result = Ok(());
    c(
        "contact::constrained_forward_dynamics",
        count(|| {
            result = contact::constrained_forward_dynamics(
                model, &mut data, &mut cd, &q, &v, &tau, &feet, None,
            )
        }),
    );
    let gamma = vec![0.1; 12];
    let mut result_gamma = Ok(());
    c(
        "contact::constrained_forward_dynamics (γ)",
        count(|| {
            result_gamma = contact::constrained_forward_dynamics(
                model,
                &mut data,
                &mut cd,
                &q,
                &v,
                &tau,
                &feet,
                Some(&gamma),
            )
        }),
    );
    // The error paths allocate nothing either.
    let mut errors = Vec::with_capacity(2);
    let three = [feet[0], feet[1], feet[0]];
    c(
        "contact error paths",
        count(|| {
            errors.push(contact::constrained_forward_dynamics(
                model, &mut data, &mut cd, &q, &v, &tau, &three, None,
            ));
            errors.push(contact::constrained_forward_dynamics(
                model,
                &mut data,
                &mut cd,
                &q,
                &v,
                &tau,
                &[feet[0], feet[0]],
                None,
            ));
        }),
    );

    result.unwrap();
    result_gamma.unwrap();
    assert!(errors.iter().all(|e| e.is_err()), "{errors:?}");
    assert!(q_out.iter().all(|x| x.is_finite()));
    let bad: Vec<_> = checks.iter().filter(|(_, n)| *n > 0).collect();
    assert!(bad.is_empty(), "{name}: heap allocations in {bad:?}");
    assert_eq!(checks.len(), 25);
}

fn model(name: &str) -> Model {
    test_models()
        .into_iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("no test model {name}"))
        .1
}

#[test]
fn floating_humanoid_algorithms_do_not_allocate() {
    run("humanoid24_floating", &model("humanoid24_floating"));
}

#[test]
fn talos_algorithms_do_not_allocate() {
    run("talos_full_v2", &model("talos_full_v2"));
}

/// A whole control cycle (model update + the paper's 4-level behavior on both feet with its
/// contact step, and a fixed-base arm hierarchy) allocates nothing after the first cycle.
#[test]
fn control_cycle_allocates_nothing() {
    use controller::control::behavior::PaperOrder;
    use controller::control::spec::paper_sec5;
    use controller::model::{builtin, BaseKind};
    let model = builtin::humanoid(BaseKind::Floating);
    let mut data = Data::new(&model);
    let mut rng = Rng::new(5);
    for order in [PaperOrder::Shared, PaperOrder::CogFirst] {
        let mut h = paper_sec5(&model, order).unwrap().hierarchy;
        let states: Vec<(Vec<f64>, Vec<f64>)> = (0..20)
            .map(|_| {
                let q = configuration::random_configuration(&model, || rng.uniform());
                (q, rng.normals(model.nv))
            })
            .collect();
        dynamics::compute_all_terms(&model, &mut data, &states[0].0, &states[0].1);
        h.update(&model, &data, &states[0].0, &states[0].1);
        let mut levers = [0usize; 3];
        let (mut fading, mut handing_over, mut ties) = (0usize, 0usize, 0usize);
        let n = count(|| {
            for (q, v) in &states {
                dynamics::compute_all_terms(&model, &mut data, q, v);
                black_box(h.update(&model, &data, q, v));
                let r = &h.contact.as_ref().expect("contact cones on").report;
                levers[0] += r.internal as usize;
                levers[1] += r.scaled as usize;
                levers[2] += r.infeasible as usize;
                fading += h.reports[0].fading;
                handing_over += h.reports.iter().map(|r| r.handing_over).sum::<usize>();
                ties += h.reports[0].ties;
            }
        });
        assert_eq!(n, 0, "{order:?}: {n} allocations in 20 control cycles");
        // Random states: the contact step's second lever (the motion split and the staged
        // QP) and its least-violation fallback ran too.
        assert!(
            levers[1] > 0 && levers[2] > 0,
            "{order:?}: levers {levers:?}"
        );
        // Random states put joints inside their activation zones and buffers: the JLC rows,
        // engaged and fading (the blend of hierarchies), were exercised.
        assert!(h.reports[0].rows > 0);
        assert!(fading > 0, "{order:?}: no joint-limit row faded");
        // And levels handed fading directions over to the levels below.
        assert!(handing_over > 0, "{order:?}: no direction handed over");
        // And near ties of dependent rows had their second order solved (3 and 6 of 20).
        assert!(ties > 0, "{order:?}: no near tie blended");
    }
}

/// The whole-body law as the loop runs it: steady cycles, a goal change, the blend that
/// follows and torque limits allocate nothing.
#[test]
fn whole_body_law_allocates_nothing() {
    use controller::control::behavior::PaperOrder;
    use controller::control::law::Law;
    use controller::control::spec::paper_sec5;
    use controller::control::{Change, WholeBody};
    use controller::model::{builtin, BaseKind};
    use nalgebra::DVector;
    let model = builtin::humanoid(BaseKind::Floating);
    let mut data = Data::new(&model);
    let mut law = WholeBody::new(
        &model,
        paper_sec5(&model, PaperOrder::CogFirst).unwrap(),
        1e-3,
    );
    assert!(!law.hierarchy().effort.is_empty());
    let mut rng = Rng::new(9);
    let states: Vec<(DVector<f64>, DVector<f64>)> = (0..10)
        .map(|_| {
            let q = configuration::random_configuration(&model, || rng.uniform());
            (
                DVector::from_vec(q),
                DVector::from_vec(rng.normals(model.nv)),
            )
        })
        .collect();
    let mut tau = vec![0.0; model.joint_names.len()];
    let mut diag = shm_types::Diagnostics::ZERO;
    law.update(&model, &mut data, &states[0].0, &states[0].1, &mut tau)
        .unwrap();
    let goal = vec![0.3, -0.2, 0.6];
    let mut change = Some(Change::Goal {
        primitive: "hand".into(),
        goal,
    });
    let n = count(|| {
        for k in 0..60 {
            if k == 5 {
                if let Some(c) = change.as_mut() {
                    law.apply(&model, c).unwrap();
                }
            }
            let (q, v) = &states[k % states.len()];
            law.update(&model, &mut data, q, v, &mut tau).unwrap();
            law.diagnostics(&mut diag);
            assert!(k != 6 || law.blending());
        }
    });
    assert_eq!(n, 0, "{n} allocations in 60 cycles of the whole-body law");
}
