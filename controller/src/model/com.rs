//! Centre of mass of the whole robot, its velocity, drift and Jacobian (Eq. 24:
//! x_cog = Σ m_i x_com(i) / M, J_cog = Σ m_i J_com(i) / M). Which links count follows
//! [`Model::com_convention`]: all of them by default (a fixed base's root too), or only the
//! moving bodies as Pinocchio does ([`ComConvention::MovingBodies`]).

use super::kinematics::{forward_pass, joint_jacobians};
use super::spatial::WorldInertia;
use super::{ComConvention, Data, Model};
use nalgebra::Vector3;

/// The first body the COM counts: under [`ComConvention::MovingBodies`] a fixed base's
/// root body (welded to the world, so constant) is left out, unless nothing else has mass.
fn first_counted(model: &Model) -> usize {
    if model.com_convention == ComConvention::MovingBodies
        && !model.is_floating()
        && model.moving_mass() > 0.0
    {
        1
    } else {
        0
    }
}

/// Mass and first moment (world frame) of the counted bodies, after the subtree sums:
/// the root's subtree, or the moving bodies summed from `data.oinertia` (not the total
/// less the root, which would lose a light arm's digits on a heavy root).
fn counted_sums(model: &Model, data: &Data) -> (f64, Vector3<f64>) {
    if first_counted(model) == 0 {
        return (data.subtree_mass[0], data.subtree_mc[0]);
    }
    let mut m = 0.0;
    let mut mc = Vector3::zeros();
    for i in first_counted(model)..model.bodies.len() {
        m += data.oinertia[i].m;
        mc += data.oinertia[i].mc;
    }
    (m, mc)
}

/// Subtree masses and first moments (`data.subtree_mass`, `data.subtree_mc`) and `data.com`.
fn subtree_sums(model: &Model, data: &mut Data) {
    for i in 0..model.bodies.len() {
        data.subtree_mass[i] = data.oinertia[i].m;
        data.subtree_mc[i] = data.oinertia[i].mc;
    }
    for i in (1..model.bodies.len()).rev() {
        if let Some(p) = model.bodies[i].parent {
            data.subtree_mass[p] += data.subtree_mass[i];
            let mc = data.subtree_mc[i];
            data.subtree_mc[p] += mc;
        }
    }
    let (m, mc) = counted_sums(model, data);
    data.com = mc / m;
}

/// COM Jacobian from the subtree sums: the column of velocity d on body i is
/// (m_sub v_d + ω_d × mc_sub) / M, with S_d = (v_d, ω_d) at the world origin.
fn jacobian_from_subtrees(model: &Model, data: &mut Data) {
    let inv_m = 1.0 / counted_sums(model, data).0;
    for d in 0..model.nv {
        let i = model.dof_body[d];
        let s = &data.axes[d];
        let col = (s.lin * data.subtree_mass[i] + s.ang.cross(&data.subtree_mc[i])) * inv_m;
        data.com_jacobian.set_column(d, &col);
    }
}

/// COM, its velocity and its drift (acceleration at q̈ = 0) and Jacobian, from the twists
/// and drift accelerations of a [`kinematics`](super::kinematics::kinematics) pass.
pub(crate) fn com_terms(model: &Model, data: &mut Data) {
    subtree_sums(model, data);
    jacobian_from_subtrees(model, data);
    let mut vel = Vector3::zeros();
    let mut acc = Vector3::zeros();
    for i in 0..model.bodies.len() {
        let m = data.oinertia[i].m;
        if m == 0.0 {
            continue;
        }
        let c = data.oinertia[i].mc / m;
        let v = &data.ov[i];
        let vc = v.at_point(&c);
        vel += vc * m;
        acc += (data.oa[i].at_point(&c) + v.ang.cross(&vc)) * m;
    }
    let inv_m = 1.0 / counted_sums(model, data).0;
    data.com_velocity = vel * inv_m;
    data.com_drift = acc * inv_m;
}

/// Centre of mass at q, into `data.com` (Pinocchio's centerOfMass(q)).
pub fn center_of_mass<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d Vector3<f64> {
    super::kinematics::forward_kinematics(model, data, q);
    let mut m = 0.0;
    let mut mc = Vector3::zeros();
    for (i, b) in model.bodies.iter().enumerate().skip(first_counted(model)) {
        m += b.inertia.mass;
        mc += data.omi[i].act_point(&b.inertia.com) * b.inertia.mass;
    }
    data.com = mc / m;
    &data.com
}

/// COM and its Jacobian at q, into `data.com` and `data.com_jacobian`.
pub fn com_jacobian(model: &Model, data: &mut Data, q: &[f64]) {
    joint_jacobians(model, data, q);
    for i in 0..model.bodies.len() {
        data.oinertia[i] = WorldInertia::from_body(&model.bodies[i].inertia, &data.omi[i]);
    }
    subtree_sums(model, data);
    jacobian_from_subtrees(model, data);
}

/// COM, velocity, drift and Jacobian at (q, v).
pub fn com_all(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_pass(model, data, q, Some(v), None);
    com_terms(model, data);
}
