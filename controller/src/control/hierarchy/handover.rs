//! A level handing a direction over to the levels below as its eigenvalue fades (Eq. 23):
//! the same nested blend as [`fading`](super::fading), over the level's eigen-directions
//! rather than its rows.
//!
//! The level's directions v_a with weight w_a = 1 are taken in full; its fading ones,
//! sorted w₁ ≥ … ≥ w_p with 0 < w_i < 1, are taken in H_i, the hierarchy in which the level
//! controls its full directions and the first i fading ones, each exactly (1/σ, no weight).
//! The levels below are solved in every H_i (i = 0 … p) and blended with the weights
//! w_i − w_{i+1} (w₀ = 1, w_{p+1} = 0):
//!
//! ```text
//! g = g_level + Σ_i (w_i − w_{i+1}) g_below(H_i),   g_level = C Σ_a w_a/σ_a v_a v_aᵀ t
//! ```
//!
//! Direction a is in hierarchies of total weight w_a, so the level's own force is its faded
//! inverse exactly, and each H_i is a strict hierarchy whose levels below compensate the
//! force the level has in H_i. As w → 1 the hierarchy without the direction loses its
//! weight, as w → 0 the one with it; two fading directions trading places have a hierarchy
//! of weight 0 between them. The levels below thus see a fading direction either whole or
//! not at all, never scaled by √(1 − w): there, a lower level's own eigenvalue falls into
//! its fade band as the direction leaves, and its 1/σ gain turns a slow fade above into a
//! steep torque change below (docs/continuity.md, "Behind and high").

use super::{cache_rows, rest, shrink, Solve, Workspace};
use crate::control::hierarchy::fading::Fading;
use crate::linalg::{axpy, col, col_mut, copy_block, dot, set_identity, times};
use nalgebra::{DMatrix, DVector};

/// What one level's blend needs, preallocated.
pub(super) struct Handover {
    /// C before the level (r × rc) and its width.
    c: DMatrix<f64>,
    rc: usize,
    /// The level's directions with w > 0 (rc entries each): the full ones first, then the
    /// fading ones by weight descending; their weights and v_aᵀ t / σ_a.
    v: DMatrix<f64>,
    w: Vec<f64>,
    coef: Vec<f64>,
    order: Vec<usize>,
    /// How many are full, and p, how many fading.
    full: usize,
    p: usize,
    /// The directions one hierarchy takes (destroyed by [`shrink`]), and their force.
    x: DMatrix<f64>,
    h: Vec<f64>,
    /// Σ g of the levels above this one.
    g_above: DVector<f64>,
    /// The blended forces of the levels below (as `ws.forces`).
    acc: DMatrix<f64>,
}

impl Default for Handover {
    /// Empty (no allocation): what stands in while a blend holds the level's own.
    fn default() -> Self {
        Handover::new(0, 0)
    }
}

impl Handover {
    /// For `n` coordinates and `cols` columns of forces.
    pub(super) fn new(n: usize, cols: usize) -> Self {
        Handover {
            c: DMatrix::zeros(n, n),
            rc: 0,
            v: DMatrix::zeros(n, n),
            w: vec![0.0; n],
            coef: vec![0.0; n],
            order: Vec::with_capacity(n),
            full: 0,
            p: 0,
            x: DMatrix::zeros(n, n),
            h: vec![0.0; n],
            g_above: DVector::zeros(n),
            acc: DMatrix::zeros(n, cols),
        }
    }
}

impl Handover {
    /// Keep what the hierarchies of the blend need from the level just solved into column
    /// `out` of `ws.forces`, with `kept` weighted directions in `ws.v`, `ws.w`, `ws.sigma`
    /// (some fading), C as the levels above left it. Returns p, the fading directions: the
    /// hierarchies are H_0 … H_p ([`Handover::enter`]).
    pub(super) fn prepare(&mut self, ws: &Workspace, out: usize, kept: usize) -> usize {
        let r = ws.r;
        let rc = if ws.fresh { r } else { ws.rc };
        if ws.fresh {
            set_identity(&mut self.c, r);
        } else {
            copy_block(&ws.c, &mut self.c, r, rc);
        }
        self.rc = rc;
        // Full directions first, then the fading ones by weight, descending.
        let w = &ws.w[..kept];
        self.order.clear();
        self.order.extend((0..kept).filter(|&a| w[a] >= 1.0));
        self.full = self.order.len();
        self.order.extend((0..kept).filter(|&a| w[a] < 1.0));
        for i in self.full + 1..kept {
            let mut j = i;
            while j > self.full && w[self.order[j - 1]] < w[self.order[j]] {
                self.order.swap(j - 1, j);
                j -= 1;
            }
        }
        for (b, &a) in self.order.iter().enumerate() {
            let v = col(&ws.v, a, rc);
            col_mut(&mut self.v, b, rc).copy_from_slice(v);
            self.w[b] = w[a];
            self.coef[b] = dot(v, &ws.t[..rc]) / ws.sigma[a];
        }
        let g_level = col(&ws.forces, out, r);
        for ((a, g), x) in self.g_above.as_mut_slice()[..r]
            .iter_mut()
            .zip(&ws.g_acc.as_slice()[..r])
            .zip(g_level)
        {
            *a = g - x;
        }
        self.p = kept - self.full;
        self.p
    }

    /// The weight of H_i, w_i − w_{i+1}; when positive, C and Σ g are set to H_i's: the
    /// level takes its full directions and the first i fading ones exactly.
    pub(super) fn enter(&mut self, ws: &mut Workspace, i: usize) -> f64 {
        let (full, p, r, rc) = (self.full, self.p, ws.r, self.rc);
        let wi = if i == 0 { 1.0 } else { self.w[full + i - 1] };
        let weight = wi - if i < p { self.w[full + i] } else { 0.0 };
        if weight <= 0.0 {
            return 0.0;
        }
        let taken = full + i;
        let h = &mut self.h[..rc];
        h.fill(0.0);
        for b in 0..taken {
            let v = col(&self.v, b, rc);
            axpy(self.coef[b], v, h);
            col_mut(&mut self.x, b, rc).copy_from_slice(v);
        }
        let g = &mut ws.g_acc.as_mut_slice()[..r];
        times(1.0, &self.c, r, h, g);
        axpy(1.0, &self.g_above.as_slice()[..r], g);
        copy_block(&self.c, &mut ws.c, r, rc);
        ws.fresh = false;
        ws.rc = shrink(&mut ws.c, r, rc, &mut self.x, taken, &mut ws.y);
        weight
    }
}

/// Level `l` has just been solved with `kept` weighted directions in `ws.v`, `ws.w`,
/// `ws.sigma` (some fading) and its force in its column; C is as the levels above left it.
/// Solves the levels below in every hierarchy of the blend (see the module) and leaves
/// their blended forces and the damping in `ws.forces`; the reports below are those of the
/// last hierarchy with a weight.
pub(super) fn blend(
    ws: &mut Workspace,
    s: &mut Solve<'_>,
    mut fading: Option<&mut Fading>,
    l: usize,
    kept: usize,
) {
    let mut ho = std::mem::take(&mut s.handover[l]);
    let p = ho.prepare(ws, l + 1, kept);
    s.reports[l].handing_over = p;
    let outer = ws.cached;
    if !outer {
        cache_rows(ws, s, l + 1..s.tasks.len());
        ws.cached = true;
    }
    let (r, d) = (ws.r, ws.forces.ncols() - 1);
    for c in l + 2..=d {
        col_mut(&mut ho.acc, c, r).fill(0.0);
    }
    for i in 0..=p {
        let weight = ho.enter(ws, i);
        if weight <= 0.0 {
            continue;
        }
        rest(ws, s, fading.as_deref_mut(), l + 1);
        for c in l + 2..=d {
            axpy(weight, col(&ws.forces, c, r), col_mut(&mut ho.acc, c, r));
        }
    }
    for c in l + 2..=d {
        col_mut(&mut ws.forces, c, r).copy_from_slice(col(&ho.acc, c, r));
    }
    ws.cached = outer;
    s.handover[l] = ho;
}
