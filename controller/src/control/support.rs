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

use super::linalg::{axpy, col, col_mut, dot, gemv_acc, gemv_acc_at};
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
    let ld = task.jacobian.nrows();
    let mut found = None;
    for (c, x) in task.jacobian.as_slice()[r..].iter().step_by(ld).enumerate() {
        if *x != 0.0 {
            if *x != 1.0 || c < first || found.is_some() {
                return None;
            }
            found = Some(c - first);
        }
    }
    found
}

/// Row `r` of `task`'s Jacobian into `out` (nv entries).
pub(crate) fn task_row(task: &TaskRows, r: usize, out: &mut [f64]) {
    let ld = task.jacobian.nrows();
    for (o, x) in out
        .iter_mut()
        .zip(task.jacobian.as_slice()[r..].iter().step_by(ld))
    {
        *o = *x;
    }
}

/// Preallocated support-space quantities for a set of 6-D supports (frames). Matrices whose
/// rows are right-hand sides of the tree solves are kept with a velocity per column (so the
/// entries of one velocity are contiguous): Xᵀ, Xsᵀ, W_aᵀ.
pub struct SupportSpace {
    pub frames: Vec<FrameId>,
    nv: usize,
    na: usize,
    ms: usize,
    /// J_s (ms × nv) and J̇_s v.
    pub js: DMatrix<f64>,
    pub js_drift: DVector<f64>,
    /// Xᵀ = J_s A⁻¹ (ms × nv), X = A⁻¹ J_sᵀ and J_sᵀ (nv × ms).
    xt: DMatrix<f64>,
    x: DMatrix<f64>,
    jst: DMatrix<f64>,
    /// Cholesky factor L of Λ_s⁻¹ = J_s X.
    lsf: DMatrix<f64>,
    /// Xs = X L⁻ᵀ (nv × ms), so that A⁻¹ J_sᵀ Λ_s J_s A⁻¹ = Xs Xsᵀ, and Xsᵀ.
    xs: DMatrix<f64>,
    xst: DMatrix<f64>,
    /// E Φ_s (na × nv): the actuated rows of Φ_s (E = [0 I] selects them).
    ephi: DMatrix<f64>,
    /// M (na × na), the actuated block of Φ_s.
    pub m: DMatrix<f64>,
    /// Internal-force torques, orthonormalised (na × ≤ ms); `rank_null` columns valid.
    z: DMatrix<f64>,
    pub rank_null: usize,
    /// A⁻¹ (N_sᵀ h + J_sᵀ Λ_s J̇_s v).
    b: DVector<f64>,
    tmp_ms: DVector<f64>,
    tmp_nv: DVector<f64>,
    /// Householder QR of the base block J_b (ms × nb) and the basis of null(J_bᵀ) it gives.
    qr: DMatrix<f64>,
    wrench_null: DMatrix<f64>,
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
            xt: DMatrix::zeros(ms, nv),
            x: DMatrix::zeros(nv, ms),
            jst: DMatrix::zeros(nv, ms),
            xs: DMatrix::zeros(nv, ms),
            lsf: DMatrix::zeros(ms, ms),
            xst: DMatrix::zeros(ms, nv),
            ephi: DMatrix::zeros(na, nv),
            m: DMatrix::zeros(na, na),
            z: DMatrix::zeros(na, ms),
            rank_null: 0,
            b: DVector::zeros(nv),
            tmp_ms: DVector::zeros(ms),
            tmp_nv: DVector::zeros(nv),
            qr: DMatrix::zeros(ms, 6),
            wrench_null: DMatrix::zeros(ms, ms),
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
        // Xᵀ = J_s A⁻¹ (all ms right-hand sides in one tree solve), X and J_sᵀ by columns,
        // Λ_s⁻¹ = J_s X by dots (lower triangle: all the factorisation reads).
        self.xt.copy_from(&self.js);
        cholesky::solve_rows(model, &data.chol_u, &mut self.xt, ms);
        self.xt.transpose_to(&mut self.x);
        self.js.transpose_to(&mut self.jst);
        for j in 0..ms {
            for i in j..ms {
                self.lsf[(i, j)] = dot(col(&self.jst, i, nv), col(&self.x, j, nv));
            }
        }
        // Redundant supports would make this fail; two 6-D feet never do.
        let ok = cholesky::dense_decompose(&mut self.lsf, ms);
        debug_assert!(ok, "support Jacobian rank-deficient");
        // Xs = X L⁻ᵀ (Xs Lᵀ = X, a column at a time), and Xsᵀ for the dots below.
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
        self.xs.transpose_to(&mut self.xst);
        // E Φ_s = E A⁻¹ − Xs_a Xsᵀ: the actuated unit rows through one tree solve, then per
        // velocity d a gemv with row d of Xs. M is its actuated block (lower triangle mirrored).
        self.ephi.fill(0.0);
        for j in 0..na {
            self.ephi[(j, nb + j)] = 1.0;
        }
        cholesky::solve_rows(model, &data.chol_u, &mut self.ephi, na);
        for d in 0..nv {
            let xsd = col(&self.xst, d, ms);
            gemv_acc_at(-1.0, &self.xs, nb, na, xsd, col_mut(&mut self.ephi, d, na));
        }
        for j in 0..na {
            for i in j..na {
                let s = self.ephi[(i, nb + j)];
                self.m[(i, j)] = s;
                self.m[(j, i)] = s;
            }
        }
        self.internal_forces(nb);
        // M + Z Zᵀ (lower triangle) and its factor.
        self.chol_m.copy_from(&self.m);
        for k in 0..self.rank_null {
            let zk = col(&self.z, k, na);
            for (j, &zjk) in zk.iter().enumerate() {
                axpy(zjk, &zk[j..], &mut col_mut(&mut self.chol_m, j, na)[j..]);
            }
        }
        let ok = cholesky::dense_decompose(&mut self.chol_m, na);
        debug_assert!(ok, "M + ZZᵀ not positive definite");
        // b = A⁻¹ h − X Λ_s (Xᵀ h − J̇_s v).
        self.b.copy_from(&data.nle);
        cholesky::solve(model, &data.chol_u, self.b.as_mut_slice());
        let t = self.tmp_ms.as_mut_slice();
        for (t, d) in t.iter_mut().zip(self.js_drift.iter()) {
            *t = -d;
        }
        for d in 0..nv {
            axpy(data.nle[d], col(&self.xt, d, ms), t);
        }
        cholesky::dense_solve(&self.lsf, ms, t);
        for d in 0..nv {
            self.b[d] -= dot(col(&self.xt, d, ms), t);
        }
    }

    /// Z: orthonormal basis of the internal-force torques J_{s,a}ᵀ f, f ∈ null(J_{s,b}ᵀ):
    /// null(J_bᵀ) from a Householder QR of J_b (the trailing columns of Q), its torques
    /// through J_{s,a}ᵀ, then Gram–Schmidt with column pivoting.
    fn internal_forces(&mut self, nb: usize) {
        let (na, ms) = (self.na, self.ms);
        self.rank_null = 0;
        if ms <= nb {
            return;
        }
        // J_b = Q R; the unit reflector v_k (H_k = I − 2 v_k v_kᵀ) replaces column k, rows k..
        for k in 0..nb {
            col_mut(&mut self.qr, k, ms).copy_from_slice(col(&self.js, k, ms));
        }
        for k in 0..nb {
            let (left, right) = self.qr.as_mut_slice().split_at_mut((k + 1) * ms);
            let v = &mut left[k * ms + k..];
            let norm2 = dot(v, v);
            if norm2 <= f64::MIN_POSITIVE {
                return; // J_b rank-deficient: no internal forces are counted
            }
            let alpha = if v[0] >= 0.0 {
                -norm2.sqrt()
            } else {
                norm2.sqrt()
            };
            v[0] -= alpha;
            let inv = 1.0 / dot(v, v).sqrt();
            for x in v.iter_mut() {
                *x *= inv;
            }
            for cj in right.chunks_exact_mut(ms).take(nb - k - 1) {
                let seg = &mut cj[k..];
                axpy(-2.0 * dot(v, seg), v, seg);
            }
        }
        // null(J_bᵀ) = span of Q e_c, c ≥ nb; their torques J_{s,a}ᵀ Q e_c into z.
        let nf = ms - nb;
        for i in 0..nf {
            let y = col_mut(&mut self.wrench_null, i, ms);
            y.fill(0.0);
            y[nb + i] = 1.0;
            for k in (0..nb).rev() {
                let v = &col(&self.qr, k, ms)[k..];
                axpy(-2.0 * dot(v, &y[k..]), v, &mut y[k..]);
            }
            let zi = col_mut(&mut self.z, i, na);
            zi.fill(0.0);
            gemv_acc_at(1.0, &self.jst, nb, na, col(&self.wrench_null, i, ms), zi);
        }
        let norm = |z: &DMatrix<f64>, c: usize| dot(col(z, c, na), col(z, c, na)).sqrt();
        let norm0 = (0..nf).map(|c| norm(&self.z, c)).fold(0.0, f64::max);
        for k in 0..nf {
            let (mut best, mut best_norm) = (k, 0.0);
            for c in k..nf {
                let nrm = norm(&self.z, c);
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
            for x in col_mut(&mut self.z, k, na) {
                *x *= inv;
            }
            let (done, rest) = self.z.as_mut_slice().split_at_mut((k + 1) * na);
            let zk = &done[k * na..];
            for zc in rest.chunks_exact_mut(na).take(nf - k - 1) {
                axpy(-dot(zk, zc), zk, zc);
            }
            self.rank_null = k + 1;
        }
    }

    /// J*_k = (J_k Φ_s)[:, actuated] M⁺ and c_k = J̇_k v − J_k b for a level's rows, with
    /// J*_k Φ = (J_k Φ_s)[:, actuated] (M⁺ M = I − Z Zᵀ and Φ_s[:, actuated] Z = 0), which
    /// is E Φ_s J_kᵀ: one gemv a row, Φ_s itself is never formed.
    pub(crate) fn project_task(&mut self, task: &TaskRows, out: &mut TorqueRows) {
        let (nv, na) = (self.nv, self.na);
        let nb = nv - na;
        let nz = self.rank_null;
        for r in 0..task.rows {
            let unit = unit_row(task, r, nb);
            out.unit[r] = unit;
            let js = col_mut(&mut out.jstar_t, r, na);
            let jphi = col_mut(&mut out.jphi_t, r, na);
            if let Some(j) = unit {
                // (I − Z Zᵀ)_j, M_j and c = J̇ v − b_j.
                js.fill(0.0);
                js[j] = 1.0;
                for q in 0..nz {
                    axpy(-self.z[(j, q)], col(&self.z, q, na), js);
                }
                jphi.copy_from_slice(col(&self.m, j, na));
                out.c[r] = task.drift[r] - self.b[nb + j];
                continue;
            }
            let jr = self.tmp_nv.as_mut_slice();
            task_row(task, r, jr);
            out.c[r] = task.drift[r] - dot(jr, self.b.as_slice());
            jphi.fill(0.0);
            gemv_acc(1.0, &self.ephi, na, jr, jphi);
            // J*ᵀ = M⁺ (J Φ)ᵀ = (M + Z Zᵀ)⁻¹ (J Φ)ᵀ − Z Zᵀ (J Φ)ᵀ.
            js.copy_from_slice(jphi);
            cholesky::dense_solve(&self.chol_m, na, js);
            for q in 0..nz {
                let zq = col(&self.z, q, na);
                axpy(-dot(zq, jphi), zq, js);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{builtin, configuration, dynamics, BaseKind};

    /// Dense references for one state: Φ_s, b (DESIGN.md section 3) and J_s.
    struct Reference {
        phi_s: DMatrix<f64>,
        b: DVector<f64>,
    }

    fn reference(model: &Model, data: &Data, frames: &[FrameId]) -> Reference {
        let nv = model.nv;
        let a_inv = data
            .mass_matrix
            .clone()
            .try_inverse()
            .expect("A is invertible");
        let ms = 6 * frames.len();
        let mut js = DMatrix::zeros(ms, nv);
        let mut drift = DVector::zeros(ms);
        for (c, &f) in frames.iter().enumerate() {
            kinematics::frame_jacobian(model, data, f, js.view_mut((6 * c, 0), (6, nv)));
            let d = kinematics::frame_drift(model, data, f);
            for k in 0..3 {
                drift[6 * c + k] = d.lin[k];
                drift[6 * c + 3 + k] = d.ang[k];
            }
        }
        let x = &a_inv * js.transpose();
        let lambda = (&js * &x).try_inverse().expect("supports independent");
        let phi_s = &a_inv - &x * &lambda * x.transpose();
        let h = DVector::from_column_slice(data.nle.as_slice());
        let b = &a_inv * &h - &x * &lambda * (&js * &a_inv * &h - drift);
        Reference { phi_s, b }
    }

    fn stance(model: &Model, seed: u64) -> (Data, Vec<f64>) {
        let mut data = Data::new(model);
        let mut rng = configuration::SplitMix64::new(seed);
        let mut q = configuration::neutral(model);
        for x in &mut q[7..] {
            *x += 0.3 * (rng.uniform() - 0.5);
        }
        let v: Vec<f64> = (0..model.nv).map(|_| rng.uniform() - 0.5).collect();
        dynamics::compute_all_terms(model, &mut data, &q, &v);
        (data, v)
    }

    fn close(what: &str, got: &[f64], want: &[f64], scale: f64) {
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() <= 1e-9 * scale, "{what}[{i}]: {g} vs {w}");
        }
    }

    /// M, Z, and a level's J*, J* Φ and c (a unit row and the COM rows) against the dense
    /// formulas, in double support; one foot leaves no internal forces.
    #[test]
    fn matches_the_dense_formulas() {
        let model = builtin::humanoid(BaseKind::Floating);
        let (nv, na) = (model.nv, model.joint_names.len());
        let nb = nv - na;
        let feet = ["l_sole", "r_sole"].map(|f| model.frame_id(f).expect("built-in frame"));
        for seed in 0..4 {
            let (data, v) = stance(&model, seed);
            let mut s = SupportSpace::new(&model, feet.to_vec(), na);
            s.update(&model, &data, &v);
            let r = reference(&model, &data, &feet);
            let m_ref = r.phi_s.view((nb, nb), (na, na)).into_owned();
            let scale = m_ref.amax();
            close("M", s.m.as_slice(), m_ref.as_slice(), scale);
            assert_eq!(s.rank_null, 6, "double support leaves 6 internal forces");
            let z = s.z.columns(0, 6).into_owned();
            assert!((z.transpose() * &z - DMatrix::identity(6, 6)).amax() < 1e-12);
            assert!((&m_ref * &z).amax() < 1e-9 * scale, "Z is not in null(M)");
            let m_plus = m_ref.clone().pseudo_inverse(1e-9 * scale).expect("SVD");
            // A level of 4 rows: the COM (3 general rows) and the unit row of joint 5.
            let mut task = TaskRows::new(4, nv);
            task.rows = 4;
            task.jacobian.fill(0.0);
            for k in 0..3 {
                for d in 0..nv {
                    task.jacobian[(k, d)] = data.com_jacobian[(k, d)];
                }
                task.drift[k] = data.com_drift[k];
            }
            task.jacobian[(3, nb + 5)] = 1.0;
            task.drift[3] = 0.0;
            let mut out = TorqueRows::new(4, na);
            s.project_task(&task, &mut out);
            assert_eq!(out.unit[..4], [None, None, None, Some(5)]);
            for row in 0..4 {
                let j = task.jacobian.row(row).into_owned();
                let jphi = (&j * &r.phi_s).columns(nb, na).into_owned();
                let jstar = &jphi * &m_plus;
                close("J* Φ", col(&out.jphi_t, row, na), jphi.as_slice(), scale);
                let js_scale = jstar.amax().max(1.0);
                close("J*", col(&out.jstar_t, row, na), jstar.as_slice(), js_scale);
                let c = task.drift[row] - (&j * &r.b)[0];
                close("c", &[out.c[row]], &[c], c.abs().max(1.0));
            }
        }
        let (data, v) = stance(&model, 7);
        let mut one = SupportSpace::new(&model, vec![feet[0]], na);
        one.update(&model, &data, &v);
        assert_eq!(one.rank_null, 0, "one foot: no internal forces");
        let r = reference(&model, &data, &feet[..1]);
        let m_ref = r.phi_s.view((nb, nb), (na, na)).into_owned();
        close(
            "M, one foot",
            one.m.as_slice(),
            m_ref.as_slice(),
            m_ref.amax(),
        );
    }
}
