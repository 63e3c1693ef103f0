//! The small strictly convex QP of the contact step, min ½|y|² subject to A y ≥ b, by the
//! dual active-set method of Goldfarb & Idnani (Math. Programming 27, 1983) with H = I:
//! start at the unconstrained minimum y = 0, add the most violated constraint, step in the
//! null space of the active normals while the multipliers stay ≥ 0, drop the one that would
//! turn negative. Every iterate is optimal for the constraints it has seen, so it stops at
//! the exact optimum in a finite number of steps, or proves the set empty. Preallocated:
//! no allocation per solve.

use crate::linalg::{axpy, copy_block, dot};
use nalgebra::DMatrix;

/// Why a solve gave no point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpError {
    /// No y satisfies every constraint.
    Infeasible,
    /// The iteration bound was reached (degenerate constraints); treated as infeasible.
    Stalled,
}

/// Workspace for up to `n` unknowns and `m` constraints.
#[derive(Clone, Debug)]
pub struct Qp {
    n: usize,
    /// The solution of the last solve.
    pub y: Vec<f64>,
    /// The active constraints and their multipliers.
    active: Vec<usize>,
    u: Vec<f64>,
    /// NᵀN of the active normals, a copy for its Cholesky factor, Nᵀa_p and r.
    gram: DMatrix<f64>,
    ntn: DMatrix<f64>,
    nta: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
}

impl Qp {
    pub fn new(n: usize) -> Self {
        Self {
            n,
            y: vec![0.0; n],
            active: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            gram: DMatrix::zeros(n, n),
            ntn: DMatrix::zeros(n, n),
            nta: vec![0.0; n],
            r: vec![0.0; n],
            z: vec![0.0; n],
        }
    }

    /// Use the first `n` unknowns only (at most the size it was made for).
    pub fn set_unknowns(&mut self, n: usize) {
        assert!(
            n <= self.ntn.nrows(),
            "more unknowns than the workspace holds"
        );
        self.n = n;
    }

    /// min ½|y|² s.t. a_i · y ≥ b_i for i < m, with a_i column i of `a` (its first n
    /// entries: one constraint per column, contiguous), of unit norm so that `tol` is a
    /// distance. On success `self.y` is the solution and every constraint holds to `tol`.
    pub fn solve(
        &mut self,
        a: &DMatrix<f64>,
        b: &[f64],
        m: usize,
        tol: f64,
    ) -> Result<(), QpError> {
        let (n, ld) = (self.n, a.nrows());
        let row = |i: usize| &a.as_slice()[i * ld..i * ld + n];
        self.y.fill(0.0);
        self.active.clear();
        self.u.clear();
        let slack = |y: &[f64], i: usize| dot(row(i), &y[..n]) - b[i];
        for _ in 0..(4 * m + 8 * n + 16) {
            // The most violated constraint.
            // (A violation counts beyond tol relative to the row's scale and the point's,
            // so that round-off never re-enters a constraint just added.)
            let ymax = self.y[..n].iter().fold(1.0f64, |a, y| a.max(y.abs()));
            let mut p = usize::MAX;
            let mut worst = 0.0;
            for i in 0..m {
                let s = slack(&self.y, i);
                if s < -tol * (ymax + b[i].abs()) && s < worst {
                    worst = s;
                    p = i;
                }
            }
            if p == usize::MAX {
                return Ok(());
            }
            // Nᵀ a_p, kept in step with the active set (the Gram NᵀN is kept as it grows).
            for (j, &i) in self.active.iter().enumerate() {
                self.nta[j] = dot(row(i), row(p));
            }
            let mut up = 0.0;
            // Steps until p joins the active set (or the problem is shown infeasible).
            loop {
                let q = self.active.len();
                // r = (NᵀN)⁻¹ Nᵀ a_p, z = a_p − N r.
                copy_block(&self.gram, &mut self.ntn, q, q);
                if !spd_solve(&mut self.ntn, q, &self.nta[..q], &mut self.r[..q]) {
                    return Err(QpError::Stalled);
                }
                self.z[..n].copy_from_slice(row(p));
                for (j, &i) in self.active.iter().enumerate() {
                    axpy(-self.r[j], row(i), &mut self.z[..n]);
                }
                // Partial step: the first active multiplier to reach zero.
                let mut t2 = f64::INFINITY;
                let mut drop = usize::MAX;
                for j in 0..q {
                    if self.r[j] > 1e-14 {
                        let t = self.u[j] / self.r[j];
                        if t < t2 {
                            t2 = t;
                            drop = j;
                        }
                    }
                }
                let zz = dot(&self.z[..n], &self.z[..n]);
                // Unit rows: z below 1e-6 in length means a_p lies in the active span, and so
                // does a step beyond 1e10 (a nearly dependent row: taken, it cycles).
                let t1 = match -slack(&self.y, p) / zz {
                    t if q < n && zz > 1e-12 && t < 1e10 => t,
                    _ => f64::INFINITY,
                };
                let t = t1.min(t2);
                if !t.is_finite() {
                    return Err(QpError::Infeasible);
                }
                if t1.is_finite() {
                    axpy(t, &self.z[..n], &mut self.y[..n]);
                }
                for j in 0..q {
                    self.u[j] -= t * self.r[j];
                }
                up += t;
                if t == t1 {
                    for j in 0..q {
                        self.gram[(q, j)] = self.nta[j];
                        self.gram[(j, q)] = self.nta[j];
                    }
                    self.gram[(q, q)] = dot(row(p), row(p));
                    self.active.push(p);
                    self.u.push(up);
                    break;
                }
                self.drop_active(drop);
            }
        }
        Err(QpError::Stalled)
    }

    /// Active constraint `j` leaves: its multiplier, its Nᵀa_p entry and its row and column
    /// of the Gram.
    fn drop_active(&mut self, j: usize) {
        let q = self.active.len();
        self.active.remove(j);
        self.u.remove(j);
        self.nta.copy_within(j + 1..q, j);
        for c in 0..q {
            for r in j..q - 1 {
                self.gram[(r, c)] = self.gram[(r + 1, c)];
            }
        }
        for c in j..q - 1 {
            for r in 0..q - 1 {
                self.gram[(r, c)] = self.gram[(r, c + 1)];
            }
        }
    }
}

/// Solve S x = rhs for the leading q × q block of the symmetric positive definite S (its
/// lower triangle overwritten by the Cholesky factor). False when S is singular.
fn spd_solve(s: &mut DMatrix<f64>, q: usize, rhs: &[f64], x: &mut [f64]) -> bool {
    for j in 0..q {
        let mut d = s[(j, j)];
        for k in 0..j {
            d -= s[(j, k)] * s[(j, k)];
        }
        if d <= 1e-18 {
            return false;
        }
        let d = d.sqrt();
        s[(j, j)] = d;
        for i in j + 1..q {
            let mut v = s[(i, j)];
            for k in 0..j {
                v -= s[(i, k)] * s[(j, k)];
            }
            s[(i, j)] = v / d;
        }
    }
    for i in 0..q {
        let mut v = rhs[i];
        for k in 0..i {
            v -= s[(i, k)] * x[k];
        }
        x[i] = v / s[(i, i)];
    }
    for i in (0..q).rev() {
        let mut v = x[i];
        for k in i + 1..q {
            v -= s[(k, i)] * x[k];
        }
        x[i] = v / s[(i, i)];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against a brute force over active sets on random small problems: the same optimum,
    /// or both infeasible.
    #[test]
    fn matches_the_optimum_of_every_active_set_or_proves_infeasibility() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let (n, m) = (3, 6);
        let mut qp = Qp::new(n);
        let (mut solved, mut infeasible) = (0, 0);
        for _ in 0..400 {
            // One constraint per column (the layout `solve` takes).
            let mut a = DMatrix::zeros(n, m);
            let mut b = vec![0.0; m];
            for i in 0..m {
                let row: Vec<f64> = (0..n).map(|_| rnd()).collect();
                let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt();
                for c in 0..n {
                    a[(c, i)] = row[c] / norm;
                }
                b[i] = rnd();
            }
            // Brute force: every subset of ≤ n constraints held with equality.
            let mut best: Option<(f64, Vec<f64>)> = None;
            for mask in 0u32..(1 << m) {
                let idx: Vec<usize> = (0..m).filter(|i| mask >> i & 1 == 1).collect();
                if idx.len() > n {
                    continue;
                }
                // y = Nᵀ λ with N Nᵀ λ = b_S (the projection of 0 on the face).
                let k = idx.len();
                let mut g = DMatrix::zeros(k, k);
                for (r, &i) in idx.iter().enumerate() {
                    for (c, &j) in idx.iter().enumerate() {
                        g[(r, c)] = (0..n).map(|d| a[(d, i)] * a[(d, j)]).sum();
                    }
                }
                let rhs = nalgebra::DVector::from_iterator(k, idx.iter().map(|&i| b[i]));
                let lam = if k == 0 {
                    rhs
                } else {
                    match g.clone().lu().solve(&rhs) {
                        Some(l) => l,
                        None => continue,
                    }
                };
                if lam.iter().any(|l| *l < -1e-12) {
                    continue;
                }
                let y: Vec<f64> = (0..n)
                    .map(|d| {
                        idx.iter()
                            .zip(lam.iter())
                            .map(|(&i, l)| a[(d, i)] * l)
                            .sum()
                    })
                    .collect();
                let ok =
                    (0..m).all(|i| (0..n).map(|d| a[(d, i)] * y[d]).sum::<f64>() >= b[i] - 1e-9);
                let f: f64 = y.iter().map(|x| x * x).sum();
                if ok && best.as_ref().is_none_or(|(bf, _)| f < *bf) {
                    best = Some((f, y));
                }
            }
            match (qp.solve(&a, &b, m, 1e-12), best) {
                (Ok(()), Some((_, y))) => {
                    solved += 1;
                    for d in 0..n {
                        assert!((qp.y[d] - y[d]).abs() < 1e-8, "{:?} vs {:?}", qp.y, y);
                    }
                }
                (Err(QpError::Infeasible), None) => infeasible += 1,
                (got, best) => panic!("qp {got:?}, brute force {best:?}"),
            }
        }
        assert!(
            solved > 50 && infeasible > 10,
            "{solved} solved, {infeasible} infeasible"
        );
    }
}
