//! Inverse dynamics (RNEA), h(q, v) and g(q), the joint-space inertia (CRBA), forward
//! dynamics, and [`compute_all_terms`] which gets everything the controller needs in one
//! forward and one backward pass.

use super::kinematics::{forward_pass, joint_jacobians};
use super::spatial::{Force, Motion, WorldInertia};
use super::{cholesky, Data, Model};

/// Spatial acceleration that stands for gravity (the world accelerating upwards).
#[inline]
fn gravity_accel(model: &Model) -> Motion {
    Motion::new(-model.gravity, nalgebra::Vector3::zeros())
}

/// Net force on each body: f_i = I_i (a_i − a_g) + v_i ×* I_i v_i, into `data.of`.
#[inline]
fn body_forces(model: &Model, data: &mut Data) {
    let ag = gravity_accel(model);
    for i in 0..model.bodies.len() {
        let inertia = &data.oinertia[i];
        let v = &data.ov[i];
        data.of[i] = inertia.mul(&(data.oa[i] + ag)) + v.cross_force(&inertia.mul(v));
    }
}

/// Backward pass: τ_d = S_dᵀ f_i with subtree forces accumulated towards the root.
#[inline]
fn backward_torques(model: &Model, data: &mut Data) {
    for i in (0..model.bodies.len()).rev() {
        let b = &model.bodies[i];
        let f = data.of[i];
        for d in b.idx_v..b.idx_v + b.joint.nv() {
            data.tau[d] = data.axes[d].dot(&f);
        }
        if let Some(p) = b.parent {
            data.of[p] += f;
        }
    }
}

/// τ = RNEA(q, v, a) = A(q) a + h(q, v), into `data.tau` (world-frame RNEA, Featherstone
/// Table 5.1 with all quantities at the world origin).
pub fn rnea<'d>(model: &Model, data: &'d mut Data, q: &[f64], v: &[f64], a: &[f64]) -> &'d [f64] {
    forward_pass(model, data, q, Some(v), Some(a));
    body_forces(model, data);
    backward_torques(model, data);
    data.tau.as_slice()
}

/// h(q, v) = b(q, v) + g(q) (Eq. 1), into `data.nle`.
pub fn nonlinear_effects<'d>(model: &Model, data: &'d mut Data, q: &[f64], v: &[f64]) -> &'d [f64] {
    forward_pass(model, data, q, Some(v), None);
    body_forces(model, data);
    backward_torques(model, data);
    data.nle.copy_from(&data.tau);
    data.nle.as_slice()
}

/// g(q), into `data.gravity`.
pub fn gravity<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d [f64] {
    forward_pass(model, data, q, None, None);
    body_forces(model, data);
    backward_torques(model, data);
    data.gravity.copy_from(&data.tau);
    data.gravity.as_slice()
}

/// Composite inertias (`data.ycrb`) and the joint-space inertia from them: for a velocity
/// d of body i, F = Ic_i S_d and A[e, d] = S_eᵀ F for every e at or above d.
fn composite_mass_matrix(model: &Model, data: &mut Data) {
    let nb = model.bodies.len();
    data.ycrb.copy_from_slice(&data.oinertia);
    for i in (1..nb).rev() {
        if let Some(p) = model.bodies[i].parent {
            let yi = data.ycrb[i];
            data.ycrb[p] += yi;
        }
    }
    let n = model.nv;
    let m = data.mass_matrix.as_mut_slice();
    for d in 0..n {
        let f: Force = data.ycrb[model.dof_body[d]].mul(&data.axes[d]);
        m[d * n + d] = data.axes[d].dot(&f);
        for &k in model.ancestors(d) {
            let x = data.axes[k].dot(&f);
            m[d * n + k] = x;
            m[k * n + d] = x;
        }
    }
}

/// A(q) by the composite-rigid-body algorithm, full symmetric, into `data.mass_matrix`.
/// Entries between velocities on different branches are structurally zero: they are set
/// by [`Data::new`] and never written, so leave them alone.
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d nalgebra::DMatrix<f64> {
    joint_jacobians(model, data, q);
    for i in 0..model.bodies.len() {
        data.oinertia[i] = WorldInertia::from_body(&model.bodies[i].inertia, &data.omi[i]);
    }
    composite_mass_matrix(model, data);
    &data.mass_matrix
}

/// h, A and its factor from one forward and one backward pass (what forward dynamics needs).
pub(crate) fn inertia_and_bias(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_pass(model, data, q, Some(v), None);
    body_forces(model, data);
    backward_torques(model, data);
    data.nle.copy_from(&data.tau);
    composite_mass_matrix(model, data);
    cholesky::decompose(model, data);
}

/// Everything the controller's model update needs, from one forward and one backward pass:
/// placements, joint Jacobian axes, twists, drift accelerations (q̈ = 0), h in `data.nle`,
/// g in `data.gravity`, A in `data.mass_matrix` and its tree-sparse factor in `data.chol_u`,
/// and the COM with its velocity, drift and Jacobian.
pub fn compute_all_terms(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    inertia_and_bias(model, data, q, v);
    // g_d = S_dᵀ Ic_i (−a_g): gravity alone, from the composite inertias.
    let ag = gravity_accel(model);
    for d in 0..model.nv {
        data.gravity[d] = data.axes[d].dot(&data.ycrb[model.dof_body[d]].mul(&ag));
    }
    super::com::com_terms(model, data);
}

/// q̈ = A⁻¹ (τ − h) by CRBA and the tree-sparse Cholesky factor, into `data.ddq`.
pub fn forward_dynamics<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
) -> &'d [f64] {
    inertia_and_bias(model, data, q, v);
    for d in 0..model.nv {
        data.ddq[d] = tau[d] - data.nle[d];
    }
    let Data { chol_u, ddq, .. } = data;
    cholesky::solve(model, chol_u, ddq.as_mut_slice());
    data.ddq.as_slice()
}
