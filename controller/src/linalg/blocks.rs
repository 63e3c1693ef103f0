//! Dense kernels on contiguous slices, for preallocated outputs. nalgebra's `gemm` packs its
//! operands in temporary buffers (a heap allocation per call); these do not. Column-major
//! throughout: every kernel walks columns, never rows.

use nalgebra::DMatrix;

use super::kernels::{gemv_into, gemv_kernel};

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

/// The leading `rows × cols` block of `dst` ← that of `src`, column by column (nalgebra's
/// view copies go entry by entry).
pub fn copy_block(src: &DMatrix<f64>, dst: &mut DMatrix<f64>, rows: usize, cols: usize) {
    for c in 0..cols {
        col_mut(dst, c, rows).copy_from_slice(col(src, c, rows));
    }
}

/// The leading `cols × rows` block of `dst` ← the transpose of that `rows × cols` of `src`,
/// in blocks of two rows by two columns: a pair from each of two columns of `src` becomes a
/// pair in each of two columns of `dst` (two loads, two shuffles and two stores for four
/// entries, not four single moves).
pub fn transpose(src: &DMatrix<f64>, rows: usize, cols: usize, dst: &mut DMatrix<f64>) {
    let ld = dst.nrows();
    let d = dst.as_mut_slice();
    let mut j = 0;
    while j + 2 <= cols {
        let (c0, c1) = (col(src, j, rows), col(src, j + 1, rows));
        let pairs = c0.chunks_exact(2).zip(c1.chunks_exact(2));
        for (i, (a, b)) in pairs.enumerate() {
            let at = 2 * i * ld + j;
            d[at..at + 2].copy_from_slice(&[a[0], b[0]]);
            d[at + ld..at + ld + 2].copy_from_slice(&[a[1], b[1]]);
        }
        if rows % 2 == 1 {
            let at = (rows - 1) * ld + j;
            d[at..at + 2].copy_from_slice(&[c0[rows - 1], c1[rows - 1]]);
        }
        j += 2;
    }
    if j < cols {
        for (i, &x) in col(src, j, rows).iter().enumerate() {
            d[i * ld + j] = x;
        }
    }
}

/// The Householder reflector H = I − 2h u uᵀ (h = 1 / ‖u‖²) that takes a vector x, of first
/// entry `x0` and ‖x‖² = `norm2`, to α e₁: u = x − α e₁ with α = −sign(x₀) ‖x‖ (no
/// cancellation in x₀ − α). Returns (α, ‖u‖²), ‖u‖² = 2 |α| (|α| + |x₀|): no second square
/// root, and u need never be normalised.
#[inline]
pub fn reflector(x0: f64, norm2: f64) -> (f64, f64) {
    let alpha = if x0 >= 0.0 {
        -norm2.sqrt()
    } else {
        norm2.sqrt()
    };
    (alpha, 2.0 * alpha.abs() * (alpha.abs() + x0.abs()))
}

/// The leading `n × n` block of `m` ← I (the rest untouched).
pub fn set_identity(m: &mut DMatrix<f64>, n: usize) {
    for j in 0..n {
        let c = col_mut(m, j, n);
        c.fill(0.0);
        c[j] = 1.0;
    }
}

/// y ← y + α A x for the leading `rows × x.len()` block of `a`.
#[inline]
pub fn gemv_acc(alpha: f64, a: &DMatrix<f64>, rows: usize, x: &[f64], y: &mut [f64]) {
    gemv_kernel(alpha, a.as_slice(), a.nrows(), rows, x, y);
}

/// y ← α L x for a lower-triangular `l` (column c zero above row c; its leading
/// `rows × x.len()` block): each block of eight rows skips the columns that are zero there.
#[inline]
pub fn lower_times(alpha: f64, l: &DMatrix<f64>, rows: usize, x: &[f64], y: &mut [f64]) {
    let (a, ld) = (l.as_slice(), l.nrows());
    for i in (0..rows).step_by(8) {
        let cols = x.len().min(i + 8);
        let block = (rows - i).min(8);
        gemv_into(alpha, &a[i..], ld, block, &x[..cols], &mut y[i..]);
    }
}

/// y ← α A x for the leading `rows × x.len()` block of `a` (y's first `rows` entries).
#[inline]
pub fn times(alpha: f64, a: &DMatrix<f64>, rows: usize, x: &[f64], y: &mut [f64]) {
    gemv_into(alpha, a.as_slice(), a.nrows(), rows, x, y);
}
