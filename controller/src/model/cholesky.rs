//! Factorisations of the joint-space inertia that exploit the tree (Featherstone,
//! "Rigid Body Dynamics Algorithms", section 6.5). The dense kernels are in
//! [`linalg`](crate::linalg).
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

/// x ← U x (U of [`decompose`]; undoes [`solve_u`]): column k of U adds U[r, k] x_k to its
/// ancestors r, in increasing k so that every x_k is read before it is scaled.
pub fn mul_u(model: &Model, chol_u: &DMatrix<f64>, x: &mut [f64]) {
    let n = model.nv;
    let u = chol_u.as_slice();
    for k in 0..n {
        let col = &u[k * n..k * n + n];
        let xk = x[k];
        for &r in model.ancestors(k) {
            x[r] += col[r] * xk;
        }
        x[k] = col[k] * xk;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{builtin, configuration, dynamics, BaseKind};

    fn humanoid_factor() -> (Model, Data) {
        let model = builtin::humanoid(BaseKind::Floating);
        let mut data = Data::new(&model);
        let mut rng = configuration::SplitMix64::new(3);
        let mut q = configuration::neutral(&model);
        for x in &mut q[7..] {
            *x += 0.4 * (rng.uniform() - 0.5);
        }
        let v: Vec<f64> = (0..model.nv).map(|_| rng.uniform() - 0.5).collect();
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        (model, data)
    }

    /// U x undoes U⁻¹ x, and matches the dense product with the factor.
    #[test]
    fn multiply_by_the_factor() {
        let (model, data) = humanoid_factor();
        let nv = model.nv;
        let mut rng = configuration::SplitMix64::new(4);
        let x0: Vec<f64> = (0..nv).map(|_| rng.uniform() - 0.5).collect();
        let mut x = x0.clone();
        mul_u(&model, &data.chol_u, &mut x);
        let want = data.chol_u.upper_triangle() * nalgebra::DVector::from_column_slice(&x0);
        let mut back = x.clone();
        solve_u(&model, &data.chol_u, &mut back);
        for d in 0..nv {
            assert!(
                (x[d] - want[d]).abs() < 1e-12 * want.amax().max(1.0),
                "U x [{d}]"
            );
            assert!((back[d] - x0[d]).abs() < 1e-12, "U⁻¹ U x [{d}]");
        }
    }
}
