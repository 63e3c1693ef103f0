//! The prioritized multi-level hierarchy (Sec. 4, Eq. 11–23), fixed base exactly as the
//! paper, floating base in its support-consistent form (DESIGN.md section 3).
//!
//! Both reduce to one recursion in a torque space of dimension n with an inverse inertia
//! Φ (n × n, symmetric positive semi-definite), task Jacobians J*_k (m_k × n) and drifts c_k
//! such that ẍ_k = J*_k Φ Γ + c_k:
//!
//! * fixed base: n = nv, Φ = A⁻¹, J*_k = J_k, c_k = J̇_k v, and Γ = h + Σ Γ_k;
//! * floating base on supports: n = n_a, Φ = M = U N_s A⁻¹ N_sᵀ Uᵀ, J*_k = J_k A⁻¹ N_sᵀ Uᵀ M⁺,
//!   c_k = J̇_k v − J_k A⁻¹ (N_sᵀ h + J_sᵀ Λ_s J̇_s v), and Γ = Σ Γ_k.

use super::eigen::SymmetricEigen;
use super::linalg::{axpy, col, col_mut, dot, gemv_acc};
use super::primitive::{Primitive, TaskRows};
use super::saturation::{saturate, Saturation};
use super::support::{unit_row, SupportSpace, TorqueRows};
use crate::model::{cholesky, Data, Model};
use nalgebra::{DMatrix, DVector};

/// Feasibility of one level this cycle (Sec. 4.3).
#[derive(Clone, Debug, Default)]
pub struct LevelReport {
    /// Rows of the level (stacked primitives, Eq. 30).
    pub rows: usize,
    /// Directions controlled fully (eigenvalue of Λ⁻¹ above the upper fade threshold).
    pub rank: usize,
    /// Eigenvalues of S Λ⁻¹_k|p S (Eq. 22, Λ⁻¹ = J*_k|p Φ J*_k|pᵀ) with S the row scaling
    /// that gives the unprojected level a unit diagonal, ascending; `rows` of them are valid.
    /// 1 is an unhindered direction, 0 one the higher levels (or a singularity) took away.
    pub eigenvalues: Vec<f64>,
    /// Largest over smallest eigenvalue (∞ when singular).
    pub condition: f64,
    /// Some direction of the level is faded out: the level cannot be fully accomplished.
    pub infeasible: bool,
}

/// Thresholds of the smooth fade of Eq. 23 on the row-scaled eigenvalues σ of Λ⁻¹ (see
/// [`LevelReport::eigenvalues`]): inverted in full above `hi`, dropped below `lo`, and
/// weighted by a smoothstep between, so the torque never jumps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fade {
    pub lo: f64,
    pub hi: f64,
}

impl Default for Fade {
    fn default() -> Self {
        Fade { lo: 1e-3, hi: 1e-2 }
    }
}

/// A behavior (ordered levels of primitives) and everything its control needs, preallocated.
pub struct Hierarchy {
    pub primitives: Vec<Primitive>,
    /// Levels, top first; each lists indices into `primitives` (shared priority).
    pub levels: Vec<Vec<usize>>,
    pub fade: Fade,
    /// Damping of the residual null space (N·m·s/rad).
    pub damping: f64,
    pub reports: Vec<LevelReport>,
    /// The torque of the last update (n entries: every joint fixed base, actuated floating).
    pub torque: DVector<f64>,
    /// Its parts, one column each: the base torque (h for a fixed base, 0 on supports),
    /// Γ_k of every level top first (Eq. 20), and the residual null-space damping.
    pub parts: DMatrix<f64>,
    /// |τ_j| limits (from the URDF efforts); empty: no limits.
    pub effort: Vec<f64>,
    /// What the limits did in the last update.
    pub saturation: Saturation,
    /// Stacked rows of each level, joint space.
    pub tasks: Vec<TaskRows>,
    /// Supports of a floating base (`None`: fixed base).
    pub support: Option<SupportSpace>,
    ws: Workspace,
}

/// Everything one cycle writes, preallocated. Row-indexed quantities are stored transposed
/// (one contiguous column per row): every kernel walks columns.
struct Workspace {
    n: usize,
    /// Ψ = N_p Φ (symmetric whatever the fade), so that J_k|p Φ = J*_k Ψ.
    psi: DMatrix<f64>,
    /// N_pᵀ.
    null_t: DMatrix<f64>,
    /// No level with rows yet: Ψ = Φ and N_p = I.
    fresh: bool,
    gamma_acc: DVector<f64>,
    rows: TorqueRows,
    /// J_k|pᵀ and (J_k|p Φ)ᵀ (n × m).
    jp_t: DMatrix<f64>,
    jpphi_t: DMatrix<f64>,
    lam_inv: DMatrix<f64>,
    row_scale: DVector<f64>,
    eig: SymmetricEigen,
    lam: DMatrix<f64>,
    /// (Λ J_k|p Φ)ᵀ (n × m) and one of its rows.
    g: DMatrix<f64>,
    g_row: Vec<f64>,
    rhs: DVector<f64>,
    force: DVector<f64>,
    /// The last level's two vectors through Λ (a pair per row) and scratch.
    pairs: Vec<[f64; 2]>,
    pairs_tmp: Vec<[f64; 2]>,
    /// Actuated (torque-space) velocities and N_pᵀ of them after the last level.
    vel: DVector<f64>,
    damp: DVector<f64>,
}

impl Hierarchy {
    /// Preallocate for `levels` of `primitives`; `support`: the floating base's supports.
    pub fn new(
        model: &Model,
        primitives: Vec<Primitive>,
        levels: Vec<Vec<usize>>,
        support: Option<SupportSpace>,
    ) -> Self {
        let n = match &support {
            Some(_) => model.joint_names.len(),
            None => model.nv,
        };
        let caps: Vec<usize> = levels
            .iter()
            .map(|l| {
                l.iter()
                    .map(|&p| primitives[p].max_rows(model))
                    .sum::<usize>()
                    .max(1)
            })
            .collect();
        let m = caps.iter().copied().max().unwrap_or(1);
        let contributions = levels.len() + 2;
        Hierarchy {
            tasks: caps.iter().map(|&c| TaskRows::new(c, model.nv)).collect(),
            reports: caps
                .iter()
                .map(|&c| LevelReport {
                    eigenvalues: vec![0.0; c],
                    ..Default::default()
                })
                .collect(),
            primitives,
            levels,
            fade: Fade::default(),
            damping: 0.0,
            torque: DVector::zeros(n),
            parts: DMatrix::zeros(n, contributions),
            effort: Vec::new(),
            saturation: Saturation::new(contributions, n),
            support,
            ws: Workspace {
                n,
                psi: DMatrix::zeros(n, n),
                null_t: DMatrix::zeros(n, n),
                fresh: true,
                gamma_acc: DVector::zeros(n),
                rows: TorqueRows::new(m, n),
                jp_t: DMatrix::zeros(n, m),
                jpphi_t: DMatrix::zeros(n, m),
                lam_inv: DMatrix::zeros(m, m),
                row_scale: DVector::zeros(m),
                eig: SymmetricEigen::new(m),
                lam: DMatrix::zeros(m, m),
                g: DMatrix::zeros(n, m),
                g_row: vec![0.0; m],
                rhs: DVector::zeros(m),
                force: DVector::zeros(m),
                pairs: vec![[0.0; 2]; m],
                pairs_tmp: vec![[0.0; 2]; m],
                vel: DVector::zeros(n),
                damp: DVector::zeros(n),
            },
        }
    }

    /// Index of the primitive called `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.primitives.iter().position(|p| p.name == name)
    }

    /// The primitive called `name`, to change its goal, gains or enable flag.
    pub fn primitive_mut(&mut self, name: &str) -> Option<&mut Primitive> {
        self.primitives.iter_mut().find(|p| p.name == name)
    }

    /// One control cycle: Γ into `self.torque`. `data` must hold
    /// [`compute_all_terms`](crate::model::dynamics::compute_all_terms) at (q, v).
    pub fn update(&mut self, model: &Model, data: &Data, q: &[f64], v: &[f64]) -> &DVector<f64> {
        let ws = &mut self.ws;
        let n = ws.n;
        // Ψ = Φ and the base torque.
        match &mut self.support {
            None => {
                ws.psi.fill_with_identity();
                cholesky::solve_columns(model, &data.chol_u, &mut ws.psi);
                self.torque.copy_from(&data.nle);
            }
            Some(s) => {
                s.update(model, data, v);
                ws.psi.copy_from(&s.m);
                self.torque.fill(0.0);
            }
        }
        ws.null_t.fill_with_identity();
        ws.fresh = true;
        ws.gamma_acc.fill(0.0);
        ws.vel
            .as_mut_slice()
            .copy_from_slice(&v[model.base_nv()..model.base_nv() + n]);
        ws.damp.copy_from(&ws.vel);
        for (l, level) in self.levels.iter().enumerate() {
            let task = &mut self.tasks[l];
            task.rows = 0;
            for &p in level {
                let prim = &mut self.primitives[p];
                if prim.enabled {
                    prim.evaluate(model, data, q, v, task);
                }
            }
        }
        let last = self.tasks.iter().rposition(|t| t.rows > 0);
        for (l, task) in self.tasks.iter().enumerate() {
            let m = task.rows;
            let report = &mut self.reports[l];
            report.rows = m;
            if m == 0 {
                self.parts.column_mut(l + 1).fill(0.0);
                report.rank = 0;
                report.condition = 1.0;
                report.infeasible = false;
                continue;
            }
            // J*_k, J*_k Φ and c_k in torque space.
            match &mut self.support {
                None => project_fixed(model, data, task, &mut ws.rows),
                Some(s) => s.project_task(task, &mut ws.rows),
            }
            let mut gamma = self.parts.column_mut(l + 1);
            let last = Some(l) == last;
            level_torque(ws, task, report, self.fade, last, gamma.as_mut_slice());
        }
        // Residual null space: damping that no level above can see.
        let damp = self.parts.ncols() - 1;
        for r in 0..n {
            let s = if self.damping > 0.0 { ws.damp[r] } else { 0.0 };
            self.parts[(r, damp)] = -self.damping * s;
        }
        self.parts.set_column(0, &self.torque);
        self.torque += &ws.gamma_acc;
        self.torque += self.parts.column(damp);
        if !self.effort.is_empty() {
            saturate(
                &self.parts,
                &self.effort,
                self.torque.as_mut_slice(),
                &mut self.saturation,
            );
        }
        &self.torque
    }

    /// Limit the torque to the model's URDF efforts (joints without one stay unlimited).
    pub fn limit_to_efforts(&mut self, model: &Model) {
        self.effort = model
            .limits
            .iter()
            .map(|l| {
                if l.effort.is_finite() && l.effort > 0.0 {
                    l.effort
                } else {
                    f64::INFINITY
                }
            })
            .collect();
    }
}

/// Fixed base: J* = J, J* Φ = (A⁻¹ Jᵀ)ᵀ by one solve a row, c = J̇ v.
fn project_fixed(model: &Model, data: &Data, task: &TaskRows, out: &mut TorqueRows) {
    let nv = model.nv;
    for r in 0..task.rows {
        out.unit[r] = unit_row(task, r, 0);
        out.c[r] = task.drift[r];
        for (d, x) in col_mut(&mut out.jstar_t, r, nv).iter_mut().enumerate() {
            *x = task.jacobian[(r, d)];
        }
        let jphi = col_mut(&mut out.jphi_t, r, nv);
        jphi.copy_from_slice(col(&out.jstar_t, r, nv));
        cholesky::solve(model, &data.chol_u, jphi);
    }
}

/// One level of the recursion (Eq. 15, 16, 20–23, 19) on the rows in `ws.rows`. The last
/// level leaves N_p and Ψ alone: only N_pᵀ v after it is needed (the damping).
fn level_torque(
    ws: &mut Workspace,
    task: &TaskRows,
    report: &mut LevelReport,
    fade: Fade,
    last: bool,
    gamma: &mut [f64],
) {
    let (n, m) = (ws.n, task.rows);
    let rows = &ws.rows;
    // Row scales from the unprojected level, s_r = 1 / sqrt((J* Φ J*ᵀ)_rr): the analysis
    // runs on S Λ⁻¹ S, which is unit-free (metres and radians may share a level).
    for r in 0..m {
        let d = dot(col(&rows.jphi_t, r, n), col(&rows.jstar_t, r, n));
        ws.row_scale[r] = if d > 0.0 { 1.0 / d.sqrt() } else { 0.0 };
    }
    // J_k|p = J*_k N_p (Eq. 15) and J_k|p Φ = J*_k Ψ. A unit row j (J* = (I − Z Zᵀ)_j)
    // needs no product: Zᵀ N_p = Zᵀ and Zᵀ Ψ = 0, so J_k|p = (N_p − Z Zᵀ)_j, J_k|p Φ = Ψ_j.
    for r in 0..m {
        let js = col(&rows.jstar_t, r, n);
        let (jp, jpphi) = (col_mut(&mut ws.jp_t, r, n), col_mut(&mut ws.jpphi_t, r, n));
        if ws.fresh {
            jp.copy_from_slice(js);
            jpphi.copy_from_slice(col(&rows.jphi_t, r, n));
        } else if let Some(j) = rows.unit[r] {
            jp.copy_from_slice(js);
            axpy(1.0, col(&ws.null_t, j, n), jp);
            jp[j] -= 1.0;
            jpphi.copy_from_slice(col(&ws.psi, j, n));
        } else {
            jp.fill(0.0);
            gemv_acc(1.0, &ws.null_t, n, js, jp);
            jpphi.fill(0.0);
            gemv_acc(1.0, &ws.psi, n, js, jpphi);
        }
    }
    // Λ⁻¹ = J|p Φ J|pᵀ (Eq. 16), row-scaled.
    for c in 0..m {
        for r in c..m {
            let s = dot(col(&ws.jpphi_t, r, n), col(&ws.jp_t, c, n));
            let s = s * ws.row_scale[r] * ws.row_scale[c];
            ws.lam_inv[(r, c)] = s;
            ws.lam_inv[(c, r)] = s;
        }
    }
    // Eigen-decomposition (Eq. 22) and Λ = S U_r Σ_r⁻¹ U_rᵀ S with a smooth fade (Eq. 23).
    // The last level applies Λ to two vectors only: U stays implicit there.
    if last {
        ws.eig.decompose_values(&mut ws.lam_inv, m);
    } else {
        ws.eig.decompose(&mut ws.lam_inv, m);
    }
    let (lo, hi) = (fade.lo, fade.hi);
    let mut rank = 0;
    let (mut vmin, mut vmax) = (f64::INFINITY, 0.0f64);
    for i in 0..m {
        let s = ws.eig.values[i];
        vmin = vmin.min(s);
        vmax = vmax.max(s);
        let w = if s >= hi {
            rank += 1;
            1.0
        } else if s <= lo {
            0.0
        } else {
            let t = (s - lo) / (hi - lo);
            t * t * (3.0 - 2.0 * t)
        };
        ws.eig.values[i] = if w > 0.0 { w / s } else { 0.0 };
        report.eigenvalues[i] = s;
    }
    sort_ascending(&mut report.eigenvalues[..m]);
    report.rank = rank;
    report.condition = if vmin > 0.0 {
        vmax / vmin
    } else {
        f64::INFINITY
    };
    report.infeasible = rank < m;
    // F = Λ (ẍ_ref − c − J* Φ Σ_{i<k} Γ_i): the higher levels' torques compensated.
    for r in 0..m {
        let comp = dot(col(&ws.rows.jphi_t, r, n), ws.gamma_acc.as_slice());
        ws.force[r] = task.xddot_ref[r] - ws.rows.c[r] - comp;
    }
    if last {
        // With the damped velocity's term J|p Φ v alongside (N_pᵀ v after this level is
        // N_pᵀ v − J|pᵀ Λ J|p Φ v), both through Λ at once.
        for r in 0..m {
            ws.pairs[r] = [ws.force[r], dot(col(&ws.jpphi_t, r, n), ws.vel.as_slice())];
        }
        apply_lambda(&ws.eig, &ws.row_scale, m, &mut ws.pairs, &mut ws.pairs_tmp);
        ws.damp.fill(0.0);
        gemv_acc(
            1.0,
            &ws.null_t,
            n,
            ws.vel.as_slice(),
            ws.damp.as_mut_slice(),
        );
        for r in 0..m {
            ws.force[r] = ws.pairs[r][0];
            axpy(-ws.pairs[r][1], col(&ws.jp_t, r, n), ws.damp.as_mut_slice());
        }
    } else {
        // Λ = Σ_i (w_i/σ_i) (S u_i)(S u_i)ᵀ, column by column.
        for c in 0..m {
            let lc = col_mut(&mut ws.lam, c, m);
            lc.fill(0.0);
            for i in 0..m {
                let u = col(&ws.eig.vectors, i, m);
                axpy(ws.eig.values[i] * u[c], u, lc);
            }
            for (r, x) in lc.iter_mut().enumerate() {
                *x *= ws.row_scale[r] * ws.row_scale[c];
            }
        }
        ws.rhs.as_mut_slice()[..m].copy_from_slice(&ws.force.as_slice()[..m]);
        ws.force.as_mut_slice()[..m].fill(0.0);
        let rhs = &ws.rhs.as_slice()[..m];
        gemv_acc(1.0, &ws.lam, m, rhs, ws.force.as_mut_slice());
    }
    // Γ_k = J|pᵀ F (Eq. 20).
    gamma.fill(0.0);
    gemv_acc(1.0, &ws.jp_t, n, &ws.force.as_slice()[..m], gamma);
    axpy(1.0, gamma, ws.gamma_acc.as_mut_slice());
    if last {
        return;
    }
    // N_p ← N_p − Φ J|pᵀ Λ J|p (Eq. 19), kept as N_pᵀ ← N_pᵀ − J|pᵀ G ᵀ with G = (Λ J|p Φ)ᵀ,
    // and Ψ ← Ψ − J|p Φᵀ Gᵀ alike.
    for c in 0..m {
        let gc = col_mut(&mut ws.g, c, n);
        gc.fill(0.0);
        gemv_acc(1.0, &ws.jpphi_t, n, col(&ws.lam, c, m), gc);
    }
    for b in 0..n {
        for (r, x) in ws.g_row[..m].iter_mut().enumerate() {
            *x = ws.g[(b, r)];
        }
        let gb = &ws.g_row[..m];
        gemv_acc(-1.0, &ws.jp_t, n, gb, col_mut(&mut ws.null_t, b, n));
        gemv_acc(-1.0, &ws.jpphi_t, n, gb, col_mut(&mut ws.psi, b, n));
    }
    ws.fresh = false;
}

/// x ← Λ x = S U W Uᵀ S x on two vectors at once (a pair per row, the first `m`), without
/// forming Λ.
fn apply_lambda(
    eig: &SymmetricEigen,
    scale: &DVector<f64>,
    m: usize,
    x: &mut [[f64; 2]],
    tmp: &mut [[f64; 2]],
) {
    for (x, s) in x[..m].iter_mut().zip(scale.iter()) {
        *x = [x[0] * s, x[1] * s];
    }
    eig.to_eigenbasis(x, tmp);
    for (x, w) in x[..m].iter_mut().zip(&eig.values) {
        *x = [x[0] * w, x[1] * w];
    }
    eig.from_eigenbasis(x, tmp);
    for (x, s) in x[..m].iter_mut().zip(scale.iter()) {
        *x = [x[0] * s, x[1] * s];
    }
}

/// Insertion sort (a handful of values, no allocation).
fn sort_ascending(x: &mut [f64]) {
    for i in 1..x.len() {
        let mut j = i;
        while j > 0 && x[j - 1] > x[j] {
            x.swap(j - 1, j);
            j -= 1;
        }
    }
}
