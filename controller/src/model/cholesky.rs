//! Factorisations of the joint-space inertia that exploit the tree (Featherstone,
//! "Rigid Body Dynamics Algorithms", section 6.5), and a small dense Cholesky for
//! task-space matrices.
//!
//! A[i, j] ≠ 0 only when one of i, j is an ancestor of the other, and ancestors have smaller
//! indices; A = U Uᵀ with U upper triangular keeps that sparsity (no fill-in), so the
//! factorisation costs Σ depth² instead of nv³/3. Column k of U holds k's ancestors.

use super::{Data, Model};
use nalgebra::DMatrix;

/// A = U Uᵀ into `data.chol_u`, from `data.mass_matrix`.
pub fn decompose(model: &Model, data: &mut Data) {
    let n = model.nv;
    let a = data.mass_matrix.as_slice();
    let u = data.chol_u.as_mut_slice();
    for k in 0..n {
        let mut i = Some(k);
        while let Some(r) = i {
            u[k * n + r] = a[k * n + r];
            i = model.dof_parent[r];
        }
    }
    for k in (0..n).rev() {
        let ukk = u[k * n + k].sqrt();
        u[k * n + k] = ukk;
        let mut i = model.dof_parent[k];
        while let Some(r) = i {
            u[k * n + r] /= ukk;
            i = model.dof_parent[r];
        }
        let mut i = model.dof_parent[k];
        while let Some(r) = i {
            let uik = u[k * n + r];
            let mut j = Some(r);
            while let Some(c) = j {
                u[r * n + c] -= uik * u[k * n + c];
                j = model.dof_parent[c];
            }
            i = model.dof_parent[r];
        }
    }
}

/// x ← U⁻¹ x (the first half of a solve). With W = U⁻¹ Jᵀ, J A⁻¹ Jᵀ = Wᵀ W.
pub fn solve_u(model: &Model, chol_u: &DMatrix<f64>, x: &mut [f64]) {
    let n = model.nv;
    let u = chol_u.as_slice();
    for k in (0..n).rev() {
        let xk = x[k] / u[k * n + k];
        x[k] = xk;
        let mut i = model.dof_parent[k];
        while let Some(r) = i {
            x[r] -= u[k * n + r] * xk;
            i = model.dof_parent[r];
        }
    }
}

/// x ← U⁻ᵀ x (the second half of a solve).
pub fn solve_ut(model: &Model, chol_u: &DMatrix<f64>, x: &mut [f64]) {
    let n = model.nv;
    let u = chol_u.as_slice();
    for k in 0..n {
        let mut s = x[k];
        let mut i = model.dof_parent[k];
        while let Some(r) = i {
            s -= u[k * n + r] * x[r];
            i = model.dof_parent[r];
        }
        x[k] = s / u[k * n + k];
    }
}

/// x ← A⁻¹ x.
pub fn solve(model: &Model, chol_u: &DMatrix<f64>, x: &mut [f64]) {
    solve_u(model, chol_u, x);
    solve_ut(model, chol_u, x);
}

/// Every column of `m` (nv rows) ← A⁻¹ column.
pub fn solve_columns(model: &Model, chol_u: &DMatrix<f64>, m: &mut DMatrix<f64>) {
    let n = m.nrows();
    for col in m.as_mut_slice().chunks_exact_mut(n) {
        solve(model, chol_u, col);
    }
}

/// Dense Cholesky in place of the leading `n × n` block of a symmetric positive-definite
/// matrix: its lower triangle becomes L with M = L Lᵀ. `false` if M is not positive definite.
pub fn dense_decompose(m: &mut DMatrix<f64>, n: usize) -> bool {
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        m[(j, j)] = d;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s / d;
        }
    }
    true
}

/// x ← M⁻¹ x with the factor of [`dense_decompose`].
pub fn dense_solve(l: &DMatrix<f64>, n: usize, x: &mut [f64]) {
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= l[(i, k)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= l[(k, i)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
}
