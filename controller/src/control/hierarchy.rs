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
use super::linalg::mul_to;
use super::primitive::{Primitive, TaskRows};
use super::saturation::{saturate, Saturation};
use super::support::SupportSpace;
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

struct Workspace {
    n: usize,
    phi: DMatrix<f64>,
    null: DMatrix<f64>,
    gamma_acc: DVector<f64>,
    phi_gamma: DVector<f64>,
    jstar: DMatrix<f64>,
    c: DVector<f64>,
    jp: DMatrix<f64>,
    jp_phi: DMatrix<f64>,
    lam_inv: DMatrix<f64>,
    row_scale: DVector<f64>,
    eig: SymmetricEigen,
    lam: DMatrix<f64>,
    lam_jp: DMatrix<f64>,
    rhs: DVector<f64>,
    force: DVector<f64>,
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
                phi: DMatrix::zeros(n, n),
                null: DMatrix::zeros(n, n),
                gamma_acc: DVector::zeros(n),
                phi_gamma: DVector::zeros(n),
                jstar: DMatrix::zeros(m, n),
                c: DVector::zeros(m),
                jp: DMatrix::zeros(m, n),
                jp_phi: DMatrix::zeros(m, n),
                lam_inv: DMatrix::zeros(m, m),
                row_scale: DVector::zeros(m),
                eig: SymmetricEigen::new(m),
                lam: DMatrix::zeros(m, m),
                lam_jp: DMatrix::zeros(m, n),
                rhs: DVector::zeros(m),
                force: DVector::zeros(m),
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
        // Φ and the base torque.
        match &mut self.support {
            None => {
                ws.phi.fill_with_identity();
                cholesky::solve_columns(model, &data.chol_u, &mut ws.phi);
                self.torque.copy_from(&data.nle);
            }
            Some(s) => {
                s.update(model, data, v);
                ws.phi.copy_from(&s.m);
                self.torque.fill(0.0);
            }
        }
        ws.null.fill_with_identity();
        ws.gamma_acc.fill(0.0);
        for (l, level) in self.levels.iter().enumerate() {
            let task = &mut self.tasks[l];
            task.rows = 0;
            for &p in level {
                let prim = &mut self.primitives[p];
                if prim.enabled {
                    prim.evaluate(model, data, q, v, task);
                }
            }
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
            // J*_k and c_k in torque space.
            match &mut self.support {
                None => {
                    for r in 0..m {
                        for c in 0..n {
                            ws.jstar[(r, c)] = task.jacobian[(r, c)];
                        }
                        ws.c[r] = task.drift[r];
                    }
                }
                Some(s) => s.project_task(task, &mut ws.jstar, &mut ws.c),
            }
            let mut gamma = self.parts.column_mut(l + 1);
            level_torque(ws, task, report, self.fade, m, gamma.as_mut_slice());
        }
        // Residual null space: damping that no level above can see.
        let last = self.parts.ncols() - 1;
        let base_v = model.base_nv();
        for r in 0..n {
            let mut s = 0.0;
            if self.damping > 0.0 {
                for c in 0..n {
                    s += ws.null[(c, r)] * v[base_v + c];
                }
            }
            self.parts[(r, last)] = -self.damping * s;
        }
        self.parts.set_column(0, &self.torque);
        self.torque += &ws.gamma_acc;
        self.torque += self.parts.column(last);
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

/// One level of the recursion (Eq. 15, 16, 20–23, 19) on the rows in `ws.jstar`, `ws.c`.
fn level_torque(
    ws: &mut Workspace,
    task: &TaskRows,
    report: &mut LevelReport,
    fade: Fade,
    m: usize,
    gamma: &mut [f64],
) {
    let n = ws.n;
    // Row scales from the unprojected level, s_r = 1 / sqrt((J* Φ J*ᵀ)_rr): the analysis
    // runs on S Λ⁻¹ S, which is unit-free (metres and radians may share a level).
    for r in 0..m {
        let mut d = 0.0;
        for a in 0..n {
            let mut t = 0.0;
            for b in 0..n {
                t += ws.phi[(a, b)] * ws.jstar[(r, b)];
            }
            d += ws.jstar[(r, a)] * t;
        }
        ws.row_scale[r] = if d > 0.0 { 1.0 / d.sqrt() } else { 0.0 };
    }
    // J_k|p = J*_k N_p (Eq. 15).
    mul_to(
        ws.jstar.view((0, 0), (m, n)),
        ws.null.as_view(),
        ws.jp.view_mut((0, 0), (m, n)),
    );
    mul_to(
        ws.jp.view((0, 0), (m, n)),
        ws.phi.as_view(),
        ws.jp_phi.view_mut((0, 0), (m, n)),
    );
    // Λ⁻¹ = J|p Φ J|pᵀ (Eq. 16), row-scaled.
    for r in 0..m {
        for c in 0..=r {
            let mut s = 0.0;
            for k in 0..n {
                s += ws.jp_phi[(r, k)] * ws.jp[(c, k)];
            }
            let s = s * ws.row_scale[r] * ws.row_scale[c];
            ws.lam_inv[(r, c)] = s;
            ws.lam_inv[(c, r)] = s;
        }
    }
    // Eigen-decomposition (Eq. 22) and Λ = S U_r Σ_r⁻¹ U_rᵀ S with a smooth fade (Eq. 23).
    ws.eig.decompose(&mut ws.lam_inv, m);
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
    for r in 0..m {
        for c in 0..=r {
            let mut s = 0.0;
            for i in 0..m {
                s += ws.eig.vectors[(r, i)] * ws.eig.values[i] * ws.eig.vectors[(c, i)];
            }
            let s = s * ws.row_scale[r] * ws.row_scale[c];
            ws.lam[(r, c)] = s;
            ws.lam[(c, r)] = s;
        }
    }
    // F = Λ (ẍ_ref − c − J* Φ Σ_{i<k} Γ_i): the higher levels' torques compensated.
    ws.phi_gamma.gemv(1.0, &ws.phi, &ws.gamma_acc, 0.0);
    for r in 0..m {
        let mut s = task.xddot_ref[r] - ws.c[r];
        for k in 0..n {
            s -= ws.jstar[(r, k)] * ws.phi_gamma[k];
        }
        ws.rhs[r] = s;
    }
    for r in 0..m {
        let mut s = 0.0;
        for c in 0..m {
            s += ws.lam[(r, c)] * ws.rhs[c];
        }
        ws.force[r] = s;
    }
    // Γ_k = J|pᵀ F (Eq. 20).
    for k in 0..n {
        let mut s = 0.0;
        for r in 0..m {
            s += ws.jp[(r, k)] * ws.force[r];
        }
        gamma[k] = s;
        ws.gamma_acc[k] += s;
    }
    // N_p ← N_p − Φ J|pᵀ Λ J|p (Eq. 19).
    mul_to(
        ws.lam.view((0, 0), (m, m)),
        ws.jp.view((0, 0), (m, n)),
        ws.lam_jp.view_mut((0, 0), (m, n)),
    );
    let jp_phi = ws.jp_phi.view((0, 0), (m, n));
    let lam_jp = ws.lam_jp.view((0, 0), (m, n));
    ws.null.gemm_tr(-1.0, &jp_phi, &lam_jp, 1.0);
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
