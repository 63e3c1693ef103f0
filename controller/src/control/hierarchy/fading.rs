//! Rows that engage continuously (joint limits fading in over their buffer,
//! [`TaskRows::activation`]): the continuous inverse of Mansard, Khatib & Kheddar (IEEE TRO
//! 2009) in a nested form, one hierarchy more per fading row rather than one per subset.
//!
//! The fading level's engaged rows act as one level; its fading rows r₁ … r_k, sorted by
//! activation h₁ ≥ … ≥ h_k, act each in full as a level of its own after them, in that
//! order. H_i, the hierarchy with the first i fading rows, is solved for i = 0 … k and the
//! forces are blended with the weights h_i − h_{i+1} (h₀ = 1, h_{k+1} = 0):
//!
//! ```text
//! g = g_above + g_E + Σ_i h_i g_{r_i} + Σ_i (h_i − h_{i+1}) g_below(H_i)
//! ```
//!
//! The weights sum to 1, and r_i is in hierarchies of total weight h_i. The torque is
//! continuous as an activation goes to 0 (its hierarchies lose their weight), to 1 (H_{i−1}
//! loses its weight and r_i joins the engaged rows: the same hierarchy) and as two rows
//! trade places in the order (the hierarchy between them weighs 0). The levels above and
//! the engaged rows hold exactly in every H_i, hence in the blend (accelerations are affine
//! in g); the levels below get from each fading direction what it leaves them, and none of
//! them pushes harder through a half-open direction (a projector weighted by √(1 − h)
//! would let them, and the torque would then change steeply as h → 1). The H_i share their
//! levels down to r_i: only the levels below are solved again, k + 1 times, and only in
//! cycles with a fading row.

use super::{damping_force, fill_spectrum, level, levels, Stack, Workspace};
use crate::control::primitive::TaskRows;
use crate::control::space::{Reduced, Scaled};
use crate::control::LevelReport;
use crate::linalg::{axpy, col, col_mut, copy_block, times, transpose};
use crate::model::{Data, Model};
use nalgebra::{DMatrix, DVector};

/// What a blend needs, preallocated.
pub(super) struct Fading {
    /// The rows of one part of the fading level: the engaged ones, or one fading row.
    rows: TaskRows,
    report: LevelReport,
    /// The fading rows, by activation descending.
    order: Vec<usize>,
    /// The blended forces: the fading level's column and those below (as `ws.forces`).
    acc: DMatrix<f64>,
    /// The shared levels' C, its width and freshness, and Σ g, kept across a hierarchy below.
    c: DMatrix<f64>,
    rc: usize,
    fresh: bool,
    g_acc: DVector<f64>,
    spectrum: Vec<f64>,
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
            c: DMatrix::zeros(n, n),
            rc: 0,
            fresh: true,
            g_acc: DVector::zeros(n),
            spectrum: vec![0.0; m],
        }
    }

    /// Level `f` (with fading rows) and every level below, blended (see the module), with
    /// the residual damping: their forces into `ws.forces`. The reports below are H_k's
    /// (every fading row in); level f's gathers the spectra of its parts.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn blend(
        &mut self,
        ws: &mut Workspace,
        space: &mut dyn Reduced,
        model: &Model,
        data: &Data,
        stack: Stack<'_>,
        f: usize,
        last: Option<usize>,
        damping: Option<&[f64]>,
    ) {
        let task = &stack.tasks[f];
        let (m, r, below) = (task.rows, ws.r, stack.tasks.len());
        let d = ws.forces.ncols() - 1;
        let h = |i: usize| task.activation[i];
        self.order.clear();
        self.order.extend((0..m).filter(|&i| h(i) < 1.0));
        for i in 1..self.order.len() {
            let mut j = i;
            while j > 0 && h(self.order[j - 1]) < h(self.order[j]) {
                self.order.swap(j - 1, j);
                j -= 1;
            }
        }
        let k = self.order.len();
        self.acc.fill(0.0);
        let report = &mut stack.reports[f];
        (report.rows, report.rank, report.infeasible, report.fading) = (m, 0, false, k);
        ws.pending[f] = None;
        let mut done = 0;
        self.rows.rows = 0;
        for i in (0..m).filter(|&i| h(i) >= 1.0) {
            self.rows.push_row(task, i);
        }
        if self.rows.rows > 0 {
            self.part(
                ws,
                space,
                model,
                data,
                &mut stack.reports[f],
                stack.fade,
                f,
                1.0,
                &mut done,
            );
        }
        // The last level with rows, when it is below f (else the damping is found here).
        let last = last.filter(|&l| l > f);
        // The rows below as every hierarchy of the blend takes them: S B, S (ẍ_ref − c).
        for l in f + 1..below {
            let (sb, se0) = &mut ws.cache[l];
            if stack.tasks[l].rows > 0 {
                space.scaled_rows(
                    model,
                    data,
                    &stack.tasks[l],
                    Scaled {
                        ct: None,
                        rc: r,
                        g_acc: &ws.zeros[..r],
                        bt: &mut ws.bt,
                        at: sb,
                        se: se0,
                    },
                );
            }
        }
        for i in 0..=k {
            let hi = if i == 0 { 1.0 } else { h(self.order[i - 1]) };
            if i > 0 {
                self.rows.rows = 0;
                self.rows.push_row(task, self.order[i - 1]);
                self.part(
                    ws,
                    space,
                    model,
                    data,
                    &mut stack.reports[f],
                    stack.fade,
                    f,
                    hi,
                    &mut done,
                );
            }
            let weight = hi - if i < k { h(self.order[i]) } else { 0.0 };
            if weight <= 0.0 {
                continue;
            }
            let shared = i < k;
            if shared {
                self.save(ws);
            }
            ws.cached = true;
            levels(
                ws,
                space,
                model,
                data,
                stack.tasks,
                stack.reports,
                stack.fade,
                f + 1..below,
                last,
                damping,
            );
            ws.cached = false;
            if let (None, Some(v_a)) = (last, damping) {
                residual(ws, space, model, data, v_a);
            }
            damping_force(ws, damping, stack.gain);
            for c in f + 2..=d {
                axpy(weight, col(&ws.forces, c, r), col_mut(&mut self.acc, c, r));
            }
            if shared {
                self.restore(ws);
            }
        }
        for c in f + 1..=d {
            col_mut(&mut ws.forces, c, r).copy_from_slice(col(&self.acc, c, r));
        }
        let report = &mut stack.reports[f];
        self.spectrum[..m].copy_from_slice(&report.eigenvalues[..m]);
        fill_spectrum(report, &self.spectrum[..m], m);
    }

    /// The part in `self.rows` solved in full as a level (C and Σ g updated), its force
    /// times `weight` into level f's column, its spectrum into `report` from row `done` on.
    #[allow(clippy::too_many_arguments)]
    fn part(
        &mut self,
        ws: &mut Workspace,
        space: &mut dyn Reduced,
        model: &Model,
        data: &Data,
        report: &mut LevelReport,
        fade: super::Fade,
        f: usize,
        weight: f64,
        done: &mut usize,
    ) {
        let rows = self.rows.rows;
        self.report.rows = rows;
        let owed = level(
            ws,
            space,
            model,
            data,
            &self.rows,
            &mut self.report,
            fade,
            f + 1,
            false,
            None,
        );
        if let Some(k) = owed {
            ws.eig.eigenvalues(&mut ws.gram, k);
            fill_spectrum(&mut self.report, &ws.eig.values[..k], rows);
        }
        let r = ws.r;
        axpy(
            weight,
            col(&ws.forces, f + 1, r),
            col_mut(&mut self.acc, f + 1, r),
        );
        report.rank += self.report.rank;
        report.infeasible |= self.report.infeasible;
        report.eigenvalues[*done..*done + rows].copy_from_slice(&self.report.eigenvalues[..rows]);
        *done += rows;
    }

    fn save(&mut self, ws: &Workspace) {
        copy_block(&ws.c, &mut self.c, ws.r, ws.rc);
        (self.rc, self.fresh) = (ws.rc, ws.fresh);
        self.g_acc.copy_from(&ws.g_acc);
    }

    fn restore(&self, ws: &mut Workspace) {
        copy_block(&self.c, &mut ws.c, ws.r, self.rc);
        (ws.rc, ws.fresh) = (self.rc, self.fresh);
        ws.g_acc.copy_from(&self.g_acc);
    }
}

/// ws.damp ← C Cᵀ P v_a: the damped velocity through what the levels so far left (for a
/// hierarchy whose last level is above the blend, which cannot leave it to that level).
fn residual(ws: &mut Workspace, space: &mut dyn Reduced, model: &Model, data: &Data, v_a: &[f64]) {
    let (r, rc) = (ws.r, ws.rc);
    space.project(model, data, v_a, &mut ws.nu.as_mut_slice()[..r]);
    if ws.fresh {
        ws.damp.as_mut_slice()[..r].copy_from_slice(&ws.nu.as_slice()[..r]);
        return;
    }
    transpose(&ws.c, r, rc, &mut ws.ct);
    times(1.0, &ws.ct, rc, &ws.nu.as_slice()[..r], &mut ws.q[..rc]);
    times(1.0, &ws.c, r, &ws.q[..rc], &mut ws.damp.as_mut_slice()[..r]);
}
