//! Contact feasibility (docs/architecture.md): the supports are unilateral soles on a floor,
//! not bolts. With rigid supports the contact wrenches are affine in the torque,
//!
//! ```text
//! w(τ) = Λ_s (J_s A⁻¹ (h − Uᵀτ) − J̇_s v),      Λ_s⁻¹ = J_s A⁻¹ J_sᵀ
//! ```
//!
//! (the ground's wrench on each foot, force then moment about the sole frame, world axes).
//! Each must stay inside its sole's contact wrench cone (Caron, Pham & Nakamura, RSS 2015:
//! f_z ≥ f_min, friction pyramid, centre of pressure inside the shrunk sole, yaw bound).
//! Two levers, in one QP:
//!
//! 1. Internal forces. A wrench change Δw with J_bᵀ Δw = 0 (J_b: the base columns of J_s)
//!    is produced by τ_z = −J_aᵀ Δw and changes no acceleration (Uᵀτ_z + J_sᵀ Δw = 0):
//!    6 directions in double support, priced ½|Δw|². Strict priority and decoupling are
//!    untouched: q̈ is the same.
//! 2. The parts' scales: the lowest contributions (the residual damping, then the lowest
//!    level's motion, ...) may be scaled down, each at a linear price per unit of scale,
//!    100× dearer per part upwards; an exact price, so a part keeps its scale while the
//!    internal forces it spares are worth less, and the lowest give way first. The
//!    torque either lever adds is priced too (½ρ|Δτ|²): of the answers near in price, the
//!    smaller torque change. The torque limits are rows of the same QP ([`super::qp`]);
//!    the levels above stay exact. A level gives way by its motion only: the torque that
//!    holds its task still against gravity stays
//!    ([`Hierarchy::split_motion`](super::Hierarchy)).
//!
//! Before either, every cycle, the untwist ([`Contact::untwist`]): the hierarchy leaves the
//! internal wrench to chance, and a twist between the feet that a rigid floor holds for
//! ever makes a soft or compliant one creep; internal forces (lever 1's directions, q̈
//! unchanged) take part of it away, and push a sole that crept back towards where it was
//! set down ([`Anchors`]).

// Over 600 lines: the contact step's two levers and the QP rows they share, on one workspace, and the cone's test.

use super::anchor::Anchors;
use super::qp::Qp;
use crate::linalg::{col, col_mut, dot, times};
use crate::model::{cholesky, kinematics, Data, FrameId, Model};
use nalgebra::{DMatrix, Vector3};

/// The cone margins and friction the law assumes (a behavior file's `[contact]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSpec {
    /// Friction coefficient the law keeps within (at most the floor's), ≥ 0.
    pub mu: f64,
    /// Smallest normal force a support keeps, N (> 0 keeps every foot loaded).
    pub min_normal: f64,
    /// The centre of pressure stays this far inside every sole edge, m.
    pub cop_margin: f64,
    /// A sole that crept is pushed back with this much friction per m of creep (N/m) and
    /// per rad of turn (N·m/rad) ([`Anchors`]); 0 and 0: not pushed back.
    pub anchor_force: f64,
    pub anchor_moment: f64,
}

impl Default for ContactSpec {
    fn default() -> Self {
        Self {
            mu: 0.5,
            min_normal: 20.0,
            cop_margin: 0.015,
            anchor_force: 3000.0,
            anchor_moment: 600.0,
        }
    }
}

/// A sole: its frame and rectangle (centre and half sizes in the sole frame, m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sole {
    pub frame: FrameId,
    pub center: [f64; 2],
    pub half: [f64; 2],
}

impl Sole {
    /// The sole at `frame`, its rectangle from the corner frames ([`sole_rect`]).
    pub fn of(model: &Model, frame: FrameId) -> Option<Sole> {
        let (x, y) = sole_rect(model, frame)?;
        Some(Sole {
            frame,
            center: [0.5 * (x[0] + x[1]), 0.5 * (y[0] + y[1])],
            half: [0.5 * (x[1] - x[0]), 0.5 * (y[1] - y[0])],
        })
    }
}

/// The rectangle of the corner frames `<sole>_fl/_fr/_bl/_br` on the sole's body, in the
/// sole frame: (x range, y range). `None` without all four or on another body.
pub fn sole_rect(model: &Model, sole: FrameId) -> Option<([f64; 2], [f64; 2])> {
    let s = &model.frames[sole];
    let (mut x, mut y) = (
        [f64::INFINITY, f64::NEG_INFINITY],
        [f64::INFINITY, f64::NEG_INFINITY],
    );
    for suffix in ["_fl", "_fr", "_bl", "_br"] {
        let c = &model.frames[model.frame_id(&format!("{}{suffix}", s.name))?];
        if c.body != s.body {
            return None;
        }
        let p = s.placement.rot.transpose() * (c.placement.trans - s.placement.trans);
        x = [x[0].min(p.x), x[1].max(p.x)];
        y = [y[0].min(p.y), y[1].max(p.y)];
    }
    Some((x, y))
}

/// One support this cycle, after the contact step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SoleReport {
    /// Ground on foot: force N, moment N·m about the sole frame origin, world axes.
    pub wrench: [f64; 6],
    /// Normal force (along the sole's z), N.
    pub normal: f64,
    /// Distance of the centre of pressure inside the nearest edge of the (unshrunk) sole,
    /// m; negative outside, −∞ without a positive normal force.
    pub cop_margin: f64,
    /// Tangential over normal force (∞ without a positive normal force).
    pub friction_ratio: f64,
}

/// What the contact step did this cycle.
#[derive(Clone, Debug, Default)]
pub struct ContactReport {
    pub soles: Vec<SoleReport>,
    /// The untwist's internal forces were added ([`Contact::begin`]).
    pub untwisted: bool,
    /// Internal forces were added to keep the wrenches in their cones.
    pub internal: bool,
    /// Scale of each torque part (`Hierarchy::parts` columns) left by the step; 1: exact.
    pub scale: Vec<f64>,
    /// Some part was scaled.
    pub scaled: bool,
    /// Not even every part at scale 0 made the wrenches feasible: the cone rows were
    /// relaxed by one unknown priced far above everything else, so the internal forces and
    /// the scales bring the wrenches as close to their cones as they can (some wrench is
    /// outside).
    pub infeasible: bool,
    /// Not even the relaxed cones let the lowered parts meet the torque limits: the torque
    /// was clipped to them ([`Contact::give_way`]).
    pub clipped: bool,
}

/// Rows per sole: f_z ≥ f_min, 4 friction, 4 centre of pressure, 8 yaw.
const ROWS: usize = 17;
/// The untwist ([`Contact::untwist`]): a sole's normal moment counts as its force at this
/// arm, m, and each unit of internal wrench (N, N·m) costs this much against the friction
/// it takes away. With 0.1 instead of 1 the twist goes more completely and the torque's
/// slopes grow 2–3× on the floor (docs/contact.md, "The internal twist").
pub const UNTWIST_ARM: f64 = 1.0;
const UNTWIST_PRICE: f64 = 1.0;

/// How much more a newton of cone violation costs than a newton of internal force, in the
/// least-violation fallback.
const RELAX_WEIGHT: f64 = 1e5;
/// A lost support's wrench components stay within ± this (N, N·m).
const LOST_BAND: f64 = 1.0;
/// The QP's most rows: the cones, both torque limits of every joint, both bounds of every
/// part's scale and δ ≥ 0.
fn qp_rows(soles: usize, na: usize, parts: usize) -> usize {
    ROWS * soles + 2 * na + 2 * parts + 1
}

/// The lowest part's (the residual damping's) price per unit of scale given up, N² (the
/// internal forces cost ½|x|²). A part gives way where the internal forces it spares are
/// worth more than its price: the lowest level (PRICE · PRICE_STEP = 10⁵ N²) roughly where
/// the internal force times its motion's wrench change passes 10⁵ N² (1 kN against 100 N).
/// High enough that every internal-force case of the property test stays lever 1's; lower
/// prices smooth more and scale more (docs/continuity.md, "Both levers in one QP").
const PRICE: f64 = 1e3;
/// How much dearer each part is than the one below (10 let the hand give way so early that
/// a reach fell).
const PRICE_STEP: f64 = 100.0;
/// What the torque the step adds costs, against the internal forces' ½|x|² (N² per
/// (N·m)², as ½ρ|Δτ|²): through the parts' scales, and through the internal forces. With
/// it the QP takes, of the answers its prices leave near one another, the one that changes
/// the torque least: without it the cheapest part was swung whole when its motion barely
/// moved the wrenches (a weak lever: a small change in what the cones ask became a large
/// torque change, docs/continuity.md, "Weak levers"). A scale still moves only once the
/// cones' price passes its linear price: lowest first as before.
const SCALE_TORQUE_PRICE: f64 = 3e4;
/// The same for the internal forces' torque: lower, so that lever 1 stays the cheaper one
/// (at 10⁵ the internal-forces-only regime was priced out).
const INTERNAL_TORQUE_PRICE: f64 = 300.0;
/// Constraint tolerance (N, N·m; the rows are unit vectors).
const TOL: f64 = 1e-9;

/// The contact step's model and workspace, sized once.
pub struct Contact {
    pub spec: ContactSpec,
    pub soles: Vec<Sole>,
    pub report: ContactReport,
    /// Where the soles were set down, and the wrench the untwist aims at.
    pub anchors: Anchors,
    m: usize,
    /// Internal-force directions: an orthonormal basis of null(J_bᵀ), m × ni.
    basis: DMatrix<f64>,
    ni: usize,
    js: DMatrix<f64>,
    drift: Vec<f64>,
    /// Y = U⁻¹ J_sᵀ (nv × m; A = U Uᵀ, [`cholesky`]): Λ_s⁻¹ = Yᵀ Y and J_s A⁻¹ x = Yᵀ U⁻¹ x.
    y: DMatrix<f64>,
    lam: DMatrix<f64>,
    /// τ_z per unit of each internal direction, na × ni.
    t_int: DMatrix<f64>,
    /// Each sole's cone rows in its rectangle-centre coordinates, and in world-aligned
    /// wrench coordinates this cycle (all soles, ROWS each, m columns).
    local: Vec<[[f64; 6]; ROWS]>,
    world: DMatrix<f64>,
    /// The cone rows times each internal direction and each part's wrench change.
    world_basis: DMatrix<f64>,
    world_part: DMatrix<f64>,
    bound: Vec<f64>,
    /// The QP: constraints on the internal amounts (one per column), right-hand sides.
    a: DMatrix<f64>,
    b: Vec<f64>,
    qp: Qp,
    w: Vec<f64>,
    /// Wrench change per unit of each torque part, m × parts.
    w_part: DMatrix<f64>,
    x: Vec<f64>,
    /// The prices' shift of the QP's unknowns ([`Contact::feasible_with`]).
    y0: Vec<f64>,
    /// The torque per unknown (na × unknowns, each times the root of its torque price), and
    /// the QP's metric I + GᵀG (factored in place).
    g_torque: DMatrix<f64>,
    metric: DMatrix<f64>,
    /// Supports the driver reports out of contact: their wrench is held at zero.
    lost: Vec<bool>,
    /// The cone rows get one more unknown, their common relaxation (the least violation).
    relax_var: bool,
    /// nv scratch, and the orthonormal range of J_b (m × base).
    scratch: Vec<f64>,
    range: DMatrix<f64>,
    u: Vec<f64>,
    /// The untwist ([`Contact::untwist`]): each sole's tangential forces and normal moment
    /// per internal direction (3 rows a sole, ni columns), their Gram, and
    /// the internal amounts.
    qn: DMatrix<f64>,
    qw: Vec<f64>,
    gq: DMatrix<f64>,
    x0: Vec<f64>,
}

impl Contact {
    /// For `soles` on a floating base of `model`.
    pub fn new(model: &Model, soles: Vec<Sole>, spec: ContactSpec, parts: usize) -> Self {
        let (nv, na) = (model.nv, model.nv - model.base_nv());
        let m = 6 * soles.len();
        let ni = m.saturating_sub(model.base_nv());
        let rows = qp_rows(soles.len(), na, parts);
        let local = soles.iter().map(|s| cone_rows(&spec, s)).collect();
        Self {
            anchors: Anchors::new(soles.len()),
            report: ContactReport {
                soles: vec![SoleReport::default(); soles.len()],
                scale: vec![1.0; parts],
                ..ContactReport::default()
            },
            spec,
            soles,
            m,
            basis: DMatrix::zeros(m, ni),
            ni,
            js: DMatrix::zeros(m, nv),
            drift: vec![0.0; m],
            y: DMatrix::zeros(nv, m),
            lam: DMatrix::zeros(m, m),
            t_int: DMatrix::zeros(na, ni),
            local,
            world: DMatrix::zeros(ROWS * m / 6, m),
            world_basis: DMatrix::zeros(ROWS * m / 6, ni),
            world_part: DMatrix::zeros(ROWS * m / 6, parts),
            bound: vec![0.0; ROWS * m / 6],
            a: DMatrix::zeros(ni + parts + 1, rows),
            b: vec![0.0; rows],
            qp: Qp::new(ni + parts + 1),
            w: vec![0.0; m],
            w_part: DMatrix::zeros(m, parts),
            x: vec![0.0; ni],
            y0: vec![0.0; ni + parts + 1],
            g_torque: DMatrix::zeros(na, ni + parts + 1),
            metric: DMatrix::zeros(ni + parts + 1, ni + parts + 1),
            relax_var: false,
            lost: vec![false; m / 6],
            scratch: vec![0.0; nv],
            range: DMatrix::zeros(m, model.base_nv()),
            u: vec![0.0; m],
            qn: DMatrix::zeros(m / 2, ni),
            qw: vec![0.0; m / 2],
            gq: DMatrix::zeros(ni, ni),
            x0: vec![0.0; ni],
        }
    }

    /// Mark support `i` out of contact (the driver says the ground does not bear on it) or
    /// back: a lost support's planned wrench is held at zero (|each component| ≤ 1 N or
    /// N·m), so the law neither pulls it down nor leans on it. Out of range: ignored.
    pub fn set_lost(&mut self, i: usize, lost: bool) {
        if let Some(l) = self.lost.get_mut(i) {
            *l = lost;
        }
        self.anchors.set_lost(i, lost);
    }

    /// Which supports are marked out of contact, in order.
    pub fn lost(&self) -> impl Iterator<Item = bool> + '_ {
        self.lost.iter().copied()
    }

    /// For a hierarchy rebuilt with `parts` torque parts (allocates: not in a cycle).
    pub fn resize_parts(&mut self, parts: usize) {
        let (na, ni) = (self.t_int.nrows(), self.ni);
        self.report.scale = vec![1.0; parts];
        self.w_part = DMatrix::zeros(self.m, parts);
        self.a = DMatrix::zeros(ni + parts + 1, qp_rows(self.soles.len(), na, parts));
        self.b = vec![0.0; self.a.ncols()];
        self.world_part = DMatrix::zeros(self.world.nrows(), parts);
        self.qp = Qp::new(ni + parts + 1);
        self.y0 = vec![0.0; ni + parts + 1];
        self.g_torque = DMatrix::zeros(na, ni + parts + 1);
        self.metric = DMatrix::zeros(ni + parts + 1, ni + parts + 1);
    }

    /// The supports' dynamics this cycle and the wrenches of `torque`, with `untwist` first
    /// [`Contact::untwist`]'s internal forces added to it; whether every cone row and torque
    /// limit then holds (nothing more is added; else [`Contact::give_way`] chooses, its
    /// internal forces priced from there). `scale`: the parts' scales so far, copied to the
    /// report.
    pub fn begin(
        &mut self,
        model: &Model,
        data: &Data,
        scale: &[f64],
        effort: &[f64],
        torque: &mut [f64],
        untwist: bool,
    ) -> bool {
        let r = &mut self.report;
        r.internal = false;
        r.untwisted = false;
        r.scaled = false;
        r.infeasible = false;
        r.clipped = false;
        r.scale.copy_from_slice(scale);
        if self.m == 0 {
            return true;
        }
        self.dynamics(model, data);
        self.wrench(model, data, torque);
        self.x.fill(0.0);
        self.internal_basis(model);
        if untwist {
            // The aim is the untwist's alone: once a cycle, not again on a blended torque.
            let stiffness = (self.spec.anchor_force, self.spec.anchor_moment);
            let frames = self.soles.iter().map(|s| s.frame);
            self.anchors.update(model, data, frames, stiffness);
            self.report.untwisted = self.untwist(model, data, torque);
        }
        // Every row holding as it is: nothing to add (the QP's answer would be x = 0).
        let inside = (0..self.world.nrows()).all(|i| {
            let w: f64 = (0..self.m).map(|c| self.world[(i, c)] * self.w[c]).sum();
            w >= self.bound[i]
        }) && torque.iter().zip(effort).all(|(t, e)| t.abs() <= *e);
        inside
    }

    /// The internal forces that take less friction: of the wrenches with the same motion,
    /// the one minimising the soles' squared tangential forces and normal moments (per
    /// UNTWIST_ARM) away from the anchors' aim ([`Anchors`]: zero for a sole where it was
    /// set down) plus UNTWIST_PRICE times the squared internal wrench, added to `torque`
    /// and `self.w` (the motion is unchanged). The hierarchy's torque leaves the internal
    /// wrench to chance: a twist between the feet that a rigid floor holds for ever makes
    /// soft or compliant contacts creep (in MuJoCo the feet splayed until the hips met their
    /// limits and the robot fell). Linear in the wrench and independent of the internal
    /// basis chosen: continuous. Whether any was added.
    fn untwist(&mut self, model: &Model, data: &Data, torque: &mut [f64]) -> bool {
        let ni = self.ni;
        // With a support lost its wrench is held at zero: nothing to move onto it.
        if ni == 0 || self.lost.iter().any(|&l| l) {
            return false;
        }
        let mut rows = 0;
        for (s, sole) in self.soles.iter().enumerate() {
            let rot = kinematics::frame_placement(model, data, sole.frame).rot;
            for k in 0..3 {
                // The sole's x and y axes on the force, its normal on the moment.
                let (axis, off, scale) = match k {
                    0 | 1 => (rot.column(k).into_owned(), 0, 1.0),
                    _ => (rot.column(2).into_owned(), 3, 1.0 / UNTWIST_ARM),
                };
                let i0 = 6 * s + off;
                let aim = &self.anchors.wrench()[i0..i0 + 3];
                self.qw[rows] = scale
                    * (0..3)
                        .map(|d| axis[d] * (self.w[i0 + d] - aim[d]))
                        .sum::<f64>();
                for c in 0..ni {
                    self.qn[(rows, c)] = scale
                        * (0..3)
                            .map(|d| axis[d] * self.basis[(i0 + d, c)])
                            .sum::<f64>();
                }
                rows += 1;
            }
        }
        // (QNᵀ QN + price · I) x₀ = −QNᵀ Q w.
        for a in 0..ni {
            for b in 0..=a {
                let g: f64 = (0..rows).map(|i| self.qn[(i, a)] * self.qn[(i, b)]).sum();
                self.gq[(a, b)] = g;
                self.gq[(b, a)] = g;
            }
            self.x0[a] = -(0..rows).map(|i| self.qn[(i, a)] * self.qw[i]).sum::<f64>();
        }
        for a in 0..ni {
            self.gq[(a, a)] += UNTWIST_PRICE;
        }
        if !crate::linalg::dense_decompose(&mut self.gq, ni) {
            return false;
        }
        crate::linalg::dense_solve(&self.gq, ni, &mut self.x0);
        add_internal(&self.t_int, &self.basis, &self.x0, torque, &mut self.w);
        true
    }

    /// Both levers in one QP, after [`Contact::begin`] found a row violated: internal
    /// forces x (½|x|², N²) and a scale change Δs_j ∈ [−s_j, 0] of every part j ≥ 1 of
    /// `torque` (= Σ report.scale_j · parts column j), each priced p_j |Δs_j| + ½ p_j Δs_j²
    /// with p_j growing PRICE_STEP-fold per part upwards from the lowest (PRICE), and the
    /// torque they add priced ½ρ|Δτ|² ([`SCALE_TORQUE_PRICE`], [`INTERNAL_TORQUE_PRICE`]).
    /// A linear price is exact: a part keeps its scale while the internal forces it would
    /// spare are worth less than p_j, so where the internal forces needed stay moderate the
    /// answer is lever 1's (q̈ untouched), and each part gives way only after the ones below
    /// could not help at their price: lowest first. One strictly convex QP with no switch between
    /// problems: the torque is continuous in the state where the feasible set has an
    /// interior. When not even every part at scale 0 will do, the cone rows are relaxed
    /// (the least violation, reported infeasible).
    pub fn give_way(
        &mut self,
        model: &Model,
        data: &Data,
        parts: &DMatrix<f64>,
        effort: &[f64],
        torque: &mut [f64],
    ) {
        self.wrench(model, data, torque);
        let np = parts.ncols();
        for k in 1..np {
            self.part_wrench(model, data, parts, k);
        }
        rows_times(&self.world, &self.w_part, &mut self.world_part);
        let mut found = self.feasible_with(torque, effort, parts);
        if !found {
            self.report.infeasible = true;
            self.relax_var = true;
            found = self.feasible_with(torque, effort, parts);
            self.relax_var = false;
        }
        if found {
            for j in 1..np {
                let d = self.scale_change(j);
                if d < 0.0 {
                    self.report.scaled = true;
                    self.report.scale[j] += d;
                    self.shift(torque, parts.column(j).as_slice(), j, d);
                }
            }
        } else {
            // Not even the torque limits can be met with the cones relaxed: clip to them.
            self.report.scaled = true;
            self.report.clipped = true;
            for (t, e) in torque.iter_mut().zip(effort) {
                *t = t.clamp(-e, *e);
            }
            self.wrench(model, data, torque);
        }
    }

    /// Add the internal forces the last feasible test found, the torque kept inside
    /// `effort` (the QP meets the limits to its round-off; the limits are hard); fill the
    /// report.
    pub fn finish(&mut self, model: &Model, data: &Data, effort: &[f64], torque: &mut [f64]) {
        if self.m == 0 {
            return;
        }
        let used = self.x.iter().any(|x| *x != 0.0);
        self.report.internal = used;
        if used {
            add_internal(&self.t_int, &self.basis, &self.x, torque, &mut self.w);
        }
        for (t, e) in torque.iter_mut().zip(effort) {
            *t = t.clamp(-e, *e);
        }
        self.fill_report(model, data);
    }

    /// torque += d·part, w += d·(its wrench change, column `j` of `w_part`).
    fn shift(&mut self, torque: &mut [f64], part: &[f64], j: usize, d: f64) {
        for (t, p) in torque.iter_mut().zip(part) {
            *t += d * p;
        }
        for (i, w) in self.w.iter_mut().enumerate() {
            *w += d * self.w_part[(i, j)];
        }
    }

    /// The scale change of part j found by [`Contact::feasible_with`] (0 below round-off:
    /// the part's bound held).
    fn scale_change(&self, j: usize) -> f64 {
        let s = self.report.scale[j];
        let d = self.qp.y[self.ni + j - 1] / weight(j, self.w_part.ncols());
        if d > -1e-12 {
            return 0.0;
        }
        (s + d).clamp(0.0, s) - s
    }

    /// J_s, J̇_s v, Λ_s⁻¹ (factored), the cone rows in world axes.
    fn dynamics(&mut self, model: &Model, data: &Data) {
        let (nv, m) = (model.nv, self.m);
        for (s, sole) in self.soles.iter().enumerate() {
            kinematics::frame_jacobian(
                model,
                data,
                sole.frame,
                self.js.view_mut((6 * s, 0), (6, nv)),
            );
            let d = kinematics::frame_drift(model, data, sole.frame);
            self.drift[6 * s..6 * s + 3].copy_from_slice(d.lin.as_slice());
            self.drift[6 * s + 3..6 * s + 6].copy_from_slice(d.ang.as_slice());
        }
        for r in 0..m {
            let y = col_mut(&mut self.y, r, nv);
            for (d, x) in y.iter_mut().enumerate() {
                *x = self.js[(r, d)];
            }
            cholesky::solve_u(model, &data.chol_u, y);
        }
        for r in 0..m {
            for c in 0..=r {
                self.lam[(r, c)] = dot(col(&self.y, r, nv), col(&self.y, c, nv));
            }
        }
        let ok = crate::linalg::dense_decompose(&mut self.lam, m);
        debug_assert!(
            ok,
            "supports checked independent when the behavior was built"
        );
        // Cone rows in world axes: a_f' = R (a_f + c × a_m), a_m' = R a_m.
        for (s, sole) in self.soles.iter().enumerate() {
            if self.lost[s] {
                // ±w_i ≥ −1: the wrench held at zero; the remaining rows are empty.
                for k in 0..ROWS {
                    let i = ROWS * s + k;
                    self.world.row_mut(i).fill(0.0);
                    if k < 12 {
                        self.world[(i, 6 * s + k / 2)] = if k % 2 == 0 { 1.0 } else { -1.0 };
                        self.bound[i] = -LOST_BAND;
                    } else {
                        self.bound[i] = 0.0;
                    }
                }
                continue;
            }
            let rot = kinematics::frame_placement(model, data, sole.frame).rot;
            let c = Vector3::new(sole.center[0], sole.center[1], 0.0);
            for (k, row) in self.local[s].iter().enumerate() {
                let af = Vector3::new(row[0], row[1], row[2]);
                let am = Vector3::new(row[3], row[4], row[5]);
                let (wf, wm) = (rot * (af + c.cross(&am)), rot * am);
                let i = ROWS * s + k;
                self.world.row_mut(i).fill(0.0);
                for d in 0..3 {
                    self.world[(i, 6 * s + d)] = wf[d];
                    self.world[(i, 6 * s + 3 + d)] = wm[d];
                }
                self.bound[i] = if k == 0 { self.spec.min_normal } else { 0.0 };
            }
        }
    }

    /// The internal-force directions (an orthonormal basis of null(J_bᵀ)) and their
    /// torques, after [`Contact::dynamics`]; every cycle (the untwist, then the QP).
    fn internal_basis(&mut self, model: &Model) {
        let (nv, m, base) = (model.nv, self.m, model.base_nv());
        // Internal directions: complete the base columns of J_s to an orthonormal basis of
        // R^m (Gram–Schmidt on them, then on the unit vectors); the completion spans
        // null(J_bᵀ).
        let mut kept = 0;
        for c in 0..base {
            for i in 0..m {
                self.u[i] = self.js[(i, c)];
            }
            if orthonormalize(&mut self.u, &self.range.columns(0, kept)) {
                self.range.column_mut(kept).copy_from_slice(&self.u);
                kept += 1;
            }
        }
        let mut found = 0;
        for e in 0..m {
            if found == self.ni {
                break;
            }
            self.u.fill(0.0);
            self.u[e] = 1.0;
            let ok = orthonormalize(&mut self.u, &self.range.columns(0, kept))
                && orthonormalize(&mut self.u, &self.basis.columns(0, found));
            if ok {
                self.basis.column_mut(found).copy_from_slice(&self.u);
                found += 1;
            }
        }
        rows_times(&self.world, &self.basis, &mut self.world_basis);
        // τ_z = −J_aᵀ Δw per direction.
        for c in 0..self.ni {
            for j in 0..nv - base {
                self.t_int[(j, c)] = -(0..m)
                    .map(|i| self.js[(i, base + j)] * self.basis[(i, c)])
                    .sum::<f64>();
            }
        }
    }

    /// w ← w(τ).
    fn wrench(&mut self, model: &Model, data: &Data, torque: &[f64]) {
        let (nv, base) = (model.nv, model.base_nv());
        let x = &mut self.scratch;
        for d in 0..nv {
            x[d] = data.nle[d] - if d >= base { torque[d - base] } else { 0.0 };
        }
        cholesky::solve_u(model, &data.chol_u, x);
        for i in 0..self.m {
            self.w[i] = dot(col(&self.y, i, nv), x) - self.drift[i];
        }
        crate::linalg::dense_solve(&self.lam, self.m, &mut self.w);
    }

    /// Column j of w_part ← the wrench change per unit of parts column j:
    /// −Λ_s J_s A⁻¹ Uᵀ part.
    fn part_wrench(&mut self, model: &Model, data: &Data, parts: &DMatrix<f64>, j: usize) {
        let (nv, base) = (model.nv, model.base_nv());
        let x = &mut self.scratch;
        x[..base].fill(0.0);
        x[base..].copy_from_slice(parts.column(j).as_slice());
        cholesky::solve_u(model, &data.chol_u, x);
        let m = self.m;
        let w = &mut self.w_part.as_mut_slice()[j * m..(j + 1) * m];
        for (i, w) in w.iter_mut().enumerate() {
            *w = -dot(col(&self.y, i, nv), x);
        }
        crate::linalg::dense_solve(&self.lam, m, w);
    }

    /// The QP of [`Contact::give_way`]: whether internal forces and scale changes of the
    /// parts 1.. (each in [−its scale, 0]) satisfy every cone row and torque limit at
    /// (torque, self.w). Unknowns y = (x, ỹ, [δ̃]) with ỹ_j = W_j Δs_j, W_j = √p_j: the
    /// price ½ỹ² + W_j |ỹ| is ½|y − y₀|² (y₀_j = W_j) up to a constant; the torque prices
    /// add ½|G y|² (G: the torque per unknown, times the root of its price), so the QP is
    /// solved in the metric I + GᵀG (u = Lᵀy) and in z = u − L⁻¹y₀. On success `self.x`
    /// holds x and `self.qp.y` holds y.
    fn feasible_with(&mut self, torque: &[f64], effort: &[f64], parts: &DMatrix<f64>) -> bool {
        let (ni, m) = (self.ni, self.m);
        let np = self.w_part.ncols();
        let (free, k) = (np - 1, 1);
        let n = ni + free + self.relax_var as usize;
        let relax = self.relax_var.then_some(n - 1);
        let mut rows = 0;
        // One row coef · y ≥ rhs, normalised; false when it has no unknown and fails.
        let mut push =
            |a: &mut DMatrix<f64>, b: &mut [f64], coef: &dyn Fn(usize) -> f64, rhs: f64| {
                let mut norm = 0.0;
                for c in 0..n {
                    let v = coef(c);
                    a[(c, rows)] = v;
                    norm += v * v;
                }
                let norm = norm.sqrt();
                if norm < 1e-12 {
                    // Nothing free can move this row: it holds or the test fails.
                    return rhs <= TOL;
                }
                for c in 0..n {
                    a[(c, rows)] /= norm;
                }
                b[rows] = rhs / norm;
                rows += 1;
                true
            };
        // A part already at scale 0 cannot move: its unknown is left out (column of zeros,
        // no bounds), which keeps the active normals independent.
        let scale = &self.report.scale;
        let fixed = |c: usize| c < ni + free && scale[k + c - ni] == 0.0;
        let ok = 'rows: {
            let (world, wb, wp, t) = (
                &self.world,
                &self.world_basis,
                &self.world_part,
                &self.t_int,
            );
            for i in 0..world.nrows() {
                let slack: f64 = (0..m).map(|c| world[(i, c)] * self.w[c]).sum::<f64>();
                let coef = |c: usize| {
                    if Some(c) == relax {
                        1.0 / RELAX_WEIGHT
                    } else if c < ni {
                        wb[(i, c)]
                    } else if fixed(c) {
                        0.0
                    } else {
                        wp[(i, k + c - ni)] / weight(k + c - ni, np)
                    }
                };
                if !push(&mut self.a, &mut self.b, &coef, self.bound[i] - slack) {
                    break 'rows false;
                }
            }
            for (j, e) in effort.iter().enumerate() {
                if !e.is_finite() {
                    continue;
                }
                // e − τ − Δτ ≥ 0 and e + τ + Δτ ≥ 0, Δτ = T x + Σ part·ỹ / weight.
                let d = |c: usize| {
                    if c < ni {
                        t[(j, c)]
                    } else if Some(c) == relax || fixed(c) {
                        0.0
                    } else {
                        parts[(j, k + c - ni)] / weight(k + c - ni, np)
                    }
                };
                if !push(&mut self.a, &mut self.b, &|c| -d(c), torque[j] - e)
                    || !push(&mut self.a, &mut self.b, &d, -e - torque[j])
                {
                    break 'rows false;
                }
            }
            // Each free scale in [0, its current value]: −S s ≤ ỹ ≤ 0.
            for v in 0..free {
                let j = k + v;
                if fixed(ni + v) {
                    continue;
                }
                let unit = |c: usize| if c == ni + v { 1.0 } else { 0.0 };
                let lo = -weight(j, np) * scale[j];
                if !push(&mut self.a, &mut self.b, &|c| -unit(c), 0.0)
                    || !push(&mut self.a, &mut self.b, &unit, lo)
                {
                    break 'rows false;
                }
            }
            if let Some(r) = relax {
                // δ ≥ 0.
                let unit = |c: usize| if c == r { 1.0 } else { 0.0 };
                if !push(&mut self.a, &mut self.b, &unit, 0.0) {
                    break 'rows false;
                }
            }
            true
        };
        if !ok {
            self.x.fill(0.0);
            return false;
        }
        if rows == 0 {
            self.x.fill(0.0);
            self.qp.y.fill(0.0);
            return true;
        }
        // The prices: y₀ on the free scales' unknowns, the rows shifted to z = y − y₀.
        self.y0[..n].fill(0.0);
        for v in 0..free {
            if !fixed(ni + v) {
                self.y0[ni + v] = weight(k + v, np);
            }
        }
        // The torque prices: the objective is ½yᵀHy − y₀ᵀy with H = I + GᵀG, solved in
        // u = Lᵀy (H = LLᵀ): ½|u − L⁻¹y₀|², rows L⁻¹a (renormalised), y = L⁻ᵀu.
        let na = effort.len();
        let (rx, rs) = (INTERNAL_TORQUE_PRICE.sqrt(), SCALE_TORQUE_PRICE.sqrt());
        for c in 0..n {
            for j in 0..na {
                self.g_torque[(j, c)] = if c < ni {
                    rx * self.t_int[(j, c)]
                } else if Some(c) == relax || fixed(c) {
                    0.0
                } else {
                    rs * parts[(j, k + c - ni)] / weight(k + c - ni, np)
                };
            }
        }
        let g = &self.g_torque;
        for a in 0..n {
            for b in 0..=a {
                let h = dot(col(g, a, na), col(g, b, na)) + if a == b { 1.0 } else { 0.0 };
                self.metric[(a, b)] = h;
                self.metric[(b, a)] = h;
            }
        }
        if !crate::linalg::dense_decompose(&mut self.metric, n) {
            self.x.fill(0.0);
            return false;
        }
        let ld = self.a.nrows();
        for r in 0..rows {
            let a = &mut self.a.as_mut_slice()[r * ld..r * ld + n];
            crate::linalg::dense_solve_lower(&self.metric, n, a);
            let norm = dot(a, a).sqrt();
            a.iter_mut().for_each(|x| *x /= norm);
            self.b[r] /= norm;
        }
        crate::linalg::dense_solve_lower(&self.metric, n, &mut self.y0[..n]);
        for r in 0..rows {
            let a = &self.a.as_slice()[r * ld..][..n];
            self.b[r] -= dot(a, &self.y0[..n]);
        }
        self.qp.set_unknowns(n);
        let ok = self.qp.solve(&self.a, &self.b, rows, TOL * 1e-3).is_ok();
        if ok {
            for (y, y0) in self.qp.y[..n].iter_mut().zip(&self.y0) {
                *y += y0;
            }
            crate::linalg::dense_solve_upper(&self.metric, n, &mut self.qp.y[..n]);
            self.x.copy_from_slice(&self.qp.y[..ni]);
        } else {
            self.x.fill(0.0);
        }
        ok
    }

    fn fill_report(&mut self, model: &Model, data: &Data) {
        for (s, sole) in self.soles.iter().enumerate() {
            let rep = &mut self.report.soles[s];
            let w = &self.w[6 * s..6 * s + 6];
            rep.wrench.copy_from_slice(w);
            let pose = kinematics::frame_placement(model, data, sole.frame);
            let rt = pose.rot.transpose();
            let f = rt * Vector3::new(w[0], w[1], w[2]);
            let mo = rt * Vector3::new(w[3], w[4], w[5]);
            rep.normal = f.z;
            if f.z > 0.0 {
                // CoP in the sole frame: p = (−m_y, m_x) / f_z … of the moment about the origin.
                let p = [-mo.y / f.z, mo.x / f.z];
                let d = [
                    sole.half[0] - (p[0] - sole.center[0]).abs(),
                    sole.half[1] - (p[1] - sole.center[1]).abs(),
                ];
                rep.cop_margin = d[0].min(d[1]);
                rep.friction_ratio = (f.x * f.x + f.y * f.y).sqrt() / f.z;
            } else {
                rep.cop_margin = f64::NEG_INFINITY;
                rep.friction_ratio = f64::INFINITY;
            }
        }
    }
}

/// Internal amounts `x` (one per direction) into `torque` (+ T_int x) and the wrenches
/// `w` (+ N x).
fn add_internal(
    t_int: &DMatrix<f64>,
    basis: &DMatrix<f64>,
    x: &[f64],
    torque: &mut [f64],
    w: &mut [f64],
) {
    for (j, t) in torque.iter_mut().enumerate() {
        *t += x
            .iter()
            .enumerate()
            .map(|(c, x)| t_int[(j, c)] * x)
            .sum::<f64>();
    }
    for (i, w) in w.iter_mut().enumerate() {
        *w += x
            .iter()
            .enumerate()
            .map(|(c, x)| basis[(i, c)] * x)
            .sum::<f64>();
    }
}

/// W_j = √p_j for part j of `parts`: p = PRICE for the lowest part, PRICE_STEP times more
/// per part upwards.
fn weight(j: usize, parts: usize) -> f64 {
    (PRICE * PRICE_STEP.powi((parts - 1 - j) as i32)).sqrt()
}

/// Remove from `u` its components along the orthonormal columns of `basis` (twice, for
/// round-off) and normalise. False when almost nothing is left (u was dependent).
fn orthonormalize(u: &mut [f64], basis: &nalgebra::DMatrixView<'_, f64>) -> bool {
    for _ in 0..2 {
        for c in 0..basis.ncols() {
            let b = basis.column(c);
            let d: f64 = b.iter().zip(u.iter()).map(|(b, u)| b * u).sum();
            for (u, b) in u.iter_mut().zip(b.iter()) {
                *u -= d * b;
            }
        }
    }
    let n = u.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n < 0.3 {
        return false;
    }
    for x in u.iter_mut() {
        *x /= n;
    }
    true
}

/// The contact wrench cone of a rectangular sole (Caron, Pham & Nakamura, RSS 2015) as
/// rows a·(f, m) ≥ b in the sole's axes, moment about the rectangle's centre: the wrenches
/// of corner forces of the whole sole inside their friction pyramids, with the centre of
/// pressure inside the sole shrunk by the CoP margin. b = f_min for the first row, 0 for
/// the others. The margin shrinks the CoP rows only: the yaw bound is the whole sole's (a
/// sole whose CoP is kept inside still grips at its corners).
fn cone_rows(spec: &ContactSpec, sole: &Sole) -> [[f64; 6]; ROWS] {
    let mu = spec.mu;
    let x = (sole.half[0] - spec.cop_margin).max(0.0);
    let y = (sole.half[1] - spec.cop_margin).max(0.0);
    let [xf, yf] = sole.half;
    let mut rows = [[0.0; 6]; ROWS];
    rows[0] = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    // |f_x|, |f_y| ≤ μ f_z.
    rows[1] = [-1.0, 0.0, mu, 0.0, 0.0, 0.0];
    rows[2] = [1.0, 0.0, mu, 0.0, 0.0, 0.0];
    rows[3] = [0.0, -1.0, mu, 0.0, 0.0, 0.0];
    rows[4] = [0.0, 1.0, mu, 0.0, 0.0, 0.0];
    // |m_x| ≤ Y f_z, |m_y| ≤ X f_z.
    rows[5] = [0.0, 0.0, y, -1.0, 0.0, 0.0];
    rows[6] = [0.0, 0.0, y, 1.0, 0.0, 0.0];
    rows[7] = [0.0, 0.0, x, 0.0, -1.0, 0.0];
    rows[8] = [0.0, 0.0, x, 0.0, 1.0, 0.0];
    // τ_min ≤ m_z ≤ τ_max:
    //   m_z + μ(X+Y) f_z − |Y f_x − μ m_x| − |X f_y − μ m_y| ≥ 0,
    //   μ(X+Y) f_z − m_z − |Y f_x + μ m_x| − |X f_y + μ m_y| ≥ 0,
    // X, Y the whole sole's half sizes.
    let mut k = 9;
    for s1 in [-1.0, 1.0] {
        for s2 in [-1.0, 1.0] {
            rows[k] = [-s1 * yf, -s2 * xf, mu * (xf + yf), s1 * mu, s2 * mu, 1.0];
            rows[k + 1] = [-s1 * yf, -s2 * xf, mu * (xf + yf), -s1 * mu, -s2 * mu, -1.0];
            k += 2;
        }
    }
    rows
}

/// out ← a b, column by column (no temporary: nalgebra's product would allocate).
fn rows_times(a: &DMatrix<f64>, b: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    let (rows, inner) = (a.nrows(), b.nrows());
    for c in 0..b.ncols() {
        times(1.0, a, rows, col(b, c, inner), col_mut(out, c, rows));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    const CORNERS: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];

    /// The wrench about the rectangle's centre of `forces` at the sole's four corners.
    fn corner_wrench(sole: &Sole, forces: &[[f64; 3]; 4]) -> [f64; 6] {
        let mut w = [0.0; 6];
        for (c, f) in CORNERS.iter().zip(forces) {
            let p = [c[0] * sole.half[0], c[1] * sole.half[1]];
            for d in 0..3 {
                w[d] += f[d];
            }
            w[3] += p[1] * f[2];
            w[4] -= p[0] * f[2];
            w[5] += p[0] * f[1] - p[1] * f[0];
        }
        w
    }

    fn slack(row: &[f64; 6], w: &[f64; 6]) -> f64 {
        (0..6).map(|d| row[d] * w[d]).sum()
    }

    /// Every wrench that four corner forces inside their friction pyramids produce lies
    /// inside the cone when its centre of pressure is inside the shrunk sole, and the
    /// cone's faces are tight: random forces reach the CoP and friction faces, and the
    /// whole sole's largest yaw moment (every corner at its friction limit, turning the
    /// same way, CoP at the centre) lies on a yaw face, with or without a CoP margin.
    #[test]
    fn the_cone_holds_every_corner_force_combination() {
        let sole = Sole {
            frame: 0,
            center: [0.02, -0.01],
            half: [0.1, 0.05],
        };
        for margin in [0.0, 0.02] {
            let spec = ContactSpec {
                mu: 0.6,
                min_normal: 0.0,
                cop_margin: margin,
                ..ContactSpec::default()
            };
            let rows = cone_rows(&spec, &sole);
            let mut rnd = rng(3);
            let (mut tightest, mut inside) = (f64::INFINITY, 0);
            for _ in 0..20000 {
                let mut forces = [[0.0; 3]; 4];
                for f in forces.iter_mut() {
                    let fz = rnd();
                    // Extremes of the pyramid are the likeliest to find a wrong face.
                    let mut t =
                        || spec.mu * fz * if rnd() < 0.5 { -1.0 } else { 1.0 } * rnd().sqrt();
                    *f = [t(), t(), fz];
                }
                let w = corner_wrench(&sole, &forces);
                let cop = [-w[4] / w[2], w[3] / w[2]];
                if (0..2).any(|d| cop[d].abs() > sole.half[d] - margin) {
                    continue;
                }
                inside += 1;
                for r in rows.iter() {
                    let s = slack(r, &w);
                    assert!(s >= -1e-12, "row {r:?} violated by {s} at {w:?}");
                    tightest = tightest.min(s / w[2]);
                }
            }
            assert!(
                inside > 1000 && tightest < 1e-3,
                "no face reached: {tightest}"
            );
            for turn in [1.0, -1.0] {
                let f = |c: &[f64; 2]| {
                    let t = turn * spec.mu;
                    [-t * c[1].signum(), t * c[0].signum(), 1.0]
                };
                let w = corner_wrench(&sole, &CORNERS.map(|c| f(&c)));
                let bound = spec.mu * (sole.half[0] + sole.half[1]) * 4.0;
                assert!((w[5] - turn * bound).abs() < 1e-12, "{w:?}");
                let least = rows
                    .iter()
                    .map(|r| slack(r, &w))
                    .fold(f64::INFINITY, f64::min);
                assert!(least.abs() < 1e-12, "margin {margin}: yaw face at {least}");
            }
        }
    }
}
