//! A level with rows that engage continuously (joint limits fading in over their buffer,
//! [`TaskRows::activation`]): the continuous inverse of Mansard, Khatib & Kheddar (IEEE TRO
//! 2009) in a nested form, one hierarchy more per fading row rather than one per subset.
//!
//! Every row of the level acts in full as a level of its own, in the order of its key
//! ([`TaskRows::key`], descending: the activation, and past full engagement the depth into
//! the zone), r₁ … r_m with activations h₁ ≥ … ≥ h_m. H_i, the hierarchy with the first i
//! rows, is solved for every i where h_i − h_{i+1} > 0 (h₀ = 1, h_{m+1} = 0) and the forces
//! are blended with those weights:
//!
//! ```text
//! g = g_above + Σ_i h_i g_{r_i} + Σ_i (h_i − h_{i+1}) g_below(H_i)
//! ```
//!
//! The weights sum to 1, and r_i is in hierarchies of total weight h_i. The engaged rows
//! (h = 1) weigh 0 between them: the levels below are solved once after them and once per
//! fading row. The torque is continuous as an activation goes to 0 (its hierarchies lose
//! their weight), to 1 (H_{i−1} loses its weight; the row keeps its place, its key
//! continuing past 1: engaged rows are never regrouped) and as two rows trade places in
//! the order (the hierarchy between them weighs 0) when both are achieved in either order.
//! Dependent rows are not (the one placed first takes their shared direction), so near a
//! tie (keys within TIE) of a dependent pair, neighbours in the order or not, both orders
//! are solved and blended, equal halves at the tie, by how close and how dependent the
//! pair is (how much each one's fade weight changes with the other placed first): each such
//! pair is a coin, β for its other order, and the orders the coins allow are blended with
//! the products of their coins ([`Orders`]), so that a row passing two others at once is as
//! continuous as a pair trading places.
//! The levels above and the engaged rows hold exactly in every H_i, hence in the blend
//! (accelerations are affine in g); the levels below get from each fading direction what
//! it leaves them, and none of them pushes harder through a half-open direction (a
//! projector weighted by √(1 − h) would let them, and the torque would then change steeply
//! as h → 1). The H_i share their levels down to r_i: only the levels below are solved
//! again. A row with a direction in its fade band hands it over as a level does
//! ([`handover`](super::handover)): the rows after it and the levels below run in each of
//! its hierarchies.

use super::handover::Handover;
use super::{
    cache_rows, fill_spectrum, level, rest, scaled_rows, weight, Solve, Solved, Workspace,
};
use crate::control::primitive::TaskRows;
use crate::control::LevelReport;
use crate::linalg::{axpy, col, col_mut, copy_block, dot, transpose};
use nalgebra::{DMatrix, DVector};

/// Keys closer than this count as a near tie (both orders blended).
const TIE: f64 = 0.01;
/// Without the pair's own Gram: a pair of rows counts as independent once each one's
/// eigenvalue is this many times the fade's top.
const DEPENDENT: f64 = 10.0;
/// At most this many dependent pairs near a tie are blended (the largest β) and this many
/// orders of their rows (the heaviest; the key order is the heaviest of all): three rows
/// near each other have 6, two pairs apart 4.
const PAIRS: usize = 5;
const ORDERS: usize = 12;
/// With it: the two orders of a pair differ where a row's fade weight (Eq. 23) depends on
/// whether the other is before it; a difference of 1 / ORDERED or more blends in full (a
/// smoothstep up to it).
const ORDERED: f64 = 20.0;

/// 0 below 0, 1 above 1, a smoothstep between.
fn smooth(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// What a blend needs, preallocated.
pub(super) struct Fading {
    /// The row of one part of the level.
    rows: TaskRows,
    report: LevelReport,
    /// The level's rows, by key descending.
    order: Vec<usize>,
    /// The blended forces: the fading level's column and those below (as `ws.forces`).
    acc: DMatrix<f64>,
    /// The recursion's state kept across a hierarchy below, and at the blend's entry
    /// across the first of two orders (a near tie).
    kept: Kept,
    entry: Kept,
    /// For each pair near a tie (at j: its slot in `snaps`), the state and the blended
    /// forces as the first order enters H_j and how often it entered (once: the second
    /// order can start there); taken only while `snapping`. The first order's forces,
    /// kept across the second.
    snap_at: Vec<Option<usize>>,
    snaps: Vec<Snap>,
    snapping: bool,
    /// For each row at position i of the order that starts a near tie, the Gram of its row
    /// a and of each row b after it within TIE, in the space the rows before a leave:
    /// |a|² at i (NaN: not measured), |b|² and a·b at (i, j) (measured on the first
    /// order's way).
    aa: Vec<f64>,
    bb: DMatrix<f64>,
    ab: DMatrix<f64>,
    first_acc: DMatrix<f64>,
    /// The orders blended and their weights, the key order kept while another runs, and
    /// the blend's sum.
    orders: Orders,
    sorted: Vec<usize>,
    sum: DMatrix<f64>,
    spectrum: Vec<f64>,
    /// Each part's rank and feasibility (part 0: none of the level's rows, part i: the
    /// i-th row in the order) and its blend over the directions it hands over.
    part_rank: Vec<usize>,
    part_infeasible: Vec<bool>,
    handover: Vec<Handover>,
}

impl Fading {
    /// For levels of up to `m` rows, `n` coordinates, `nv` velocities and `cols` columns of
    /// forces.
    pub(super) fn new(m: usize, n: usize, nv: usize, cols: usize) -> Self {
        Fading {
            rows: TaskRows::new(m, nv),
            report: LevelReport {
                eigenvalues: vec![0.0; m],
                ..Default::default()
            },
            order: Vec::with_capacity(m),
            acc: DMatrix::zeros(n, cols),
            kept: Kept::new(n),
            entry: Kept::new(n),
            snap_at: vec![None; m + 1],
            snaps: (0..m).map(|_| Snap::new(n, cols)).collect(),
            snapping: false,
            aa: vec![f64::NAN; m],
            bb: DMatrix::zeros(m, m),
            ab: DMatrix::zeros(m, m),
            first_acc: DMatrix::zeros(n, cols),
            orders: Orders::new(m),
            sorted: Vec::with_capacity(m),
            sum: DMatrix::zeros(n, cols),
            spectrum: vec![0.0; m],
            part_rank: vec![0; m + 1],
            part_infeasible: vec![false; m + 1],
            handover: (0..=m).map(|_| Handover::new(n, 0)).collect(),
        }
    }

    /// Level `f` and every level below, blended (see the module), with the residual
    /// damping: their forces into `ws.forces`. The reports below are H_m's (every row in);
    /// level f's gathers the spectra of its parts.
    pub(super) fn blend(&mut self, ws: &mut Workspace, s: &mut Solve<'_>, f: usize) {
        let task = &s.tasks[f];
        let (m, r, below) = (task.rows, ws.r, s.tasks.len());
        let d = ws.forces.ncols() - 1;
        let key = |i: usize| task.key[i];
        self.order.clear();
        self.order.extend(0..m);
        for i in 1..m {
            let mut j = i;
            while j > 0 && key(self.order[j - 1]) < key(self.order[j]) {
                self.order.swap(j - 1, j);
                j -= 1;
            }
        }
        self.acc.fill(0.0);
        let report = &mut s.reports[f];
        let fading = (0..m).filter(|&i| task.activation[i] < 1.0).count();
        (report.rows, report.rank, report.infeasible, report.fading) = (m, 0, false, fading);
        (report.handing_over, report.ties) = (0, 0);
        ws.pending[f] = None;
        // The parts take their rows from `self.rows`, not from a cache (a blend above may
        // have filled it).
        let outer = ws.cached;
        ws.cached = false;
        self.part_rank.fill(0);
        self.part_infeasible.fill(false);
        // The rows below as every hierarchy of the blend takes them.
        if !outer {
            cache_rows(ws, s, f + 1..below);
        }
        // Two rows with nearly equal keys: if one of them is not fully achieved after the
        // other (dependent rows: the one placed first takes a shared direction), both
        // orders, blended with equal halves at the tie, so that their trading places does
        // not step the torque (neighbours or not: an independent row between them must not
        // hide them). Independent rows give the same torque in either order.
        let gaps = |order: &[usize], i: usize| key(order[i]) - key(order[i + 1]);
        // Another order first moving the row at j can start at H_j: the parts before it and
        // their hierarchies are the same in both orders. Every near pair's H_j is kept.
        self.snap_at[..=m].fill(None);
        self.aa[..m].fill(f64::NAN);
        let mut near = 0;
        for j in 0..m.saturating_sub(1) {
            if gaps(&self.order, j) < TIE {
                self.snap_at[j] = Some(near);
                self.snaps[near].entered = 0;
                near += 1;
            }
        }
        let near = near > 0;
        if near {
            self.entry.keep(ws);
        }
        self.snapping = near;
        self.from(ws, s, f, 0, 1.0);
        self.snapping = false;
        if near {
            // The pair at order[i], order[j] (parts i + 1 and j + 1; part 0: none of the
            // rows): how dependent it is, from the pair's Gram in the space the rows before
            // order[i] leave: how much each row's fade weight changes with the other placed
            // before it (0 where both are achieved in full either way, or where they are
            // orthogonal there). Unmeasured (a blend above took the first order elsewhere):
            // 1 while either one's eigenvalue is at the fade's top or below, 0 from
            // DEPENDENT times the top up. Smoothsteps throughout, so that the second order
            // fades in continuously.
            let fade = s.fade_of(f);
            let ev = &s.reports[f].eigenvalues;
            let order = &self.order;
            let (aa, bb, ab) = (&self.aa, &self.bb, &self.ab);
            let near = |i: usize, j: usize| key(order[i]) - key(order[j]) < TIE;
            let beta = |i: usize, j: usize| {
                let dependent = if aa[i].is_nan() {
                    let sigma = ev[i].min(ev[j]);
                    1.0 - smooth((sigma - fade.hi) / ((DEPENDENT - 1.0) * fade.hi))
                } else {
                    // Each row's weight first and after the other (which takes its share
                    // of their span): the orders differ where these differ.
                    let (x, y, xy) = (aa[i], bb[(i, j)], ab[(i, j)]);
                    let after = |u: f64, v: f64| if v > 0.0 { u - xy * xy / v } else { u };
                    let w = |u: f64| weight(fade, u);
                    smooth(ORDERED * (w(x) - w(after(x, y))).max(w(y) - w(after(y, x))))
                };
                let gap = key(order[i]) - key(order[j]);
                0.5 * (1.0 - smooth(gap / TIE)) * dependent
            };
            // Each near pair's β: the probability that it comes in the other order. The
            // orders are blended as one distribution over the coins ([`Orders`]),
            // continuous as any key passes any other. Superposing pair swaps was not, where
            // a row passed two others at once (docs/continuity.md, "A three-row near tie").
            self.orders.pairs.clear();
            for i in 0..m {
                for j in (i + 1..m).take_while(|&j| near(i, j)) {
                    let b = beta(i, j);
                    if b > 0.0 {
                        self.orders.pairs.push((i, j, b));
                    }
                }
            }
            self.orders.keys.clear();
            self.orders.keys.extend(self.order.iter().map(|&i| key(i)));
            self.orders.blend_of();
            let count = self.orders.count;
            s.reports[f].ties = count - 1;
            if count > 1 {
                self.first_acc.copy_from(&self.acc);
                self.sum.copy_from(&self.acc);
                self.sorted.clear();
                self.sorted.extend_from_slice(&self.order);
            }
            // Σ w(π) run(π) = first + Σ_{π ≠ key order} w(π) (run(π) − first).
            for t in 1..count {
                let (perm, w) = (&self.orders.perms[t], self.orders.weights[t]);
                let differs = (0..m).find(|&k| perm[k] != k).unwrap_or(m);
                for (slot, &p) in self.order.iter_mut().zip(perm.iter()) {
                    *slot = self.sorted[p];
                }
                // The last kept entry at or before the first moved row (H_p entered once):
                // the order shares everything before it with the first.
                let start = (0..=differs.min(m - 1)).rev().find_map(|p| {
                    self.snap_at[p]
                        .filter(|&k| self.snaps[k].entered == 1)
                        .map(|k| (p, k))
                });
                match start {
                    Some((p, k)) => {
                        self.acc.copy_from(&self.snaps[k].acc);
                        self.snaps[k].kept.put(ws);
                        self.after(ws, s, f, p, 1.0);
                    }
                    None => {
                        self.acc.fill(0.0);
                        self.entry.put(ws);
                        self.from(ws, s, f, 0, 1.0);
                    }
                }
                self.order.copy_from_slice(&self.sorted);
                let (sum, first) = (&mut self.sum, &self.first_acc);
                for ((x, a), f) in sum.iter_mut().zip(self.acc.iter()).zip(first.iter()) {
                    *x += w * (a - f);
                }
            }
            if count > 1 {
                self.acc.copy_from(&self.sum);
            }
        }
        ws.cached = outer;
        for c in f + 1..=d {
            col_mut(&mut ws.forces, c, r).copy_from_slice(col(&self.acc, c, r));
        }
        let report = &mut s.reports[f];
        report.rank = self.part_rank[..=m].iter().sum();
        report.infeasible = self.part_infeasible[..=m].iter().any(|&x| x);
        self.spectrum[..m].copy_from_slice(&report.eigenvalues[..m]);
        fill_spectrum(report, &self.spectrum[..m], m);
    }

    /// Part `i` (0: none of the level's rows; i ≥ 1: the row `order[i − 1]`) solved in
    /// full as a level on the state the parts before it left, then the levels below with
    /// its weight and the parts after it; every force into `self.acc` times `mult`. A part
    /// handing fading directions over ([`handover`](super::handover)) runs the rest in
    /// each of its hierarchies, `mult` times their weights.
    fn from(&mut self, ws: &mut Workspace, s: &mut Solve<'_>, f: usize, i: usize, mult: f64) {
        if i == 0 {
            return self.after(ws, s, f, i, mult);
        }
        if self.snapping && self.snap_at[i - 1].is_some() && self.aa[i - 1].is_nan() {
            self.measure_ties(ws, s, f, i - 1);
        }
        let task = &s.tasks[f];
        self.rows.rows = 0;
        self.rows.push_row(task, self.order[i - 1]);
        let hi = task.activation[self.order[i - 1]];
        let rows = self.rows.rows;
        self.report.rows = rows;
        let fade = s.fade_of(f);
        let solved = level(
            ws,
            &mut *s.space,
            s.model,
            s.data,
            &self.rows,
            &mut self.report,
            fade,
            f + 1,
            false,
            None,
        );
        if let Solved::Owed(n) = solved {
            ws.eig.eigenvalues(&mut ws.gram, n);
            fill_spectrum(&mut self.report, &ws.eig.values[..n], rows);
        }
        let r = ws.r;
        axpy(
            hi * mult,
            col(&ws.forces, f + 1, r),
            col_mut(&mut self.acc, f + 1, r),
        );
        self.part_rank[i] = self.report.rank;
        self.part_infeasible[i] = self.report.infeasible;
        let at = i - 1;
        s.reports[f].eigenvalues[at..at + rows].copy_from_slice(&self.report.eigenvalues[..rows]);
        let Solved::Handover(kept) = solved else {
            return self.after(ws, s, f, i, mult);
        };
        let mut ho = std::mem::take(&mut self.handover[i]);
        let p = ho.prepare(ws, f + 1, kept);
        s.reports[f].handing_over += p;
        for q in 0..=p {
            let weight = ho.enter(ws, q);
            if weight > 0.0 {
                self.after(ws, s, f, i, mult * weight);
            }
        }
        self.handover[i] = ho;
    }

    /// The Gram of the row at position i of the order and of the rows after it within TIE
    /// (row-scaled), in the space the rows before it leave (C as it is now), into `aa`,
    /// `bb`, `ab`.
    fn measure_ties(&mut self, ws: &mut Workspace, s: &mut Solve<'_>, f: usize, i: usize) {
        let task = &s.tasks[f];
        let m = self.order.len();
        let a = task.key[self.order[i]];
        let last = (i + 1..m)
            .take_while(|&j| a - task.key[self.order[j]] < TIE)
            .last()
            .unwrap_or(i);
        self.rows.rows = 0;
        for j in i..=last {
            self.rows.push_row(task, self.order[j]);
        }
        let r = ws.r;
        let rc = if ws.fresh { r } else { ws.rc };
        if !ws.fresh {
            transpose(&ws.c, r, rc, &mut ws.ct);
        }
        scaled_rows(ws, &mut *s.space, s.model, s.data, &self.rows, rc);
        let x = col(&ws.at, 0, rc);
        self.aa[i] = dot(x, x);
        for j in i + 1..=last {
            let y = col(&ws.at, j - i, rc);
            (self.bb[(i, j)], self.ab[(i, j)]) = (dot(y, y), dot(x, y));
        }
    }

    /// After part i: the levels below with the part's weight h_i − h_{i+1} and the parts
    /// after it, on the state part i left (kept across the levels below).
    fn after(&mut self, ws: &mut Workspace, s: &mut Solve<'_>, f: usize, i: usize, mult: f64) {
        if let Some(k) = self.snap_at[i].filter(|_| self.snapping) {
            // Entered once, from the main chain (mult 1), or the second order cannot start here.
            let snap = &mut self.snaps[k];
            snap.entered += if mult == 1.0 { 1 } else { 2 };
            snap.kept.keep(ws);
            snap.acc.copy_from(&self.acc);
        }
        let task = &s.tasks[f];
        let k = self.order.len();
        let h = |j: usize| task.activation[self.order[j]];
        let hi = if i == 0 { 1.0 } else { h(i - 1) };
        // Negative (by less than TIE) for the pair a near tie swapped.
        let weight = hi - if i < k { h(i) } else { 0.0 };
        let (r, d) = (ws.r, ws.forces.ncols() - 1);
        let shared = i < k;
        if weight != 0.0 {
            if shared {
                self.kept.keep(ws);
            }
            ws.cached = true;
            rest(ws, s, None, f + 1);
            ws.cached = false;
            for c in f + 2..=d {
                axpy(
                    mult * weight,
                    col(&ws.forces, c, r),
                    col_mut(&mut self.acc, c, r),
                );
            }
            if shared {
                self.kept.put(ws);
            }
        }
        if shared {
            self.from(ws, s, f, i + 1, mult);
        }
    }
}

/// The recursion's state and the blended forces as the first order entered a hierarchy,
/// and how often it did.
struct Snap {
    kept: Kept,
    acc: DMatrix<f64>,
    entered: usize,
}

impl Snap {
    fn new(n: usize, cols: usize) -> Self {
        Snap {
            kept: Kept::new(n),
            acc: DMatrix::zeros(n, cols),
            entered: 0,
        }
    }
}

/// The recursion's state at one point: C, its width and freshness, and Σ g.
struct Kept {
    c: DMatrix<f64>,
    rc: usize,
    fresh: bool,
    g_acc: DVector<f64>,
}

impl Kept {
    fn new(n: usize) -> Self {
        Kept {
            c: DMatrix::zeros(n, n),
            rc: 0,
            fresh: true,
            g_acc: DVector::zeros(n),
        }
    }

    fn keep(&mut self, ws: &Workspace) {
        copy_block(&ws.c, &mut self.c, ws.r, ws.rc);
        (self.rc, self.fresh) = (ws.rc, ws.fresh);
        self.g_acc.copy_from(&ws.g_acc);
    }

    fn put(&self, ws: &mut Workspace) {
        copy_block(&self.c, &mut ws.c, ws.r, self.rc);
        (ws.rc, ws.fresh) = (self.rc, self.fresh);
        ws.g_acc.copy_from(&self.g_acc);
    }
}

/// The orders of a level's rows blended near its ties, and their weights. Each dependent
/// pair near a tie (i < j in the key order, β > 0) is a coin: the other order with
/// probability β. A set of flipped pairs weighs Π β · Π (1 − β) over the pairs flipped and
/// kept, normalised over the sets that some order satisfies; its order is the first in the
/// key order that keeps every pair not near a tie and every coin as it fell (independent
/// rows near a tie are free: either order gives the same torque). The weights are
/// continuous in the keys: a pair's β is ½ at its tie, where it trades places in the key
/// order, and 0 where it leaves the tie.
struct Orders {
    /// The coins: positions in the key order and β, the PAIRS largest.
    pairs: Vec<(usize, usize, f64)>,
    /// The level's keys by position in the key order.
    keys: Vec<f64>,
    /// Each order as positions in the key order (the first: the key order itself).
    perms: Vec<Vec<usize>>,
    weights: Vec<f64>,
    count: usize,
    /// The order being built and which positions it has placed.
    current: Vec<usize>,
    placed: Vec<bool>,
}

impl Orders {
    fn new(m: usize) -> Self {
        Orders {
            pairs: Vec::with_capacity(m * m / 2 + 1),
            keys: Vec::with_capacity(m),
            perms: (0..ORDERS).map(|_| vec![0; m]).collect(),
            weights: vec![0.0; ORDERS],
            count: 0,
            current: vec![0; m],
            placed: vec![false; m],
        }
    }

    /// The orders of the m rows with keys `keys` under the coins in `pairs` (the heaviest
    /// ORDERS of them), with normalised weights.
    fn blend_of(&mut self) {
        let m = self.keys.len();
        // The largest β first (stable), at most PAIRS of them.
        for i in 1..self.pairs.len() {
            let mut j = i;
            while j > 0 && self.pairs[j - 1].2 < self.pairs[j].2 {
                self.pairs.swap(j - 1, j);
                j -= 1;
            }
        }
        self.pairs.truncate(PAIRS);
        self.count = 0;
        let lo = self.pairs.iter().map(|p| p.0).min().unwrap_or(0);
        let hi = self.pairs.iter().map(|p| p.1).max().unwrap_or(0);
        for flips in 0..1usize << self.pairs.len() {
            let w: f64 = (self.pairs.iter().enumerate())
                .map(|(t, p)| if flips >> t & 1 == 1 { p.2 } else { 1.0 - p.2 })
                .product();
            if w > 0.0 && self.arrange(m, lo, hi, flips) {
                self.keep(m, w);
            }
        }
        let total: f64 = self.weights[..self.count].iter().sum();
        self.weights[..self.count]
            .iter_mut()
            .for_each(|w| *w /= total);
    }

    /// Whether row x must come before row y (positions in the key order) when the coins
    /// set in `flips` came up.
    fn before(&self, x: usize, y: usize, flips: usize) -> bool {
        let (a, b) = (x.min(y), x.max(y));
        let coin = self.pairs.iter().position(|p| (p.0, p.1) == (a, b));
        match coin {
            Some(t) => (flips >> t & 1 == 1) != (x == a),
            None => x == a && self.keys[a] - self.keys[b] >= TIE,
        }
    }

    /// The first order in the key order where the coins in `flips` fell that way, into
    /// `current`; false if there is none. Rows outside lo..=hi keep their places: none of
    /// them has a coin, and every row between that they are near is free of them.
    fn arrange(&mut self, m: usize, lo: usize, hi: usize, flips: usize) -> bool {
        for (p, slot) in self.current[..m].iter_mut().enumerate() {
            *slot = p;
        }
        self.placed[lo..=hi].fill(false);
        for k in lo..=hi {
            let next = (lo..=hi).find(|&x| {
                !self.placed[x]
                    && !(lo..=hi).any(|y| !self.placed[y] && y != x && self.before(y, x, flips))
            });
            let Some(x) = next else {
                return false;
            };
            self.placed[x] = true;
            self.current[k] = x;
        }
        true
    }

    /// The order in `current` with weight w, if there is room or it outweighs the lightest.
    fn keep(&mut self, m: usize, w: f64) {
        let slot = if self.count < ORDERS {
            self.count += 1;
            self.count - 1
        } else {
            let lightest = (1..ORDERS)
                .min_by(|&a, &b| self.weights[a].total_cmp(&self.weights[b]))
                .unwrap_or(0);
            if lightest == 0 || w <= self.weights[lightest] {
                return;
            }
            lightest
        };
        self.perms[slot][..m].copy_from_slice(&self.current[..m]);
        self.weights[slot] = w;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blend's weight of each order of the rows (as row ids), with every pair near a
    /// tie dependent: β = ½ (1 − s(gap / TIE)); `free` pairs (row ids) are independent.
    fn weights_by_order(keys: &[f64], free: &[(usize, usize)]) -> Vec<(Vec<usize>, f64)> {
        let m = keys.len();
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_by(|&a, &b| keys[b].total_cmp(&keys[a]));
        let mut orders = Orders::new(m);
        orders.keys.extend(order.iter().map(|&i| keys[i]));
        for i in 0..m {
            for j in i + 1..m {
                let gap = keys[order[i]] - keys[order[j]];
                let pair = (order[i].min(order[j]), order[i].max(order[j]));
                if gap < TIE && !free.contains(&pair) {
                    orders.pairs.push((i, j, 0.5 * (1.0 - smooth(gap / TIE))));
                }
            }
        }
        orders.blend_of();
        let mut out: Vec<(Vec<usize>, f64)> = (0..orders.count)
            .map(|t| {
                let rows = orders.perms[t][..m].iter().map(|&p| order[p]).collect();
                (rows, orders.weights[t])
            })
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// The largest difference between two blends' weights of the same order.
    fn distance(a: &[(Vec<usize>, f64)], b: &[(Vec<usize>, f64)]) -> f64 {
        let weight = |set: &[(Vec<usize>, f64)], o: &Vec<usize>| {
            set.iter().find(|(p, _)| p == o).map_or(0.0, |(_, w)| *w)
        };
        a.iter()
            .chain(b)
            .map(|(o, _)| (weight(a, o) - weight(b, o)).abs())
            .fold(0.0, f64::max)
    }

    /// A row passing two rows tied exactly (docs/continuity.md, "A three-row near tie"):
    /// the weights of the orders change continuously, and at the triple tie all six are
    /// equal. Pair swaps superposed on the key order jumped by half a swap there.
    #[test]
    fn a_row_passing_a_tied_pair_moves_the_weights_continuously() {
        let at = |c: f64| weights_by_order(&[0.028, 0.028, c, 0.5], &[]);
        for eps in [1e-6, 1e-9] {
            let d = distance(&at(0.028 + eps), &at(0.028 - eps));
            assert!(d < 1e3 * eps, "weights jump by {d} across the tie ({eps})");
        }
        let tie = at(0.028);
        assert_eq!(tie.len(), 6);
        for (order, w) in &tie {
            assert_eq!(order[0], 3, "{order:?}: the row far above moved");
            assert!((w - 1.0 / 6.0).abs() < 1e-12, "{order:?}: {w}");
        }
        // Far from the pair, only the pair's two orders, in halves.
        let apart = at(0.028 - 2.0 * TIE);
        assert_eq!(apart.len(), 2);
        assert!(apart
            .iter()
            .all(|(o, w)| o[3] == 2 && (w - 0.5).abs() < 1e-12));
        // Sweeping the third row through: every step of 1e-5 moves the weights by little.
        let mut last = at(0.028 + 1.5 * TIE);
        for k in 1..=3000 {
            let next = at(0.028 + 1.5 * TIE - k as f64 * 1e-5);
            let d = distance(&last, &next);
            assert!(d < 0.01, "step {k}: weights jump by {d}");
            last = next;
        }
    }

    /// Eight rows tied at once: the blend stays bounded (PAIRS coins, ORDERS orders, the key
    /// order first and heaviest), its weights a distribution.
    #[test]
    fn a_wide_tie_is_blended_within_its_bounds() {
        let blend = weights_by_order(&[0.3; 8], &[]);
        assert!(blend.len() > 1 && blend.len() <= ORDERS, "{}", blend.len());
        let total: f64 = blend.iter().map(|(_, w)| w).sum();
        assert!((total - 1.0).abs() < 1e-12, "weights sum to {total}");
        let key: Vec<usize> = (0..8).collect();
        let first = blend
            .iter()
            .find(|(o, _)| *o == key)
            .expect("the key order");
        assert!(blend.iter().all(|(_, w)| *w <= first.1 && *w > 0.0));
    }

    /// An independent row between a dependent pair near a tie does not block its blend: the
    /// pair's other order is there with its β, the row free of both.
    #[test]
    fn an_independent_row_between_a_pair_keeps_its_blend() {
        let (a, n, b) = (0.030, 0.027, 0.025);
        let blend = weights_by_order(&[a, n, b], &[(0, 1), (1, 2)]);
        assert_eq!(blend.len(), 2, "{blend:?}");
        let flipped = blend.iter().find(|(o, _)| {
            let at = |r: usize| o.iter().position(|&x| x == r);
            at(2) < at(0)
        });
        let beta = 0.5 * (1.0 - smooth((a - b) / TIE));
        let (_, w) = flipped.expect("the pair's other order is blended");
        assert!((w - beta).abs() < 1e-12, "{w} against β {beta}");
    }
}
