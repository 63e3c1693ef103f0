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

use super::linalg::mul_to;
use super::primitive::TaskRows;
use crate::model::{cholesky, kinematics, Data, FrameId, Model};
use nalgebra::{DMatrix, DVector};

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
    /// Φ_s (nv × nv).
    phi_s: DMatrix<f64>,
    /// M (na × na) and M⁺.
    pub m: DMatrix<f64>,
    pub m_plus: DMatrix<f64>,
    /// Internal-force torques, orthonormalised (na × ≤ ms); `rank_null` columns valid.
    z: DMatrix<f64>,
    pub rank_null: usize,
    /// A⁻¹ (N_sᵀ h + J_sᵀ Λ_s J̇_s v).
    b: DVector<f64>,
    tmp_ms: DVector<f64>,
    jb_gram: DMatrix<f64>,
    pf: DMatrix<f64>,
    chol_m: DMatrix<f64>,
    jphi: DMatrix<f64>,
}

impl SupportSpace {
    pub fn new(model: &Model, frames: Vec<FrameId>, max_task_rows: usize) -> Self {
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
            phi_s: DMatrix::zeros(nv, nv),
            m: DMatrix::zeros(na, na),
            m_plus: DMatrix::zeros(na, na),
            z: DMatrix::zeros(na, ms),
            rank_null: 0,
            b: DVector::zeros(nv),
            tmp_ms: DVector::zeros(ms),
            jb_gram: DMatrix::zeros(6, 6),
            pf: DMatrix::zeros(ms, ms),
            chol_m: DMatrix::zeros(na, na),
            jphi: DMatrix::zeros(max_task_rows.max(1), nv),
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
        // X = A⁻¹ J_sᵀ, Λ_s⁻¹ = J_s X.
        for r in 0..ms {
            for d in 0..nv {
                self.x[(d, r)] = self.js[(r, d)];
            }
        }
        cholesky::solve_columns(model, &data.chol_u, &mut self.x);
        mul_to(self.js.as_view(), self.x.as_view(), self.lsf.as_view_mut());
        // Redundant supports would make this fail; two 6-D feet never do.
        let ok = cholesky::dense_decompose(&mut self.lsf, ms);
        debug_assert!(ok, "support Jacobian rank-deficient");
        // Xs = X L⁻ᵀ: solve L Xsᵀ = Xᵀ row by row of X.
        for d in 0..nv {
            for i in 0..ms {
                let mut s = self.x[(d, i)];
                for k in 0..i {
                    s -= self.lsf[(i, k)] * self.xs[(d, k)];
                }
                self.xs[(d, i)] = s / self.lsf[(i, i)];
            }
        }
        // Φ_s = A⁻¹ − Xs Xsᵀ.
        self.phi_s.fill_with_identity();
        cholesky::solve_columns(model, &data.chol_u, &mut self.phi_s);
        for c in 0..nv {
            for r in 0..nv {
                let mut s = 0.0;
                for k in 0..ms {
                    s += self.xs[(r, k)] * self.xs[(c, k)];
                }
                self.phi_s[(r, c)] -= s;
            }
        }
        for c in 0..na {
            for r in 0..na {
                self.m[(r, c)] = self.phi_s[(nb + r, nb + c)];
            }
        }
        self.internal_forces(nb);
        // M⁺ = (M + Z Zᵀ)⁻¹ − Z Zᵀ.
        for c in 0..na {
            for r in 0..na {
                let mut zz = 0.0;
                for k in 0..self.rank_null {
                    zz += self.z[(r, k)] * self.z[(c, k)];
                }
                self.chol_m[(r, c)] = self.m[(r, c)] + zz;
                self.m_plus[(r, c)] = if r == c { 1.0 } else { 0.0 };
            }
        }
        let ok = cholesky::dense_decompose(&mut self.chol_m, na);
        debug_assert!(ok, "M + ZZᵀ not positive definite");
        for c in 0..na {
            let col = &mut self.m_plus.as_mut_slice()[c * na..(c + 1) * na];
            cholesky::dense_solve(&self.chol_m, na, col);
        }
        for c in 0..na {
            for r in 0..na {
                let mut zz = 0.0;
                for k in 0..self.rank_null {
                    zz += self.z[(r, k)] * self.z[(c, k)];
                }
                self.m_plus[(r, c)] -= zz;
            }
        }
        // b = A⁻¹ h − X Λ_s (Xᵀ h − J̇_s v).
        self.b.copy_from(&data.nle);
        cholesky::solve(model, &data.chol_u, self.b.as_mut_slice());
        for i in 0..ms {
            let mut s = -self.js_drift[i];
            for d in 0..nv {
                s += self.x[(d, i)] * data.nle[d];
            }
            self.tmp_ms[i] = s;
        }
        cholesky::dense_solve(&self.lsf, ms, self.tmp_ms.as_mut_slice());
        for d in 0..nv {
            let mut s = 0.0;
            for i in 0..ms {
                s += self.x[(d, i)] * self.tmp_ms[i];
            }
            self.b[d] -= s;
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

    /// J*_k = (J_k Φ_s)[:, actuated] M⁺ and c_k = J̇_k v − J_k b, for a level's rows.
    pub fn project_task(
        &mut self,
        task: &TaskRows,
        jstar: &mut DMatrix<f64>,
        c: &mut DVector<f64>,
    ) {
        let (nv, na) = (self.nv, self.na);
        let nb = nv - na;
        let m = task.rows;
        mul_to(
            task.jacobian.view((0, 0), (m, nv)),
            self.phi_s.as_view(),
            self.jphi.view_mut((0, 0), (m, nv)),
        );
        mul_to(
            self.jphi.view((0, nb), (m, na)),
            self.m_plus.as_view(),
            jstar.view_mut((0, 0), (m, na)),
        );
        for r in 0..m {
            let mut s = task.drift[r];
            for d in 0..nv {
                s -= task.jacobian[(r, d)] * self.b[d];
            }
            c[r] = s;
        }
    }
}
