//! The exact finish of a floor solve ([`Exact::finish`]): an active set guessed from the
//! current impulses, improved over a few rounds of direct solves on the Delassus matrix,
//! and kept only if it meets every complementarity condition.

use super::{norm, slip_beyond_creep};
use nalgebra::DMatrix;

/// The finish keeps a solution whose every velocity condition holds to this, m/s.
const RESIDUAL: f64 = 1e-10;
/// Pivots below this fraction of the largest diagonal of D_AA mark dependent rows.
const PIVOT: f64 = 1e-10;
/// Direct solves per finish, at most.
const ROUNDS: usize = 6;

/// What a corner or a stop is in the guessed active set.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Role {
    /// No impulse, its row above its bound.
    Free,
    /// Loaded and at its bound; a corner sticking (tangential velocity zero).
    Held,
    /// A corner loaded and sticking, its friction impulse held fixed on its cone (the
    /// sole's other corners fix its slip).
    Clamped,
}

/// The floor's problem as the finish sees it: the Delassus matrix `d`, the impulses,
/// velocities and normal bounds of `mc` corner rows (3 per corner: normal, two tangents)
/// and the stop rows after them up to `m`, the friction coefficient, and the `compliance`
/// creep / h of sticking (u_t + compliance λ_t = 0).
pub(super) struct Problem<'a> {
    pub(super) d: &'a DMatrix<f64>,
    pub(super) lambda: &'a mut [f64],
    pub(super) u: &'a mut [f64],
    pub(super) bound: &'a [f64],
    pub(super) mu: f64,
    pub(super) compliance: f64,
    pub(super) mc: usize,
    pub(super) m: usize,
}

impl Problem<'_> {
    /// λ[r] ← `value`, u ← u + D e_r Δλ.
    fn set(&mut self, r: usize, value: f64) {
        let dl = value - self.lambda[r];
        if dl != 0.0 {
            let n = self.d.nrows();
            let col = &self.d.as_slice()[r * n..r * n + self.m];
            for (ui, di) in self.u[..self.m].iter_mut().zip(col) {
                *ui += di * dl;
            }
            self.lambda[r] = value;
        }
    }

    /// Row r is a corner's tangent.
    fn tangent(&self, r: usize) -> bool {
        r < self.mc && !r.is_multiple_of(3)
    }

    /// The velocity row r must reach when held: its bound (normal, stop) or 0 (tangent,
    /// with its creep: u_t + compliance λ_t).
    fn target(&self, r: usize) -> f64 {
        if self.tangent(r) {
            0.0
        } else {
            self.bound[r]
        }
    }

    /// The current impulses and velocities solve the problem to `RESIDUAL` m/s (rad/s for
    /// stops), every loaded corner sticking (with its creep) inside or on its cone.
    fn complementary(&self) -> bool {
        let (l, u, b) = (&*self.lambda, &*self.u, self.bound);
        for a in 0..self.mc / 3 {
            let (rn, r1, r2) = (3 * a, 3 * a + 1, 3 * a + 2);
            if l[rn] > 0.0 {
                let inside = norm(l[r1], l[r2]) <= self.mu * l[rn];
                let slip = slip_beyond_creep([u[r1], u[r2]], [l[r1], l[r2]], self.compliance);
                if !inside || (u[rn] - b[rn]).abs() > RESIDUAL || slip > RESIDUAL {
                    return false;
                }
            } else if l[rn] < 0.0 || l[r1] != 0.0 || l[r2] != 0.0 || u[rn] < b[rn] - RESIDUAL {
                return false;
            }
        }
        (self.mc..self.m).all(|r| {
            if l[r] > 0.0 {
                (u[r] - b[r]).abs() <= RESIDUAL
            } else {
                l[r] == 0.0 && u[r] >= b[r] - RESIDUAL
            }
        })
    }
}

/// The finish's preallocated workspace.
#[derive(Clone, Debug)]
pub(super) struct Exact {
    /// Role of each corner, then of each stop.
    role: Vec<Role>,
    /// The rows held at equality, their matrix D_AA (factored in place), right-hand side,
    /// pivot order, solution, and the scratch of the minimum-norm step.
    rows: Vec<usize>,
    kmat: Vec<f64>,
    rhs: Vec<f64>,
    perm: Vec<usize>,
    sol: Vec<f64>,
    null: Vec<f64>,
    gram: Vec<f64>,
    /// The impulses and velocities to restore when the finish is rejected.
    saved_lambda: Vec<f64>,
    saved_u: Vec<f64>,
}

impl Exact {
    /// Workspace for up to `units` corners and stops and `m` rows.
    pub(super) fn new(units: usize, m: usize) -> Self {
        Self {
            role: vec![Role::Free; units],
            rows: Vec::with_capacity(m),
            kmat: vec![0.0; m * m],
            rhs: vec![0.0; m],
            perm: Vec::with_capacity(m),
            sol: vec![0.0; m],
            null: vec![0.0; m * m],
            gram: vec![0.0; m * m],
            saved_lambda: vec![0.0; m],
            saved_u: vec![0.0; m],
        }
    }

    /// Guess the active set from the current impulses (loaded corners stick, pushing stops
    /// hold), then up to `ROUNDS` times: solve the held rows at equality for the
    /// minimum-norm impulses, and revise the guess (a corner or stop that pulls is
    /// released; else one that the others push through its bound is held; else the held
    /// row left farthest above its bound is released; else a sticking corner outside its
    /// cone keeps its friction clamped onto the cone). The result is kept only if it
    /// satisfies every complementarity condition of the problem to `RESIDUAL`, the
    /// accuracy the sweeps reach; rejected (a sliding corner, a wrong guess, inconsistent
    /// bounds), nothing changes and the sweeps go on.
    pub(super) fn finish(&mut self, p: &mut Problem) -> bool {
        if !self.guess(p) {
            return false;
        }
        self.saved_lambda[..p.m].copy_from_slice(&p.lambda[..p.m]);
        self.saved_u[..p.m].copy_from_slice(&p.u[..p.m]);
        for _ in 0..ROUNDS {
            self.solve(p);
            if !self.revise(p) {
                break;
            }
        }
        if p.complementary() {
            return true;
        }
        p.lambda[..p.m].copy_from_slice(&self.saved_lambda[..p.m]);
        p.u[..p.m].copy_from_slice(&self.saved_u[..p.m]);
        false
    }

    /// The first guess from the current impulses; false when nothing is loaded.
    fn guess(&mut self, p: &Problem) -> bool {
        let na = p.mc / 3;
        let units = na + p.m - p.mc;
        for (i, role) in self.role[..units].iter_mut().enumerate() {
            let r = if i < na { 3 * i } else { p.mc + i - na };
            *role = if p.lambda[r] > 0.0 {
                Role::Held
            } else {
                Role::Free
            };
        }
        self.role[..units].iter().any(|&r| r != Role::Free)
    }

    /// The held rows at equality, D_AA δ = b_A − u_A, applied to λ and u, for the δ that
    /// makes λ_A + δ shortest (D_AA is singular when a sole has more corners than it has
    /// freedoms; the minimum norm spreads the load over them). A held tangent sticks with
    /// its creep: the compliance joins its diagonal.
    fn solve(&mut self, p: &mut Problem) {
        let na = p.mc / 3;
        self.rows.clear();
        for (i, &role) in self.role[..na + p.m - p.mc].iter().enumerate() {
            match (role, i < na) {
                (Role::Free, _) => {}
                (Role::Held, true) => self.rows.extend([3 * i, 3 * i + 1, 3 * i + 2]),
                (Role::Clamped, true) => self.rows.push(3 * i),
                (_, false) => self.rows.push(p.mc + i - na),
            }
        }
        let k = self.rows.len();
        let n = p.d.nrows();
        let d = p.d.as_slice();
        for (i, &ri) in self.rows.iter().enumerate() {
            let mut c = p.target(ri) - p.u[ri];
            for (j, &rj) in self.rows.iter().enumerate() {
                let dij = d[rj * n + ri];
                if j <= i {
                    self.kmat[i * k + j] = dij;
                }
                c += dij * p.lambda[rj];
            }
            if p.tangent(ri) {
                self.kmat[i * k + i] += p.compliance;
            }
            self.rhs[i] = c;
        }
        min_norm_solve(
            k,
            &mut self.kmat[..k * k],
            &self.rhs[..k],
            &mut self.perm,
            &mut self.sol[..k],
            &mut self.null,
            &mut self.gram,
        );
        for (&r, &x) in self.rows.iter().zip(&self.sol[..k]) {
            p.set(r, x);
        }
    }

    /// Corner or stop `i` out of the active set, its impulses zero.
    fn release(&mut self, p: &mut Problem, i: usize) {
        let na = p.mc / 3;
        self.role[i] = Role::Free;
        let rows = if i < na {
            3 * i..3 * i + 3
        } else {
            let r = p.mc + i - na;
            r..r + 1
        };
        for r in rows {
            p.set(r, 0.0);
        }
    }

    /// One revision of the guess after a solve; false when it stands.
    fn revise(&mut self, p: &mut Problem) -> bool {
        let na = p.mc / 3;
        let units = na + p.m - p.mc;
        let mc = p.mc;
        let row = |i: usize| if i < na { 3 * i } else { mc + i - na };
        // Release what pulls.
        let mut changed = false;
        for i in 0..units {
            if self.role[i] != Role::Free && p.lambda[row(i)] < 0.0 {
                self.release(p, i);
                changed = true;
            }
        }
        if changed {
            return true;
        }
        // Hold what is pushed through its bound.
        for i in 0..units {
            let r = row(i);
            if self.role[i] == Role::Free && p.u[r] < p.bound[r] - RESIDUAL {
                self.role[i] = Role::Held;
                changed = true;
            }
        }
        if changed {
            return true;
        }
        // Release the held row the others keep farthest above its bound (with more
        // corners than freedoms the bounds of a sole need not be consistent).
        let mut above = (RESIDUAL, None);
        for i in 0..units {
            let r = row(i);
            if self.role[i] != Role::Free && p.u[r] - p.bound[r] > above.0 {
                above = (p.u[r] - p.bound[r], Some(i));
            }
        }
        if let Some(i) = above.1 {
            self.release(p, i);
            return true;
        }
        // Clamp friction outside its cone onto it.
        for a in 0..na {
            let (rn, r1, r2) = (3 * a, 3 * a + 1, 3 * a + 2);
            let (ln, t) = (p.lambda[rn], norm(p.lambda[r1], p.lambda[r2]));
            if self.role[a] != Role::Free && t > p.mu * ln {
                self.role[a] = Role::Clamped;
                let s = p.mu * ln / t;
                let (t1, t2) = (p.lambda[r1] * s, p.lambda[r2] * s);
                p.set(r1, t1);
                p.set(r2, t2);
                changed = true;
            }
        }
        changed
    }
}

/// The minimum-norm x of K x = c for a symmetric positive semidefinite K (k × k, row
/// major, its lower triangle read and factored in place) and a consistent c. A diagonally
/// pivoted Cholesky factor K[perm] = L Lᵀ, L = [L₁; L₂], splits the rows into `rank`
/// independent ones and the dependent rest; with M = L₁⁻ᵀ L₂ᵀ every solution is
/// x[perm] = (y₀ − M y₂, y₂), y₀ = L₁⁻ᵀ L₁⁻¹ c[perm]₁, and the shortest one has
/// (I + MᵀM) y₂ = Mᵀ y₀. `null` and `gram` are scratch of at least k² entries.
fn min_norm_solve(
    k: usize,
    kmat: &mut [f64],
    c: &[f64],
    perm: &mut Vec<usize>,
    x: &mut [f64],
    null: &mut [f64],
    gram: &mut [f64],
) {
    perm.clear();
    perm.extend(0..k);
    let dmax = (0..k).map(|i| kmat[i * k + i]).fold(0.0, f64::max);
    let mut rank = 0;
    for j in 0..k {
        let (mut p, mut best) = (j, kmat[j * k + j]);
        for i in j + 1..k {
            if kmat[i * k + i] > best {
                (p, best) = (i, kmat[i * k + i]);
            }
        }
        if best <= PIVOT * dmax {
            break;
        }
        if p != j {
            // Symmetric swap of j and p in the lower triangle.
            for col in 0..j {
                kmat.swap(j * k + col, p * k + col);
            }
            kmat.swap(j * k + j, p * k + p);
            for i in j + 1..p {
                kmat.swap(i * k + j, p * k + i);
            }
            for i in p + 1..k {
                kmat.swap(i * k + j, i * k + p);
            }
            perm.swap(j, p);
        }
        // The diagonal keeps 1 / L[j, j]; column j of L goes to x (free until the end) so
        // that the update reads it contiguously.
        let inv = 1.0 / kmat[j * k + j].sqrt();
        kmat[j * k + j] = inv;
        for i in j + 1..k {
            kmat[i * k + j] *= inv;
            x[i] = kmat[i * k + j];
        }
        for i in j + 1..k {
            let lij = x[i];
            for (a, &b) in kmat[i * k + j + 1..=i * k + i]
                .iter_mut()
                .zip(&x[j + 1..=i])
            {
                *a -= lij * b;
            }
        }
        rank += 1;
    }
    // L₁ is kmat[i, l] for l < i < rank (its diagonal inverted on the diagonal), L₂
    // kmat[i, l] for i ≥ rank, l < rank.
    let l1_solve = |y: &mut [f64]| {
        for i in 0..rank {
            let row = &kmat[i * k..i * k + i];
            let s: f64 = row.iter().zip(&y[..i]).map(|(a, b)| a * b).sum();
            y[i] = (y[i] - s) * kmat[i * k + i];
        }
    };
    let l1t_solve = |y: &mut [f64]| {
        for i in (0..rank).rev() {
            let yi = y[i] * kmat[i * k + i];
            y[i] = yi;
            for (yl, &lil) in y[..i].iter_mut().zip(&kmat[i * k..i * k + i]) {
                *yl -= lil * yi;
            }
        }
    };
    // y in pivot order, x[perm[i]] = y[i] at the end; y₂ = 0 so far.
    let y = &mut gram[..k];
    for (yi, &pi) in y.iter_mut().zip(perm.iter()) {
        *yi = c[pi];
    }
    l1_solve(y);
    l1t_solve(y);
    y[rank..].fill(0.0);
    x[..k].copy_from_slice(y);
    let free = k - rank;
    if free > 0 && rank > 0 {
        // Column j of M (rank entries) at null[j * rank..]: L₁ᵀ m_j = row rank + j of L₂.
        for j in 0..free {
            let mj = &mut null[j * rank..(j + 1) * rank];
            mj.copy_from_slice(&kmat[(rank + j) * k..(rank + j) * k + rank]);
            l1t_solve(mj);
        }
        // G = I + MᵀM (free × free, lower triangle) and g = Mᵀ y₀, after the slot of y.
        let (g, gmat) = gram[k..].split_at_mut(free);
        for i in 0..free {
            let mi = &null[i * rank..(i + 1) * rank];
            g[i] = mi.iter().zip(&x[..rank]).map(|(a, b)| a * b).sum();
            for j in 0..=i {
                let mj = &null[j * rank..(j + 1) * rank];
                let s: f64 = mi.iter().zip(mj).map(|(a, b)| a * b).sum();
                gmat[i * free + j] = s + if i == j { 1.0 } else { 0.0 };
            }
        }
        // G's Cholesky factor in place (G ≥ I: no pivoting), then y₂ = G⁻¹ g.
        for j in 0..free {
            let mut s = gmat[j * free + j];
            for l in 0..j {
                s -= gmat[j * free + l] * gmat[j * free + l];
            }
            let piv = s.sqrt();
            gmat[j * free + j] = piv;
            for i in j + 1..free {
                let mut s = gmat[i * free + j];
                for l in 0..j {
                    s -= gmat[i * free + l] * gmat[j * free + l];
                }
                gmat[i * free + j] = s / piv;
            }
        }
        for i in 0..free {
            let mut s = g[i];
            for l in 0..i {
                s -= gmat[i * free + l] * g[l];
            }
            g[i] = s / gmat[i * free + i];
        }
        for i in (0..free).rev() {
            let mut s = g[i];
            for l in i + 1..free {
                s -= gmat[l * free + i] * g[l];
            }
            g[i] = s / gmat[i * free + i];
        }
        // y₁ = y₀ − M y₂.
        for (j, &y2) in g.iter().enumerate() {
            x[rank + j] = y2;
            for (xi, mi) in x[..rank].iter_mut().zip(&null[j * rank..(j + 1) * rank]) {
                *xi -= mi * y2;
            }
        }
    }
    // From pivot order back to row order.
    let y = &mut gram[..k];
    y.copy_from_slice(&x[..k]);
    for (i, &pi) in perm.iter().enumerate() {
        x[pi] = y[i];
    }
}
