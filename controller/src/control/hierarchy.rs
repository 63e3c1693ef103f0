//! The prioritized multi-level hierarchy (Sec. 4, Eq. 11–23), fixed base exactly as the
//! paper, floating base in its support-consistent form (docs/architecture.md, "Supports").
//!
//! Both run one recursion in the coordinates of [`space`](super::space), where a level
//! accelerates as ẍ_k = B_k g + c_k and the inverse inertia is the identity. The projected
//! inverse inertia of the levels above, Φ_p = N_p Φ (Eq. 19), is kept as a factor C with
//! Φ_p = C Cᵀ, so that for level k, with A_k = S B_k C (S the row scaling),
//!
//! ```text
//! S Λ_k⁻¹ S = A_k A_kᵀ                     (Eq. 16; its spectrum from the smaller Gram)
//! g_k = C A_kᵀ (A_k A_kᵀ)⁺_w S e_k,  e_k = ẍ_ref − c_k − B_k Σ_{i<k} g_i   (Eq. 20–23)
//! C ← C (I − V Vᵀ)                          (Eq. 19; V: the level's directions)
//! ```
//!
//! with (·)⁺_w the faded inverse of Eq. 23. A direction inside the fade band (0 < w < 1)
//! is handed to the levels below by a blend of the hierarchies with and without it
//! ([`handover`]), rows fading in or out by a blend with and without them ([`fading`]). The torque of level k is τ_k = P⁺ g_k; the fixed
//! base adds h.

// Over 600 lines: the recursion of Eq. 15–23 in one piece: the level solve, its two force paths and the update of C share one workspace (the blend of fading rows is hierarchy/fading.rs).

mod fading;
mod handover;

use super::contact::Contact;
use super::primitive::{Primitive, PrimitiveKind, TaskRows};
use super::saturation::{saturate, Saturation};
use super::space::{FixedBase, Reduced, Scaled};
use super::support::SupportSpace;
use crate::linalg::eigen::SymmetricEigen;
use crate::linalg::{
    axpy, col, col_mut, copy_block, dot, gemm_into, gemv_acc, gemv_into, reflector, set_identity,
    times, transpose,
};
use crate::linalg::{ger_kernel, syrk_lower};
use crate::model::{Data, Model};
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
    /// Rows engaged in part (joint limits fading in or out, [`TaskRows::activation`]): the
    /// levels below were solved this many times more.
    pub fading: usize,
    /// Directions whose eigenvalue is inside the fade band, handed over to the levels below
    /// (hierarchy/handover.rs): they were solved this many times more.
    pub handing_over: usize,
    /// How many orders of dependent rows near a tie, other than the key order, were solved
    /// and blended (hierarchy/fading.rs).
    pub ties: usize,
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
    /// The same before the contact step (the levels and the torque limits only).
    pub before_contact: DVector<f64>,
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
    /// Their contact wrench cones (`None`: the supports are treated as bolted).
    pub contact: Option<Contact>,
    /// `parts` holds the motion split of [`Hierarchy::split_motion`] this cycle.
    split: bool,
    fading: fading::Fading,
    /// Each level's blend over the directions it hands over.
    handover: Vec<handover::Handover>,
    fixed: FixedBase,
    ws: Workspace,
}

/// Everything one cycle writes, preallocated; vectors of the coordinates g have n entries
/// of which the first r are used. Row-indexed quantities are stored transposed (one
/// contiguous column per row): every kernel walks columns.
struct Workspace {
    n: usize,
    /// r, the coordinates this cycle.
    r: usize,
    /// C (r × rc) with Φ_p = C Cᵀ; `fresh`: no level with rows yet, C = I.
    c: DMatrix<f64>,
    rc: usize,
    /// Cᵀ (rc × r), for the products of a level's rows with C.
    ct: DMatrix<f64>,
    fresh: bool,
    /// Σ g_i of the levels so far.
    g_acc: DVector<f64>,
    /// The forces g of the columns of `parts` (the levels and the damping; r entries each),
    /// mapped to torques in one pass at the end of the cycle.
    forces: DMatrix<f64>,
    /// The parts before [`Hierarchy::split_motion`].
    full: DMatrix<f64>,
    /// B_k rows (r entries) and A_k = S B_k C rows (rc entries).
    bt: DMatrix<f64>,
    at: DMatrix<f64>,
    /// S e_k.
    se: Vec<f64>,
    /// Each level's rows as a blend's hierarchies take them (`cached`: [`level`] takes
    /// its rows from here).
    cache: Vec<Cached>,
    cached: bool,
    zeros: Vec<f64>,
    /// The Gram G (A Aᵀ or Aᵀ A), a copy for its Cholesky factor and one for that of
    /// G − hi·I.
    gram: DMatrix<f64>,
    gram2: DMatrix<f64>,
    shifted: DMatrix<f64>,
    /// Each level's Gram whose eigenvalues [`Hierarchy::spectra`] still owes (its size;
    /// swapped in from `gram`).
    saved: Vec<DMatrix<f64>>,
    pending: Vec<Option<usize>>,
    z: Vec<f64>,
    y: Vec<f64>,
    eig: SymmetricEigen,
    /// The level's directions with a weight w > 0 (rc entries each) and their weights.
    v: DMatrix<f64>,
    w: Vec<f64>,
    /// Their eigenvalues σ, and t = Aᵀ S e.
    sigma: Vec<f64>,
    t: Vec<f64>,
    h: Vec<f64>,
    /// The last level's two vectors through its eigenbasis (a pair per entry) and scratch.
    pairs: Vec<[f64; 2]>,
    pairs_tmp: Vec<[f64; 2]>,
    /// P v_a (the damped velocity as a force), Cᵀ of it, and the damping force.
    nu: DVector<f64>,
    q: Vec<f64>,
    damp: DVector<f64>,
}

/// A level's S B (r entries a row, one column each), S (ẍ_ref − c), and where each row's
/// leading zeros end (rows of a triangular factor: the products skip them).
struct Cached {
    sb: DMatrix<f64>,
    se: Vec<f64>,
    first: Vec<usize>,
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
            before_contact: DVector::zeros(n),
            parts: DMatrix::zeros(n, contributions),
            effort: Vec::new(),
            saturation: Saturation::new(contributions, n),
            support,
            contact: None,
            split: false,
            fading: fading::Fading::new(m, n, model.nv, contributions),
            handover: (0..caps.len())
                .map(|_| handover::Handover::new(n, contributions))
                .collect(),
            fixed: FixedBase::new(model),
            ws: Workspace {
                n,
                r: n,
                c: DMatrix::zeros(n, n),
                rc: n,
                ct: DMatrix::zeros(n, n),
                fresh: true,
                g_acc: DVector::zeros(n),
                forces: DMatrix::zeros(n, contributions),
                full: DMatrix::zeros(n, contributions),
                bt: DMatrix::zeros(n, m),
                at: DMatrix::zeros(n, m),
                se: vec![0.0; m],
                cache: caps
                    .iter()
                    .map(|&c| Cached {
                        sb: DMatrix::zeros(n, c),
                        se: vec![0.0; c],
                        first: vec![0; c],
                    })
                    .collect(),
                cached: false,
                zeros: vec![0.0; n],
                // The Gram is the smaller of m × m and rc × rc: never more than n × n.
                gram: DMatrix::zeros(n, n),
                gram2: DMatrix::zeros(n, n),
                shifted: DMatrix::zeros(n, n),
                saved: (0..caps.len()).map(|_| DMatrix::zeros(n, n)).collect(),
                pending: vec![None; caps.len()],
                z: vec![0.0; m],
                y: vec![0.0; n],
                eig: SymmetricEigen::new(n),
                v: DMatrix::zeros(n, n),
                w: vec![0.0; n],
                sigma: vec![0.0; n],
                t: vec![0.0; n],
                h: vec![0.0; n],
                pairs: vec![[0.0; 2]; n],
                pairs_tmp: vec![[0.0; 2]; n],
                nu: DVector::zeros(n),
                q: vec![0.0; n],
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

    /// Evaluated once every `period` seconds (the joint limits' `release` is counted in
    /// cycles of it: [`Primitive::set_period`]); until this is called the law is a function
    /// of the state alone.
    pub fn set_period(&mut self, period: f64) {
        for p in &mut self.primitives {
            p.set_period(period);
        }
    }

    /// One control cycle: Γ into `self.torque` and every level's report. `data` must hold
    /// [`compute_all_terms`](crate::model::dynamics::compute_all_terms) at (q, v).
    pub fn update(&mut self, model: &Model, data: &Data, q: &[f64], v: &[f64]) -> &DVector<f64> {
        self.control(model, data, q, v);
        self.spectra();
        &self.torque
    }

    /// The torque part of [`Hierarchy::update`]: Γ, each level's rank and feasibility, and
    /// the eigenvalues of the levels that needed them (a fade acts). The eigenvalues of the
    /// others, for the report only, wait for [`Hierarchy::spectra`], so that an RT loop can
    /// send the torque first.
    pub fn control(&mut self, model: &Model, data: &Data, q: &[f64], v: &[f64]) -> &DVector<f64> {
        // A COG goal between the soles follows their anchors (docs/contact.md, "Anchors").
        if let (Some(c), Some(s)) = (&self.contact, &self.support) {
            if let Some(centre) = c.anchors.centre().filter(|_| !c.lost().any(|l| l)) {
                for p in &mut self.primitives {
                    p.follow(&s.frames, &centre);
                }
            }
        }
        let ws = &mut self.ws;
        let n = ws.n;
        let space: &mut dyn Reduced = match &mut self.support {
            None => {
                self.parts.set_column(0, &data.nle);
                &mut self.fixed
            }
            Some(s) => {
                s.update(model, data, v);
                self.parts.column_mut(0).fill(0.0);
                s
            }
        };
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
        if !space.ready() {
            // Supports that do not pin the base: nothing can be controlled.
            for (task, report) in self.tasks.iter().zip(&mut self.reports) {
                report.rows = task.rows;
                report.rank = 0;
                report.eigenvalues.fill(0.0);
                report.condition = f64::INFINITY;
                report.infeasible = task.rows > 0;
            }
            self.parts.fill(0.0);
            self.torque.fill(0.0);
            ws.pending.fill(None);
            return &self.torque;
        }
        ws.r = space.dim();
        self.split = false;
        let base = model.base_nv();
        let damping = (self.damping > 0.0).then_some(&v[base..base + n]);
        self.forces(model, data, damping);
        self.sum_parts();
        let limited = !self.effort.is_empty();
        if limited && self.contact.is_some() {
            // The contact step keeps the limits in its QP with the cones, each part at its
            // price (continuous; the staged saturation is not).
            self.saturation.flag(self.torque.as_slice(), &self.effort);
            self.before_contact.copy_from(&self.torque);
            self.contact_step(model, data, true);
            if !self.contact.as_ref().is_some_and(|c| c.report.clipped) {
                return &self.torque;
            }
            // Lowering every level's motion left the torque over its limits (what the
            // levels hold is too much): outside the feasible set there is no continuity to
            // keep, so the whole contributions are scaled in stages, then the step again.
            if self.split {
                self.parts.copy_from(&self.ws.full);
                self.split = false;
            }
            self.sum_parts();
        }
        if limited {
            saturate(
                &self.parts,
                &self.effort,
                self.torque.as_mut_slice(),
                &mut self.saturation,
            );
        }
        self.before_contact.copy_from(&self.torque);
        self.contact_step(model, data, true);
        &self.torque
    }

    /// τ = Σ parts: the base column and every level's Γ_k (Eq. 20).
    fn sum_parts(&mut self) {
        self.torque.fill(0.0);
        for k in 0..self.parts.ncols() {
            self.torque += self.parts.column(k);
        }
    }

    /// The level forces g_k (Eq. 15–23) and, with `damping` (the actuated velocities), the
    /// residual damping, mapped to torques in parts columns 1.. (the base column is left as
    /// it is). Needs the tasks evaluated and the coordinates updated this cycle.
    fn forces(&mut self, model: &Model, data: &Data, damping: Option<&[f64]>) {
        let limits = self.levels.iter().position(|l| {
            l.iter()
                .any(|&p| matches!(self.primitives[p].kind, PrimitiveKind::JointLimits { .. }))
        });
        let Hierarchy {
            support,
            fixed,
            ws,
            tasks,
            reports,
            parts,
            fade,
            damping: gain,
            fading,
            handover,
            ..
        } = self;
        let space: &mut dyn Reduced = match support {
            None => fixed,
            Some(s) => s,
        };
        let damp = parts.ncols() - 1;
        ws.fresh = true;
        ws.g_acc.fill(0.0);
        let mut s = Solve {
            space,
            model,
            data,
            tasks,
            reports,
            fade: *fade,
            limits,
            gain: *gain,
            last: tasks.iter().rposition(|t| t.rows > 0),
            damping,
            handover,
        };
        rest(ws, &mut s, Some(fading), 0);
        let space = s.space;
        // Γ_k = P⁺ g_k for every level and the damping, in one pass.
        space.torques(model, data, &mut ws.forces, 1..damp + 1, parts);
    }

    /// Split every level's Γ_k into what holds its task still against the bias forces (its
    /// Γ_k with ẍ_ref = 0) and its motion (the rest): the holding parts join column 0 and
    /// the columns 1.. keep the motion only, so that scaling a column slows a level down
    /// without dropping the gravity it carries. Σ parts is unchanged. Once per cycle, on
    /// demand (the contact step's second lever): one more pass of the level solves.
    pub fn split_motion(&mut self, model: &Model, data: &Data) {
        if self.split {
            return;
        }
        self.split = true;
        self.ws.full.copy_from(&self.parts);
        for t in &mut self.tasks {
            t.xddot_ref.fill(0.0);
        }
        self.forces(model, data, None);
        let (full, parts) = (&self.ws.full, &mut self.parts);
        let levels = self.levels.len();
        for j in 0..parts.nrows() {
            let mut hold = full[(j, 0)];
            for k in 1..=levels {
                hold += parts[(j, k)];
                parts[(j, k)] = full[(j, k)] - parts[(j, k)];
            }
            parts[(j, 0)] = hold;
            let d = levels + 1;
            parts[(j, d)] = full[(j, d)];
        }
    }

    /// The contact step on `self.torque` (internal forces and the parts' scales in one QP:
    /// [`Contact::begin`], [`Contact::give_way`]); nothing without contact cones. Run by
    /// [`Hierarchy::control`] with the untwist ([`Contact::begin`]), and again by a caller
    /// that changed the torque since (a blend of untwisted torques: `untwist` false).
    pub fn contact_step(&mut self, model: &Model, data: &Data, untwist: bool) {
        let Some(mut c) = self.contact.take() else {
            return;
        };
        let torque = self.torque.as_mut_slice();
        if !c.begin(
            model,
            data,
            &self.saturation.scale,
            &self.effort,
            torque,
            untwist,
        ) {
            // The levels give way by their motion, not by the gravity they hold: from the
            // torque as the limits left it, each level's motion part is lowered (scale 1:
            // as it stands), the limits kept in the same QP as the cones.
            self.split_motion(model, data);
            c.report.scale.fill(1.0);
            c.give_way(
                model,
                data,
                &self.parts,
                &self.effort,
                self.torque.as_mut_slice(),
            );
        }
        c.finish(model, data, &self.effort, self.torque.as_mut_slice());
        self.contact = Some(c);
    }

    /// The eigenvalues and condition numbers [`Hierarchy::control`] left for later, from
    /// the Grams it kept.
    pub fn spectra(&mut self) {
        let ws = &mut self.ws;
        for (l, report) in self.reports.iter_mut().enumerate() {
            if let Some(k) = ws.pending[l].take() {
                ws.eig.eigenvalues(&mut ws.saved[l], k);
                fill_spectrum(report, &ws.eig.values[..k], report.rows);
            }
        }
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

/// The levels and what solves them, for [`rest`] and the blends.
struct Solve<'a> {
    space: &'a mut dyn Reduced,
    model: &'a Model,
    data: &'a Data,
    tasks: &'a [TaskRows],
    reports: &'a mut [LevelReport],
    fade: Fade,
    /// The joint-limit level: it keeps the default fade ([`Solve::fade_of`]).
    limits: Option<usize>,
    gain: f64,
    /// The last level with rows.
    last: Option<usize>,
    /// The actuated velocities, when the residual null space is damped.
    damping: Option<&'a [f64]>,
    handover: &'a mut [handover::Handover],
}

impl Solve<'_> {
    /// Level l's fade: the behavior's, but the joint-limit level keeps the default band
    /// (their rows are only faded where they are dependent, so a wider band for the tasks
    /// never fades a limit into its hard stop).
    fn fade_of(&self, l: usize) -> Fade {
        if Some(l) == self.limits {
            Fade::default()
        } else {
            self.fade
        }
    }
}

/// Levels `from..` in turn (see [`level`]) and the residual damping: forces into their
/// columns of `ws.forces`, their reports, and the Grams whose eigenvalues are owed kept for
/// [`Hierarchy::spectra`]. The joint-limit level (or the first with rows fading in or out)
/// is solved row by row and blends the hierarchies below it ([`fading`]; `fading` is
/// `None` inside that blend), and a level
/// handing a faded direction over blends those below it ([`handover`]).
fn rest(
    ws: &mut Workspace,
    s: &mut Solve<'_>,
    mut fading: Option<&mut fading::Fading>,
    from: usize,
) {
    let tasks = s.tasks;
    for (l, task) in tasks.iter().enumerate().skip(from) {
        // The joint-limit level always row by row in the order of its keys (so that a row
        // engaging in full keeps its place), as does any level with a row fading.
        let ordered = task.fading() || (Some(l) == s.limits && task.rows > 1);
        if let (true, Some(f)) = (ordered, fading.as_deref_mut()) {
            f.blend(ws, s, l);
            return;
        }
        let fade = s.fade_of(l);
        let report = &mut s.reports[l];
        report.rows = task.rows;
        report.fading = 0;
        report.handing_over = 0;
        report.ties = 0;
        ws.pending[l] = None;
        if task.rows == 0 {
            col_mut(&mut ws.forces, l + 1, ws.r).fill(0.0);
            report.rank = 0;
            report.condition = 1.0;
            report.infeasible = false;
            continue;
        }
        let last = Some(l) == s.last;
        let solved = level(
            ws,
            &mut *s.space,
            s.model,
            s.data,
            task,
            report,
            fade,
            l + 1,
            last,
            s.damping,
        );
        match solved {
            Solved::Owed(k) => {
                // The Gram changes places with the saved one (both n × n): no copy.
                std::mem::swap(&mut ws.gram, &mut ws.saved[l]);
                ws.pending[l] = Some(k);
            }
            Solved::Done => {}
            Solved::Handover(kept) => {
                handover::blend(ws, s, fading, l, kept);
                return;
            }
        }
    }
    // The last level with rows is above: the damped velocity through what is left.
    if let Some(v_a) = s.damping {
        if s.last.is_none_or(|l| l < from) {
            residual(ws, s, v_a);
        }
    }
    damping_force(ws, s.damping, s.gain);
}

/// ws.damp ← C Cᵀ P v_a: the damped velocity through what the levels so far left (C = I
/// when none had rows).
fn residual(ws: &mut Workspace, s: &mut Solve<'_>, v_a: &[f64]) {
    let (r, rc) = (ws.r, ws.rc);
    s.space
        .project(s.model, s.data, v_a, &mut ws.nu.as_mut_slice()[..r]);
    if ws.fresh {
        ws.damp.as_mut_slice()[..r].copy_from_slice(&ws.nu.as_slice()[..r]);
        return;
    }
    transpose(&ws.c, r, rc, &mut ws.ct);
    times(1.0, &ws.ct, rc, &ws.nu.as_slice()[..r], &mut ws.q[..rc]);
    times(1.0, &ws.c, r, &ws.q[..rc], &mut ws.damp.as_mut_slice()[..r]);
}

/// S B and S (ẍ_ref − c) of levels `range` into `ws.cache`, as every hierarchy of a blend
/// takes them ([`level`] reads them from there while `ws.cached`).
fn cache_rows(ws: &mut Workspace, s: &mut Solve<'_>, range: std::ops::Range<usize>) {
    let r = ws.r;
    for l in range {
        let Cached { sb, se, first } = &mut ws.cache[l];
        let m = s.tasks[l].rows;
        if m > 0 {
            s.space.scaled_rows(
                s.model,
                s.data,
                &s.tasks[l],
                Scaled {
                    ct: None,
                    rc: r,
                    g_acc: &ws.zeros[..r],
                    bt: &mut ws.bt,
                    at: sb,
                    se,
                },
            );
            for (i, f) in first[..m].iter_mut().enumerate() {
                *f = col(sb, i, r).iter().take_while(|&&b| b == 0.0).count();
            }
        }
    }
}

/// A = S B C and S e of every row of `task` into `ws.at`, `ws.se` ([`Reduced::scaled_rows`];
/// Cᵀ in `ws.ct` unless `ws.fresh`, C's width `rc`).
fn scaled_rows(
    ws: &mut Workspace,
    space: &mut dyn Reduced,
    model: &Model,
    data: &Data,
    task: &TaskRows,
    rc: usize,
) {
    let r = ws.r;
    space.scaled_rows(
        model,
        data,
        task,
        Scaled {
            ct: (!ws.fresh).then_some(&ws.ct),
            rc,
            g_acc: &ws.g_acc.as_slice()[..r],
            bt: &mut ws.bt,
            at: &mut ws.at,
            se: &mut ws.se,
        },
    );
}

/// What [`level`] leaves to its caller.
enum Solved {
    /// Nothing.
    Done,
    /// The eigenvalues of its Gram (this size, in `ws.gram`), for the report.
    Owed(usize),
    /// This many directions with a weight (in `ws.v`, `ws.w`, `ws.sigma`; C not updated),
    /// some of them fading: [`handover::blend`] solves the levels below.
    Handover(usize),
}

/// The residual null space's damping force −d·ws.damp (no level above sees it) into the
/// last column of `ws.forces`.
fn damping_force(ws: &mut Workspace, damping: Option<&[f64]>, gain: f64) {
    let (r, d) = (ws.r, ws.forces.ncols() - 1);
    let g = col_mut(&mut ws.forces, d, r);
    if damping.is_some() {
        for (g, x) in g.iter_mut().zip(&ws.damp.as_slice()[..r]) {
            *g = -gain * x;
        }
    } else {
        g.fill(0.0);
    }
}

/// The weight of Eq. 23 for a row-scaled eigenvalue σ: 1 above `hi`, 0 below `lo`, a
/// smoothstep between.
fn weight(fade: Fade, s: f64) -> f64 {
    if s >= fade.hi {
        1.0
    } else if s <= fade.lo {
        0.0
    } else {
        let t = (s - fade.lo) / (fade.hi - fade.lo);
        t * t * (3.0 - 2.0 * t)
    }
}

/// One level of the recursion (Eq. 15, 16, 20–23, 19): its force g_k into column `out` of
/// `ws.forces`, added to `ws.g_acc`; C updated unless `last`. The last level instead leaves
/// in `ws.damp` the damped velocity's force through what no level controls,
/// C (I − V W Vᵀ) Cᵀ P v_a, when `damping` holds v_a (the actuated velocities).
/// Returns the size of the level's Gram (left in `ws.gram`) when its eigenvalues are still
/// owed to the report, i.e. when the fade did not act.
#[allow(clippy::too_many_arguments)]
fn level(
    ws: &mut Workspace,
    space: &mut dyn Reduced,
    model: &Model,
    data: &Data,
    task: &TaskRows,
    report: &mut LevelReport,
    fade: Fade,
    out: usize,
    last: bool,
    damping: Option<&[f64]>,
) -> Solved {
    let (m, r) = (task.rows, ws.r);
    let rc = if ws.fresh { r } else { ws.rc };
    // B_k's rows, the row scales s_i = 1 / ‖B_i‖ (S Λ⁻¹ S is unit-free: metres and radians
    // may share a level), S e with the higher levels' forces compensated, and A = S B C.
    if !ws.fresh {
        transpose(&ws.c, r, rc, &mut ws.ct);
    }
    if ws.cached {
        // Inside a blend (`fading`): S B and S (ẍ_ref − c) are the same in every hierarchy
        // it solves, kept from its first; only C and Σ g differ.
        let Cached { sb, se: se0, first } = &ws.cache[out - 1];
        for i in 0..m {
            let f = first[i].min(r);
            ws.se[i] = se0[i] - dot(&col(sb, i, r)[f..], &ws.g_acc.as_slice()[f..r]);
        }
        if ws.fresh {
            copy_block(sb, &mut ws.at, r, m);
        } else {
            // A = S B C for all rows at once: Aᵀ = Cᵀ (S B)ᵀ, column by column.
            let (ldc, lds, lda) = (ws.ct.nrows(), sb.nrows(), ws.at.nrows());
            let (ct, at) = (ws.ct.as_slice(), ws.at.as_mut_slice());
            gemm_into(
                1.0,
                ct,
                ldc,
                rc,
                r,
                sb.as_slice(),
                lds,
                &first[..m],
                at,
                lda,
            );
        }
    } else {
        scaled_rows(ws, space, model, data, task, rc);
    }
    // The spectrum of A Aᵀ (Eq. 22) from the smaller of A Aᵀ (m × m) and Aᵀ A (rc × rc);
    // the directions V in g are Aᵀ U Σ⁻¹ or the eigenvectors of Aᵀ A themselves. The last
    // level through Aᵀ A applies V to two vectors only: V stays implicit there.
    let left = m <= rc;
    let k = if left { m } else { rc };
    gram(ws, m, rc, left);
    // A level whose every eigenvalue is above the fade (the usual case: G − hi·I positive
    // definite) needs no eigenvectors: (A Aᵀ)⁻¹ or (Aᵀ A)⁻¹ by Cholesky, and C loses span
    // Aᵀ; its eigenvalues, for the report only, are left to [`Hierarchy::spectra`].
    // The shifted Gram's factor tells (G − hi·I positive definite), and G's own is the one
    // the solves use; the two are factored side by side.
    copy_block(&ws.gram, &mut ws.gram2, k, k);
    copy_block(&ws.gram, &mut ws.shifted, k, k);
    for a in 0..k {
        ws.shifted[(a, a)] -= fade.hi;
    }
    let full = crate::linalg::dense_decompose_pair(&mut ws.shifted, &mut ws.gram2, k) == [true; 2];
    // A last level of full column rank (Aᵀ A invertible) leaves nothing to damp.
    let damped = match damping {
        Some(v_a) if last && (left || !full) => {
            space.project(model, data, v_a, &mut ws.nu.as_mut_slice()[..r]);
            true
        }
        Some(_) if last => {
            ws.damp.as_mut_slice()[..r].fill(0.0);
            false
        }
        _ => false,
    };
    if damped {
        // q = Cᵀ P v_a, the damped velocity seen from what the levels above left.
        let (nu, q) = (&ws.nu.as_slice()[..r], &mut ws.q[..rc]);
        if ws.fresh {
            q.copy_from_slice(nu);
        } else {
            times(1.0, &ws.ct, rc, nu, q);
        }
    }
    let kept = if full {
        report.rank = k;
        report.infeasible = k < m;
        full_rank_force(ws, m, rc, left, damped);
        0
    } else {
        let kept = faded_force(ws, m, rc, left, last, damped, fade);
        let values = &ws.eig.values[..k];
        report.rank = values.iter().filter(|&&s| s >= fade.hi).count();
        report.infeasible = report.rank < m;
        fill_spectrum(report, values, m);
        kept
    };
    let g = col_mut(&mut ws.forces, out, r);
    times_c(ws.fresh, &ws.c, r, &ws.h[..rc], g);
    axpy(1.0, g, &mut ws.g_acc.as_mut_slice()[..r]);
    if last {
        if damped {
            times_c(
                ws.fresh,
                &ws.c,
                r,
                &ws.q[..rc],
                &mut ws.damp.as_mut_slice()[..r],
            );
        }
        return owed(full, k);
    }
    // A direction on its way out (0 < w < 1) is handed over to the levels below by a blend
    // of the hierarchies with and without it ([`handover`]); with every direction in full
    // or out, C ← C (I − V W Vᵀ) (Eq. 19): the directions taken in full leave C.
    if !full && ws.w[..kept].iter().any(|&w| w < 1.0) {
        return Solved::Handover(kept);
    }
    if ws.fresh {
        set_identity(&mut ws.c, r);
        ws.fresh = false;
    }
    ws.rc = if full && !left {
        0
    } else if full {
        shrink(&mut ws.c, r, rc, &mut ws.at, m, &mut ws.y)
    } else {
        shrink(&mut ws.c, r, rc, &mut ws.v, kept, &mut ws.y)
    };
    owed(full, k)
}

fn owed(full: bool, k: usize) -> Solved {
    if full {
        Solved::Owed(k)
    } else {
        Solved::Done
    }
}

/// The report's eigenvalues from the `values` of the smaller Gram (the m − k missing ones
/// are zero), ascending, and the condition number.
fn fill_spectrum(report: &mut LevelReport, values: &[f64], m: usize) {
    // The values sorted, then the zeros slid in after the non-positive ones: the order a
    // sort of all m would give.
    let (e, k) = (&mut report.eigenvalues[..m], values.len());
    e[..k].copy_from_slice(values);
    sort_ascending(&mut e[..k]);
    let np = e[..k].iter().take_while(|&&x| x <= 0.0).count();
    e.copy_within(np..k, m - k + np);
    e[np..m - k + np].fill(0.0);
    let (vmin, vmax) = (
        e.first().copied().unwrap_or(0.0),
        e.last().copied().unwrap_or(0.0),
    );
    report.condition = if vmin > 0.0 {
        vmax / vmin
    } else {
        f64::INFINITY
    };
}

/// h = (Aᵀ A)⁻¹ Aᵀ S e for a level with every direction in full (the Gram's factor in
/// `ws.gram2`), and q ← q − (Aᵀ A)⁺ Aᵀ A q when `damped` (through A Aᵀ only: with Aᵀ A
/// invertible q would end zero, and is not asked for).
fn full_rank_force(ws: &mut Workspace, m: usize, rc: usize, left: bool, damped: bool) {
    let h = &mut ws.h[..rc];
    if left {
        // h = Aᵀ (A Aᵀ)⁻¹ S e.
        let z = &mut ws.z[..m];
        z.copy_from_slice(&ws.se[..m]);
        crate::linalg::dense_solve(&ws.gram2, m, z);
        times_at(&ws.at, rc, z, h);
        if damped {
            for (i, zi) in z.iter_mut().enumerate() {
                *zi = dot(col(&ws.at, i, rc), &ws.q[..rc]);
            }
            crate::linalg::dense_solve(&ws.gram2, m, z);
            gemv_acc(-1.0, &ws.at, rc, z, &mut ws.q[..rc]);
        }
    } else {
        // A has full column rank: h = (Aᵀ A)⁻¹ Aᵀ S e, and nothing is left to damp.
        times_at(&ws.at, rc, &ws.se[..m], h);
        crate::linalg::dense_solve(&ws.gram2, rc, h);
    }
}

/// The level through its eigenvectors (Eq. 22–23): h = V (W / Λ) Vᵀ t with t = Aᵀ S e, and
/// q ← q − V W Vᵀ q when `damped`. Returns how many directions have w > 0; they are left in
/// `ws.v` (rc entries each) with their weights in `ws.w`, unless the level is the last
/// through Aᵀ A, where V stays implicit.
fn faded_force(
    ws: &mut Workspace,
    m: usize,
    rc: usize,
    left: bool,
    last: bool,
    damped: bool,
    fade: Fade,
) -> usize {
    let k = if left { m } else { rc };
    let implicit = last && !left;
    if implicit {
        ws.eig.decompose_values(&mut ws.gram, k);
    } else {
        ws.eig.decompose(&mut ws.gram, k);
    }
    let t = &mut ws.t[..rc];
    times_at(&ws.at, rc, &ws.se[..m], t);
    let h = &mut ws.h[..rc];
    if implicit {
        for j in 0..rc {
            ws.pairs[j] = [t[j], ws.q[j]];
        }
        ws.eig.to_eigenbasis(&mut ws.pairs, &mut ws.pairs_tmp);
        for a in 0..rc {
            let s = ws.eig.values[a];
            let w = weight(fade, s);
            let x = &mut ws.pairs[a];
            *x = if w > 0.0 {
                [x[0] * w / s, x[1] * w]
            } else {
                [0.0; 2]
            };
        }
        ws.eig.from_eigenbasis(&mut ws.pairs, &mut ws.pairs_tmp);
        for j in 0..rc {
            h[j] = ws.pairs[j][0];
            ws.q[j] -= ws.pairs[j][1];
        }
        return 0;
    }
    h.fill(0.0);
    let mut kept = 0;
    for a in 0..k {
        let s = ws.eig.values[a];
        let w = weight(fade, s);
        if w == 0.0 {
            continue;
        }
        let v = col_mut(&mut ws.v, kept, rc);
        let u = col(&ws.eig.vectors, a, k);
        if left {
            // v = Aᵀ u / √σ.
            v.fill(0.0);
            let inv = 1.0 / s.sqrt();
            for (i, &ui) in u.iter().enumerate() {
                axpy(ui * inv, col(&ws.at, i, rc), v);
            }
        } else {
            v.copy_from_slice(u);
        }
        let v = col(&ws.v, kept, rc);
        axpy(w / s * dot(v, t), v, h);
        if damped {
            let vq = w * dot(v, &ws.q[..rc]);
            axpy(-vq, v, &mut ws.q[..rc]);
        }
        ws.w[kept] = w;
        ws.sigma[kept] = s;
        kept += 1;
    }
    kept
}

/// The Gram of A into `ws.gram`: A Aᵀ (m × m) when `left`, else Aᵀ A (rc × rc); full.
fn gram(ws: &mut Workspace, m: usize, rc: usize, left: bool) {
    if left {
        for a in 0..m {
            for b in a..m {
                let g = dot(col(&ws.at, a, rc), col(&ws.at, b, rc));
                ws.gram[(a, b)] = g;
                ws.gram[(b, a)] = g;
            }
        }
        return;
    }
    // Aᵀ A is X Xᵀ for X the stored Aᵀ (rc × m): its lower triangle in register-blocked
    // products, four columns at a time; the upper triangle is mirrored.
    let (lda, ldg) = (ws.at.nrows(), ws.gram.nrows());
    syrk_lower(ws.at.as_slice(), lda, rc, m, ws.gram.as_mut_slice(), ldg);
    let g = ws.gram.as_mut_slice();
    for j in 0..rc {
        for i in j + 1..rc {
            g[i * ldg + j] = g[j * ldg + i];
        }
    }
}

/// C ← C H, H = H₀ ⋯ H_{k−1} the Householder reflectors of X = [x₀ … x_{k−1}] (rc × k,
/// destroyed): C H's first k columns are C times an orthonormal basis of span X, the others
/// C times its complement. The first k are dropped: C loses span X. Returns the number of
/// columns left (packed to the front).
fn shrink(
    c: &mut DMatrix<f64>,
    r: usize,
    rc: usize,
    x: &mut DMatrix<f64>,
    k: usize,
    y: &mut [f64],
) -> usize {
    let (ldx, ldc) = (x.nrows(), c.nrows());
    let y = &mut y[..r];
    for a in 0..k {
        let (done, rest) = x.as_mut_slice().split_at_mut((a + 1) * ldx);
        // H = I − 2h u uᵀ with u = x_a − α e₁ (on rows a..), h = 1 / ‖u‖², u not normalised.
        let u = &mut done[a * ldx + a..a * ldx + rc];
        let norm2 = dot(u, u);
        if norm2 <= f64::MIN_POSITIVE {
            continue; // x_a lies in the span of the previous ones
        }
        let (alpha, unorm2) = reflector(u[0], norm2);
        u[0] -= alpha;
        let h2 = 2.0 / unorm2;
        for xb in rest.chunks_exact_mut(ldx).take(k - a - 1) {
            let seg = &mut xb[a..rc];
            axpy(-h2 * dot(u, seg), u, seg);
        }
        // Columns a..rc of C ← C (I − 2h u uᵀ).
        gemv_into(-h2, &c.as_slice()[a * ldc..], ldc, r, u, y);
        ger_kernel(&mut c.as_mut_slice()[a * ldc..], ldc, y, u);
    }
    // Pack: each dropped column takes the last column still kept (only C Cᵀ counts, not
    // the order of C's columns), so a level moves as many columns as it drops.
    let dropped = |a: usize| a < k;
    let (mut a, mut len) = (0, rc);
    loop {
        while len > a && dropped(len - 1) {
            len -= 1;
        }
        while a < len && !dropped(a) {
            a += 1;
        }
        if a >= len {
            return len;
        }
        len -= 1;
        let (lo, hi) = c.as_mut_slice().split_at_mut(len * ldc);
        lo[a * ldc..a * ldc + r].copy_from_slice(&hi[..r]);
        a += 1;
    }
}

/// y ← Aᵀ x = Σ x_i (row i of A), A's rows the columns of `at` (rc entries).
fn times_at(at: &DMatrix<f64>, rc: usize, x: &[f64], y: &mut [f64]) {
    times(1.0, at, rc, x, y);
}

/// y ← C x (`fresh`: C = I).
fn times_c(fresh: bool, c: &DMatrix<f64>, r: usize, x: &[f64], y: &mut [f64]) {
    if fresh {
        y[..x.len()].copy_from_slice(x);
    } else {
        times(1.0, c, r, x, y);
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
