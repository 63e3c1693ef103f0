//! Eigen-decomposition of a small symmetric matrix in place (cyclic Jacobi), for the
//! feasibility analysis of Eq. 22–23: no allocation, accurate small eigenvalues.

use nalgebra::DMatrix;

/// Decompose the leading `n × n` block of the symmetric `a` (destroyed): `vals[..n]` get the
/// eigenvalues and the first `n` columns of `vecs` (leading block) the eigenvectors.
pub fn symmetric_eigen(a: &mut DMatrix<f64>, n: usize, vecs: &mut DMatrix<f64>, vals: &mut [f64]) {
    for i in 0..n {
        for j in 0..n {
            vecs[(i, j)] = if i == j { 1.0 } else { 0.0 };
        }
    }
    let scale: f64 = (0..n).map(|i| a[(i, i)].abs()).fold(0.0, f64::max);
    for _sweep in 0..50 {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        if off.sqrt() <= 1e-15 * scale.max(f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                // Rotation annihilating a[p, q] (Golub & Van Loan, Alg. 8.4.1).
                let tau = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
                let t = if tau == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = t * c;
                rotate_columns(a, n, p, q, c, s);
                for k in 0..n {
                    let apk = a[(p, k)];
                    let aqk = a[(q, k)];
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
                rotate_columns(vecs, n, p, q, c, s);
            }
        }
    }
    for i in 0..n {
        vals[i] = a[(i, i)];
    }
}

/// Columns p, q of the leading n rows ← the Givens rotation (c, s) of them.
#[inline]
fn rotate_columns(m: &mut DMatrix<f64>, n: usize, p: usize, q: usize, c: f64, s: f64) {
    for k in 0..n {
        let mp = m[(k, p)];
        let mq = m[(k, q)];
        m[(k, p)] = c * mp - s * mq;
        m[(k, q)] = s * mp + c * mq;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reconstructs_a_rank_deficient_matrix() {
        // B Bᵀ with B 5×3: rank 3, two zero eigenvalues.
        let b = DMatrix::from_fn(5, 3, |i, j| (0.5 + i as f64).powi(j as i32)); // Vandermonde
        let m = &b * b.transpose();
        let mut a = DMatrix::zeros(6, 6);
        a.view_mut((0, 0), (5, 5)).copy_from(&m);
        let mut vecs = DMatrix::zeros(6, 6);
        let mut vals = [0.0; 6];
        symmetric_eigen(&mut a, 5, &mut vecs, &mut vals);
        let v = vecs.view((0, 0), (5, 5));
        let rebuilt = v
            * DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&vals[..5]))
            * v.transpose();
        assert!((rebuilt - &m).amax() < 1e-13 * m.amax());
        assert!((v.transpose() * v - DMatrix::identity(5, 5)).amax() < 1e-13);
        let small = vals[..5].iter().filter(|x| x.abs() < 1e-12).count();
        assert_eq!(small, 2, "eigenvalues {vals:?}");
    }
}
