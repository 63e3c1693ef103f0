//! Dense kernels on column-major slices, with AVX2 + FMA builds chosen at run time: dot,
//! axpy, gemv, ger, and a small dense Cholesky (factor, pair of factors, solves, inverse of
//! the factor) for task-space matrices.

use nalgebra::DMatrix;

/// Σ aᵢ bᵢ over the shorter of the two, in four partial sums (so the compiler can use SIMD).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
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
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &mut y[..n]);
    let mut cy = y.chunks_exact_mut(4);
    let mut cx = x.chunks_exact(4);
    for (y, x) in (&mut cy).zip(&mut cx) {
        for k in 0..4 {
            y[k] += alpha * x[k];
        }
    }
    for (y, x) in cy.into_remainder().iter_mut().zip(cx.remainder()) {
        *y += alpha * x;
    }
}

/// This CPU has AVX2 and FMA (the standard library detects once and caches the answer).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// `a · b + c`, fused where `FMA` (only where the CPU has it: elsewhere `mul_add` is a
/// library call).
#[inline(always)]
pub(crate) fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        c + a * b
    }
}

/// `fn name(args)` running `body::<true>` compiled for AVX2 and FMA (as `fma_name`) on an
/// x86-64 that has them, `body::<false>` (the portable build) elsewhere; `body[x, ..]` passes
/// further const arguments after that one.
macro_rules! fma_dispatch {
    ($(#[$meta:meta])* $vis:vis fn $name:ident, $fma:ident => $body:ident $([$($extra:tt),+])? ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?) => {
        $(#[$meta])*
        #[inline]
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if $crate::linalg::has_avx2_fma() {
                // SAFETY: the CPU has both features, checked just above.
                return unsafe { $fma($($arg),*) };
            }
            $body::<false $($(, $extra)+)?>($($arg),*)
        }

        /// The AVX2 + FMA build of the function of the same name without `fma_`.
        ///
        /// # Safety
        /// The CPU must support AVX2 and FMA.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $fma($($arg: $ty),*) $(-> $ret)? {
            $body::<true $($(, $extra)+)?>($($arg),*)
        }
    };
}
pub(crate) use fma_dispatch;

fma_dispatch! {
    /// y ← y + α A x with A[i, c] = a[c · ld + i] (i < rows, c < x.len()): blocks of eight
    /// rows, then four, two and one, whose sums stay in registers while the columns stream by.
    ///
    /// On an x86-64 with AVX2 and FMA (checked once, then a cached flag) the same loops run
    /// compiled for them, with fused multiply-adds: four products per instruction instead of
    /// two, rounded once. Elsewhere the portable build's SSE2.
    pub(crate) fn gemv_kernel, gemv_kernel_fma => gemv_rows[true](
        alpha: f64, a: &[f64], ld: usize, rows: usize, x: &[f64], y: &mut [f64]
    )
}

fma_dispatch! {
    /// y ← α A x, as [`gemv_kernel`] but writing y (its first `rows` entries) instead of
    /// adding to it: no zeroing first.
    pub(crate) fn gemv_into, gemv_into_fma => gemv_rows[false](
        alpha: f64, a: &[f64], ld: usize, rows: usize, x: &[f64], y: &mut [f64]
    )
}

fma_dispatch! {
    /// A ← A + x yᵀ for A[i, c] = a[c · ld + i] (i < x.len(), c < y.len()): one axpy a column
    /// (fused where the CPU has it).
    pub(crate) fn ger_kernel, ger_kernel_fma => ger_columns(
        a: &mut [f64], ld: usize, x: &[f64], y: &[f64]
    )
}

/// The body of [`ger_kernel`].
#[inline(always)]
fn ger_columns<const FMA: bool>(a: &mut [f64], ld: usize, x: &[f64], y: &[f64]) {
    let n = x.len();
    for (c, &yc) in y.iter().enumerate() {
        for (ai, &xi) in a[c * ld..c * ld + n].iter_mut().zip(x) {
            *ai = madd::<FMA>(xi, yc, *ai);
        }
    }
}

/// y ← y + α A x (`ACC`) or y ← α A x; `FMA`: fused multiply-adds.
#[inline(always)]
fn gemv_rows<const FMA: bool, const ACC: bool>(
    alpha: f64,
    a: &[f64],
    ld: usize,
    rows: usize,
    x: &[f64],
    y: &mut [f64],
) {
    let mut i = 0;
    while i + 8 <= rows {
        gemv_block::<8, FMA, ACC>(alpha, a, ld, i, x, y);
        i += 8;
    }
    if i + 4 <= rows {
        gemv_block::<4, FMA, ACC>(alpha, a, ld, i, x, y);
        i += 4;
    }
    if i + 2 <= rows {
        gemv_block::<2, FMA, ACC>(alpha, a, ld, i, x, y);
        i += 2;
    }
    if i < rows {
        gemv_block::<1, FMA, ACC>(alpha, a, ld, i, x, y);
    }
}

/// Rows i..i + B of [`gemv_kernel`].
#[inline(always)]
fn gemv_block<const B: usize, const FMA: bool, const ACC: bool>(
    alpha: f64,
    a: &[f64],
    ld: usize,
    i: usize,
    x: &[f64],
    y: &mut [f64],
) {
    let Some(last) = x.len().checked_sub(1) else {
        if !ACC {
            y[i..i + B].fill(0.0);
        }
        return;
    };
    // Every column's B entries lie in `a`, checked once here: a checked slice per column
    // cost more instructions than the column's multiply-adds.
    assert!(
        last * ld + i + B <= a.len(),
        "gemv: A is shorter than its columns"
    );
    let col = |c: usize| -> &[f64; B] {
        debug_assert!(c <= last);
        // SAFETY: c ≤ last, so c·ld + i + B ≤ last·ld + i + B ≤ a.len() (asserted above),
        // and [f64; B] has f64's alignment.
        unsafe { &*a.as_ptr().add(c * ld + i).cast::<[f64; B]>() }
    };
    let mut acc = [0.0; B];
    if FMA {
        // A fused multiply-add waits four cycles for its sum and does four rows: two sets
        // of sums (even and odd columns) keep two of them in flight per register.
        let mut odd = [0.0; B];
        let mut pairs = x.chunks_exact(2);
        for (p, xp) in (&mut pairs).enumerate() {
            let (a0, a1) = (col(2 * p), col(2 * p + 1));
            for k in 0..B {
                acc[k] = madd::<true>(xp[0], a0[k], acc[k]);
                odd[k] = madd::<true>(xp[1], a1[k], odd[k]);
            }
        }
        if let [xl] = pairs.remainder() {
            let al = col(x.len() - 1);
            for k in 0..B {
                acc[k] = madd::<true>(*xl, al[k], acc[k]);
            }
        }
        for k in 0..B {
            acc[k] += odd[k];
        }
    } else {
        for (c, &xc) in x.iter().enumerate() {
            let ac = col(c);
            for k in 0..B {
                acc[k] += xc * ac[k];
            }
        }
    }
    for (y, s) in y[i..i + B].iter_mut().zip(acc) {
        *y = if ACC { *y + alpha * s } else { alpha * s };
    }
}

fma_dispatch! {
    /// Y ← α A X, column by column: y_j (its first `rows` entries, at `y[j · ldy..]`) is α A
    /// times x_j (`x[j · ldx..]`, `k` entries) for j < from.len(), A[i, c] = a[c · lda + i];
    /// x_j is zero before entry `from[j]` (those entries are skipped). Four columns at a
    /// time share every load of A (a block of eight rows gives eight independent sums in
    /// registers); the rest one by one as [`gemv_into`].
    pub(crate) fn gemm_into, gemm_into_fma => gemm_columns(
        alpha: f64, a: &[f64], lda: usize, rows: usize, k: usize,
        x: &[f64], ldx: usize, from: &[usize], y: &mut [f64], ldy: usize
    )
}

/// The body of [`gemm_into`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemm_columns<const FMA: bool>(
    alpha: f64,
    a: &[f64],
    lda: usize,
    rows: usize,
    k: usize,
    x: &[f64],
    ldx: usize,
    from: &[usize],
    y: &mut [f64],
    ldy: usize,
) {
    let n = from.len();
    let mut j = 0;
    while j + 4 <= n {
        let c0 = from[j..j + 4].iter().copied().min().unwrap_or(0).min(k);
        let x0 = std::array::from_fn(|q| (j + q) * ldx + c0);
        gemm_rows::<FMA>(
            alpha,
            (&a[c0 * lda..], lda, rows),
            (x, x0, 1, k - c0),
            (&mut *y, j * ldy, ldy, 4),
        );
        j += 4;
    }
    for j in j..n {
        let c0 = from[j].min(k);
        let xj = &x[j * ldx + c0..j * ldx + k];
        let y = &mut y[j * ldy..j * ldy + rows];
        gemv_rows::<FMA, false>(alpha, &a[c0 * lda..], lda, rows, xj, y);
    }
}

/// Rows i..i + B of four columns of [`gemm_into`] (y_q at `y[at + q · ldy..]`, the first
/// `cols` of them stored): X's column q has its k entries at `x[x0[q] + c · sc]`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemm_block<const B: usize, const FMA: bool>(
    alpha: f64,
    a: &[f64],
    lda: usize,
    i: usize,
    (x, x0, sc, k): (&[f64], [usize; 4], usize, usize),
    (y, at, ldy, cols): (&mut [f64], usize, usize, usize),
) {
    let mut acc = [[0.0; B]; 4];
    if let Some(last) = k.checked_sub(1) {
        // As in gemv_block: every column's B entries lie in `a`, and every entry of X read
        // lies in `x`, checked once.
        assert!(
            last * lda + i + B <= a.len(),
            "gemm: A is shorter than its columns"
        );
        assert!(
            x0.iter().all(|&o| o + last * sc < x.len()),
            "gemm: X is shorter than its columns"
        );
        for c in 0..k {
            // SAFETY: c ≤ last, so c·lda + i + B ≤ a.len() and x0[q] + c·sc < x.len()
            // (asserted above), and [f64; B] has f64's alignment.
            let ac = unsafe { &*a.as_ptr().add(c * lda + i).cast::<[f64; B]>() };
            for (q, acc) in acc.iter_mut().enumerate() {
                let xq = unsafe { *x.get_unchecked(x0[q] + c * sc) };
                for r in 0..B {
                    acc[r] = madd::<FMA>(xq, ac[r], acc[r]);
                }
            }
        }
    }
    for (q, acc) in acc.iter().enumerate().take(cols) {
        let yq = &mut y[at + q * ldy + i..at + q * ldy + i + B];
        for (y, s) in yq.iter_mut().zip(acc) {
            *y = alpha * s;
        }
    }
}

/// The four-column sweep of [`gemm_into`] and [`syrk_lower`] over `rows` rows of A.
#[inline(always)]
fn gemm_rows<const FMA: bool>(
    alpha: f64,
    (a, lda, rows): (&[f64], usize, usize),
    xs: (&[f64], [usize; 4], usize, usize),
    (y, at, ldy, cols): (&mut [f64], usize, usize, usize),
) {
    let mut i = 0;
    while i + 8 <= rows {
        gemm_block::<8, FMA>(alpha, a, lda, i, xs, (&mut *y, at, ldy, cols));
        i += 8;
    }
    if i + 4 <= rows {
        gemm_block::<4, FMA>(alpha, a, lda, i, xs, (&mut *y, at, ldy, cols));
        i += 4;
    }
    if i + 2 <= rows {
        gemm_block::<2, FMA>(alpha, a, lda, i, xs, (&mut *y, at, ldy, cols));
        i += 2;
    }
    if i < rows {
        gemm_block::<1, FMA>(alpha, a, lda, i, xs, (y, at, ldy, cols));
    }
}

fma_dispatch! {
    /// The lower triangle (and the diagonal blocks' upper corners) of G = A Aᵀ for A
    /// (`rows` × `k`, A[i, c] = a[c · lda + i]) into g (column j from row j on, at
    /// `g[j · ldg + j..]`), four columns at a time: the products of [`gemm_into`] with A's
    /// own rows as the right-hand columns, read in place (no transpose).
    pub(crate) fn syrk_lower, syrk_lower_fma => syrk_columns(
        a: &[f64], lda: usize, rows: usize, k: usize, g: &mut [f64], ldg: usize
    )
}

/// The body of [`syrk_lower`].
#[inline(always)]
fn syrk_columns<const FMA: bool>(
    a: &[f64],
    lda: usize,
    rows: usize,
    k: usize,
    g: &mut [f64],
    ldg: usize,
) {
    let mut j = 0;
    while j < rows {
        let cols = (rows - j).min(4);
        // Column q of X is row j + q of A: entries j + q + c·lda (a missing fourth repeats
        // the last, not stored).
        let x0 = std::array::from_fn(|q| j + q.min(cols - 1));
        let xs = (a, x0, lda, k);
        gemm_rows::<FMA>(
            1.0,
            (&a[j..], lda, rows - j),
            xs,
            (&mut *g, j * ldg + j, ldg, cols),
        );
        j += cols;
    }
}

/// Dense Cholesky in place of the leading `n × n` block of a symmetric positive-definite
/// matrix: its lower triangle becomes L with M = L Lᵀ, and the strict upper triangle (not
/// read; scratch on the way) becomes zero, so the block is L itself. `false` if M is not
/// positive definite (the block is then left half done).
pub fn dense_decompose(m: &mut DMatrix<f64>, n: usize) -> bool {
    let ld = m.nrows();
    decompose_columns(m.as_mut_slice(), ld, n)
}

fma_dispatch! {
    /// The columns of [`dense_decompose`] (on an x86-64 with AVX2 and FMA, compiled for them
    /// whole, so that each column's product is inlined, not a call).
    fn decompose_columns, decompose_columns_fma => decompose_all(a: &mut [f64], ld: usize, n: usize) -> bool
}

/// The body of [`decompose_columns`].
#[inline(always)]
fn decompose_all<const FMA: bool>(a: &mut [f64], ld: usize, n: usize) -> bool {
    (0..n).all(|j| decompose_column::<FMA, true>(a, ld, n, j))
}

/// [`dense_decompose`] of two matrices at once, column by column: each column ends in a
/// square root and a division whose latency the other matrix's column fills. Returns
/// whether each is positive definite (a matrix that is not is left half done). Unlike
/// [`dense_decompose`], the strict upper triangle is left holding scratch (row j of L above
/// column j's diagonal), not zeroed: the consumers read L's lower triangle only.
pub fn dense_decompose_pair(m1: &mut DMatrix<f64>, m2: &mut DMatrix<f64>, n: usize) -> [bool; 2] {
    let (ld1, ld2) = (m1.nrows(), m2.nrows());
    decompose_two(m1.as_mut_slice(), ld1, m2.as_mut_slice(), ld2, n)
}

fma_dispatch! {
    /// The columns of [`dense_decompose_pair`], compiled whole as [`decompose_columns`].
    fn decompose_two, decompose_two_fma => decompose_pair_all(
        a1: &mut [f64], ld1: usize, a2: &mut [f64], ld2: usize, n: usize
    ) -> [bool; 2]
}

/// The body of [`decompose_two`].
#[inline(always)]
fn decompose_pair_all<const FMA: bool>(
    a1: &mut [f64],
    ld1: usize,
    a2: &mut [f64],
    ld2: usize,
    n: usize,
) -> [bool; 2] {
    let mut ok = [true; 2];
    for j in 0..n {
        ok[0] = ok[0] && decompose_column::<FMA, false>(a1, ld1, n, j);
        ok[1] = ok[1] && decompose_column::<FMA, false>(a2, ld2, n, j);
        if ok == [false; 2] {
            break;
        }
    }
    ok
}

/// Column j of [`dense_decompose`] (columns before it done): `false` if its pivot is not
/// positive. `CLEAN`: zero the scratch above the diagonal afterwards.
#[inline(always)]
fn decompose_column<const FMA: bool, const CLEAN: bool>(
    a: &mut [f64],
    ld: usize,
    n: usize,
    j: usize,
) -> bool {
    // Column j (rows j..n) ← M[j.., j] − L[j.., ..j] L[j, ..j]ᵀ: row j of L goes to the
    // column's unused upper part, then one register-blocked product (no chain of axpys on
    // the same column).
    for k in 0..j {
        a[j * ld + k] = a[k * ld + j];
    }
    let (done, rest) = a.split_at_mut(j * ld);
    let (x, cj) = rest[..n].split_at_mut(j);
    gemv_rows::<FMA, true>(-1.0, &done[j..], ld, n - j, x, cj);
    if CLEAN {
        x.fill(0.0);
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
    true
}

/// x ← L⁻¹ x with the factor of [`dense_decompose`] (the first half of [`dense_solve`]).
pub fn dense_solve_lower(l: &DMatrix<f64>, n: usize, x: &mut [f64]) {
    let ld = l.nrows();
    let a = l.as_slice();
    // Column by column: x_i, then the rest of x loses L[i+1.., i] x_i (nothing to do for a
    // zero: a unit vector costs only the trailing block).
    for i in 0..n {
        let c = &a[i * ld + i..i * ld + n];
        let xi = x[i] / c[0];
        x[i] = xi;
        if xi != 0.0 {
            axpy(-xi, &c[1..], &mut x[i + 1..n]);
        }
    }
}

/// `inv` ← L⁻¹ for the factor of [`dense_decompose`] (its leading `n × n` block; L's upper
/// triangle is not read, and `inv`'s is not written: zero in a matrix that started zero),
/// column by column from the last: with X = L⁻¹, X L = I gives
/// X[j+1.., j] = −X[j+1.., j+1..] L[j+1.., j] / L_jj, the trailing block of X (lower
/// triangular, done) times a column of L: one register-blocked product per column, each
/// block of eight rows on the columns that are not zero there.
pub fn dense_inverse_lower(l: &DMatrix<f64>, n: usize, inv: &mut DMatrix<f64>) {
    let (ld, ldi) = (l.nrows(), inv.nrows());
    inverse_lower(l.as_slice(), ld, n, inv.as_mut_slice(), ldi);
}

fma_dispatch! {
    /// The body of [`dense_inverse_lower`] on slices, compiled whole as [`decompose_columns`].
    fn inverse_lower, inverse_lower_fma => inverse_lower_all(
        a: &[f64], ld: usize, n: usize, x: &mut [f64], ldi: usize
    )
}

/// The body of [`inverse_lower`].
#[inline(always)]
fn inverse_lower_all<const FMA: bool>(a: &[f64], ld: usize, n: usize, x: &mut [f64], ldi: usize) {
    // X's diagonal 1 / L_jj first: n independent divisions in flight together, none of them
    // then on the way from one column to the next.
    for j in 0..n {
        x[j * ldi + j] = 1.0 / a[j * ld + j];
    }
    for j in (0..n).rev() {
        let (left, done) = x.split_at_mut((j + 1) * ldi);
        let xj = &mut left[j * ldi + j..j * ldi + n];
        let d = xj[0];
        let (lj, xj) = (&a[j * ld + j + 1..j * ld + n], &mut xj[1..]);
        // Rows i.. of X's trailing block are zero in its columns from i + 8 on.
        for i in (0..lj.len()).step_by(8) {
            let rows = (lj.len() - i).min(8);
            let block = &done[j + 1 + i..];
            gemv_rows::<FMA, false>(-d, block, ldi, rows, &lj[..i + rows], &mut xj[i..]);
        }
    }
}

/// x ← M⁻¹ x with the factor of [`dense_decompose`].
pub fn dense_solve(l: &DMatrix<f64>, n: usize, x: &mut [f64]) {
    dense_solve_lower(l, n, x);
    dense_solve_upper(l, n, x);
}

/// x ← L⁻ᵀ x with the factor of [`dense_decompose`] (the second half of [`dense_solve`]).
pub fn dense_solve_upper(l: &DMatrix<f64>, n: usize, x: &mut [f64]) {
    // Lᵀ z = y: z_i = (y_i − L[i+1.., i] · z[i+1..]) / L_ii.
    let ld = l.nrows();
    let a = l.as_slice();
    for i in (0..n).rev() {
        let c = &a[i * ld + i..i * ld + n];
        x[i] = (x[i] - dot(&c[1..], &x[i + 1..n])) / c[0];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::SplitMix64;

    type Factor<'a> = &'a dyn Fn(&mut [f64]) -> bool;
    type Pair<'a> = &'a dyn Fn(&mut [f64], &mut [f64]) -> [bool; 2];
    type Invert<'a> = &'a dyn Fn(&[f64], &mut [f64]);

    /// Both bodies of the dense factor, its pair and the inverse of the factor (portable, and
    /// AVX2 + FMA where this CPU has them), for every size up to 19 (the products' blocks of
    /// eight, four, two and one rows, and the inverse's two and three blocks of eight):
    /// L Lᵀ = M with zeros above the diagonal, the pair's lower triangles are the factor's,
    /// and L L⁻¹ = I from the pair's output (whose upper triangle is scratch), the inverse
    /// not writing above the diagonal (there it starts as NaN and stays so).
    #[test]
    fn dense_factor_and_inverse_both_paths() {
        let mut rng = SplitMix64::new(11);
        for n in 1..=19 {
            let ld = n + 1;
            let b = DMatrix::from_fn(n, n, |_, _| rng.uniform() - 0.5);
            let spd = &b * b.transpose() + DMatrix::identity(n, n);
            let mut m = DMatrix::zeros(ld, ld);
            m.view_mut((0, 0), (n, n)).copy_from(&spd);
            let lower = |a: &DMatrix<f64>| a.view((0, 0), (n, n)).lower_triangle();
            let check = |fma: bool, factor: Factor, pair: Pair, invert: Invert| {
                let mut l = m.clone();
                assert!(factor(l.as_mut_slice()), "n = {n}, fma {fma}");
                let lv = l.view((0, 0), (n, n)).into_owned();
                assert!(lv == lower(&l), "upper triangle, n = {n}, fma {fma}");
                assert!(
                    (&lv * lv.transpose() - &spd).amax() < 1e-12,
                    "L Lᵀ, n = {n}"
                );
                let (mut p1, mut p2) = (m.clone(), m.clone());
                assert_eq!(pair(p1.as_mut_slice(), p2.as_mut_slice()), [true; 2]);
                assert!(
                    lower(&p1) == lv && lower(&p2) == lv,
                    "pair, n = {n}, fma {fma}"
                );
                let mut inv = DMatrix::from_element(ld, ld, f64::NAN);
                invert(p1.as_slice(), inv.as_mut_slice());
                let untouched = (0..n).all(|j| (0..j).all(|i| inv[(i, j)].is_nan()));
                assert!(untouched, "L⁻¹ above the diagonal, n = {n}, fma {fma}");
                let err = (&lv * lower(&inv) - DMatrix::identity(n, n)).amax();
                assert!(err < 1e-12, "L L⁻¹, n = {n}, fma {fma}");
            };
            check(
                false,
                &|a| decompose_all::<false>(a, ld, n),
                &|a1, a2| decompose_pair_all::<false>(a1, ld, a2, ld, n),
                &|a, u| inverse_lower_all::<false>(a, ld, n, u, ld),
            );
            #[cfg(target_arch = "x86_64")]
            if has_avx2_fma() {
                // SAFETY (each call): the CPU has AVX2 and FMA, checked just above.
                check(
                    true,
                    &|a| unsafe { decompose_columns_fma(a, ld, n) },
                    &|a1, a2| unsafe { decompose_two_fma(a1, ld, a2, ld, n) },
                    &|a, u| unsafe { inverse_lower_fma(a, ld, n, u, ld) },
                );
            }
        }
    }

    /// Both bodies of gemv_kernel and gemv_into (portable, and AVX2 + FMA where this CPU has
    /// them) against a plain sum, for every block remainder and odd and even column counts:
    /// one adds to y, the other overwrites it (y starts as NaN there).
    #[test]
    fn gemv_both_paths() {
        let mut rng = SplitMix64::new(5);
        let ld = 20;
        let a: Vec<f64> = (0..ld * 9).map(|_| rng.uniform() - 0.5).collect();
        let x: Vec<f64> = (0..9).map(|_| rng.uniform() - 0.5).collect();
        #[cfg(target_arch = "x86_64")]
        let fma = has_avx2_fma();
        for rows in 0..=ld {
            for cols in [0, 1, 2, 7, 9] {
                let ax: Vec<f64> = (0..rows)
                    .map(|i| 0.5 * (0..cols).map(|c| a[c * ld + i] * x[c]).sum::<f64>())
                    .collect();
                for acc in [true, false] {
                    let (y0, base) = if acc { (1.0, 1.0) } else { (f64::NAN, 0.0) };
                    let close =
                        |y: &[f64]| y.iter().zip(&ax).all(|(g, w)| (g - base - w).abs() < 1e-14);
                    let mut y = vec![y0; rows];
                    if acc {
                        gemv_rows::<false, true>(0.5, &a, ld, rows, &x[..cols], &mut y);
                    } else {
                        gemv_rows::<false, false>(0.5, &a, ld, rows, &x[..cols], &mut y);
                    }
                    assert!(close(&y), "portable, {rows} × {cols}, acc {acc}");
                    #[cfg(target_arch = "x86_64")]
                    if fma {
                        let mut y = vec![y0; rows];
                        let x = &x[..cols];
                        // SAFETY: the CPU has AVX2 and FMA, checked above.
                        unsafe {
                            if acc {
                                gemv_kernel_fma(0.5, &a, ld, rows, x, &mut y);
                            } else {
                                gemv_into_fma(0.5, &a, ld, rows, x, &mut y);
                            }
                        }
                        assert!(close(&y), "AVX2 + FMA, {rows} × {cols}, acc {acc}");
                    }
                }
            }
        }
    }

    /// Both bodies of gemm_into against a plain sum, for every row-block remainder and
    /// column counts with and without a remainder of four (y starts as NaN).
    #[test]
    fn gemm_both_paths() {
        let mut rng = SplitMix64::new(7);
        let (lda, ldx, ldy) = (21, 11, 23);
        let a: Vec<f64> = (0..lda * 9).map(|_| rng.uniform() - 0.5).collect();
        let x: Vec<f64> = (0..ldx * 9).map(|_| rng.uniform() - 0.5).collect();
        #[cfg(target_arch = "x86_64")]
        let fma = has_avx2_fma();
        // x_j zero before entry j % 3: skipped, and the sum the same.
        let x: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(e, &v)| if e % ldx < (e / ldx) % 3 { 0.0 } else { v })
            .collect();
        let from: Vec<usize> = (0..9).map(|j| j % 3).collect();
        for rows in 0..=lda {
            for (k, n) in [(0, 4), (1, 1), (2, 5), (7, 8), (9, 9), (9, 3)] {
                let from = &from[..n];
                let want = |i: usize, j: usize| {
                    0.5 * (0..k).map(|c| a[c * lda + i] * x[j * ldx + c]).sum::<f64>()
                };
                let check = |y: &[f64], what: &str| {
                    for j in 0..n {
                        for i in 0..rows {
                            let (g, w) = (y[j * ldy + i], want(i, j));
                            assert!((g - w).abs() < 1e-14, "{what}, {rows} × {k} × {n}: {g} {w}");
                        }
                    }
                };
                let mut y = vec![f64::NAN; ldy * n];
                gemm_columns::<false>(0.5, &a, lda, rows, k, &x, ldx, from, &mut y, ldy);
                check(&y, "portable");
                #[cfg(target_arch = "x86_64")]
                if fma {
                    let mut y = vec![f64::NAN; ldy * n];
                    // SAFETY: the CPU has AVX2 and FMA, checked above.
                    unsafe { gemm_into_fma(0.5, &a, lda, rows, k, &x, ldx, from, &mut y, ldy) };
                    check(&y, "AVX2 + FMA");
                }
            }
        }
    }

    /// Both bodies of syrk_lower against a plain sum: the lower triangle of A Aᵀ for every
    /// row count (remainders of four and of the row blocks) and a few inner sizes.
    #[test]
    fn syrk_both_paths() {
        let mut rng = SplitMix64::new(8);
        let (lda, ldg) = (19, 21);
        let a: Vec<f64> = (0..lda * 9).map(|_| rng.uniform() - 0.5).collect();
        #[cfg(target_arch = "x86_64")]
        let fma = has_avx2_fma();
        for rows in 0..=lda {
            for k in [0, 1, 2, 7, 9] {
                let want = |i: usize, j: usize| {
                    (0..k).map(|c| a[c * lda + i] * a[c * lda + j]).sum::<f64>()
                };
                let check = |g: &[f64], what: &str| {
                    for j in 0..rows {
                        for i in j..rows {
                            let (got, w) = (g[j * ldg + i], want(i, j));
                            assert!((got - w).abs() < 1e-14, "{what}, {rows} × {k}: {got} {w}");
                        }
                    }
                };
                let mut g = vec![f64::NAN; ldg * ldg];
                syrk_columns::<false>(&a, lda, rows, k, &mut g, ldg);
                check(&g, "portable");
                #[cfg(target_arch = "x86_64")]
                if fma {
                    let mut g = vec![f64::NAN; ldg * ldg];
                    // SAFETY: the CPU has AVX2 and FMA, checked above.
                    unsafe { syrk_lower_fma(&a, lda, rows, k, &mut g, ldg) };
                    check(&g, "AVX2 + FMA");
                }
            }
        }
    }

    /// Both bodies of ger_kernel against a plain sum.
    #[test]
    fn ger_both_paths() {
        let mut rng = SplitMix64::new(6);
        let ld = 13;
        let a0: Vec<f64> = (0..ld * 5).map(|_| rng.uniform() - 0.5).collect();
        let x: Vec<f64> = (0..11).map(|_| rng.uniform() - 0.5).collect();
        let y: Vec<f64> = (0..5).map(|_| rng.uniform() - 0.5).collect();
        let mut want = a0.clone();
        for c in 0..5 {
            for i in 0..11 {
                want[c * ld + i] += x[i] * y[c];
            }
        }
        let close = |a: &[f64]| a.iter().zip(&want).all(|(g, w)| (g - w).abs() < 1e-15);
        let mut a = a0.clone();
        ger_columns::<false>(&mut a, ld, &x, &y);
        assert!(close(&a), "portable");
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() {
            let mut a = a0.clone();
            // SAFETY: the CPU has AVX2 and FMA, checked above.
            unsafe { ger_kernel_fma(&mut a, ld, &x, &y) };
            assert!(close(&a), "AVX2 + FMA");
        }
    }

    /// Two matrices factored side by side give each one's own factor, and one that is not
    /// positive definite is reported without stopping the other.
    #[test]
    fn dense_factor_pair() {
        let mut rng = SplitMix64::new(6);
        let n = 9;
        let b = DMatrix::from_fn(n, n, |_, _| rng.uniform() - 0.5);
        let spd = &b * b.transpose() + DMatrix::identity(n, n);
        let mut alone = spd.clone();
        assert!(dense_decompose(&mut alone, n));
        let mut shifted = spd.clone();
        for i in 0..n {
            shifted[(i, i)] -= 10.0; // below its smallest eigenvalue: not positive definite
        }
        let (mut m1, mut m2) = (spd.clone(), spd.clone());
        assert_eq!(dense_decompose_pair(&mut m1, &mut m2, n), [true; 2]);
        // The pair leaves scratch above the diagonal: its lower triangles are the factor.
        assert_eq!(m1.lower_triangle(), alone);
        assert_eq!(m2.lower_triangle(), alone);
        let mut m2 = spd.clone();
        assert_eq!(
            dense_decompose_pair(&mut shifted, &mut m2, n),
            [false, true]
        );
        assert_eq!(m2.lower_triangle(), alone);
    }

    /// The dense factor rebuilds M from its lower triangle alone, both solves invert their
    /// factors, and a matrix that is not positive definite is refused.
    #[test]
    fn dense_factor_and_solves() {
        let mut rng = SplitMix64::new(5);
        let (n, ld) = (7, 9);
        let b = DMatrix::from_fn(n, n, |_, _| rng.uniform() - 0.5);
        let spd = &b * b.transpose() + DMatrix::identity(n, n);
        let mut m = DMatrix::from_element(ld, ld, f64::NAN);
        for j in 0..n {
            for i in j..n {
                m[(i, j)] = spd[(i, j)]; // the strict upper triangle stays NaN: never read
            }
        }
        assert!(dense_decompose(&mut m, n));
        let l = DMatrix::from_fn(n, n, |i, j| if i >= j { m[(i, j)] } else { 0.0 });
        assert_eq!(m.view((0, 0), (n, n)), l.view((0, 0), (n, n)), "zero above");
        assert!((&l * l.transpose() - &spd).amax() < 1e-13);
        let rhs: Vec<f64> = (0..n).map(|i| i as f64 - 2.5).collect();
        let mut x = rhs.clone();
        dense_solve(&m, n, &mut x);
        let back = &spd * nalgebra::DVector::from_column_slice(&x);
        let mut y = rhs.clone();
        dense_solve_lower(&m, n, &mut y);
        let low = &l * nalgebra::DVector::from_column_slice(&y);
        for i in 0..n {
            assert!((back[i] - rhs[i]).abs() < 1e-12 && (low[i] - rhs[i]).abs() < 1e-12);
        }
        let mut not_pd = DMatrix::from_diagonal_element(3, 3, 1.0);
        not_pd[(1, 1)] = -1.0;
        assert!(!dense_decompose(&mut not_pd, 3));
    }
}
