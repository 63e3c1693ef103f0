//! Dense products into preallocated outputs. nalgebra's `gemm` packs its operands in
//! temporary buffers (a heap allocation per call); these column-axpy loops do not.

use nalgebra::{DMatrixView, DMatrixViewMut};

/// out = a b.
pub fn mul_to(a: DMatrixView<'_, f64>, b: DMatrixView<'_, f64>, mut out: DMatrixViewMut<'_, f64>) {
    debug_assert_eq!(a.ncols(), b.nrows());
    out.fill(0.0);
    for j in 0..b.ncols() {
        let mut col = out.column_mut(j);
        for k in 0..a.ncols() {
            let bkj = b[(k, j)];
            if bkj != 0.0 {
                col.axpy(bkj, &a.column(k), 1.0);
            }
        }
    }
}
