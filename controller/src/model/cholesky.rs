//! Factorisations of the joint-space inertia that exploit the tree (Featherstone,
//! "Rigid Body Dynamics Algorithms", section 6.5), and a small dense Cholesky for
//! task-space matrices.
//!
//! A[i, j] ≠ 0 only when one of i, j is an ancestor of the other, and ancestors have smaller
//! indices; A = U Uᵀ with U upper triangular keeps that sparsity (no fill-in), so the
//! factorisation costs Σ depth² instead of nv³/3. Column k of U holds k's ancestors; since
//! the ancestors of an ancestor are a tail of k's own list, every loop runs over slices of
//! [`Model::ancestors`].

use super::{Data, Model};
use nalgebra::DMatrix;

/// A = U Uᵀ into `data.chol_u`, from `data.mass_matrix`.
pub fn decompose(model: &Model, data: &mut Data) {
    let n = model.nv;
    let a = data.mass_matrix.as_slice();
    let u = data.chol_u.as_mut_slice();
    for k in 0..n {
        u[k * n + k] = a[k * n + k];
        for &r in model.ancestors(k) {
            u[k * n + r] = a[k * n + r];
        }
    }
    for k in (0..n).rev() {
        let anc = model.ancestors(k);
        let (col_k, _) = u.split_at_mut(k * n + n);
        let (lower, col_k) = col_k.split_at_mut(k * n);
        let ukk = col_k[k].sqrt();
        col_k[k] = ukk;
        let inv = 1.0 / ukk;
        for &r in anc {
            col_k[r] *= inv;
        }
        for (p, &r) in anc.iter().enumerate() {
            let urk = col_k[r];
            let col_r = &mut lower[r * n..r * n + n];
            col_r[r] -= urk * urk;
            for &c in &anc[p + 1..] {
                col_r[c] -= urk * col_k[c];
            }
        }
    }
}

/// x ← U⁻¹ x (the first half of a solve). With W = U⁻¹ Jᵀ, J A⁻¹ Jᵀ = Wᵀ W.
pub fn solve_u(model: &Model, chol_u: &DMatrix<f64>, x: &mut [f64]) {
    let n = model.nv;
    let u = chol_u.as_slice();
    for k in (0..n).rev() {
        let col = &u[k * n..k * n + n];
        let xk = x[k] / col[k];
        x[k] = xk;
        for &r in model.ancestors(k) {
            x[r] -= col[r] * xk;
        }
    }
}

/// x ← U⁻ᵀ x (the second half of a solve).
pub fn solve_ut(model: &Model, chol_u: &DMatrix<f64>, x: &mut [f64]) {
    let n = model.nv;
    let u = chol_u.as_slice();
    for k in 0..n {
        let col = &u[k * n..k * n + n];
        let mut s = x[k];
        for &r in model.ancestors(k) {
            s -= col[r] * x[r];
        }
        x[k] = s / col[k];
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
