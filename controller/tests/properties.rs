//! Identities the model algorithms must satisfy on random states, on every model of
//! `common::test_models()`: the joint-space inertia is symmetric positive definite and its
//! tree-sparse factor reproduces it, RNEA / CRBA / forward dynamics agree with each other,
//! Jacobians and drifts agree with finite differences, energy and momentum are conserved by
//! free motion, the contact solve satisfies its constraints, and invalid configurations are
//! rejected.

// Over 600 lines: one identity per test, on every test model.

mod common;

use common::{max_abs, max_diff, test_models, Rng};
use controller::model::configuration::{self, ConfigError};
use controller::model::contact::{self, ContactData, ContactError};
use controller::model::{
    builtin, cholesky, com, dynamics, kinematics, BaseKind, Data, Force, Model, Se3,
};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix4, Rotation3, Vector3};

/// Random configurations drawn per model and property.
const SAMPLES: usize = 4;

/// Step of the central finite differences.
const FD_STEP: f64 = 1e-6;
/// Relative tolerance of the finite-difference checks: truncation error of central
/// differences is O(h²)·|f'''| ≈ 1e-12 for h = 1e-6 and bounded third derivatives, rounding
/// error is O(eps·|f|/h) ≈ 1e-10 for quantities of a few metres (or m/s); 1e-6 leaves a wide
/// margin (measured worst case over all models: 3.0e-10 for the Jacobians, 5.8e-10 for
/// the drifts).
const FD_TOL: f64 = 1e-6;

/// |got − want|∞ ≤ tol · max(1, |want|∞).
fn check_rel(what: &str, got: &[f64], want: &[f64], tol: f64) {
    let scale = max_abs(want).max(1.0);
    let err = max_diff(got, want);
    assert!(
        err <= tol * scale,
        "{what}: error {err:.3e} > {tol:.1e} × {scale:.3e}\n got  {got:?}\n want {want:?}"
    );
}

/// Velocity indices at or above `k` in the tree (k itself first).
fn dof_chain(model: &Model, k: usize) -> Vec<usize> {
    let mut out = vec![k];
    let mut d = model.dof_parent[k];
    while let Some(r) = d {
        out.push(r);
        d = model.dof_parent[r];
    }
    out
}

/// One of i, j is at or above the other in the tree.
fn related(model: &Model, i: usize, j: usize) -> bool {
    dof_chain(model, i.max(j)).contains(&i.min(j))
}

fn random_state(model: &Model, rng: &mut Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = configuration::random_configuration(model, || rng.uniform());
    let v = rng.normals(model.nv);
    let a = rng.normals(model.nv);
    (q, v, a)
}

fn integrated(model: &Model, q: &[f64], v: &[f64], dt: f64) -> Vec<f64> {
    let mut out = vec![0.0; model.nq];
    configuration::integrate(model, q, v, dt, &mut out);
    out
}

fn unit(n: usize, k: usize) -> Vec<f64> {
    let mut e = vec![0.0; n];
    e[k] = 1.0;
    e
}

/// Rotation vector of a rotation matrix, accurate for small angles (atan2 instead of acos).
fn log3(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let sn = s.norm();
    if sn == 0.0 {
        return Vector3::zeros();
    }
    let th = sn.atan2((r.trace() - 1.0) * 0.5);
    s * (th / sn)
}

fn frame_jacobians(model: &Model, data: &Data) -> Vec<DMatrix<f64>> {
    (0..model.frames.len())
        .map(|f| {
            let mut j = DMatrix::zeros(6, model.nv);
            kinematics::frame_jacobian(model, data, f, j.view_mut((0, 0), (6, model.nv)));
            j
        })
        .collect()
}

fn col(m: &DMatrix<f64>, rows: std::ops::Range<usize>, k: usize) -> Vec<f64> {
    rows.map(|r| m[(r, k)]).collect()
}

// ---------------------------------------------------------------------------------------
// Joint-space inertia and its factorisation
// ---------------------------------------------------------------------------------------

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_factorised() {
    for (name, model) in test_models() {
        let n = model.nv;
        let mut rng = Rng::new(11);
        let mut data = Data::new(&model);
        for s in 0..SAMPLES {
            let tag = format!("{name}#{s}");
            let q = configuration::random_configuration(&model, || rng.uniform());
            dynamics::crba(&model, &mut data, &q);
            let a = data.mass_matrix.clone();
            let scale = a.amax();
            assert!(scale > 0.0 && a.iter().all(|x| x.is_finite()), "{tag}: A");
            let asym = (&a - a.transpose()).amax();
            assert!(asym <= 1e-12 * scale, "{tag}: A not symmetric ({asym:.3e})");
            // Tree sparsity: entries between different branches are exactly zero.
            for i in 0..n {
                for j in 0..n {
                    if !related(&model, i, j) {
                        assert_eq!(a[(i, j)], 0.0, "{tag}: A[{i},{j}] across branches");
                    }
                }
            }

            cholesky::decompose(&model, &mut data);
            for k in 0..n {
                let d = data.chol_u[(k, k)];
                assert!(d.is_finite() && d > 0.0, "{tag}: U[{k},{k}] = {d}");
            }
            // Rebuild U from its tree-sparse entries only (column k: k and its ancestors).
            let mut u = DMatrix::zeros(n, n);
            for k in 0..n {
                for r in dof_chain(&model, k) {
                    u[(r, k)] = data.chol_u[(r, k)];
                }
            }
            let err = (&u * u.transpose() - &a).amax();
            assert!(err <= 1e-10 * scale, "{tag}: U Uᵀ − A = {err:.3e}");

            // A x = b by the sparse solve, and its two halves.
            let b = rng.normals(n);
            let mut x = b.clone();
            cholesky::solve(&model, &data.chol_u, &mut x);
            let ax = &a * DVector::from_column_slice(&x);
            check_rel(&format!("{tag}: A A⁻¹ b"), ax.as_slice(), &b, 1e-10);
            let mut y = b.clone();
            cholesky::solve_u(&model, &data.chol_u, &mut y);
            let uy = &u * DVector::from_column_slice(&y);
            check_rel(&format!("{tag}: U U⁻¹ b"), uy.as_slice(), &b, 1e-10);
            let mut z = b.clone();
            cholesky::solve_ut(&model, &data.chol_u, &mut z);
            let utz = u.transpose() * DVector::from_column_slice(&z);
            check_rel(&format!("{tag}: Uᵀ U⁻ᵀ b"), utz.as_slice(), &b, 1e-10);
        }
    }
}

// ---------------------------------------------------------------------------------------
// Inverse / forward dynamics consistency
// ---------------------------------------------------------------------------------------

#[test]
fn rnea_equals_crba_plus_nonlinear_effects_and_inverts_forward_dynamics() {
    for (name, model) in test_models() {
        let n = model.nv;
        let mut rng = Rng::new(22);
        let mut data = Data::new(&model);
        for s in 0..SAMPLES {
            let tag = format!("{name}#{s}");
            let (q, v, a) = random_state(&model, &mut rng);
            let tau = dynamics::rnea(&model, &mut data, &q, &v, &a).to_vec();
            let h = dynamics::nonlinear_effects(&model, &mut data, &q, &v).to_vec();
            let m = dynamics::crba(&model, &mut data, &q).clone();
            let aah = &m * DVector::from_column_slice(&a) + DVector::from_column_slice(&h);
            check_rel(
                &format!("{tag}: A a + h vs RNEA"),
                aah.as_slice(),
                &tau,
                1e-9,
            );

            let ddq = dynamics::forward_dynamics(&model, &mut data, &q, &v, &tau).to_vec();
            assert_eq!(ddq.len(), n);
            check_rel(&format!("{tag}: FD(RNEA(a))"), &ddq, &a, 1e-8);
        }
    }
}

#[test]
fn gravity_is_rnea_at_rest_and_nonlinear_effects_at_zero_velocity() {
    for (name, model) in test_models() {
        let zero = vec![0.0; model.nv];
        let mut rng = Rng::new(33);
        let mut data = Data::new(&model);
        for s in 0..SAMPLES {
            let tag = format!("{name}#{s}");
            let q = configuration::random_configuration(&model, || rng.uniform());
            let g = dynamics::gravity(&model, &mut data, &q).to_vec();
            assert!(max_abs(&g) > 0.0, "{tag}: g = 0");
            let r0 = dynamics::rnea(&model, &mut data, &q, &zero, &zero).to_vec();
            check_rel(&format!("{tag}: RNEA(q,0,0)"), &r0, &g, 1e-12);
            let h0 = dynamics::nonlinear_effects(&model, &mut data, &q, &zero).to_vec();
            check_rel(&format!("{tag}: h(q,0)"), &h0, &g, 1e-12);
            // compute_all_terms gets g from the composite inertias instead.
            dynamics::compute_all_terms(&model, &mut data, &q, &zero);
            check_rel(
                &format!("{tag}: all_terms g"),
                data.gravity.as_slice(),
                &g,
                1e-10,
            );
            check_rel(
                &format!("{tag}: all_terms h"),
                data.nle.as_slice(),
                &g,
                1e-10,
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Jacobians, velocities and drifts against finite differences
// ---------------------------------------------------------------------------------------

#[test]
fn frame_and_com_jacobians_match_finite_differences() {
    let mut worst: f64 = 0.0;
    for (name, model) in test_models() {
        let n = model.nv;
        let mut rng = Rng::new(44);
        let mut data = Data::new(&model);
        let mut dp = Data::new(&model);
        let mut dm = Data::new(&model);
        for s in 0..2 {
            let q = configuration::random_configuration(&model, || rng.uniform());
            kinematics::joint_jacobians(&model, &mut data, &q);
            let jac = frame_jacobians(&model, &data);
            com::com_jacobian(&model, &mut data, &q);
            let jcom = data.com_jacobian.clone();
            for k in 0..n {
                let e = unit(n, k);
                let qp = integrated(&model, &q, &e, FD_STEP);
                let qm = integrated(&model, &q, &e, -FD_STEP);
                kinematics::forward_kinematics(&model, &mut dp, &qp);
                kinematics::forward_kinematics(&model, &mut dm, &qm);
                for (f, frame) in model.frames.iter().enumerate() {
                    let tag = format!("{name}#{s} frame {} column {k}", frame.name);
                    let xp = kinematics::frame_placement(&model, &dp, f);
                    let xm = kinematics::frame_placement(&model, &dm, f);
                    let lin = (xp.trans - xm.trans) / (2.0 * FD_STEP);
                    let ang = log3(&(xp.rot * xm.rot.transpose())) / (2.0 * FD_STEP);
                    let jl = col(&jac[f], 0..3, k);
                    let ja = col(&jac[f], 3..6, k);
                    check_rel(&format!("{tag} linear"), lin.as_slice(), &jl, FD_TOL);
                    check_rel(&format!("{tag} angular"), ang.as_slice(), &ja, FD_TOL);
                    worst = worst.max(max_diff(lin.as_slice(), &jl) / max_abs(&jl).max(1.0));
                    worst = worst.max(max_diff(ang.as_slice(), &ja) / max_abs(&ja).max(1.0));
                }
                let cp = *com::center_of_mass(&model, &mut dp, &qp);
                let cm = *com::center_of_mass(&model, &mut dm, &qm);
                let fd = (cp - cm) / (2.0 * FD_STEP);
                let jc: Vec<f64> = (0..3).map(|r| jcom[(r, k)]).collect();
                let tag = format!("{name}#{s} COM column {k}");
                check_rel(&tag, fd.as_slice(), &jc, FD_TOL);
                worst = worst.max(max_diff(fd.as_slice(), &jc) / max_abs(&jc).max(1.0));
            }
        }
    }
    eprintln!("worst relative Jacobian finite-difference error: {worst:.3e}");
}

#[test]
fn drifts_match_finite_differences_and_velocities_are_jacobian_times_v() {
    let mut worst: f64 = 0.0;
    for (name, model) in test_models() {
        let n = model.nv;
        let mut rng = Rng::new(55);
        let mut data = Data::new(&model);
        let mut dp = Data::new(&model);
        let mut dm = Data::new(&model);
        for s in 0..SAMPLES {
            let q = configuration::random_configuration(&model, || rng.uniform());
            let v = rng.normals(n);
            let vv = DVector::from_column_slice(&v);

            kinematics::kinematics(&model, &mut data, &q, &v);
            let jac = frame_jacobians(&model, &data);
            com::com_all(&model, &mut data, &q, &v);
            let com_vel = data.com_velocity;
            let com_drift = data.com_drift;
            let jcom = data.com_jacobian.clone();
            let jcv = &jcom * &vv;
            check_rel(
                &format!("{name}#{s} COM velocity = J v"),
                com_vel.as_slice(),
                jcv.as_slice(),
                1e-12,
            );

            // Along q(t) = q ⊕ v t at constant v: d/dt (J(q(t)) v) = J̇ v.
            let qp = integrated(&model, &q, &v, FD_STEP);
            let qm = integrated(&model, &q, &v, -FD_STEP);
            kinematics::joint_jacobians(&model, &mut dp, &qp);
            kinematics::joint_jacobians(&model, &mut dm, &qm);
            let jp = frame_jacobians(&model, &dp);
            let jm = frame_jacobians(&model, &dm);
            kinematics::kinematics(&model, &mut data, &q, &v);
            for (f, frame) in model.frames.iter().enumerate() {
                let tag = format!("{name}#{s} frame {}", frame.name);
                let vel = kinematics::frame_velocity(&model, &data, f);
                let jv = &jac[f] * &vv;
                let vel6: Vec<f64> = vel.lin.iter().chain(vel.ang.iter()).copied().collect();
                check_rel(
                    &format!("{tag} velocity = J v"),
                    &vel6,
                    jv.as_slice(),
                    1e-12,
                );

                let d = kinematics::frame_drift(&model, &data, f);
                let d6: Vec<f64> = d.lin.iter().chain(d.ang.iter()).copied().collect();
                let fd = (&jp[f] * &vv - &jm[f] * &vv) / (2.0 * FD_STEP);
                check_rel(&format!("{tag} drift"), &d6, fd.as_slice(), FD_TOL);
                worst = worst.max(max_diff(&d6, fd.as_slice()) / max_abs(fd.as_slice()).max(1.0));
            }
            com::com_jacobian(&model, &mut dp, &qp);
            com::com_jacobian(&model, &mut dm, &qm);
            let fd = (&dp.com_jacobian * &vv - &dm.com_jacobian * &vv) / (2.0 * FD_STEP);
            check_rel(
                &format!("{name}#{s} COM drift"),
                com_drift.as_slice(),
                fd.as_slice(),
                FD_TOL,
            );
            worst = worst.max(
                max_diff(com_drift.as_slice(), fd.as_slice()) / max_abs(fd.as_slice()).max(1.0),
            );
        }
    }
    eprintln!("worst relative drift finite-difference error: {worst:.3e}");
}

// ---------------------------------------------------------------------------------------
// Free motion: energy and momentum
// ---------------------------------------------------------------------------------------

/// Kinetic energy ½ vᵀ A v and world spatial momentum Σ I_i v_i (about the world origin).
fn energy_momentum(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) -> (f64, [f64; 6]) {
    dynamics::crba(model, data, q);
    let vv = DVector::from_column_slice(v);
    let e = 0.5 * vv.dot(&(&data.mass_matrix * &vv));
    kinematics::kinematics(model, data, q, v);
    let mut h = Force::default();
    for i in 0..model.bodies.len() {
        h += data.oinertia[i].mul(&data.ov[i]);
    }
    (e, [h.lin.x, h.lin.y, h.lin.z, h.ang.x, h.ang.y, h.ang.z])
}

/// Integrate free flight (τ = 0) from the seeded state for `steps` RK4 steps of `dt`;
/// the largest relative drifts of kinetic energy and world momentum (sampled every 10 ms).
fn free_flight_drift(model: &Model, dt: f64, steps: usize) -> (f64, f64) {
    let n = model.nv;
    let tau = vec![0.0; n];
    let mut data = Data::new(model);
    let mut ke = Data::new(model);
    let mut rng = Rng::new(66);
    let mut q = configuration::random_configuration(model, || rng.uniform());
    // Standard normal: about 1 rad/s (or m/s) per coordinate.
    let mut v: Vec<f64> = rng.normals(n);

    let (e0, h0) = energy_momentum(model, &mut ke, &q, &v);
    let h0_scale = max_abs(&h0);
    assert!(e0 > 1.0 && h0_scale > 1.0, "E0 = {e0}, |h0| = {h0_scale}");
    let (mut e_drift, mut h_drift): (f64, f64) = (0.0, 0.0);

    let mut fd = |q: &[f64], v: &[f64]| -> Vec<f64> {
        dynamics::forward_dynamics(model, &mut data, q, v, &tau).to_vec()
    };
    let axpy = |x: &[f64], s: f64, y: &[f64]| -> Vec<f64> {
        x.iter().zip(y).map(|(a, b)| a + s * b).collect()
    };
    let sample_every = ((0.01 / dt).round() as usize).max(1);
    for step in 1..=steps {
        // RK4 in the tangent space at q: stage positions are q ⊕ (c_i dt) v_i.
        let (v1, a1) = (v.clone(), fd(&q, &v));
        let q2 = integrated(model, &q, &v1, 0.5 * dt);
        let v2 = axpy(&v, 0.5 * dt, &a1);
        let a2 = fd(&q2, &v2);
        let q3 = integrated(model, &q, &v2, 0.5 * dt);
        let v3 = axpy(&v, 0.5 * dt, &a2);
        let a3 = fd(&q3, &v3);
        let q4 = integrated(model, &q, &v3, dt);
        let v4 = axpy(&v, dt, &a3);
        let a4 = fd(&q4, &v4);
        let vbar: Vec<f64> = (0..n)
            .map(|i| (v1[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]) / 6.0)
            .collect();
        let abar: Vec<f64> = (0..n)
            .map(|i| (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]) / 6.0)
            .collect();
        q = integrated(model, &q, &vbar, dt);
        v = axpy(&v, dt, &abar);
        if step % sample_every == 0 {
            let (e, h) = energy_momentum(model, &mut ke, &q, &v);
            e_drift = e_drift.max((e - e0).abs() / e0);
            h_drift = h_drift.max(max_diff(&h, &h0) / h0_scale);
        }
    }
    (e_drift, h_drift)
}

/// Measured over 10 s (10 000 RK4 steps of 1 ms, seed 66, E0 ≈ 322 J, |h0|∞ ≈ 210):
/// relative kinetic-energy drift max |E(t) − E(0)| / E(0) = 3.2e-10.
const ENERGY_DRIFT_TOL: f64 = 1e-9;
/// Measured in the same run: relative world-momentum drift max |h(t) − h(0)|∞ / |h(0)|∞
/// = 2.2e-5. It is much larger than the energy drift because the stage scheme adds the
/// base's stage twists as if they lived in the tangent space at q (no dexp⁻¹ correction):
/// that is a second-order error in the base placement, to which the world momentum is
/// sensitive and the kinetic energy (independent of the base placement) is not. The
/// 2 ms run below confirms the order (the drift grows about 4×, not 16×).
const MOMENTUM_DRIFT_TOL: f64 = 1e-4;

#[test]
fn free_floating_motion_conserves_energy_and_momentum() {
    let mut model = builtin::humanoid(BaseKind::Floating);
    model.gravity = Vector3::zeros();

    // The dynamics conserve both exactly: dE/dt = vᵀτ = 0 and dh/dt = 0 at any state.
    // Central differences along (q ⊕ εv, v + εa), a = FD(q, v, 0), error O(ε²).
    let mut rng = Rng::new(67);
    let mut data = Data::new(&model);
    let mut ke = Data::new(&model);
    let tau = vec![0.0; model.nv];
    for s in 0..SAMPLES {
        let (q, v, _) = random_state(&model, &mut rng);
        let a = dynamics::forward_dynamics(&model, &mut data, &q, &v, &tau).to_vec();
        let eps = 1e-5;
        let at = |t: f64| -> (Vec<f64>, Vec<f64>) {
            let qt = integrated(&model, &q, &v, t);
            let vt = v.iter().zip(&a).map(|(x, y)| x + t * y).collect();
            (qt, vt)
        };
        let (qp, vp) = at(eps);
        let (qm, vm) = at(-eps);
        let (ep, hp) = energy_momentum(&model, &mut ke, &qp, &vp);
        let (em, hm) = energy_momentum(&model, &mut ke, &qm, &vm);
        let (e0, h0) = energy_momentum(&model, &mut ke, &q, &v);
        let de = (ep - em) / (2.0 * eps) / e0;
        let dh: Vec<f64> = (0..6).map(|k| (hp[k] - hm[k]) / (2.0 * eps)).collect();
        assert!(de.abs() < 1e-7, "#{s}: dE/dt / E = {de:.3e}");
        assert!(max_abs(&dh) < 1e-7 * max_abs(&h0), "#{s}: dh/dt = {dh:?}");
    }

    let (e_drift, h_drift) = free_flight_drift(&model, 1e-3, 10_000);
    let (e_drift2, h_drift2) = free_flight_drift(&model, 2e-3, 5_000);
    eprintln!(
        "free flight 10 s: dt 1 ms: energy drift {e_drift:.3e}, momentum drift {h_drift:.3e}; \
         dt 2 ms: energy drift {e_drift2:.3e}, momentum drift {h_drift2:.3e}"
    );
    assert!(e_drift <= ENERGY_DRIFT_TOL, "energy drift {e_drift:.3e}");
    assert!(
        h_drift <= MOMENTUM_DRIFT_TOL,
        "momentum drift {h_drift:.3e}"
    );
    let ratio = h_drift2 / h_drift;
    assert!(
        (2.5..6.0).contains(&ratio),
        "momentum drift should be second order in dt: ratio {ratio:.2} for 2× dt"
    );
}

/// Base placement of a free-flyer configuration.
fn base(q: &[f64]) -> Se3 {
    Se3::from_free_flyer(&q[0..7])
}

fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

fn homogeneous(x: &Se3) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&x.rot);
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&x.trans);
    m
}

#[test]
fn free_flyer_integration_is_the_se3_exponential() {
    let model = builtin::humanoid(BaseKind::Floating);
    let n = model.nv;
    let mut rng = Rng::new(77);
    let dt = 0.37;
    for s in 0..SAMPLES {
        let q = configuration::random_configuration(&model, || rng.uniform());
        let x0 = base(&q);
        let lin = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        let ang = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        let joints = rng.normals(n - 6);

        // Pure rotation: the position stays, the orientation turns by exp(ω dt) in the body.
        let mut v = vec![0.0; n];
        v[3..6].copy_from_slice(ang.as_slice());
        let q1 = integrated(&model, &q, &v, dt);
        let x1 = base(&q1);
        check_rel(
            &format!("#{s} rotation: position"),
            x1.trans.as_slice(),
            x0.trans.as_slice(),
            1e-15,
        );
        let r = x0.rot * Rotation3::from_scaled_axis(ang * dt).matrix();
        check_rel(
            &format!("#{s} rotation: R"),
            x1.rot.as_slice(),
            r.as_slice(),
            1e-14,
        );
        assert_eq!(q1[7..], q[7..], "joints moved");

        // Pure translation: moves along R v_lin, orientation unchanged.
        let mut v = vec![0.0; n];
        v[0..3].copy_from_slice(lin.as_slice());
        let q1 = integrated(&model, &q, &v, dt);
        let x1 = base(&q1);
        let p = x0.trans + x0.rot * lin * dt;
        check_rel(
            &format!("#{s} translation: p"),
            x1.trans.as_slice(),
            p.as_slice(),
            1e-14,
        );
        check_rel(
            &format!("#{s} translation: R"),
            x1.rot.as_slice(),
            x0.rot.as_slice(),
            1e-15,
        );

        // General twist and joints: X1 = X0 exp(ξ̂ dt), q_j += v_j dt.
        let mut v = vec![0.0; n];
        v[0..3].copy_from_slice(lin.as_slice());
        v[3..6].copy_from_slice(ang.as_slice());
        v[6..].copy_from_slice(&joints);
        let q1 = integrated(&model, &q, &v, dt);
        let mut xi = Matrix4::zeros();
        xi.fixed_view_mut::<3, 3>(0, 0).copy_from(&(hat(&ang) * dt));
        xi.fixed_view_mut::<3, 1>(0, 3).copy_from(&(lin * dt));
        let want = homogeneous(&x0) * xi.exp();
        let got = homogeneous(&base(&q1));
        check_rel(
            &format!("#{s} twist: X"),
            got.as_slice(),
            want.as_slice(),
            1e-12,
        );
        let qn = (q1[3] * q1[3] + q1[4] * q1[4] + q1[5] * q1[5] + q1[6] * q1[6]).sqrt();
        assert!((qn - 1.0).abs() < 1e-15, "quaternion norm {qn}");
        let qj: Vec<f64> = (0..n - 6).map(|i| q[7 + i] + joints[i] * dt).collect();
        check_rel(&format!("#{s} twist: joints"), &q1[7..], &qj, 1e-15);

        // A constant twist: ten steps of dt/10 are one step of dt.
        let mut qs = q.clone();
        for _ in 0..10 {
            qs = integrated(&model, &qs, &v, dt / 10.0);
        }
        let gs = homogeneous(&base(&qs));
        check_rel(
            &format!("#{s} semigroup: X"),
            gs.as_slice(),
            got.as_slice(),
            1e-12,
        );
        check_rel(
            &format!("#{s} semigroup: joints"),
            &qs[7..],
            &q1[7..],
            1e-12,
        );
        // A zero step is the identity.
        let q0 = integrated(&model, &q, &v, 0.0);
        check_rel(&format!("#{s} zero step"), &q0, &q, 1e-15);
    }
}

// ---------------------------------------------------------------------------------------
// Contact dynamics
// ---------------------------------------------------------------------------------------

#[test]
fn contact_dynamics_satisfies_constraints_and_equations_of_motion() {
    let model = builtin::humanoid(BaseKind::Floating);
    let n = model.nv;
    let feet = [
        model.frame_id("l_sole").unwrap(),
        model.frame_id("r_sole").unwrap(),
    ];
    let m = 6 * feet.len();
    let mut data = Data::new(&model);
    let mut check = Data::new(&model);
    let mut cd = ContactData::new(&model, 2);
    let mut rng = Rng::new(88);
    for s in 0..SAMPLES {
        let (q, v, tau) = random_state(&model, &mut rng);
        let tau: Vec<f64> = tau.iter().map(|x| 50.0 * x).collect();
        let gamma_rand = rng.normals(m);
        for (g, gamma) in [(0, vec![0.0; m]), (1, gamma_rand)] {
            let tag = format!("#{s} γ{g}");
            let arg = if g == 0 { None } else { Some(gamma.as_slice()) };
            contact::constrained_forward_dynamics(
                &model, &mut data, &mut cd, &q, &v, &tau, &feet, arg,
            )
            .unwrap();
            let ddq = data.ddq.as_slice().to_vec();
            let lambda = cd.wrench.rows(0, m).into_owned();

            // Independent contact Jacobian and drift at (q, v).
            kinematics::kinematics(&model, &mut check, &q, &v);
            let mut jc = DMatrix::zeros(m, n);
            let mut drift = vec![0.0; m];
            for (c, &f) in feet.iter().enumerate() {
                kinematics::frame_jacobian(&model, &check, f, jc.view_mut((6 * c, 0), (6, n)));
                let d = kinematics::frame_drift(&model, &check, f);
                drift[6 * c..6 * c + 3].copy_from_slice(d.lin.as_slice());
                drift[6 * c + 3..6 * c + 6].copy_from_slice(d.ang.as_slice());
            }
            let acc = &jc * DVector::from_column_slice(&ddq) + DVector::from_column_slice(&drift);
            check_rel(
                &format!("{tag}: J q̈ + J̇ v = γ"),
                acc.as_slice(),
                &gamma,
                1e-9,
            );

            // A q̈ + h = RNEA(q, v, q̈) = τ + J_cᵀ λ.
            let lhs = dynamics::rnea(&model, &mut check, &q, &v, &ddq).to_vec();
            let rhs = DVector::from_column_slice(&tau) + jc.transpose() * &lambda;
            check_rel(
                &format!("{tag}: A q̈ + h = τ + Jᵀλ"),
                &lhs,
                rhs.as_slice(),
                1e-9,
            );
        }
    }

    let (q, v, tau) = random_state(&model, &mut rng);
    let head = model.frame_id("head").unwrap();
    let three = [feet[0], feet[1], head];
    let r = contact::constrained_forward_dynamics(
        &model, &mut data, &mut cd, &q, &v, &tau, &three, None,
    );
    assert_eq!(
        r,
        Err(ContactError::TooMany {
            given: 3,
            capacity: 2
        })
    );
    // Redundant contacts: J_c A⁻¹ J_cᵀ is singular in exact arithmetic; rounding must not
    // let it through as a tiny positive pivot, on any state.
    for s in 0..200 {
        let (q, v, tau) = random_state(&model, &mut rng);
        // Also two 6-D contacts on one rigid body: rank 6 of 12, not bit-identical rows.
        let fl = model.frame_id("l_sole_fl").unwrap();
        for same in [[feet[0], feet[0]], [feet[1], feet[1]], [feet[0], fl]] {
            let r = contact::constrained_forward_dynamics(
                &model, &mut data, &mut cd, &q, &v, &tau, &same, None,
            );
            assert_eq!(r, Err(ContactError::Singular), "#{s}");
        }
    }
    let r = contact::constrained_forward_dynamics(
        &model,
        &mut data,
        &mut cd,
        &q,
        &v,
        &tau,
        &feet,
        Some(&[0.0; 6]),
    );
    assert_eq!(
        r,
        Err(ContactError::GammaLength {
            got: 6,
            expected: 12
        })
    );
}

// ---------------------------------------------------------------------------------------
// Configuration validation
// ---------------------------------------------------------------------------------------

#[test]
fn check_configuration_rejects_bad_vectors() {
    let model = builtin::humanoid(BaseKind::Floating);
    let nq = model.nq;
    let mut rng = Rng::new(99);
    let q = configuration::random_configuration(&model, || rng.uniform());
    assert_eq!(configuration::check_configuration(&model, &q), Ok(()));
    assert_eq!(
        configuration::check_configuration(&model, &configuration::neutral(&model)),
        Ok(())
    );

    let r = configuration::check_configuration(&model, &q[..nq - 1]);
    assert_eq!(
        r,
        Err(ConfigError::Length {
            what: "q",
            got: nq - 1,
            expected: nq
        })
    );
    let mut long = q.clone();
    long.push(0.0);
    assert!(matches!(
        configuration::check_configuration(&model, &long),
        Err(ConfigError::Length { got, expected, .. }) if got == nq + 1 && expected == nq
    ));
    // A fixed-base model does not take a free-flyer configuration.
    let fixed = builtin::humanoid(BaseKind::Fixed);
    assert!(matches!(
        configuration::check_configuration(&fixed, &q),
        Err(ConfigError::Length { .. })
    ));

    for (index, bad) in [(9, f64::NAN), (4, f64::INFINITY), (0, f64::NEG_INFINITY)] {
        let mut x = q.clone();
        x[index] = bad;
        assert_eq!(
            configuration::check_configuration(&model, &x),
            Err(ConfigError::NotFinite { what: "q", index })
        );
    }

    let mut x = q.clone();
    for e in &mut x[3..7] {
        *e *= 1.1;
    }
    match configuration::check_configuration(&model, &x) {
        Err(ConfigError::Quaternion(norm)) => assert!((norm - 1.1).abs() < 1e-12, "{norm}"),
        other => panic!("expected a quaternion error, got {other:?}"),
    }
    let mut x = q.clone();
    x[3..7].fill(0.0);
    assert_eq!(
        configuration::check_configuration(&model, &x),
        Err(ConfigError::Quaternion(0.0))
    );
    // Within the 1e-6 tolerance is accepted.
    let mut x = q;
    for e in &mut x[3..7] {
        *e *= 1.0 + 1e-9;
    }
    assert_eq!(configuration::check_configuration(&model, &x), Ok(()));
}

/// The built-in stance stands: soles flat on z = 0, the COM over their centre, no joint in the paper's activation zones.
#[test]
fn humanoid_stance_has_flat_soles_on_the_ground() {
    let model = builtin::humanoid(BaseKind::Floating);
    let q = builtin::humanoid_stance(&model);
    let mut data = Data::new(&model);
    kinematics::forward_kinematics(&model, &mut data, &q);
    for sole in ["l_sole", "r_sole"] {
        let x = kinematics::frame_placement(&model, &data, model.frame_id(sole).unwrap());
        assert!(x.trans.z.abs() < 1e-12, "{sole} z = {}", x.trans.z);
        assert!(
            (x.rot - nalgebra::Matrix3::identity()).abs().max() < 1e-12,
            "{sole} tilted"
        );
    }
    let com = *controller::model::com::center_of_mass(&model, &mut data, &q);
    let feet: Vector3<f64> = ["l_sole", "r_sole"]
        .iter()
        .map(|f| kinematics::frame_placement(&model, &data, model.frame_id(f).unwrap()).trans)
        .sum::<Vector3<f64>>()
        / 2.0;
    assert!(
        (com.x - feet.x).abs() < 1e-9 && (com.y - feet.y).abs() < 1e-9,
        "COM {com} feet {feet}"
    );
    for (j, l) in model.limits.iter().enumerate() {
        let x = q[7 + j];
        assert!(
            x > l.lower + 0.12 || !l.lower.is_finite(),
            "{} near its lower limit",
            model.joint_names[j]
        );
        assert!(
            x < l.upper - 0.12 || !l.upper.is_finite(),
            "{} near its upper limit",
            model.joint_names[j]
        );
    }
}
