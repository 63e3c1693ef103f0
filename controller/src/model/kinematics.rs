//! Forward kinematics, joint and frame Jacobians, frame velocity and drift.

use super::spatial::{axis_angle, Motion, Se3, WorldInertia};
use super::{Data, FrameId, JointKind, Model};
use nalgebra::{DMatrixViewMut, Vector3};

/// Placement of body `i` in the world from its parent's and its joint coordinate.
#[inline]
fn place_body(model: &Model, data: &mut Data, i: usize, q: &[f64]) {
    let b = &model.bodies[i];
    let local = match b.joint {
        JointKind::Fixed => Se3::identity(),
        JointKind::FreeFlyer => Se3::from_free_flyer(&q[b.idx_q..b.idx_q + 7]),
        JointKind::Revolute { axis } => Se3 {
            rot: b.placement.rot * axis_angle(&axis, q[b.idx_q]),
            trans: b.placement.trans,
        },
        JointKind::Prismatic { axis } => Se3 {
            rot: b.placement.rot,
            trans: b.placement.trans + b.placement.rot * axis * q[b.idx_q],
        },
    };
    data.omi[i] = match b.parent {
        Some(p) => data.omi[p].compose(&local),
        None => local,
    };
}

/// World motion axes of body `i`'s velocities (its columns of the joint Jacobian).
#[inline]
fn body_axes(model: &Model, data: &mut Data, i: usize) {
    let b = &model.bodies[i];
    let m = &data.omi[i];
    match b.joint {
        JointKind::Fixed => {}
        JointKind::FreeFlyer => {
            // v_world = R v_local at the base origin p, i.e. R v_local + p × ω at the origin.
            for k in 0..3 {
                let r = m.rot.column(k).into_owned();
                data.axes[b.idx_v + k] = Motion::new(r, Vector3::zeros());
                data.axes[b.idx_v + 3 + k] = Motion::new(m.trans.cross(&r), r);
            }
        }
        JointKind::Revolute { axis } => {
            let w = m.rot * axis;
            data.axes[b.idx_v] = Motion::new(m.trans.cross(&w), w);
        }
        JointKind::Prismatic { axis } => {
            data.axes[b.idx_v] = Motion::new(m.rot * axis, Vector3::zeros());
        }
    }
}

/// Joint twist `Σ S_d v_d` of body `i`.
#[inline]
pub(crate) fn joint_motion(model: &Model, data: &Data, i: usize, v: &[f64]) -> Motion {
    let b = &model.bodies[i];
    let mut m = Motion::zero();
    for d in b.idx_v..b.idx_v + b.joint.nv() {
        m += data.axes[d].scale(v[d]);
    }
    m
}

/// Body placements `data.omi` (Pinocchio's forwardKinematics(q)).
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    for i in 0..model.bodies.len() {
        place_body(model, data, i, q);
    }
}

/// Placements and the joint Jacobian `data.axes` (Pinocchio's computeJointJacobians).
pub fn joint_jacobians(model: &Model, data: &mut Data, q: &[f64]) {
    for i in 0..model.bodies.len() {
        place_body(model, data, i, q);
        body_axes(model, data, i);
    }
}

/// The forward pass shared by the dynamics: placements, axes, world inertias, twists and
/// accelerations (gravity excluded) for the joint acceleration `a` (`None`: q̈ = 0, the drift).
pub(crate) fn forward_pass(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: Option<&[f64]>,
    a: Option<&[f64]>,
) {
    for i in 0..model.bodies.len() {
        place_body(model, data, i, q);
        body_axes(model, data, i);
        let b = &model.bodies[i];
        data.oinertia[i] = WorldInertia::from_body(&b.inertia, &data.omi[i]);
        let (v_up, a_up) = match b.parent {
            Some(p) => (data.ov[p], data.oa[p]),
            None => (Motion::zero(), Motion::zero()),
        };
        let vj = match v {
            Some(v) => joint_motion(model, data, i, v),
            None => Motion::zero(),
        };
        let vi = v_up + vj;
        // Ṡ = v_i × S for axes fixed in body i, hence the v_i × v_J bias.
        let mut ai = a_up + vi.cross(&vj);
        if let Some(a) = a {
            ai += joint_motion(model, data, i, a);
        }
        data.ov[i] = vi;
        data.oa[i] = ai;
    }
}

/// Placements, axes, twists and drift accelerations (q̈ = 0): what frame velocities,
/// frame drifts J̇v and the COM drift need.
pub fn kinematics(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_pass(model, data, q, Some(v), None);
}

/// Placement of a frame in the world (after any kinematics pass).
pub fn frame_placement(model: &Model, data: &Data, frame: FrameId) -> Se3 {
    let f = &model.frames[frame];
    data.omi[f.body].compose(&f.placement)
}

/// The last velocity index at or above `body` in the tree.
#[inline]
pub(crate) fn last_dof(model: &Model, mut body: usize) -> Option<usize> {
    loop {
        let b = &model.bodies[body];
        let nv = b.joint.nv();
        if nv > 0 {
            return Some(b.idx_v + nv - 1);
        }
        body = b.parent?;
    }
}

/// Jacobian of a point `p` (world) rigidly attached to `body`, world-aligned axes
/// (Pinocchio's LOCAL_WORLD_ALIGNED): rows 0..3 linear, 3..6 angular, or only the linear
/// rows when `out` has 3 rows. Needs the axes of a kinematics pass; writes every column.
pub fn point_jacobian(
    model: &Model,
    data: &Data,
    body: usize,
    p: &Vector3<f64>,
    mut out: DMatrixViewMut<'_, f64>,
) {
    // Column by column (a view's own fill goes entry by entry through its strides), the
    // usual 3 and 6 rows by fixed-size stores: a call to memset per column costs more.
    for c in 0..out.ncols() {
        let mut col = out.column_mut(c);
        let col = col.as_mut_slice();
        match col.len() {
            3 => col.copy_from_slice(&[0.0; 3]),
            6 => col.copy_from_slice(&[0.0; 6]),
            _ => col.fill(0.0),
        }
    }
    let angular = out.nrows() >= 6;
    point_jacobian_columns(model, data, body, p, |k, lin, ang| {
        out[(0, k)] = lin.x;
        out[(1, k)] = lin.y;
        out[(2, k)] = lin.z;
        if angular {
            out[(3, k)] = ang.x;
            out[(4, k)] = ang.y;
            out[(5, k)] = ang.z;
        }
    });
}

/// The columns of [`point_jacobian`] that can be nonzero, one call of `column(k, linear,
/// angular)` for each velocity k that moves `body` (its last velocity and their ancestors),
/// for a caller that lays the Jacobian out its own way.
#[inline]
pub fn point_jacobian_columns(
    model: &Model,
    data: &Data,
    body: usize,
    p: &Vector3<f64>,
    mut column: impl FnMut(usize, &Vector3<f64>, &Vector3<f64>),
) {
    let Some(top) = last_dof(model, body) else {
        return;
    };
    for &k in std::iter::once(&top).chain(model.ancestors(top)) {
        let s = &data.axes[k];
        column(k, &s.at_point(p), &s.ang);
    }
}

/// 6 × nv frame Jacobian, LOCAL_WORLD_ALIGNED (3 × nv: its linear rows).
pub fn frame_jacobian(model: &Model, data: &Data, frame: FrameId, out: DMatrixViewMut<'_, f64>) {
    let p = frame_placement(model, data, frame).trans;
    point_jacobian(model, data, model.frames[frame].body, &p, out);
}

/// Classical velocity of a frame: linear velocity of its origin and angular velocity, world axes.
pub fn frame_velocity(model: &Model, data: &Data, frame: FrameId) -> Motion {
    let p = frame_placement(model, data, frame).trans;
    let v = &data.ov[model.frames[frame].body];
    Motion::new(v.at_point(&p), v.ang)
}

/// Drift J̇v of a frame: the classical acceleration of its origin and its angular acceleration
/// at q̈ = 0, world axes. Needs [`kinematics`].
pub fn frame_drift(model: &Model, data: &Data, frame: FrameId) -> Motion {
    let p = frame_placement(model, data, frame).trans;
    point_drift(model, data, model.frames[frame].body, &p)
}

/// Drift of a world point `p` rigidly attached to `body` (see [`frame_drift`]).
#[inline]
pub fn point_drift(model: &Model, data: &Data, body: usize, p: &Vector3<f64>) -> Motion {
    let _ = model;
    let v = &data.ov[body];
    let a = &data.oa[body];
    Motion::new(a.at_point(p) + v.ang.cross(&v.at_point(p)), a.ang)
}
