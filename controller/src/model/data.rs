//! The workspace every algorithm writes into, sized once from a [`Model`].

use super::spatial::{Force, Motion, Se3, WorldInertia};
use super::Model;
use nalgebra::{DMatrix, DVector, Matrix3xX, Vector3};

/// Preallocated results and intermediates of the model algorithms (Pinocchio's `Data`).
/// Which fields are valid depends on the last algorithm called; each one says what it fills.
#[derive(Clone, Debug)]
pub struct Data {
    /// Body placements in the world.
    pub omi: Vec<Se3>,
    /// Body inertias about the world origin.
    pub oinertia: Vec<WorldInertia>,
    /// Body twists at the world origin.
    pub ov: Vec<Motion>,
    /// Body accelerations at the world origin, gravity excluded (with q̈ = 0 after
    /// [`kinematics`](super::kinematics::kinematics): the drift).
    pub oa: Vec<Motion>,
    /// Net spatial force on each body's subtree (RNEA backward pass).
    pub of: Vec<Force>,
    /// Composite (subtree) inertias, world origin.
    pub ycrb: Vec<WorldInertia>,
    /// Motion axis of every velocity in the world at the origin: the columns of the
    /// joint Jacobian (Pinocchio's `data.J` in WORLD convention).
    pub axes: Vec<Motion>,
    /// Joint-space inertia A(q), full symmetric.
    pub mass_matrix: DMatrix<f64>,
    /// Tree-sparse factor U of A = U Uᵀ (upper triangle).
    pub chol_u: DMatrix<f64>,
    /// Output of [`rnea`](super::dynamics::rnea).
    pub tau: DVector<f64>,
    /// h(q, v) = b + g.
    pub nle: DVector<f64>,
    /// g(q).
    pub gravity: DVector<f64>,
    /// Output of forward dynamics.
    pub ddq: DVector<f64>,
    pub com: Vector3<f64>,
    pub com_velocity: Vector3<f64>,
    /// COM acceleration at q̈ = 0.
    pub com_drift: Vector3<f64>,
    /// ∂com/∂q (3 × nv).
    pub com_jacobian: Matrix3xX<f64>,
    /// Mass of each body's subtree and its first moment (world).
    pub subtree_mass: Vec<f64>,
    pub subtree_mc: Vec<Vector3<f64>>,
}

impl Data {
    pub fn new(model: &Model) -> Self {
        let nb = model.bodies.len();
        let nv = model.nv;
        Data {
            omi: vec![Se3::identity(); nb],
            oinertia: vec![WorldInertia::zero(); nb],
            ov: vec![Motion::zero(); nb],
            oa: vec![Motion::zero(); nb],
            of: vec![Force::default(); nb],
            ycrb: vec![WorldInertia::zero(); nb],
            axes: vec![Motion::zero(); nv],
            mass_matrix: DMatrix::zeros(nv, nv),
            chol_u: DMatrix::zeros(nv, nv),
            tau: DVector::zeros(nv),
            nle: DVector::zeros(nv),
            gravity: DVector::zeros(nv),
            ddq: DVector::zeros(nv),
            com: Vector3::zeros(),
            com_velocity: Vector3::zeros(),
            com_drift: Vector3::zeros(),
            com_jacobian: Matrix3xX::zeros(nv),
            subtree_mass: vec![0.0; nb],
            subtree_mc: vec![Vector3::zeros(); nb],
        }
    }
}
