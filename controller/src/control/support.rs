//! The support-consistent reduction of a floating base standing on rigid supports
//! (Sentis, Park & Khatib, IEEE T-RO 2010; docs/architecture.md, "Supports"), in the
//! coordinates of [`space`](super::space).
//!
//! The supports, J_s q̈ + J̇_s v = 0, leave r = nv − m_s velocities u free (actuated joints);
//! every other velocity follows from them, v = K u. A Gaussian elimination of J_s picks
//! the dependent velocities, the base's first, and gives K and an acceleration q̈_p that keeps
//! the supports. On the motions the supports allow, with K_a the actuated rows of K,
//!
//! ```text
//! H = Kᵀ A K = L Lᵀ,   H u̇ = K_aᵀ τ − Kᵀ (A q̈_p + h),   q̈ = q̈_p + K u̇
//! ```
//!
//! so g = P τ with P = L⁻¹ K_aᵀ, B_k = J_k K L⁻ᵀ and c_k = J_k q̈₀ + J̇_k v, q̈₀ the
//! support-consistent acceleration at τ = 0. Pᵀ P = K_a H⁻¹ K_aᵀ is the paper's
//! M = U N_s A⁻¹ N_sᵀ Uᵀ, factored; null(P) holds the internal-force torques (6 in double
//! support), and τ = P⁺ g = K_a (K_aᵀ K_a)⁻¹ L g is the torque without them.

// Over 600 lines: one reduction: its update, rows, torques and the unit-row fast path beside the rows it must equal, and their tests.

use super::primitive::TaskRows;
use super::space::{a_row, inverse_norm, scaled_rows_by_row, Reduced, Scaled};
use crate::linalg::{axpy, col, col_mut, dot, gemv_into, lower_times, set_identity};
use crate::linalg::{fma_dispatch, madd};
use crate::model::{kinematics, Data, FrameId, Model};
use nalgebra::{DMatrix, DVector};

/// What a velocity is in v = K u: the free coordinate `i` (u_i), or dependent (row `p` of
/// the eliminated J_s).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Role {
    Free(usize),
    Dependent(usize),
}

/// Preallocated support-space quantities for a set of 6-D supports (frames).
pub struct SupportSpace {
    pub frames: Vec<FrameId>,
    nv: usize,
    na: usize,
    ms: usize,
    /// Rank of J_s (m_s unless supports are redundant) and r = nv − rank.
    rank: usize,
    r: usize,
    /// The supports determine the base motion this cycle (else the law commands nothing).
    pub pinned: bool,
    /// Internal forces: the actuated velocities the supports determine (6 in double support).
    pub rank_null: usize,
    /// [J_s | −J̇_s v] on the velocities the supports see, by rows (m_s rows of ns + 1
    /// entries, `ld_elim` apart: padded to a multiple of four with zeros, so that a row
    /// operation has no remainder), written from the supports' Jacobian columns and brought
    /// to echelon form by the elimination (each pivot row scaled to a unit pivot).
    elim: Vec<f64>,
    ld_elim: usize,
    /// The pivot row of one elimination step, the row and column of each pivot, and the rows
    /// without a pivot yet (ascending).
    pivot: Vec<f64>,
    pivot_row: Vec<usize>,
    pivot_col: Vec<usize>,
    live: Vec<usize>,
    /// The pivot rows on the coupled free columns and the drift (back substitution), padded
    /// alike.
    reduced: Vec<f64>,
    /// The velocities J_s can see: the base and every ancestor of a support (ascending; the
    /// set is closed under ancestors, so the others are closed under descendants). Fixed by
    /// the model and the support frames.
    seen: Vec<usize>,
    is_seen: Vec<bool>,
    /// Each seen velocity's position in `seen` (its column in `elim`).
    seen_at: Vec<usize>,
    /// For each velocity k, k and its ancestors that J_s sees (`tree[tree_at[k]..tree_at[k +
    /// 1]]`): the only rows of K that can be nonzero in row k of W = Uᵀ K (see `update`).
    tree: Vec<usize>,
    tree_at: Vec<usize>,
    /// The column in `seen` of each coupled free coordinate.
    free_col: Vec<usize>,
    /// Free coordinates coupled to the supports: the last `nc` (the first r − nc, the
    /// velocities J_s cannot see, have a zero column in K_dep).
    nc: usize,
    role: Vec<Role>,
    /// Velocity of each dependent row (rank) and of each free coordinate (r).
    dep: Vec<usize>,
    free: Vec<usize>,
    /// K's dependent rows on the coupled columns (rank × nc; K's other columns are zero
    /// there).
    kdep: DMatrix<f64>,
    /// K's rows on the coupled columns, one column each (nc × nv; a dependent velocity's,
    /// row p of K_dep in column dep[p], is written by the elimination), and the rows of W = Uᵀ K
    /// there (A = U Uᵀ the tree factor) on the velocities J_s sees, as the columns of
    /// `ws_rows` (nc × ns) and as the rows of `ws_cols` (ns × nc).
    krow: DMatrix<f64>,
    ws_rows: DMatrix<f64>,
    ws_cols: DMatrix<f64>,
    /// W's rows on the velocities J_s sees, summed: W_sᵀ W_s = L₂₂ L₂₂ᵀ (nc × nc).
    g22: DMatrix<f64>,
    /// L of H = Kᵀ A K = L Lᵀ (lower triangle, r × r), and L⁻¹: every solve of a cycle is
    /// then a product, and a free joint's row of B a column of it. Both are zero above the
    /// diagonal because nothing ever writes there (whatever r is, an entry above the
    /// diagonal stays above it), so no cycle clears it.
    l: DMatrix<f64>,
    linv: DMatrix<f64>,
    /// ‖L⁻¹ e_i‖², the squared norm of a free joint's row of B.
    linv_norm2: Vec<f64>,
    /// Cholesky factor of K_aᵀ K_a's coupled block (nc × nc; the rest is I), its inverse,
    /// and the block's inverse (K_aᵀ K_a)⁻¹ itself: the torques multiply by it instead of
    /// running two chains of substitutions.
    ka: DMatrix<f64>,
    ka_linv: DMatrix<f64>,
    ka_inv: DMatrix<f64>,
    /// q̈_p on the dependent velocities; q̈₀; scratch.
    qdd_p: DVector<f64>,
    qdd0: DVector<f64>,
    f: DVector<f64>,
    tmp_nv: DVector<f64>,
    tmp_ms: DVector<f64>,
    tmp_r: DVector<f64>,
    tmp_b: DVector<f64>,
}

impl SupportSpace {
    /// Supports at `frames`.
    pub fn new(model: &Model, frames: Vec<FrameId>) -> Self {
        let nv = model.nv;
        let na = model.joint_names.len();
        let ms = 6 * frames.len();
        // J_s's columns that can be nonzero: the velocities of each support's body and of
        // every body above it.
        let mut is_seen = vec![false; nv];
        for &f in &frames {
            let body = &model.bodies[model.frames[f].body];
            let own = body.idx_v..body.idx_v + body.joint.nv();
            for d in own.clone() {
                is_seen[d] = true;
                for &a in model.ancestors(d) {
                    is_seen[a] = true;
                }
            }
        }
        let seen: Vec<usize> = (0..nv).filter(|&d| is_seen[d]).collect();
        let mut seen_at = vec![usize::MAX; nv];
        for (k, &d) in seen.iter().enumerate() {
            seen_at[d] = k;
        }
        let (mut tree, mut tree_at) = (Vec::new(), vec![0]);
        for k in 0..nv {
            let chain = std::iter::once(&k).chain(model.ancestors(k));
            tree.extend(chain.filter(|&&a| is_seen[a]));
            tree_at.push(tree.len());
        }
        let ld_elim = (seen.len() + 1).next_multiple_of(4);
        SupportSpace {
            frames,
            nv,
            na,
            ms,
            rank: 0,
            r: nv,
            pinned: false,
            rank_null: 0,
            elim: vec![0.0; ms * ld_elim],
            ld_elim,
            pivot: vec![0.0; ld_elim],
            pivot_row: vec![0; ms],
            pivot_col: vec![0; ms],
            live: vec![0; ms],
            reduced: vec![0.0; ms * ld_elim],
            seen,
            is_seen,
            seen_at,
            tree,
            tree_at,
            free_col: vec![0; nv],
            nc: 0,
            role: vec![Role::Free(0); nv],
            dep: vec![0; ms],
            free: vec![0; nv],
            kdep: DMatrix::zeros(ms, nv),
            krow: DMatrix::zeros(nv.div_ceil(TREE_BLOCK) * TREE_BLOCK, nv),
            ws_rows: DMatrix::zeros(nv, nv),
            ws_cols: DMatrix::zeros(nv, nv),
            g22: DMatrix::zeros(nv, nv),
            l: DMatrix::zeros(nv, nv),
            linv: DMatrix::zeros(nv, nv),
            linv_norm2: vec![0.0; nv],
            ka: DMatrix::zeros(nv, nv),
            ka_linv: DMatrix::zeros(nv, nv),
            ka_inv: DMatrix::zeros(nv, nv),
            qdd_p: DVector::zeros(ms),
            qdd0: DVector::zeros(nv),
            f: DVector::zeros(nv),
            tmp_nv: DVector::zeros(nv),
            tmp_ms: DVector::zeros(ms),
            tmp_r: DVector::zeros(nv),
            tmp_b: DVector::zeros(nv),
        }
    }

    /// Recompute everything for the state in `data` (after compute_all_terms).
    pub fn update(&mut self, model: &Model, data: &Data, _v: &[f64]) {
        let nv = self.nv;
        // [J_s | −J̇_s v] by rows on the velocities J_s sees, each support's six rows from its
        // Jacobian's nonzero columns (no J_s by columns to transpose), and the largest |J_s|.
        let (ld, ns) = (self.ld_elim, self.seen.len());
        let w = &mut self.elim[..self.ms * ld];
        w.fill(0.0);
        let mut scale = f64::MIN_POSITIVE;
        for (&f, rows) in self.frames.iter().zip(w.chunks_exact_mut(6 * ld)) {
            let body = model.frames[f].body;
            let p = kinematics::frame_placement(model, data, f).trans;
            let seen_at = &self.seen_at;
            kinematics::point_jacobian_columns(model, data, body, &p, |k, lin, ang| {
                let (at, j) = (seen_at[k], [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]);
                for (row, x) in rows.chunks_exact_mut(ld).zip(j) {
                    row[at] = x;
                    scale = scale.max(x.abs());
                }
            });
            let d = kinematics::point_drift(model, data, body, &p);
            let drift = [d.lin.x, d.lin.y, d.lin.z, d.ang.x, d.ang.y, d.ang.z];
            for (row, x) in rows.chunks_exact_mut(ld).zip(drift) {
                row[ns] = -x;
            }
        }
        self.eliminate(1e-9 * scale);
        if !self.pinned {
            return;
        }
        let (rank, r, nc) = (self.rank, self.r, self.nc);
        let nu = r - nc;
        // H = Kᵀ A K = Wᵀ W with W = Uᵀ K (A = U Uᵀ, the tree factor). The first nu free
        // coordinates are the velocities J_s cannot see, highest first: K's columns there
        // are unit vectors, W's are rows of U, nonzero on those velocities only (they are
        // closed under descendants), and reversed they are already triangular. So
        //   L₁₁ = U on them (reversed), L₂₁ = W's rows there on the coupled columns,
        //   L₂₂ L₂₂ᵀ = W_sᵀ W_s over the rows J_s sees,
        // and only W's coupled columns are computed, through U's sparsity.
        // K's free rows: a unit vector for a coupled coordinate, zero for an unseen one (the
        // dependent rows are the elimination's). Zeroed a block at a time, by fixed stores.
        let ldk = self.krow.nrows();
        let krow = self.krow.as_mut_slice();
        let blocks = nc.next_multiple_of(TREE_BLOCK); // what tree_row reads of a row
        for (kc, role) in krow.chunks_exact_mut(ldk).zip(&self.role) {
            if let Role::Free(i) = *role {
                for block in kc[..blocks].chunks_exact_mut(TREE_BLOCK) {
                    block.copy_from_slice(&[0.0; TREE_BLOCK]);
                }
                if i >= nu {
                    kc[i - nu] = 1.0;
                }
            }
        }
        let krow = &*krow;
        let (u, ldu) = (data.chol_u.as_slice(), data.chol_u.nrows());
        let ldl = self.l.nrows();
        let l = self.l.as_mut_slice();
        let (ldw, ldt) = (self.ws_rows.nrows(), self.ws_cols.nrows());
        let (ws_rows, ws_cols) = (self.ws_rows.as_mut_slice(), self.ws_cols.as_mut_slice());
        let mut q = 0; // position in `seen`
        for k in 0..nv {
            // Row k of W: Σ over k and its ancestors a of U[a, k] K[a, :], K's row a zero
            // where J_s does not see a; written where it goes.
            let terms = &self.tree[self.tree_at[k]..self.tree_at[k + 1]];
            let uk = &u[k * ldu..];
            match self.role[k] {
                Role::Free(j) if j < nu => {
                    // L₂₁[:, j], and L₁₁[:, j] = U[free[j..], k] (from the diagonal down).
                    let lj = &mut l[j * ldl..j * ldl + r];
                    for (x, &fi) in lj[j..nu].iter_mut().zip(&self.free[j..nu]) {
                        *x = uk[fi];
                    }
                    tree_row(uk, terms, krow, ldk, &mut lj[nu..]);
                }
                _ => {
                    let wk = &mut ws_rows[q * ldw..q * ldw + nc];
                    tree_row(uk, terms, krow, ldk, wk);
                    for (t, &x) in wk.iter().enumerate() {
                        ws_cols[t * ldt + q] = x;
                    }
                    q += 1;
                }
            }
        }
        // W_sᵀ W_s, column by column.
        let ns = q;
        for j in 0..nc {
            let gj = col_mut(&mut self.g22, j, nc);
            gemv_into(1.0, ws_rows, ldw, nc, &ws_cols[j * ldt..j * ldt + ns], gj);
        }
        // K_aᵀ K_a = I + Σ over the dependent actuated rows k_p of k_pᵀ k_p, which is I on
        // the unseen coordinates (k_p is zero there): its coupled block, factored beside L₂₂.
        set_identity(&mut self.ka, nc);
        for p in 0..rank {
            if self.dep[p] < nv - self.na {
                continue;
            }
            let kp = col(&self.krow, self.dep[p], nc);
            for (j, &kpj) in kp.iter().enumerate() {
                axpy(kpj, &kp[j..], &mut col_mut(&mut self.ka, j, nc)[j..]);
            }
        }
        if crate::linalg::dense_decompose_pair(&mut self.g22, &mut self.ka, nc) != [true; 2] {
            self.pinned = false;
            return;
        }
        for t in 0..nc {
            let lj = &mut l[(nu + t) * ldl..(nu + t) * ldl + r];
            lj[nu + t..].copy_from_slice(&col(&self.g22, t, nc)[t..]);
        }
        crate::linalg::dense_inverse_lower(&self.ka, nc, &mut self.ka_linv);
        for j in 0..nc {
            for i in j..nc {
                let m = &self.ka_linv;
                let x = dot(&col(m, i, nc)[i..], &col(m, j, nc)[i..]);
                self.ka_inv[(i, j)] = x;
                self.ka_inv[(j, i)] = x;
            }
        }
        crate::linalg::dense_inverse_lower(&self.l, r, &mut self.linv);
        for (i, n2) in self.linv_norm2[..r].iter_mut().enumerate() {
            let c = &col(&self.linv, i, r)[i..];
            *n2 = dot(c, c);
        }
        // q̈₀ = q̈_p + K u̇₀ with H u̇₀ = −Kᵀ (A q̈_p + h).
        self.f.copy_from(&data.nle);
        let a = &data.mass_matrix;
        for p in 0..rank {
            axpy(
                self.qdd_p[p],
                col(a, self.dep[p], nv),
                self.f.as_mut_slice(),
            );
        }
        for p in 0..rank {
            self.tmp_ms[p] = self.f[self.dep[p]];
        }
        let fdep = &self.tmp_ms.as_slice()[..rank];
        let u0 = &mut self.tmp_r.as_mut_slice()[..r];
        for (i, u) in u0.iter_mut().enumerate() {
            let coupled = if i >= nu {
                dot(col(&self.kdep, i - nu, rank), fdep)
            } else {
                0.0
            };
            *u = -(self.f[self.free[i]] + coupled);
        }
        // u̇₀ = L⁻ᵀ (L⁻¹ ·): two products with L⁻¹, not two chains of substitutions.
        let y = &mut self.tmp_b.as_mut_slice()[..r];
        lower_times(1.0, &self.linv, r, u0, y);
        for (i, u) in u0.iter_mut().enumerate() {
            *u = dot(&col(&self.linv, i, r)[i..], &y[i..]);
        }
        for i in 0..r {
            self.qdd0[self.free[i]] = u0[i];
        }
        for p in 0..rank {
            let kp = col(&self.krow, self.dep[p], nc);
            self.qdd0[self.dep[p]] = self.qdd_p[p] + dot(kp, &u0[nu..]);
        }
    }

    /// Gaussian elimination of [J_s | −J̇_s v], base columns first, then a back substitution:
    /// the pivot columns are the dependent velocities, the others the free ones, and K_dep,
    /// q̈_p are read off the reduced matrix. Rows without a pivot (redundant supports) are
    /// dropped. Only the velocities the supports see take part (the legs and the base: arms
    /// and torso are free with a zero column of K_dep, and are numbered last).
    ///
    /// A base that the supports pin has every column dependent, so the base takes its pivots
    /// column by column, each the largest entry of its column (partial pivoting); the legs
    /// then by complete pivoting, which picks the dependent joints. The matrix is kept by
    /// rows, so a step is one axpy per row without a pivot yet; rows are not swapped,
    /// `pivot_row` remembers. Ties go to the lowest row, then the lowest column. Entries of
    /// magnitude `tol` or less are taken for zero.
    fn eliminate(&mut self, tol: f64) {
        let (nv, ms, ld) = (self.nv, self.ms, self.ld_elim);
        let nb = nv - self.na;
        let ns = self.seen.len();
        let w = &mut self.elim[..ms * ld];
        // Free(usize::MAX) marks a velocity not yet taken as a pivot.
        self.role.fill(Role::Free(usize::MAX));
        let live = &mut self.live[..ms];
        for (i, r) in live.iter_mut().enumerate() {
            *r = i;
        }
        let mut nlive = ms;
        self.rank = 0;
        // The base's columns come first in `seen`.
        let split = self.seen.iter().take_while(|&&c| c < nb).count();
        let mut base_next = 0;
        for p in 0..ms {
            let rows = &live[..nlive];
            let mut best = (0.0, 0, 0);
            if base_next < split {
                best = column_max(w, ld, rows, base_next);
                if best.0 > tol {
                    base_next += 1;
                } else {
                    base_next = split; // the supports do not pin the base
                }
            }
            if best.0 <= tol {
                best = pivot_search(w, ld, rows, split..ns);
            }
            let (mag, slot, k) = best;
            if mag <= tol {
                break;
            }
            let row = live[slot];
            live.copy_within(slot + 1..nlive, slot);
            nlive -= 1;
            let c = self.seen[k];
            self.role[c] = Role::Dependent(p);
            self.dep[p] = c;
            self.pivot_row[p] = row;
            self.pivot_col[p] = k;
            let pivot = &mut self.pivot[..ld];
            let wr = &mut w[row * ld..(row + 1) * ld];
            let inv = 1.0 / wr[k];
            for (p, x) in pivot.iter_mut().zip(wr.iter_mut()) {
                *x *= inv;
                *p = *x;
            }
            wr[k] = 1.0;
            pivot[k] = 1.0;
            for &i in &live[..nlive] {
                let wi = &mut w[i * ld..(i + 1) * ld];
                if wi[k] != 0.0 {
                    axpy(-wi[k], pivot, wi);
                    wi[k] = 0.0;
                }
            }
            self.rank = p + 1;
        }
        let rank = self.rank;
        self.pinned = (0..nb).all(|c| self.role[c] != Role::Free(usize::MAX));
        self.rank_null = rank.saturating_sub(nb);
        self.r = nv - rank;
        // Free coordinates: the velocities the supports cannot see first, highest first (see
        // `update`), then the coupled ones in `seen` order.
        let mut i = 0;
        for c in (0..nv).rev().filter(|&c| !self.is_seen[c]) {
            self.role[c] = Role::Free(i);
            self.free[i] = c;
            i += 1;
        }
        let nu = i;
        for (k, &c) in self.seen.iter().enumerate() {
            if self.role[c] == Role::Free(usize::MAX) {
                self.role[c] = Role::Free(i);
                self.free[i] = c;
                self.free_col[i - nu] = k;
                i += 1;
            }
        }
        let nc = i - nu;
        self.nc = nc;
        // The pivot rows on the coupled free columns and the drift, packed (nc + 1 each);
        // back substitution clears the later pivots from every pivot row, on those only (the
        // pivot columns end as I).
        let ldr = (nc + 1).next_multiple_of(4);
        let red = &mut self.reduced[..rank * ldr];
        for (p, rp) in red.chunks_exact_mut(ldr).enumerate() {
            let wrow = &w[self.pivot_row[p] * ld..(self.pivot_row[p] + 1) * ld];
            for (x, &k) in rp.iter_mut().zip(&self.free_col[..nc]) {
                *x = wrow[k];
            }
            rp[nc] = wrow[ns];
        }
        for p in (1..rank).rev() {
            let (above, rest) = red.split_at_mut(p * ldr);
            let rp = &rest[..ldr];
            let k = self.pivot_col[p];
            for (q, rq) in above.chunks_exact_mut(ldr).enumerate() {
                let u = w[self.pivot_row[q] * ld + k];
                if u != 0.0 {
                    axpy(-u, rp, rq);
                }
            }
        }
        // K_dep = −(the reduced rows), by columns in `kdep` and by rows in `krow`.
        let (ld_kdep, ld_krow) = (self.kdep.nrows(), self.krow.nrows());
        let (kdep, krow) = (self.kdep.as_mut_slice(), self.krow.as_mut_slice());
        for (p, rp) in red.chunks_exact(ldr).enumerate() {
            self.qdd_p[p] = rp[nc];
            let at = self.dep[p] * ld_krow;
            for (i, (k, &x)) in krow[at..at + nc].iter_mut().zip(&rp[..nc]).enumerate() {
                kdep[i * ld_kdep + p] = -x;
                *k = -x;
            }
        }
    }
}

/// The largest `value(i)` over `rows` and its position in `rows` (the first on a tie; 0 at
/// position 0 for none), chosen by selects, not branches.
fn largest(rows: &[usize], value: impl Fn(usize) -> f64) -> (f64, usize) {
    let (mut m, mut at) = (0.0, 0);
    for (slot, &i) in rows.iter().enumerate() {
        let a = value(i);
        let better = a > m;
        m = if better { a } else { m };
        at = if better { slot } else { at };
    }
    (m, at)
}

/// The entry of largest magnitude in column `k` of `w` (by rows, `ld` apart) over `rows`:
/// (|w_ik|, the position in `rows` of i, k).
fn column_max(w: &[f64], ld: usize, rows: &[usize], k: usize) -> (f64, usize, usize) {
    let (m, at) = largest(rows, |i| w[i * ld + k].abs());
    (m, at, k)
}

/// The entry of largest magnitude over `rows` of `w` (by rows, `ld` apart) and the columns
/// `cols`: (|w_ik|, the position in `rows` of i, k). Each row's maximum, the best row, and
/// only in it the column. A column that has its pivot is zero in every row without one
/// (the elimination cleared it), so it needs no mask.
fn pivot_search(
    w: &[f64],
    ld: usize,
    rows: &[usize],
    cols: std::ops::Range<usize>,
) -> (f64, usize, usize) {
    let within = |i: usize| &w[i * ld + cols.start..i * ld + cols.end];
    let (m, at) = largest(rows, |i| max_abs(within(i)));
    let Some(&i) = rows.get(at) else {
        return (0.0, 0, 0);
    };
    let k = within(i).iter().position(|x| x.abs() == m).unwrap_or(0);
    (m, at, cols.start + k)
}

/// max |x_i| (0 for none), in four independent lanes: a single running maximum would make
/// every comparison wait for the one before.
fn max_abs(x: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 4];
    let mut chunks = x.chunks_exact(4);
    for c in &mut chunks {
        for (m, v) in lanes.iter_mut().zip(c) {
            let a = v.abs();
            *m = if a > *m { a } else { *m };
        }
    }
    for (m, v) in lanes.iter_mut().zip(chunks.remainder()) {
        let a = v.abs();
        if a > *m {
            *m = a;
        }
    }
    lanes[0].max(lanes[1]).max(lanes[2].max(lanes[3]))
}

fma_dispatch! {
    /// out ← Σ over a ∈ `terms` of U[a, k] K[a, :] (`uk`: column k of U; K's rows as the
    /// columns of `krow`, `ld` apart, `ld` a multiple of [`TREE_BLOCK`]): row k of W = Uᵀ K
    /// through U's sparsity, `terms` being k and those of its ancestors whose row of K can
    /// be nonzero. Blocks of eight columns, their sums in registers, in two sets (even and
    /// odd terms) so that the additions do not wait on each other; fused where the CPU has
    /// it.
    fn tree_row, tree_row_fma => tree_row_body(
        uk: &[f64], terms: &[usize], krow: &[f64], ld: usize, out: &mut [f64]
    )
}

/// The body of [`tree_row`].
#[inline(always)]
fn tree_row_body<const FMA: bool>(
    uk: &[f64],
    terms: &[usize],
    krow: &[f64],
    ld: usize,
    out: &mut [f64],
) {
    // K's rows in blocks of eight: one bounds check a term, and the sums vectorise.
    let (blocks, _) = krow.as_chunks::<TREE_BLOCK>();
    let per = ld / TREE_BLOCK;
    for (j, out) in out.chunks_mut(TREE_BLOCK).enumerate() {
        let (mut even, mut odd) = ([0.0; TREE_BLOCK], [0.0; TREE_BLOCK]);
        let term = |a: usize| (uk[a], &blocks[a * per + j]);
        let mut pairs = terms.chunks_exact(2);
        for pair in &mut pairs {
            let ((x0, k0), (x1, k1)) = (term(pair[0]), term(pair[1]));
            for t in 0..TREE_BLOCK {
                even[t] = madd::<FMA>(x0, k0[t], even[t]);
            }
            for t in 0..TREE_BLOCK {
                odd[t] = madd::<FMA>(x1, k1[t], odd[t]);
            }
        }
        if let [a] = *pairs.remainder() {
            let (x, ka) = term(a);
            for t in 0..TREE_BLOCK {
                even[t] = madd::<FMA>(x, ka[t], even[t]);
            }
        }
        for t in 0..TREE_BLOCK {
            even[t] += odd[t];
        }
        for (o, s) in out.iter_mut().zip(even) {
            *o = s;
        }
    }
}

/// Columns of K_dep summed at once in [`tree_row`].
const TREE_BLOCK: usize = 8;

/// u ← (K_aᵀ K_a)⁻¹ u on the coupled coordinates (`inv`: the block's inverse; `tmp`: as
/// long as u). The others are unchanged: K_aᵀ K_a is I there.
fn times_inverse(inv: &DMatrix<f64>, u: &mut [f64], tmp: &mut [f64]) {
    let tmp = &mut tmp[..u.len()];
    gemv_into(1.0, inv.as_slice(), inv.nrows(), u.len(), u, tmp);
    u.copy_from_slice(tmp);
}

/// b = L⁻¹ k for a dependent joint's row k of K, which is zero on the first `nu` (unseen)
/// coordinates: b is zero there too, and the rest is L⁻¹'s trailing block times k.
fn dependent_b(linv: &DMatrix<f64>, nu: usize, r: usize, k: &[f64], b: &mut [f64]) {
    let ld = linv.nrows();
    b[..nu].fill(0.0);
    let tail = &mut b[nu..r];
    gemv_into(1.0, &linv.as_slice()[nu * ld + nu..], ld, r - nu, k, tail);
}

impl SupportSpace {
    /// Row of B of the dependent joint of row `p` of K_dep.
    fn dependent_row(&self, p: usize, b: &mut [f64]) {
        let kp = col(&self.krow, self.dep[p], self.nc);
        dependent_b(&self.linv, self.r - self.nc, self.r, kp, b);
    }
}

impl Reduced for SupportSpace {
    fn dim(&self) -> usize {
        self.r
    }

    fn ready(&self) -> bool {
        self.pinned
    }

    /// Bᵀ = L⁻¹ Kᵀ Jᵀ; a unit row of joint j needs only K's row j (for a free joint, B's
    /// row is a column of L⁻¹).
    fn row(&mut self, _: &Model, _: &Data, task: &TaskRows, row: usize, b: &mut [f64]) -> f64 {
        let (nv, rank, r) = (self.nv, self.rank, self.r);
        let nb = nv - self.na;
        let b = &mut b[..r];
        if let Some(j) = task.unit[row] {
            match self.role[nb + j] {
                Role::Free(i) => b.copy_from_slice(col(&self.linv, i, r)),
                Role::Dependent(p) => self.dependent_row(p, b),
            }
            return task.drift[row] + self.qdd0[nb + j];
        }
        let jr = self.tmp_nv.as_mut_slice();
        task.row_into(row, jr);
        for p in 0..rank {
            self.tmp_ms[p] = jr[self.dep[p]];
        }
        let jdep = &self.tmp_ms.as_slice()[..rank];
        let kj = &mut self.tmp_b.as_mut_slice()[..r];
        for (i, x) in kj.iter_mut().enumerate() {
            *x = jr[self.free[i]];
        }
        for (i, x) in kj[r - self.nc..].iter_mut().enumerate() {
            *x += dot(col(&self.kdep, i, rank), jdep);
        }
        lower_times(1.0, &self.linv, r, kj, b);
        task.drift[row] + dot(jr, self.qdd0.as_slice())
    }

    /// A level of unit rows (joint posture, joint limits) without B: a free joint's row of B
    /// is a column of L⁻¹ (its norm kept from the update), a dependent one's is L⁻¹ k_p;
    /// B g_acc = K_a (L⁻ᵀ g_acc) with one product; and A's row s Cᵀ b skips the zeros of b.
    /// Other levels go row by row.
    fn scaled_rows(&mut self, model: &Model, data: &Data, task: &TaskRows, out: Scaled<'_>) {
        let rows = task.rows;
        if task.unit[..rows].iter().any(Option::is_none) {
            return scaled_rows_by_row(self, model, data, task, out);
        }
        let (r, rc, nc) = (self.r, out.rc, self.nc);
        let nb = self.nv - self.na;
        let y = &mut self.tmp_b.as_mut_slice()[..r];
        for (i, y) in y.iter_mut().enumerate() {
            *y = dot(&col(&self.linv, i, r)[i..], &out.g_acc[i..r]);
        }
        for (i, joint) in task.unit[..rows].iter().enumerate() {
            let Some(j) = *joint else { continue };
            // b (zero before entry `first`), ‖b‖² and b · g_acc.
            let (b, first, norm2, bg) = match self.role[nb + j] {
                Role::Free(f) => (col(&self.linv, f, r), f, self.linv_norm2[f], self.tmp_b[f]),
                Role::Dependent(p) => {
                    let nu = r - nc;
                    let w = &mut self.tmp_r.as_mut_slice()[..r];
                    let kp = col(&self.krow, self.dep[p], nc);
                    dependent_b(&self.linv, nu, r, kp, w);
                    let norm2 = dot(&w[nu..], &w[nu..]);
                    let bg = dot(kp, &self.tmp_b.as_slice()[nu..r]);
                    (&self.tmp_r.as_slice()[..r], nu, norm2, bg)
                }
            };
            let s = inverse_norm(task.unit_norm2(data, nb, j, norm2));
            let c = task.drift[i] + self.qdd0[nb + j];
            out.se[i] = s * (task.xddot_ref[i] - c - bg);
            a_row(out.ct, rc, s, b, first, col_mut(out.at, i, rc));
        }
    }

    /// τ = K_a (K_aᵀ K_a)⁻¹ L g.
    fn torque(&mut self, _: &Model, _: &Data, g: &[f64], tau: &mut [f64]) {
        let (nv, r) = (self.nv, self.r);
        let nb = nv - self.na;
        let u = &mut self.tmp_r.as_mut_slice()[..r];
        lower_times(1.0, &self.l, r, &g[..r], u);
        times_inverse(
            &self.ka_inv,
            &mut u[r - self.nc..],
            self.tmp_b.as_mut_slice(),
        );
        for (j, t) in tau[..self.na].iter_mut().enumerate() {
            *t = match self.role[nb + j] {
                Role::Free(i) => u[i],
                Role::Dependent(p) => dot(col(&self.krow, self.dep[p], self.nc), &u[r - self.nc..]),
            };
        }
    }

    /// [`Reduced::torque`] of several forces in one pass: U = (K_aᵀ K_a)⁻¹ L G column by
    /// column (in place of G), then K_a, joint by joint over all columns.
    fn torques(
        &mut self,
        _: &Model,
        _: &Data,
        g: &mut DMatrix<f64>,
        cols: std::ops::Range<usize>,
        tau: &mut DMatrix<f64>,
    ) {
        let (nv, r, nc) = (self.nv, self.r, self.nc);
        let nb = nv - self.na;
        let (ldu, ldt) = (g.nrows(), tau.nrows());
        for c in cols.clone() {
            let u = &mut self.tmp_r.as_mut_slice()[..r];
            lower_times(1.0, &self.l, r, col(g, c, r), u);
            times_inverse(&self.ka_inv, &mut u[r - nc..], self.tmp_b.as_mut_slice());
            col_mut(g, c, r).copy_from_slice(u);
        }
        let (u, t) = (g.as_slice(), tau.as_mut_slice());
        for j in 0..self.na {
            match self.role[nb + j] {
                Role::Free(i) => {
                    for c in cols.clone() {
                        t[c * ldt + j] = u[c * ldu + i];
                    }
                }
                Role::Dependent(p) => {
                    let kp = col(&self.krow, self.dep[p], nc);
                    for c in cols.clone() {
                        t[c * ldt + j] = dot(kp, &u[c * ldu + r - nc..c * ldu + r]);
                    }
                }
            }
        }
    }

    /// P w = L⁻¹ K_aᵀ w.
    fn project(&mut self, _: &Model, _: &Data, w: &[f64], out: &mut [f64]) {
        let (nv, rank, r) = (self.nv, self.rank, self.r);
        let nb = nv - self.na;
        for p in 0..rank {
            let d = self.dep[p];
            self.tmp_ms[p] = if d >= nb { w[d - nb] } else { 0.0 };
        }
        let wdep = &self.tmp_ms.as_slice()[..rank];
        let kw = &mut self.tmp_b.as_mut_slice()[..r];
        for (i, o) in kw.iter_mut().enumerate() {
            *o = w[self.free[i] - nb];
        }
        for (i, o) in kw[r - self.nc..].iter_mut().enumerate() {
            *o += dot(col(&self.kdep, i, rank), wdep);
        }
        let out = &mut out[..r];
        lower_times(1.0, &self.linv, r, kw, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::space::Reduced;
    use crate::model::{builtin, configuration, dynamics, BaseKind};

    /// Dense references for one state: Φ_s, b (docs/architecture.md, "Supports") and J_s.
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

    /// The built-in humanoid and its two soles.
    fn humanoid_on_feet() -> (Model, [FrameId; 2]) {
        let model = builtin::humanoid(BaseKind::Floating);
        let feet = ["l_sole", "r_sole"].map(|f| model.frame_id(f).expect("built-in frame"));
        (model, feet)
    }

    fn close(what: &str, got: &[f64], want: &[f64], scale: f64) {
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() <= 1e-9 * scale, "{what}[{i}]: {g} vs {w}");
        }
    }

    /// Both bodies of tree_row (portable, and AVX2 + FMA where this CPU has them) against a
    /// plain sum, for one, two and three blocks of eight columns and odd and even numbers of
    /// terms; the output's length is what is written.
    #[test]
    fn tree_row_both_paths() {
        let mut rng = configuration::SplitMix64::new(3);
        let (nv, ld) = (12, 3 * TREE_BLOCK);
        let krow: Vec<f64> = (0..ld * nv).map(|_| rng.uniform() - 0.5).collect();
        let uk: Vec<f64> = (0..nv).map(|_| rng.uniform() - 0.5).collect();
        for n in [1, 6, 8, 9, 17, 24] {
            for terms in [&[4][..], &[0, 3], &[1, 2, 5, 7, 11]] {
                let want: Vec<f64> = (0..n)
                    .map(|t| terms.iter().map(|&a| uk[a] * krow[a * ld + t]).sum())
                    .collect();
                let close = |got: &[f64]| got.iter().zip(&want).all(|(g, w)| (g - w).abs() < 1e-14);
                let mut out = vec![f64::NAN; n + 1];
                tree_row_body::<false>(&uk, terms, &krow, ld, &mut out[..n]);
                assert!(close(&out) && out[n].is_nan(), "n = {n}, {terms:?}");
                #[cfg(target_arch = "x86_64")]
                if crate::linalg::has_avx2_fma() {
                    out.fill(f64::NAN);
                    // SAFETY: the CPU has AVX2 and FMA, checked just above.
                    unsafe { tree_row_fma(&uk, terms, &krow, ld, &mut out[..n]) };
                    assert!(close(&out) && out[n].is_nan(), "fma, n = {n}, {terms:?}");
                }
            }
        }
    }

    /// A level of unit rows (free and dependent joints) gives the same A = S B C and S e
    /// without B as row by row, for C = I and for a C of fewer columns (random, not
    /// orthonormal: the identity is algebraic).
    #[test]
    fn unit_rows_without_b() {
        let (model, feet) = humanoid_on_feet();
        let (nv, na) = (model.nv, model.joint_names.len());
        let nb = nv - na;
        let (data, v) = stance(&model, 4);
        let mut s = SupportSpace::new(&model, feet.to_vec());
        s.update(&model, &data, &v);
        let r = s.dim();
        let mut rng = configuration::SplitMix64::new(11);
        let mut task = TaskRows::new(na, nv);
        task.rows = na;
        task.jacobian.fill(0.0);
        for j in 0..na {
            task.jacobian[(j, nb + j)] = 1.0;
            task.unit[j] = Some(j);
            task.drift[j] = rng.uniform() - 0.5;
            task.xddot_ref[j] = 3.0 * (rng.uniform() - 0.5);
        }
        assert!(
            (0..na).any(|j| matches!(s.role[nb + j], Role::Dependent(_))),
            "the level has dependent joints"
        );
        let g_acc: Vec<f64> = (0..r).map(|_| rng.uniform() - 0.5).collect();
        let rc = r - 7;
        let c = DMatrix::from_fn(nv, nv, |_, _| rng.uniform() - 0.5);
        let ct = c.transpose();
        for (ct, rc) in [(None, r), (Some(&ct), rc)] {
            let mut results = Vec::new();
            for unit in [true, false] {
                let (mut bt, mut at) = (DMatrix::zeros(nv, na), DMatrix::zeros(nv, na));
                let mut se = vec![0.0; na];
                let out = Scaled {
                    ct,
                    rc,
                    g_acc: &g_acc,
                    bt: &mut bt,
                    at: &mut at,
                    se: &mut se,
                };
                if unit {
                    s.scaled_rows(&model, &data, &task, out);
                } else {
                    scaled_rows_by_row(&mut s, &model, &data, &task, out);
                    // Row by row, B's rows are kept: A = S B C from them, densely.
                    for i in 0..na {
                        let b = bt.view((0, i), (r, 1));
                        let a = match ct {
                            Some(_) => c.view((0, 0), (r, rc)).transpose() * b / b.norm(),
                            None => b / b.norm(),
                        };
                        close("A = S B C", col(&at, i, rc), a.as_slice(), 1.0);
                    }
                }
                results.push((at.rows(0, rc).into_owned(), se));
            }
            let (unit, by_row) = (&results[0], &results[1]);
            close("A", unit.0.as_slice(), by_row.0.as_slice(), 1.0);
            close("S e", &unit.1, &by_row.1, 1.0);
        }
    }

    /// P, B and c against the dense formulas (Pᵀ P = M, B P τ + c = J q̈ for the q̈ the
    /// supports give under τ), τ = P⁺ g inverts P and leaves the motion alone, in double
    /// support and on one foot.
    #[test]
    fn matches_the_dense_formulas() {
        let (model, feet) = humanoid_on_feet();
        let (nv, na) = (model.nv, model.joint_names.len());
        let nb = nv - na;
        for (seed, frames) in [
            (0, &feet[..]),
            (1, &feet[..]),
            (2, &feet[..]),
            (7, &feet[..1]),
        ] {
            let (data, v) = stance(&model, seed);
            let mut s = SupportSpace::new(&model, frames.to_vec());
            s.update(&model, &data, &v);
            assert!(s.ready());
            let r = s.dim();
            assert_eq!(r, nv - 6 * frames.len());
            assert_eq!(s.rank_null, 6 * frames.len() - 6, "internal forces");
            let reference = reference(&model, &data, frames);
            let m_ref = reference.phi_s.view((nb, nb), (na, na)).into_owned();
            let scale = m_ref.amax();
            // P column by column, then Pᵀ P = M.
            let mut p = DMatrix::zeros(r, na);
            let mut e = vec![0.0; na];
            for j in 0..na {
                e.fill(0.0);
                e[j] = 1.0;
                s.project(&model, &data, &e, p.column_mut(j).as_mut_slice());
            }
            let m = p.transpose() * &p;
            close("Pᵀ P = M", m.as_slice(), m_ref.as_slice(), scale);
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
            task.unit[3] = Some(5);
            task.drift[3] = 0.0;
            let mut rng = configuration::SplitMix64::new(seed + 100);
            let tau = DVector::from_fn(na, |_, _| 10.0 * (rng.uniform() - 0.5));
            let mut g = vec![0.0; r];
            s.project(&model, &data, tau.as_slice(), &mut g);
            let mut ddq = -&reference.b;
            ddq += reference.phi_s.columns(nb, na) * &tau;
            let mut b = vec![0.0; r];
            for row in 0..4 {
                let c = s.row(&model, &data, &task, row, &mut b);
                let got = dot(&b, &g) + c;
                let want = (task.jacobian.row(row) * &ddq)[0] + task.drift[row];
                close("ẍ", &[got], &[want], want.abs().max(1.0));
            }
            // τ = P⁺ g: P τ = g, and M τ = M (the original torque): the same motion.
            let mut back = DVector::zeros(na);
            s.torque(&model, &data, &g, back.as_mut_slice());
            let mut g2 = vec![0.0; r];
            s.project(&model, &data, back.as_slice(), &mut g2);
            close("P P⁺ g", &g2, &g, 1.0);
            let (got, want) = (&m_ref * &back, &m_ref * &tau);
            close(
                "M P⁺ P τ",
                got.as_slice(),
                want.as_slice(),
                want.amax().max(1.0),
            );
        }
    }
}
