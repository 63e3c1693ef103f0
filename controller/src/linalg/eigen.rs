//! Eigen-decomposition of a small symmetric matrix without allocation, for the feasibility
//! analysis of Eq. 22–23: Householder reduction to tridiagonal form, then implicit QR steps
//! with Wilkinson shifts (Golub & Van Loan, Alg. 8.3.1 and 8.3.3); for the eigenvalues alone,
//! the same steps in their root-free form (Pal–Walker–Kahan; Parlett, *The Symmetric
//! Eigenvalue Problem*, Sec. 8-15), which needs no square root per rotation.
//!
//! The eigenvectors U = Q G₁ G₂ … (Q the Householder product, Gᵢ the QR rotations) are either
//! accumulated ([`SymmetricEigen::decompose`]) or kept implicit
//! ([`SymmetricEigen::decompose_values`]): the reflectors and a log of the rotations, enough to
//! apply Uᵀ and U to a few vectors at O(n²) each instead of O(n³) for U itself.

use super::{dot, fma_dispatch, gemv_into, madd, reflector};
use nalgebra::DMatrix;

/// What the QR steps do with their rotations.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rotations {
    /// Rotate the columns of `vectors` along.
    Accumulate,
    /// Log them, to apply U later.
    Log,
}

/// One Givens rotation of the QR steps, acting on entries `k`, `k + 1`.
#[derive(Clone, Copy, Debug)]
struct Rotation {
    k: usize,
    c: f64,
    s: f64,
}

/// Preallocated workspace for matrices of up to `capacity` rows.
#[derive(Clone, Debug)]
pub struct SymmetricEigen {
    /// Eigenvectors, leading `n × n` block after [`SymmetricEigen::decompose`].
    pub vectors: DMatrix<f64>,
    /// Eigenvalues, first `n` entries (not sorted).
    pub values: Vec<f64>,
    off: Vec<f64>,
    /// Householder vectors: reflector k in column k, rows k + 1..n (zero: no reflection).
    house: DMatrix<f64>,
    w: Vec<f64>,
    /// The tridiagonal before the QR steps (to restart them when the log overflows).
    diag0: Vec<f64>,
    off0: Vec<f64>,
    /// Rotations of the QR steps in order (implicit mode), never grown past its capacity.
    log: Vec<Rotation>,
    /// Size of the last decomposition and whether U was accumulated into `vectors`.
    n: usize,
    explicit: bool,
}

impl SymmetricEigen {
    pub fn new(capacity: usize) -> Self {
        // The QR steps typically take one to two sweeps per eigenvalue (≈ n² rotations);
        // beyond 8 n² the decomposition falls back to accumulating U.
        Self::with_log(capacity, 8 * capacity * capacity)
    }

    fn with_log(capacity: usize, log: usize) -> Self {
        SymmetricEigen {
            vectors: DMatrix::zeros(capacity, capacity),
            values: vec![0.0; capacity],
            off: vec![0.0; capacity],
            house: DMatrix::zeros(capacity, capacity),
            w: vec![0.0; capacity],
            diag0: vec![0.0; capacity],
            off0: vec![0.0; capacity],
            log: Vec::with_capacity(log),
            n: 0,
            explicit: true,
        }
    }

    /// Decompose the leading `n × n` block of the symmetric `a` (destroyed): afterwards
    /// `a = V diag(values) Vᵀ` with V the leading block of `vectors`, orthonormal.
    pub fn decompose(&mut self, a: &mut DMatrix<f64>, n: usize) {
        self.tridiagonalize(a, n);
        self.accumulate_q(n);
        self.tridiagonal_qr(n, Rotations::Accumulate);
        self.explicit = true;
    }

    /// The eigenvalues of the leading `n × n` block of the symmetric `a` (destroyed) into
    /// `values`, without U.
    pub fn eigenvalues(&mut self, a: &mut DMatrix<f64>, n: usize) {
        self.tridiagonalize(a, n);
        self.tridiagonal_values(n);
    }

    /// Like [`SymmetricEigen::decompose`] but leaves `vectors` alone: U is applied with
    /// [`SymmetricEigen::to_eigenbasis`] and [`SymmetricEigen::from_eigenbasis`].
    pub fn decompose_values(&mut self, a: &mut DMatrix<f64>, n: usize) {
        self.tridiagonalize(a, n);
        self.diag0[..n].copy_from_slice(&self.values[..n]);
        self.off0[..n].copy_from_slice(&self.off[..n]);
        self.explicit = !self.tridiagonal_qr(n, Rotations::Log);
        if self.explicit {
            // The log overflowed: restart the QR steps, accumulating U.
            self.values[..n].copy_from_slice(&self.diag0[..n]);
            self.off[..n].copy_from_slice(&self.off0[..n]);
            self.accumulate_q(n);
            self.tridiagonal_qr(n, Rotations::Accumulate);
        }
    }

    /// x ← Uᵀ x for the last decomposition, on two vectors at once (a pair per entry, the
    /// first `n` entries; `tmp` alike).
    pub fn to_eigenbasis(&self, x: &mut [[f64; 2]], tmp: &mut [[f64; 2]]) {
        let n = self.n;
        if self.explicit {
            let ld = self.vectors.nrows();
            let v = self.vectors.as_slice();
            for (i, t) in tmp[..n].iter_mut().enumerate() {
                *t = [0.0; 2];
                for (x, u) in x[..n].iter().zip(&v[i * ld..i * ld + n]) {
                    t[0] += u * x[0];
                    t[1] += u * x[1];
                }
            }
            x[..n].copy_from_slice(&tmp[..n]);
            return;
        }
        for k in 0..n.saturating_sub(2) {
            self.reflect(k, x);
        }
        for g in &self.log {
            let (a, b) = (x[g.k], x[g.k + 1]);
            for l in 0..2 {
                x[g.k][l] = g.c * a[l] + g.s * b[l];
                x[g.k + 1][l] = g.c * b[l] - g.s * a[l];
            }
        }
    }

    /// x ← U x for the last decomposition, on two vectors at once (as
    /// [`SymmetricEigen::to_eigenbasis`]).
    pub fn from_eigenbasis(&self, x: &mut [[f64; 2]], tmp: &mut [[f64; 2]]) {
        let n = self.n;
        if self.explicit {
            let ld = self.vectors.nrows();
            let v = self.vectors.as_slice();
            tmp[..n].fill([0.0; 2]);
            for (i, xi) in x[..n].iter().enumerate() {
                for (t, u) in tmp[..n].iter_mut().zip(&v[i * ld..i * ld + n]) {
                    t[0] += xi[0] * u;
                    t[1] += xi[1] * u;
                }
            }
            x[..n].copy_from_slice(&tmp[..n]);
            return;
        }
        for g in self.log.iter().rev() {
            let (a, b) = (x[g.k], x[g.k + 1]);
            for l in 0..2 {
                x[g.k][l] = g.c * a[l] - g.s * b[l];
                x[g.k + 1][l] = g.s * a[l] + g.c * b[l];
            }
        }
        for k in (0..n.saturating_sub(2)).rev() {
            self.reflect(k, x);
        }
    }

    /// x ← H_k x with H_k = I − 2 v vᵀ, v in column k of `house`, on both vectors.
    fn reflect(&self, k: usize, x: &mut [[f64; 2]]) {
        let n = self.n;
        let ld = self.house.nrows();
        let v = &self.house.as_slice()[k * ld + k + 1..k * ld + n];
        let mut t = [0.0; 2];
        for (x, v) in x[k + 1..n].iter().zip(v) {
            t[0] += v * x[0];
            t[1] += v * x[1];
        }
        for (x, v) in x[k + 1..n].iter_mut().zip(v) {
            x[0] -= 2.0 * t[0] * v;
            x[1] -= 2.0 * t[1] * v;
        }
    }

    /// A = Q T Qᵀ: T's diagonal into `values`, sub-diagonal into `off`, the reflectors of Q
    /// into `house`.
    fn tridiagonalize(&mut self, a: &mut DMatrix<f64>, n: usize) {
        self.n = n;
        let lda = a.nrows();
        let a = a.as_mut_slice();
        let ldh = self.house.nrows();
        let house = self.house.as_mut_slice();
        let w = &mut self.w;
        for k in 0..n.saturating_sub(2) {
            // Householder H = I − 2h u uᵀ with u = a[k+1.., k] − α e₁, h = 1 / ‖u‖², so that
            // H a[k+1.., k] = α e₁.
            let ak = &a[k * lda + k + 1..k * lda + n];
            let x0 = ak[0];
            let (alpha, unorm2) = reflector(x0, dot(ak, ak));
            let v = &mut house[k * ldh + k + 1..k * ldh + n];
            self.off[k] = a[k * lda + k + 1];
            if unorm2 <= f64::MIN_POSITIVE {
                v.fill(0.0);
                continue;
            }
            self.off[k] = alpha;
            v.copy_from_slice(ak);
            v[0] = x0 - alpha;
            // Trailing block ← H A H = A − 2 u wᵀ − 2 w uᵀ with p = A u and
            // w = h p − h² (uᵀp) u, on the full (symmetric) block: one blocked gemv (which
            // does not wait for h's division), one fused update per column.
            let m = n - k - 1;
            let t0 = (k + 1) * lda + k + 1;
            gemv_into(1.0, &a[t0..], lda, m, v, w);
            let h = 1.0 / unorm2;
            let up = h * h * dot(&w[..m], v);
            for (wi, ui) in w[..m].iter_mut().zip(v.iter()) {
                *wi = h * *wi - up * ui;
            }
            syr2_kernel(&mut a[t0..], lda, v, &w[..m]);
            // The reflector kept as v = u / ‖u‖ (H = I − 2 v vᵀ) for U.
            let s = h.sqrt();
            for x in v.iter_mut() {
                *x *= s;
            }
        }
        for i in 0..n {
            self.values[i] = a[i * lda + i];
        }
        if n >= 2 {
            self.off[n - 2] = a[(n - 2) * lda + n - 1];
        }
        if n >= 1 {
            self.off[n - 1] = 0.0;
        }
    }

    /// `vectors` ← Q = H₀ H₁ … by backward accumulation (each reflector touches a trailing
    /// block only, column by column).
    fn accumulate_q(&mut self, n: usize) {
        let ld = self.vectors.nrows();
        let ldh = self.house.nrows();
        let q = self.vectors.as_mut_slice();
        for j in 0..n {
            q[j * ld..j * ld + n].fill(0.0);
            q[j * ld + j] = 1.0;
        }
        let house = self.house.as_slice();
        for k in (0..n.saturating_sub(2)).rev() {
            let v = &house[k * ldh + k + 1..k * ldh + n];
            for j in k + 1..n {
                let c = &mut q[j * ld + k + 1..j * ld + n];
                let t = 2.0 * dot(v, c);
                if t != 0.0 {
                    for (x, v) in c.iter_mut().zip(v) {
                        *x -= t * v;
                    }
                }
            }
        }
    }

    /// Diagonalise the tridiagonal (values, off) by implicit shifted QR steps, rotating the
    /// columns of `vectors` along, logging the rotations or neither (`rotations`). `false`
    /// when the log is full (nothing accumulated then).
    fn tridiagonal_qr(&mut self, n: usize, rotations: Rotations) -> bool {
        let (d, e) = (&mut self.values, &mut self.off);
        let ld = self.vectors.nrows();
        let z = self.vectors.as_mut_slice();
        let log = &mut self.log;
        log.clear();
        // Householder reduction already limits the accuracy to ε‖A‖ absolute, so an
        // off-diagonal below ε‖T‖ (Gershgorin bound) is as good as zero: a cluster of
        // numerically zero eigenvalues (the directions higher levels took) deflates at once.
        let norm = (0..n)
            .map(|i| d[i].abs() + e[i].abs() + if i > 0 { e[i - 1].abs() } else { 0.0 })
            .fold(0.0, f64::max);
        let tol = f64::EPSILON * norm;
        let negligible = |e: f64, _a: f64, _b: f64| e.abs() <= tol;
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
            if rotations == Rotations::Log && log.capacity() - log.len() < hi - lo {
                return false;
            }
            // Wilkinson shift from the trailing 2 × 2 block.
            let delta = 0.5 * (d[hi - 1] - d[hi]);
            let b2 = e[hi - 1] * e[hi - 1];
            let sign = if delta >= 0.0 { 1.0 } else { -1.0 };
            let mu = d[hi] - b2 / (delta + sign * (delta * delta + b2).sqrt());
            let (mut x, mut y) = (d[lo] - mu, e[lo]);
            for k in lo..hi {
                // Rotation G with Gᵀ (x, y) = (r, 0); x, y are O(‖A‖), so x² + y² neither
                // overflows nor underflows unless both are below 1e-154 (then: hypot).
                let r2 = x * x + y * y;
                let r = if r2 >= f64::MIN_POSITIVE {
                    r2.sqrt()
                } else {
                    x.hypot(y)
                };
                let (c, s) = if r == 0.0 {
                    (1.0, 0.0)
                } else {
                    let inv = 1.0 / r;
                    (x * inv, y * inv)
                };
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
                if rotations == Rotations::Accumulate {
                    let (left, right) = z.split_at_mut((k + 1) * ld);
                    let zk = &mut left[k * ld..k * ld + n];
                    let zk1 = &mut right[..n];
                    for (p, q) in zk.iter_mut().zip(zk1.iter_mut()) {
                        let (u, w) = (*p, *q);
                        *p = c * u + s * w;
                        *q = c * w - s * u;
                    }
                } else {
                    log.push(Rotation { k, c, s });
                }
            }
        }
        true
    }

    /// Eigenvalues of the tridiagonal (values, off) into `values`: the shifted QR steps of
    /// [`SymmetricEigen::tridiagonal_qr`] carried on the squared off-diagonal e², where a
    /// rotation needs c², s² only (one reciprocal, no square root), and a 2 × 2 block is
    /// solved in closed form.
    fn tridiagonal_values(&mut self, n: usize) {
        let (d, e2) = (&mut self.values[..n], &mut self.off[..n]);
        // The deflation test of the QR steps, |e| ≤ ε‖T‖, squared.
        let norm = (0..n)
            .map(|i| d[i].abs() + e2[i].abs() + if i > 0 { e2[i - 1].abs() } else { 0.0 })
            .fold(0.0, f64::max);
        let tol2 = (f64::EPSILON * norm).powi(2);
        for e in e2.iter_mut() {
            *e *= *e;
        }
        let mut hi = n.saturating_sub(1);
        let mut iterations = 0;
        while hi > 0 && iterations < 64 * n {
            if e2[hi - 1] <= tol2 {
                e2[hi - 1] = 0.0;
                hi -= 1;
                continue;
            }
            let mut lo = hi - 1;
            while lo > 0 && e2[lo - 1] > tol2 {
                lo -= 1;
            }
            iterations += 1;
            let delta = 0.5 * (d[hi - 1] - d[hi]);
            let b2 = e2[hi - 1];
            let root = (delta * delta + b2).sqrt();
            if lo + 1 == hi {
                // The eigenvalues of [[a, b], [b, c]]: (a + c)/2 ± √(δ² + b²).
                let mid = 0.5 * (d[lo] + d[hi]);
                d[lo] = mid + root;
                d[hi] = mid - root;
                e2[lo] = 0.0;
                if lo == 0 {
                    break;
                }
                hi = lo - 1;
                continue;
            }
            // Wilkinson shift, then the bulge chase with c² = p / r, s² = e² / r.
            let sigma = d[hi] - b2 / (delta + root.copysign(delta));
            let (mut c, mut s) = (1.0, 0.0);
            let mut gamma = d[lo] - sigma;
            let mut p = gamma * gamma;
            for k in lo..hi {
                let bb = e2[k];
                let r = p + bb;
                if k > lo {
                    e2[k - 1] = s * r;
                }
                // γ = c (α − σ) − s γ_old with c = p / r, s = e² / r is ν / r for
                // ν = p (α − σ) − e² γ_old, and the next p = γ² / c is ν² / (r p). ν and
                // 1 / p are formed while 1 / r is: the chain from one p to the next is one
                // addition, one division and one product.
                let alpha = d[k + 1];
                let nu = p * (alpha - sigma) - bb * gamma;
                let (inv, inv_p) = (1.0 / r, 1.0 / p);
                let old_c = c;
                c = p * inv;
                s = bb * inv;
                let old_gamma = gamma;
                gamma = nu * inv;
                d[k] = old_gamma + (alpha - gamma);
                p = if p != 0.0 {
                    nu * nu * inv_p * inv
                } else {
                    old_c * bb
                };
            }
            e2[hi - 1] = s * p;
            d[hi] = sigma + gamma;
        }
    }
}

fma_dispatch! {
    /// A ← A − 2 v wᵀ − 2 w vᵀ on the leading `v.len()` square block of A (column-major, `ld`
    /// apart): one fused update a column (fused multiply-adds where the CPU has them).
    fn syr2_kernel, syr2_kernel_fma => syr2_columns(a: &mut [f64], ld: usize, v: &[f64], w: &[f64])
}

/// The body of [`syr2_kernel`].
#[inline(always)]
fn syr2_columns<const FMA: bool>(a: &mut [f64], ld: usize, v: &[f64], w: &[f64]) {
    let m = v.len().min(w.len());
    for j in 0..m {
        let (vj, wj) = (-2.0 * v[j], -2.0 * w[j]);
        for ((x, &vi), &wi) in a[j * ld..j * ld + m].iter_mut().zip(v).zip(w) {
            *x = madd::<FMA>(vj, wi, madd::<FMA>(wj, vi, *x));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// Both bodies of syr2_kernel against A − 2 v wᵀ − 2 w vᵀ.
    #[test]
    fn syr2_both_paths() {
        let (ld, m) = (9, 7);
        let a0 = DMatrix::from_fn(ld, m, |i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.5);
        let v = DVector::from_fn(m, |i, _| (i as f64 * 0.37).sin());
        let w = DVector::from_fn(m, |i, _| (i as f64 * 0.71).cos());
        let mut want = a0.clone();
        let update = 2.0 * (&v * w.transpose() + &w * v.transpose());
        let mut block = want.view_mut((0, 0), (m, m));
        block -= &update;
        let close = |a: &DMatrix<f64>| (a - &want).amax() < 1e-15;
        let mut a = a0.clone();
        syr2_columns::<false>(a.as_mut_slice(), ld, v.as_slice(), w.as_slice());
        assert!(close(&a), "portable");
        #[cfg(target_arch = "x86_64")]
        if crate::linalg::has_avx2_fma() {
            let mut a = a0.clone();
            // SAFETY: the CPU has AVX2 and FMA, checked above.
            unsafe { syr2_kernel_fma(a.as_mut_slice(), ld, v.as_slice(), w.as_slice()) };
            assert!(close(&a), "AVX2 + FMA");
        }
    }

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
        // The values alone (root-free steps) are the same to the accuracy of either, ε‖A‖.
        let mut b = DMatrix::zeros(capacity, capacity);
        b.view_mut((0, 0), (n, n)).copy_from(m);
        let mut alone = SymmetricEigen::new(capacity);
        alone.eigenvalues(&mut b, n);
        let mut got = alone.values[..n].to_vec();
        let mut want = eig.values[..n].to_vec();
        got.sort_by(f64::total_cmp);
        want.sort_by(f64::total_cmp);
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() <= 1e-13 * scale,
                "eigenvalue alone {g} vs {w}"
            );
        }
        eig.values[..n].to_vec()
    }

    /// The implicit U of `decompose_values` (log or, when it overflows, the fallback)
    /// rebuilds A x = U diag(values) Uᵀ x, and U is orthonormal (‖U x‖ = ‖x‖).
    fn check_implicit(m: &DMatrix<f64>, eig: &mut SymmetricEigen) {
        let n = m.nrows();
        let mut a = DMatrix::zeros(eig.vectors.nrows(), eig.vectors.nrows());
        a.view_mut((0, 0), (n, n)).copy_from(m);
        eig.decompose_values(&mut a, n);
        let mut tmp = vec![[0.0; 2]; n];
        let scale = m.amax().max(1e-300);
        for j in 0..n {
            // Two vectors: A x for the first, ‖U y‖ = ‖y‖ for the second.
            let mut x: Vec<[f64; 2]> = (0..n).map(|i| [0.0, (i as f64 + 0.5).sin()]).collect();
            x[j][0] = 1.0;
            x[(j + 1) % n][0] -= 0.5;
            let first = DVector::from_fn(n, |i, _| x[i][0]);
            let want = m * &first;
            let norm = (0..n).map(|i| x[i][1] * x[i][1]).sum::<f64>().sqrt();
            eig.to_eigenbasis(&mut x, &mut tmp);
            for (x, v) in x.iter_mut().zip(&eig.values) {
                x[0] *= v;
            }
            eig.from_eigenbasis(&mut x, &mut tmp);
            let err = (DVector::from_fn(n, |i, _| x[i][0]) - want).amax();
            assert!(err < 1e-13 * scale, "n = {n}: A x off by {err}");
            let after = (0..n).map(|i| x[i][1] * x[i][1]).sum::<f64>().sqrt();
            assert!((after - norm).abs() < 1e-13 * norm, "U not orthonormal");
        }
    }

    #[test]
    fn implicit_vectors_and_their_fallback() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut logged = SymmetricEigen::new(24);
        let mut tiny_log = SymmetricEigen::with_log(24, 3);
        for n in 1..=24 {
            let b = DMatrix::from_fn(n, n, |_, _| rnd());
            let m = &b * b.transpose();
            check_implicit(&m, &mut logged);
            assert!(!logged.explicit, "n = {n}: the log overflowed");
            check_implicit(&m, &mut tiny_log);
            // A first sweep of n − 1 > 3 rotations cannot be logged.
            assert!(tiny_log.explicit || n <= 4, "n = {n}: no fallback");
        }
        check_implicit(&DMatrix::zeros(6, 6), &mut logged);
        check_implicit(&DMatrix::identity(24, 24), &mut logged);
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
