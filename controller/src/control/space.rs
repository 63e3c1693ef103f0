//! The coordinates the hierarchy runs in: generalised forces g of dimension r in which every
//! level accelerates as ẍ_k = B_k g + c_k, with identity inverse inertia.
//!
//! The paper's torque space has ẍ_k = J*_k Φ Γ + c_k with Φ positive semi-definite. Factoring
//! Φ = Pᵀ P (P: r × n of full row rank) and writing g = P Γ gives J*_k Φ Γ = B_k g with
//! B_k = J*_k Pᵀ, and Φ becomes I. The recursion of Eq. 15–21 is unchanged by this change of
//! coordinates (N_p = C Cᵀ there, see [`hierarchy`](super::hierarchy)); only the torque of a g
//! must be chosen, τ = P⁺ g, the one without a component in null(Φ) (internal forces).
//!
//! * fixed base: Φ = A⁻¹ = U⁻ᵀ U⁻¹ (A = U Uᵀ, the tree factor), P = U⁻¹, r = nv, B_k = J_k U⁻ᵀ,
//!   c_k = J̇_k v (the base torque h cancels the rest), τ = U g;
//! * floating base on supports: [`SupportSpace`](super::SupportSpace).

use super::primitive::TaskRows;
use crate::linalg::{col, col_mut, dot};
use crate::model::{cholesky, Data, Model};
use nalgebra::DMatrix;

/// A level's rows as the recursion takes them (see [`hierarchy`](super::hierarchy)): A = S B C
/// by rows and S e with e = ẍ_ref − c − B g_acc, for S = diag(1 / ‖B_i‖) (0 for a zero row).
pub(crate) struct Scaled<'a> {
    /// Cᵀ for Φ_p = C Cᵀ (its leading rc × r block; rows of A are then products with it);
    /// `None`: C = I (rc = r).
    pub ct: Option<&'a DMatrix<f64>>,
    pub rc: usize,
    /// Σ g of the levels above (r entries).
    pub g_acc: &'a [f64],
    /// Scratch for B's rows (r entries each).
    pub bt: &'a mut DMatrix<f64>,
    /// Row i of A into column i (rc entries), and S e.
    pub at: &'a mut DMatrix<f64>,
    pub se: &'a mut [f64],
}

/// 1 / ‖b‖ from ‖b‖², 0 for a zero row.
#[inline]
pub(crate) fn inverse_norm(norm2: f64) -> f64 {
    if norm2 > 0.0 {
        1.0 / norm2.sqrt()
    } else {
        0.0
    }
}

/// [`Reduced::scaled_rows`] one row of B at a time, through [`Reduced::row`].
pub(crate) fn scaled_rows_by_row<S: Reduced + ?Sized>(
    space: &mut S,
    model: &Model,
    data: &Data,
    task: &TaskRows,
    out: Scaled<'_>,
) {
    let (r, rc) = (space.dim(), out.rc);
    for i in 0..task.rows {
        let c = space.row(model, data, task, i, col_mut(out.bt, i, r));
        let b = col(out.bt, i, r);
        let norm2 = match task.unit[i] {
            Some(j) => task.unit_norm2(data, model.base_nv(), j, dot(b, b)),
            None => dot(b, b),
        };
        let s = inverse_norm(norm2);
        out.se[i] = s * (task.xddot_ref[i] - c - dot(b, &out.g_acc[..r]));
        a_row(out.ct, rc, s, b, 0, col_mut(out.at, i, rc));
    }
}

/// A's row a = s Cᵀ b (`ct`: Cᵀ, `None`: C = I) for a row b of B that is zero before entry
/// `first`.
#[inline]
pub(crate) fn a_row(
    ct: Option<&DMatrix<f64>>,
    rc: usize,
    s: f64,
    b: &[f64],
    first: usize,
    a: &mut [f64],
) {
    match ct {
        None => {
            for (a, b) in a.iter_mut().zip(b) {
                *a = s * b;
            }
        }
        Some(ct) => {
            let ld = ct.nrows();
            crate::linalg::gemv_into(s, &ct.as_slice()[first * ld..], ld, rc, &b[first..], a);
        }
    }
}

/// What the hierarchy needs from the coordinates of one cycle.
pub(crate) trait Reduced {
    /// r, the number of coordinates this cycle.
    fn dim(&self) -> usize;
    /// The coordinates can be used this cycle (a floating base must be pinned by its supports).
    fn ready(&self) -> bool;
    /// Row `row` of `task` as a row of B (`b`, r entries); returns its drift c.
    fn row(
        &mut self,
        model: &Model,
        data: &Data,
        task: &TaskRows,
        row: usize,
        b: &mut [f64],
    ) -> f64;
    /// Every row of `task` as the recursion takes it: A = S B C and S e (see [`Scaled`]).
    fn scaled_rows(&mut self, model: &Model, data: &Data, task: &TaskRows, out: Scaled<'_>) {
        scaled_rows_by_row(self, model, data, task, out);
    }
    /// τ = P⁺ g (`tau`: the torque entries, every velocity fixed base, actuated floating).
    fn torque(&mut self, model: &Model, data: &Data, g: &[f64], tau: &mut [f64]);
    /// τ = P⁺ g for columns `cols` of `g` (r entries each; destroyed) into the same columns
    /// of `tau`.
    fn torques(
        &mut self,
        model: &Model,
        data: &Data,
        g: &mut DMatrix<f64>,
        cols: std::ops::Range<usize>,
        tau: &mut DMatrix<f64>,
    ) {
        let (r, n) = (self.dim(), tau.nrows());
        for c in cols {
            self.torque(model, data, col(g, c, r), col_mut(tau, c, n));
        }
    }
    /// P w for a vector w of torque space (`w`: torque entries; `out`: r entries).
    fn project(&mut self, model: &Model, data: &Data, w: &[f64], out: &mut [f64]);
}

/// A fixed base: P = U⁻¹.
pub(crate) struct FixedBase {
    nv: usize,
}

impl FixedBase {
    pub fn new(model: &Model) -> Self {
        FixedBase { nv: model.nv }
    }
}

impl Reduced for FixedBase {
    fn dim(&self) -> usize {
        self.nv
    }

    fn ready(&self) -> bool {
        true
    }

    /// Bᵀ = U⁻¹ Jᵀ.
    fn row(
        &mut self,
        model: &Model,
        data: &Data,
        task: &TaskRows,
        row: usize,
        b: &mut [f64],
    ) -> f64 {
        task.row_into(row, &mut b[..self.nv]);
        cholesky::solve_u(model, &data.chol_u, b);
        task.drift[row]
    }

    fn torque(&mut self, model: &Model, data: &Data, g: &[f64], tau: &mut [f64]) {
        tau[..self.nv].copy_from_slice(&g[..self.nv]);
        cholesky::mul_u(model, &data.chol_u, tau);
    }

    fn project(&mut self, model: &Model, data: &Data, w: &[f64], out: &mut [f64]) {
        out[..self.nv].copy_from_slice(&w[..self.nv]);
        cholesky::solve_u(model, &data.chol_u, out);
    }
}
