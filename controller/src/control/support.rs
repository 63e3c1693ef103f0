//! The support-consistent reduction of a floating base standing on rigid supports
//! (Sentis, Park & Khatib, IEEE T-RO 2010; DESIGN.md section 3):
//!
//! ```text
//! Λ_s = (J_s A⁻¹ J_sᵀ)⁻¹,  N_s = I − A⁻¹ J_sᵀ Λ_s J_s,  M = U N_s A⁻¹ N_sᵀ Uᵀ
//! J*_k = J_k A⁻¹ N_sᵀ Uᵀ M⁺,  c_k = J̇_k v − J_k A⁻¹ (N_sᵀ h + J_sᵀ Λ_s J̇_s v)
//! ```
//!
//! N_s A⁻¹ N_sᵀ = A⁻¹ N_sᵀ = Φ_s := A⁻¹ − A⁻¹ J_sᵀ Λ_s J_s A⁻¹, so M is Φ_s's actuated block.
//! M is singular when the supports leave internal forces (6 directions in double support):
//! they are the torques τ = J_{s,a}ᵀ f with J_{s,b}ᵀ f = 0 (b: base columns, a: actuated), so
//! with Z an orthonormal basis of them, M⁺ = (M + Z Zᵀ)⁻¹ − Z Zᵀ exactly, by one Cholesky.

use super::linalg::{axpy, col, col_mut, dot};
use super::primitive::TaskRows;
use crate::model::{cholesky, kinematics, Data, FrameId, Model};
use nalgebra::{DMatrix, DVector};

/// A level's rows seen from the torque space (n columns): J*_k and J*_k Φ, each stored
/// transposed (one contiguous column per row), the drift c_k, and for each row the joint j
/// when the row of J_k is the unit row of joint j (posture, joint limits), for which
/// J*_k = (I − Z Zᵀ)_j and J*_k Φ = Φ_j exactly (fixed base: Z empty).
pub(crate) struct TorqueRows {
    pub jstar_t: DMatrix<f64>,
    pub jphi_t: DMatrix<f64>,
    pub c: DVector<f64>,
    pub unit: Vec<Option<usize>>,
}

impl TorqueRows {
    pub fn new(capacity: usize, n: usize) -> Self {
        TorqueRows {
            jstar_t: DMatrix::zeros(n, capacity),
            jphi_t: DMatrix::zeros(n, capacity),
            c: DVector::zeros(capacity),
            unit: vec![None; capacity],
        }
    }
}

/// `Some(j)` when row `r` of `task` is exactly the unit row of velocity `first + j`.
pub(crate) fn unit_row(task: &TaskRows, r: usize, first: usize) -> Option<usize> {
    let mut found = None;
    for (c, &x) in task.jacobian.row(r).iter().enumerate() {
        if x != 0.0 {
            if x != 1.0 || c < first || found.is_some() {
                return None;
            }
            found = Some(c - first);
        }
    }
    found
}

/// Preallocated support-space quantities for a set of 6-D supports (frames).
pub struct SupportSpace {
    pub frames: Vec<FrameId>,
    nv: usize,
    na: usize,
    ms: usize,
    /// J_s (ms × nv) and J̇_s v.
    pub js: DMatrix<f64>,
    pub js_drift: DVector<f64>,
    /// X = A⁻¹ J_sᵀ (nv × ms).
    x: DMatrix<f64>,
    /// Cholesky factor of Λ_s⁻¹.
    lsf: DMatrix<f64>,
    /// X L⁻ᵀ, so that A⁻¹ J_sᵀ Λ_s J_s A⁻¹ = Xs Xsᵀ.
    xs: DMatrix<f64>,
    /// Columns of U⁻¹ (A = U Uᵀ) of the actuated joints (nv × na).
    w: DMatrix<f64>,
    /// M (na × na), the actuated block of Φ_s.
    pub m: DMatrix<f64>,
    /// Internal-force torques, orthonormalised (na × ≤ ms); `rank_null` columns valid.
    z: DMatrix<f64>,
    pub rank_null: usize,
    /// A⁻¹ (N_sᵀ h + J_sᵀ Λ_s J̇_s v).
    b: DVector<f64>,
    tmp_ms: DVector<f64>,
    tmp_nv: DVector<f64>,
    jb_gram: DMatrix<f64>,
    pf: DMatrix<f64>,
    /// Cholesky factor of M + Z Zᵀ: M⁺ = (M + Z Zᵀ)⁻¹ − Z Zᵀ.
    chol_m: DMatrix<f64>,
}

impl SupportSpace {
    /// Supports at `frames`. (`_max_task_rows`: kept for the callers; nothing is sized by it.)
    pub fn new(model: &Model, frames: Vec<FrameId>, _max_task_rows: usize) -> Self {
        let nv = model.nv;
        let na = model.joint_names.len();
        let ms = 6 * frames.len();
        SupportSpace {
            frames,
            nv,
            na,
            ms,
            js: DMatrix::zeros(ms, nv),
            js_drift: DVector::zeros(ms),
            x: DMatrix::zeros(nv, ms),
            lsf: DMatrix::zeros(ms, ms),
            xs: DMatrix::zeros(nv, ms),
            w: DMatrix::zeros(nv, na),
            m: DMatrix::zeros(na, na),
            z: DMatrix::zeros(na, ms),
            rank_null: 0,
            b: DVector::zeros(nv),
            tmp_ms: DVector::zeros(ms),
            tmp_nv: DVector::zeros(nv),
            jb_gram: DMatrix::zeros(6, 6),
            pf: DMatrix::zeros(ms, ms),
            chol_m: DMatrix::zeros(na, na),
        }
    }

    /// Recompute everything for the state in `data` (after compute_all_terms).
    pub fn update(&mut self, model: &Model, data: &Data, _v: &[f64]) {
        let (nv, na, ms) = (self.nv, self.na, self.ms);
        let nb = nv - na;
        for (c, &f) in self.frames.iter().enumerate() {
            kinematics::frame_jacobian(model, data, f, self.js.view_mut((6 * c, 0), (6, nv)));
            let d = kinematics::frame_drift(model, data, f);
            for k in 0..3 {
                self.js_drift[6 * c + k] = d.lin[k];
                self.js_drift[6 * c + 3 + k] = d.ang[k];
            }
        }
        // X = A⁻¹ J_sᵀ, Λ_s⁻¹ = J_s X (lower triangle: all the factorisation reads).
        for r in 0..ms {
            for d in 0..nv {
                self.x[(d, r)] = self.js[(r, d)];
            }
        }
        cholesky::solve_columns(model, &data.chol_u, &mut self.x);
        for c in 0..ms {
            for r in c..ms {
                let mut s = 0.0;
                for d in 0..nv {
                    s += self.js[(r, d)] * self.x[(d, c)];
                }
                self.lsf[(r, c)] = s;
            }
        }
        // Redundant supports would make this fail; two 6-D feet never do.
        let ok = cholesky::dense_decompose(&mut self.lsf, ms);
        debug_assert!(ok, "support Jacobian rank-deficient");
        // Xs = X L⁻ᵀ, i.e. Xs Lᵀ = X, column by column.
        for i in 0..ms {
            let (done, rest) = self.xs.as_mut_slice().split_at_mut(i * nv);
            let xi = &mut rest[..nv];
            xi.copy_from_slice(col(&self.x, i, nv));
            for k in 0..i {
                axpy(-self.lsf[(i, k)], &done[k * nv..(k + 1) * nv], xi);
            }
            let inv = 1.0 / self.lsf[(i, i)];
            for x in xi.iter_mut() {
                *x *= inv;
            }
        }
        // M = (A⁻¹)_aa − Xs_a Xs_aᵀ with (A⁻¹)_ij = Σ_r W_ri W_rj (W = U⁻¹ upper triangular:
        // column j is zero below its diagonal). Lower triangle, then mirrored.
        for j in 0..na {
            cholesky::inverse_factor_column(
                model,
                &data.chol_u,
                nb + j,
                col_mut(&mut self.w, j, nv),
            );
        }
        for j in 0..na {
            for i in j..na {
                let top = nb + j + 1;
                let mut s = dot(col(&self.w, i, top), col(&self.w, j, top));
                for k in 0..ms {
                    s -= self.xs[(nb + i, k)] * self.xs[(nb + j, k)];
                }
                self.m[(i, j)] = s;
                self.m[(j, i)] = s;
            }
        }
        self.internal_forces(nb);
        // M + Z Zᵀ (lower triangle) and its factor.
        for j in 0..na {
            for i in j..na {
                let mut zz = 0.0;
                for k in 0..self.rank_null {
                    zz += self.z[(i, k)] * self.z[(j, k)];
                }
                self.chol_m[(i, j)] = self.m[(i, j)] + zz;
            }
        }
        let ok = cholesky::dense_decompose(&mut self.chol_m, na);
        debug_assert!(ok, "M + ZZᵀ not positive definite");
        // b = A⁻¹ h − X Λ_s (Xᵀ h − J̇_s v).
        self.b.copy_from(&data.nle);
        cholesky::solve(model, &data.chol_u, self.b.as_mut_slice());
        for i in 0..ms {
            self.tmp_ms[i] = dot(col(&self.x, i, nv), data.nle.as_slice()) - self.js_drift[i];
        }
        cholesky::dense_solve(&self.lsf, ms, self.tmp_ms.as_mut_slice());
        for i in 0..ms {
            axpy(-self.tmp_ms[i], col(&self.x, i, nv), self.b.as_mut_slice());
        }
    }

    /// Z: orthonormal basis of the internal-force torques J_{s,a}ᵀ P f, P the projector on
    /// null(J_{s,b}ᵀ), by Gram–Schmidt with column pivoting.
    fn internal_forces(&mut self, nb: usize) {
        let (na, ms) = (self.na, self.ms);
        // P = I − J_b (J_bᵀ J_b)⁻¹ J_bᵀ with J_b the ms × nb base block of J_s.
        for i in 0..nb {
            for j in 0..nb {
                let mut s = 0.0;
                for r in 0..ms {
                    s += self.js[(r, i)] * self.js[(r, j)];
                }
                self.jb_gram[(i, j)] = s;
            }
        }
        let ok = cholesky::dense_decompose(&mut self.jb_gram, nb);
        self.rank_null = 0;
        if !ok || ms <= nb {
            return;
        }
        for c in 0..ms {
            // column c of P: e_c − J_b G⁻¹ J_bᵀ e_c
            let mut g = [0.0; 6];
            for i in 0..nb {
                g[i] = self.js[(c, i)];
            }
            cholesky::dense_solve(&self.jb_gram, nb, &mut g[..nb]);
            for r in 0..ms {
                let mut s = if r == c { 1.0 } else { 0.0 };
                for i in 0..nb {
                    s -= self.js[(r, i)] * g[i];
                }
                self.pf[(r, c)] = s;
            }
        }
        // Candidate torques T = J_{s,a}ᵀ P, columns into z, then pivoted Gram–Schmidt.
        for c in 0..ms {
            for a in 0..na {
                let mut s = 0.0;
                for r in 0..ms {
                    s += self.js[(r, nb + a)] * self.pf[(r, c)];
                }
                self.z[(a, c)] = s;
            }
        }
        let norm0 = (0..ms).map(|c| self.z.column(c).norm()).fold(0.0, f64::max);
        let expected = ms - nb;
        for k in 0..expected {
            let (mut best, mut best_norm) = (k, 0.0);
            for c in k..ms {
                let nrm = self.z.column(c).norm();
                if nrm > best_norm {
                    best = c;
                    best_norm = nrm;
                }
            }
            if best_norm <= 1e-9 * norm0 {
                break;
            }
            self.z.swap_columns(k, best);
            let inv = 1.0 / best_norm;
            for a in 0..na {
                self.z[(a, k)] *= inv;
            }
            for c in k + 1..ms {
                let mut d = 0.0;
                for a in 0..na {
                    d += self.z[(a, k)] * self.z[(a, c)];
                }
                for a in 0..na {
                    let zk = self.z[(a, k)];
                    self.z[(a, c)] -= d * zk;
                }
            }
            self.rank_null = k + 1;
        }
    }

    /// J*_k = (J_k Φ_s)[:, actuated] M⁺ and c_k = J̇_k v − J_k b for a level's rows, with
    /// J*_k Φ = (J_k Φ_s)[:, actuated] (M⁺ M = I − Z Zᵀ and Φ_s[:, actuated] Z = 0).
    /// J_k Φ_s = J_k A⁻¹ − (J_k Xs) Xsᵀ by one solve a row; Φ_s is never formed.
    pub(crate) fn project_task(
        &mut self,
        model: &Model,
        data: &Data,
        task: &TaskRows,
        out: &mut TorqueRows,
    ) {
        let (nv, na, ms) = (self.nv, self.na, self.ms);
        let nb = nv - na;
        let nz = self.rank_null;
        for r in 0..task.rows {
            let unit = unit_row(task, r, nb);
            out.unit[r] = unit;
            if let Some(j) = unit {
                // (I − Z Zᵀ)_j, M_j and c = J̇ v − b_j.
                let js = col_mut(&mut out.jstar_t, r, na);
                js.fill(0.0);
                js[j] = 1.0;
                for k in 0..nz {
                    axpy(-self.z[(j, k)], col(&self.z, k, na), js);
                }
                col_mut(&mut out.jphi_t, r, na).copy_from_slice(col(&self.m, j, na));
                out.c[r] = task.drift[r] - self.b[nb + j];
                continue;
            }
            let t = self.tmp_nv.as_mut_slice();
            for (d, x) in t.iter_mut().enumerate() {
                *x = task.jacobian[(r, d)];
            }
            out.c[r] = task.drift[r] - dot(t, self.b.as_slice());
            for k in 0..ms {
                self.tmp_ms[k] = dot(col(&self.xs, k, nv), t);
            }
            cholesky::solve(model, &data.chol_u, t);
            let jp = col_mut(&mut out.jphi_t, r, na);
            jp.copy_from_slice(&t[nb..]);
            for k in 0..ms {
                axpy(-self.tmp_ms[k], &col(&self.xs, k, nv)[nb..], jp);
            }
            let js = col_mut(&mut out.jstar_t, r, na);
            js.copy_from_slice(col(&out.jphi_t, r, na));
            cholesky::dense_solve(&self.chol_m, na, js);
            for k in 0..nz {
                let zk = col(&self.z, k, na);
                axpy(
                    -dot(zk, col(&out.jphi_t, r, na)),
                    zk,
                    col_mut(&mut out.jstar_t, r, na),
                );
            }
        }
    }
}
