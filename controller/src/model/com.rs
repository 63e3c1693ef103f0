//! Centre of mass of the whole robot, its velocity, drift and Jacobian (Eq. 24:
//! x_cog = Σ m_i x_com(i) / M, J_cog = Σ m_i J_com(i) / M). Which links count follows
//! [`Model::com_convention`]: all of them by default (a fixed base's root too), or only the
//! moving bodies as Pinocchio does ([`ComConvention::MovingBodies`]).

use super::kinematics::{forward_pass, joint_jacobians};
use super::spatial::WorldInertia;
use super::{ComConvention, Data, Model};
use nalgebra::Vector3;

/// The mass and first moment (world frame) the COM leaves out: under
/// [`ComConvention::MovingBodies`], a fixed base's root body (welded to the world at the
/// identity, so constant), unless nothing else has mass.
fn excluded(model: &Model) -> (f64, Vector3<f64>) {
    if model.com_convention == ComConvention::MovingBodies
        && !model.is_floating()
        && model.moving_mass() > 0.0
    {
        let i = &model.bodies[0].inertia;
        return (i.mass, i.com * i.mass);
    }
    (0.0, Vector3::zeros())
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
    let (m0, mc0) = excluded(model);
    data.com = (data.subtree_mc[0] - mc0) / (data.subtree_mass[0] - m0);
}

/// COM Jacobian from the subtree sums: the column of velocity d on body i is
/// (m_sub v_d + ω_d × mc_sub) / M, with S_d = (v_d, ω_d) at the world origin.
fn jacobian_from_subtrees(model: &Model, data: &mut Data) {
    let inv_m = 1.0 / (data.subtree_mass[0] - excluded(model).0);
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
    let inv_m = 1.0 / (data.subtree_mass[0] - excluded(model).0);
    data.com_velocity = vel * inv_m;
    data.com_drift = acc * inv_m;
}

/// Centre of mass at q, into `data.com` (Pinocchio's centerOfMass(q)).
pub fn center_of_mass<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d Vector3<f64> {
    super::kinematics::forward_kinematics(model, data, q);
    let mut mc = Vector3::zeros();
    for (i, b) in model.bodies.iter().enumerate() {
        mc += data.omi[i].act_point(&b.inertia.com) * b.inertia.mass;
    }
    let (m0, mc0) = excluded(model);
    data.com = (mc - mc0) / (model.total_mass - m0);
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
