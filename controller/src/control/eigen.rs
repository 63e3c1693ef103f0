//! Eigen-decomposition of a small symmetric matrix without allocation, for the feasibility
//! analysis of Eq. 22–23: Householder reduction to tridiagonal form, then implicit QR steps
//! with Wilkinson shifts (Golub & Van Loan, Alg. 8.3.1 and 8.3.3), eigenvectors accumulated.
//! About a fifth of the work of cyclic Jacobi at the sizes of a posture level (24 rows).

use nalgebra::DMatrix;

/// Preallocated workspace for matrices of up to `capacity` rows.
#[derive(Clone, Debug)]
pub struct SymmetricEigen {
    /// Eigenvectors, leading `n × n` block after [`SymmetricEigen::decompose`].
    pub vectors: DMatrix<f64>,
    /// Eigenvalues, first `n` entries (not sorted).
    pub values: Vec<f64>,
    off: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
}

impl SymmetricEigen {
    pub fn new(capacity: usize) -> Self {
        SymmetricEigen {
            vectors: DMatrix::zeros(capacity, capacity),
            values: vec![0.0; capacity],
            off: vec![0.0; capacity],
            v: vec![0.0; capacity],
            w: vec![0.0; capacity],
        }
    }

    /// Decompose the leading `n × n` block of the symmetric `a` (destroyed): afterwards
    /// `a = V diag(values) Vᵀ` with V the leading block of `vectors`, orthonormal.
    pub fn decompose(&mut self, a: &mut DMatrix<f64>, n: usize) {
        self.tridiagonalize(a, n);
        self.tridiagonal_qr(n);
    }

    /// A = Q T Qᵀ: T's diagonal into `values`, sub-diagonal into `off`, Q into `vectors`.
    fn tridiagonalize(&mut self, a: &mut DMatrix<f64>, n: usize) {
        let q = &mut self.vectors;
        for i in 0..n {
            for j in 0..n {
                q[(i, j)] = if i == j { 1.0 } else { 0.0 };
            }
        }
        let (v, w) = (&mut self.v, &mut self.w);
        for k in 0..n.saturating_sub(2) {
            // Householder H = I − 2 v vᵀ with H a[k+1.., k] = α e₁.
            let norm2: f64 = (k + 1..n).map(|i| a[(i, k)] * a[(i, k)]).sum();
            let x0 = a[(k + 1, k)];
            let alpha = if x0 >= 0.0 {
                -norm2.sqrt()
            } else {
                norm2.sqrt()
            };
            let vnorm2 = norm2 - x0 * x0 + (x0 - alpha) * (x0 - alpha);
            if vnorm2 <= f64::MIN_POSITIVE {
                continue;
            }
            let inv = 1.0 / vnorm2.sqrt();
            for i in k + 1..n {
                v[i] = a[(i, k)] * inv;
            }
            v[k + 1] = (x0 - alpha) * inv;
            // Trailing block ← H A H = A − 2 v wᵀ − 2 w vᵀ with p = A v, w = p − (vᵀp) v.
            let mut vp = 0.0;
            for j in k + 1..n {
                let mut s = 0.0;
                for i in k + 1..n {
                    s += a[(i, j)] * v[i];
                }
                w[j] = s;
                vp += s * v[j];
            }
            for i in k + 1..n {
                w[i] -= vp * v[i];
            }
            for j in k + 1..n {
                let (vj, wj) = (2.0 * v[j], 2.0 * w[j]);
                for i in k + 1..n {
                    a[(i, j)] -= v[i] * wj + w[i] * vj;
                }
            }
            a[(k + 1, k)] = alpha;
            a[(k, k + 1)] = alpha;
            for i in k + 2..n {
                a[(i, k)] = 0.0;
                a[(k, i)] = 0.0;
            }
            // Q ← Q H.
            for r in 0..n {
                let mut t = 0.0;
                for i in k + 1..n {
                    t += q[(r, i)] * v[i];
                }
                let t = 2.0 * t;
                for i in k + 1..n {
                    q[(r, i)] -= t * v[i];
                }
            }
        }
        for i in 0..n {
            self.values[i] = a[(i, i)];
            self.off[i] = if i + 1 < n { a[(i + 1, i)] } else { 0.0 };
        }
    }

    /// Diagonalise the tridiagonal (values, off) by implicit shifted QR steps, rotating the
    /// columns of `vectors` along.
    fn tridiagonal_qr(&mut self, n: usize) {
        let (d, e, z) = (&mut self.values, &mut self.off, &mut self.vectors);
        let negligible =
            |e: f64, a: f64, b: f64| e.abs() <= f64::EPSILON * (a.abs() + b.abs()) || e == 0.0;
        let mut hi = n.saturating_sub(1);
        let mut iterations = 0;
        while hi > 0 && iterations < 64 * n {
            if negligible(e[hi - 1], d[hi - 1], d[hi]) {
                e[hi - 1] = 0.0;
                hi -= 1;
                continue;
            }
            let mut lo = hi - 1;
            while lo > 0 && !negligible(e[lo - 1], d[lo - 1], d[lo]) {
                lo -= 1;
            }
            iterations += 1;
            // Wilkinson shift from the trailing 2 × 2 block.
            let delta = 0.5 * (d[hi - 1] - d[hi]);
            let b2 = e[hi - 1] * e[hi - 1];
            let sign = if delta >= 0.0 { 1.0 } else { -1.0 };
            let mu = d[hi] - b2 / (delta + sign * (delta * delta + b2).sqrt());
            let (mut x, mut y) = (d[lo] - mu, e[lo]);
            for k in lo..hi {
                // Rotation G with Gᵀ (x, y) = (r, 0).
                let r = x.hypot(y);
                let (c, s) = if r == 0.0 { (1.0, 0.0) } else { (x / r, y / r) };
                if k > lo {
                    e[k - 1] = r;
                }
                let (a, b, cc) = (d[k], e[k], d[k + 1]);
                d[k] = c * c * a + 2.0 * c * s * b + s * s * cc;
                d[k + 1] = s * s * a - 2.0 * c * s * b + c * c * cc;
                e[k] = c * s * (cc - a) + (c * c - s * s) * b;
                if k + 1 < hi {
                    // The bulge below the band, chased down by the next rotation.
                    x = e[k];
                    y = s * e[k + 1];
                    e[k + 1] *= c;
                }
                for i in 0..n {
                    let (zk, zk1) = (z[(i, k)], z[(i, k + 1)]);
                    z[(i, k)] = c * zk + s * zk1;
                    z[(i, k + 1)] = c * zk1 - s * zk;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn check(m: &DMatrix<f64>, capacity: usize) -> Vec<f64> {
        let n = m.nrows();
        let mut a = DMatrix::zeros(capacity, capacity);
        a.view_mut((0, 0), (n, n)).copy_from(m);
        let mut eig = SymmetricEigen::new(capacity);
        eig.decompose(&mut a, n);
        let v = eig.vectors.view((0, 0), (n, n));
        let vals = DVector::from_row_slice(&eig.values[..n]);
        let rebuilt = v * DMatrix::from_diagonal(&vals) * v.transpose();
        let scale = m.amax().max(1e-300);
        assert!((rebuilt - m).amax() < 1e-13 * scale, "A ≠ V Λ Vᵀ");
        assert!(
            (v.transpose() * v - DMatrix::identity(n, n)).amax() < 1e-13,
            "V not orthonormal"
        );
        eig.values[..n].to_vec()
    }

    #[test]
    fn reconstructs_a_rank_deficient_matrix() {
        // B Bᵀ with B 5×3: rank 3, two zero eigenvalues.
        let b = DMatrix::from_fn(5, 3, |i, j| (0.5 + i as f64).powi(j as i32)); // Vandermonde
        let vals = check(&(&b * b.transpose()), 6);
        let small = vals.iter().filter(|x| x.abs() < 1e-12).count();
        assert_eq!(small, 2, "eigenvalues {vals:?}");
    }

    #[test]
    fn random_sizes_and_degenerate_cases() {
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in 1..=30 {
            let b = DMatrix::from_fn(n, n, |_, _| rnd());
            check(&(&b + b.transpose()), 32);
        }
        // Identity (all equal), diagonal, repeated pairs, a zero matrix, 1×1 and 2×2.
        check(&DMatrix::identity(24, 24), 24);
        check(
            &DMatrix::from_diagonal(&DVector::from_fn(7, |i, _| i as f64 - 3.0)),
            8,
        );
        let vals = check(
            &DMatrix::from_diagonal(&DVector::from_row_slice(&[2.0, 2.0, 5.0, 5.0])),
            4,
        );
        let mut sorted = vals.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(sorted, [2.0, 2.0, 5.0, 5.0]);
        check(&DMatrix::zeros(5, 5), 5);
        check(&DMatrix::from_element(1, 1, 3.0), 1);
        let vals = check(&DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]), 2);
        let mut sorted = vals;
        sorted.sort_by(f64::total_cmp);
        assert!((sorted[0] - 1.0).abs() < 1e-15 && (sorted[1] - 3.0).abs() < 1e-15);
        // Widely spread eigenvalues: the small ones keep their absolute accuracy.
        let q = {
            let b = DMatrix::from_fn(6, 6, |_, _| rnd());
            b.qr().q()
        };
        let l = DVector::from_row_slice(&[1.0, 1e-2, 1e-4, 1e-6, 1e-9, 0.0]);
        let m = &q * DMatrix::from_diagonal(&l) * q.transpose();
        let mut vals = check(&m, 6);
        vals.sort_by(f64::total_cmp);
        for (got, want) in vals.iter().zip([0.0, 1e-9, 1e-6, 1e-4, 1e-2, 1.0]) {
            assert!((got - want).abs() < 1e-14, "{got} vs {want}");
        }
    }
}
