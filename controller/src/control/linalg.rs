//! Dense kernels on contiguous slices, for preallocated outputs. nalgebra's `gemm` packs its
//! operands in temporary buffers (a heap allocation per call); these do not. Column-major
//! throughout: every kernel walks columns, never rows.

use nalgebra::DMatrix;

/// Σ aᵢ bᵢ over the shorter of the two, in four partial sums (so the compiler can use SIMD).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    let mut t = (s[0] + s[2]) + (s[1] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// y ← y + α x (over the shorter of the two).
#[inline]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

/// Column `c` of `m`, its first `rows` entries.
#[inline]
pub fn col(m: &DMatrix<f64>, c: usize, rows: usize) -> &[f64] {
    let n = m.nrows();
    &m.as_slice()[c * n..c * n + rows]
}

/// Column `c` of `m`, its first `rows` entries, mutable.
#[inline]
pub fn col_mut(m: &mut DMatrix<f64>, c: usize, rows: usize) -> &mut [f64] {
    let n = m.nrows();
    &mut m.as_mut_slice()[c * n..c * n + rows]
}

/// y ← y + α A x for the leading `rows × x.len()` block of `a` (a sum of column axpys).
#[inline]
pub fn gemv_acc(alpha: f64, a: &DMatrix<f64>, rows: usize, x: &[f64], y: &mut [f64]) {
    for (c, &xc) in x.iter().enumerate() {
        if xc != 0.0 {
            axpy(alpha * xc, col(a, c, rows), &mut y[..rows]);
        }
    }
}
