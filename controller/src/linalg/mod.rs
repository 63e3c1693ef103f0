//! The linear-algebra layer under the model and the law: dense kernels on column-major
//! slices into preallocated outputs (nalgebra's `gemm` packs its operands in temporary
//! buffers, a heap allocation per call; these do not), a small dense Cholesky, a
//! symmetric eigensolver and a seeded random generator. Column-major throughout: every kernel walks columns.

mod blocks;
pub mod eigen;
mod kernels;
mod rng;

pub use blocks::*;
pub(crate) use kernels::{
    axpy, dot, fma_dispatch, gemm_into, gemv_into, ger_kernel, has_avx2_fma, madd, syrk_lower,
};
pub use kernels::{
    dense_decompose, dense_decompose_pair, dense_inverse_lower, dense_solve, dense_solve_lower,
    dense_solve_upper,
};
pub use rng::SplitMix64;
