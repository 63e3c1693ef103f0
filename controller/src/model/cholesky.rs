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

/// x ← U⁻¹ e_k: column k of the inverse factor, nonzero only at k and its ancestors
/// (A⁻¹ = U⁻ᵀ U⁻¹, so (A⁻¹)_ij = Σ_r (U⁻¹)_ri (U⁻¹)_rj over the common ancestors).
pub fn inverse_factor_column(model: &Model, chol_u: &DMatrix<f64>, k: usize, x: &mut [f64]) {
    let n = model.nv;
    let u = chol_u.as_slice();
    x[..n].fill(0.0);
    x[k] = 1.0;
    // solve_u, visiting only the nonzeros: k, then its ancestors nearest (largest) first.
    for p in std::iter::once(k).chain(model.ancestors(k).iter().copied()) {
        let col = &u[p * n..p * n + n];
        let xp = x[p] / col[p];
        x[p] = xp;
        for &r in model.ancestors(p) {
            x[r] -= col[r] * xp;
        }
    }
}

/// Dense Cholesky in place of the leading `n × n` block of a symmetric positive-definite
/// matrix: its lower triangle becomes L with M = L Lᵀ (the strict upper triangle is not
/// read). `false` if M is not positive definite.
pub fn dense_decompose(m: &mut DMatrix<f64>, n: usize) -> bool {
    let ld = m.nrows();
    let a = m.as_mut_slice();
    for j in 0..n {
        // Column j (rows j..n) ← M[j.., j] − Σ_{k<j} L[j.., k] L[j, k], column axpys.
        let (done, rest) = a.split_at_mut(j * ld);
        let cj = &mut rest[j..n];
        for k in 0..j {
            let ck = &done[k * ld + j..k * ld + n];
            let ljk = ck[0];
            if ljk != 0.0 {
                for (x, y) in cj.iter_mut().zip(ck) {
                    *x -= ljk * y;
                }
            }
        }
        let d = cj[0];
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        cj[0] = d;
        let inv = 1.0 / d;
        for x in &mut cj[1..] {
            *x *= inv;
        }
    }
    true
}

/// x ← M⁻¹ x with the factor of [`dense_decompose`].
pub fn dense_solve(l: &DMatrix<f64>, n: usize, x: &mut [f64]) {
    let ld = l.nrows();
    let a = l.as_slice();
    // L y = x, column by column: y_i, then the rest of x loses L[i+1.., i] y_i.
    for i in 0..n {
        let c = &a[i * ld + i..i * ld + n];
        let xi = x[i] / c[0];
        x[i] = xi;
        for (y, l) in x[i + 1..n].iter_mut().zip(&c[1..]) {
            *y -= l * xi;
        }
    }
    // Lᵀ z = y: z_i = (y_i − L[i+1.., i] · z[i+1..]) / L_ii.
    for i in (0..n).rev() {
        let c = &a[i * ld + i..i * ld + n];
        let s: f64 = c[1..].iter().zip(&x[i + 1..n]).map(|(l, z)| l * z).sum();
        x[i] = (x[i] - s) / c[0];
    }
}
