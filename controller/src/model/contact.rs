//! Forward dynamics under rigid bilateral contacts (the plant's feet): solve
//!
//! ```text
//! A q̈ + h = τ + J_cᵀ λ,      J_c q̈ + J̇_c v = γ
//! ```
//!
//! for q̈ and the contact wrenches λ by the Schur complement Λ_c⁻¹ = J_c A⁻¹ J_cᵀ.
//! γ is the constraint acceleration the caller wants (zero for an ideal contact,
//! a Baumgarte term to correct drift).

use super::{cholesky, dynamics, kinematics, Data, FrameId, Model};
use nalgebra::{DMatrix, DVector};

/// Why a contact solve failed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ContactError {
    #[error("{given} contacts given, the workspace holds {capacity}")]
    TooMany { given: usize, capacity: usize },
    #[error(
        "the contact constraints are redundant or singular (J_c A⁻¹ J_cᵀ is not positive definite)"
    )]
    Singular,
    #[error("γ has {got} entries, expected {expected}")]
    GammaLength { got: usize, expected: usize },
}

/// Workspace for up to `capacity` 6-D contacts.
#[derive(Clone, Debug)]
pub struct ContactData {
    pub capacity: usize,
    /// Stacked contact Jacobians (6 rows per contact, LOCAL_WORLD_ALIGNED at the frame).
    pub jacobian: DMatrix<f64>,
    /// Stacked drifts J̇_c v.
    pub drift: DVector<f64>,
    /// A⁻¹ J_cᵀ.
    ainv_jt: DMatrix<f64>,
    /// J_c A⁻¹ J_cᵀ, then its Cholesky factor.
    lambda_inv: DMatrix<f64>,
    /// Contact wrenches, 6 per contact: force then moment about the frame origin, world axes.
    pub wrench: DVector<f64>,
    /// Unconstrained acceleration A⁻¹(τ − h).
    free: DVector<f64>,
}

impl ContactData {
    pub fn new(model: &Model, capacity: usize) -> Self {
        let m = 6 * capacity;
        Self {
            capacity,
            jacobian: DMatrix::zeros(m, model.nv),
            drift: DVector::zeros(m),
            ainv_jt: DMatrix::zeros(model.nv, m),
            lambda_inv: DMatrix::zeros(m, m),
            wrench: DVector::zeros(m),
            free: DVector::zeros(model.nv),
        }
    }
}

/// Constrained forward dynamics: q̈ into `data.ddq`, the wrenches into `cd.wrench`
/// (first `6 × contacts.len()` entries). `gamma`: desired J_c q̈ + J̇_c v (`None`: zero).
#[allow(clippy::too_many_arguments)]
pub fn constrained_forward_dynamics(
    model: &Model,
    data: &mut Data,
    cd: &mut ContactData,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    contacts: &[FrameId],
    gamma: Option<&[f64]>,
) -> Result<(), ContactError> {
    let nc = contacts.len();
    if nc > cd.capacity {
        return Err(ContactError::TooMany {
            given: nc,
            capacity: cd.capacity,
        });
    }
    let m = 6 * nc;
    if let Some(g) = gamma {
        if g.len() != m {
            return Err(ContactError::GammaLength {
                got: g.len(),
                expected: m,
            });
        }
    }
    let nv = model.nv;
    dynamics::inertia_and_bias(model, data, q, v);
    for d in 0..nv {
        cd.free[d] = tau[d] - data.nle[d];
    }
    cholesky::solve(model, &data.chol_u, cd.free.as_mut_slice());
    for (c, &f) in contacts.iter().enumerate() {
        kinematics::frame_jacobian(model, data, f, cd.jacobian.view_mut((6 * c, 0), (6, nv)));
        let drift = kinematics::frame_drift(model, data, f);
        for k in 0..3 {
            cd.drift[6 * c + k] = drift.lin[k];
            cd.drift[6 * c + 3 + k] = drift.ang[k];
        }
    }
    // A⁻¹ J_cᵀ column by column, then Λ_c⁻¹ = J_c (A⁻¹ J_cᵀ).
    let at = cd.ainv_jt.as_mut_slice();
    for r in 0..m {
        let col = &mut at[r * nv..(r + 1) * nv];
        for (d, x) in col.iter_mut().enumerate() {
            *x = cd.jacobian[(r, d)];
        }
        cholesky::solve(model, &data.chol_u, col);
    }
    for r in 0..m {
        for c in 0..=r {
            let mut s = 0.0;
            for d in 0..nv {
                s += cd.jacobian[(r, d)] * cd.ainv_jt[(d, c)];
            }
            cd.lambda_inv[(r, c)] = s;
        }
    }
    if !crate::linalg::dense_decompose(&mut cd.lambda_inv, m) {
        return Err(ContactError::Singular);
    }
    // λ = Λ_c (γ − J̇_c v − J_c q̈_free)
    for r in 0..m {
        let mut s = gamma.map_or(0.0, |g| g[r]) - cd.drift[r];
        for d in 0..nv {
            s -= cd.jacobian[(r, d)] * cd.free[d];
        }
        cd.wrench[r] = s;
    }
    crate::linalg::dense_solve(&cd.lambda_inv, m, &mut cd.wrench.as_mut_slice()[..m]);
    // q̈ = q̈_free + A⁻¹ J_cᵀ λ
    for d in 0..nv {
        let mut s = cd.free[d];
        for r in 0..m {
            s += cd.ainv_jt[(d, r)] * cd.wrench[r];
        }
        data.ddq[d] = s;
    }
    Ok(())
}
