//! How the velocities answer a joint impulse while the supports hold: the columns of the
//! support-consistent inverse inertia G = A⁻¹ − A⁻¹J_sᵀ(J_s A⁻¹ J_sᵀ)⁻¹J_s A⁻¹ (just A⁻¹
//! without supports). A torque impulse p at joint j changes v by G e_j p, which conserves
//! the robot's momentum (the impulse acts between two links) and keeps J_s v unchanged.
//! Joint friction and hard stops are both solved as such impulses.

use controller::model::{cholesky, Data, Model};
use nalgebra::DMatrix;

/// What the columns are computed from: the model, the factor of A(q) in `data.chol_u`
/// and, with supports, their Jacobian at q in the first `6 × supports` rows of
/// `support_jacobian` (all as left by the substep's dynamics solve).
#[derive(Clone, Copy)]
pub(crate) struct Dynamics<'a> {
    pub(crate) model: &'a Model,
    pub(crate) data: &'a Data,
    pub(crate) support_jacobian: &'a DMatrix<f64>,
}

/// Columns G e_j, computed on demand once per substep, in preallocated storage.
#[derive(Clone, Debug)]
pub(crate) struct ImpulseResponse {
    /// Velocity index of joint 0.
    v0: usize,
    /// A⁻¹ J_sᵀ and the factor of J_s A⁻¹ J_sᵀ, valid when `support_ready`.
    ainv_jt: DMatrix<f64>,
    lambda_inv: DMatrix<f64>,
    support_ready: bool,
    support_rhs: Vec<f64>,
    /// G e_j in column j, valid when `ready[j]`.
    columns: DMatrix<f64>,
    ready: Vec<bool>,
}

impl ImpulseResponse {
    /// Storage for `model`'s joints with `supports` 6-D supports.
    pub(crate) fn new(model: &Model, supports: usize) -> Self {
        let na = model.joint_names.len();
        let m = 6 * supports;
        Self {
            v0: model.nv - na,
            ainv_jt: DMatrix::zeros(model.nv, m),
            lambda_inv: DMatrix::zeros(m, m),
            support_ready: false,
            support_rhs: vec![0.0; m],
            columns: DMatrix::zeros(model.nv, na),
            ready: vec![false; na],
        }
    }

    /// Forget the columns: the configuration changed (call at every substep).
    pub(crate) fn invalidate(&mut self) {
        self.support_ready = false;
        self.ready.fill(false);
    }

    /// G e_j for joint j.
    pub(crate) fn column(&mut self, dynamics: &Dynamics, j: usize) -> &[f64] {
        if !self.ready[j] {
            self.compute(dynamics, j);
        }
        let nv = self.columns.nrows();
        &self.columns.as_slice()[j * nv..(j + 1) * nv]
    }

    fn compute(&mut self, dynamics: &Dynamics, j: usize) {
        let Dynamics {
            model,
            data,
            support_jacobian,
        } = *dynamics;
        let nv = model.nv;
        let m = self.ainv_jt.ncols();
        if m > 0 && !self.support_ready {
            for r in 0..m {
                for d in 0..nv {
                    self.ainv_jt[(d, r)] = support_jacobian[(r, d)];
                }
            }
            cholesky::solve_columns(model, &data.chol_u, &mut self.ainv_jt);
            for r in 0..m {
                for c in 0..=r {
                    let mut s = 0.0;
                    for d in 0..nv {
                        s += support_jacobian[(r, d)] * self.ainv_jt[(d, c)];
                    }
                    self.lambda_inv[(r, c)] = s;
                }
            }
            // The support solve of this substep factored the same matrix: this succeeds.
            self.support_ready = controller::linalg::dense_decompose(&mut self.lambda_inv, m);
        }
        let mut col = self.columns.column_mut(j);
        col.fill(0.0);
        col[self.v0 + j] = 1.0;
        cholesky::solve(model, &data.chol_u, col.as_mut_slice());
        if self.support_ready {
            // J_s A⁻¹ e_j is row v0 + j of A⁻¹ J_sᵀ (A is symmetric).
            let y = &mut self.support_rhs;
            for (r, x) in y.iter_mut().enumerate() {
                *x = self.ainv_jt[(self.v0 + j, r)];
            }
            controller::linalg::dense_solve(&self.lambda_inv, m, y);
            for d in 0..nv {
                let mut s = 0.0;
                for (r, x) in y.iter().enumerate() {
                    s += self.ainv_jt[(d, r)] * x;
                }
                col[d] -= s;
            }
        }
        self.ready[j] = true;
    }
}
