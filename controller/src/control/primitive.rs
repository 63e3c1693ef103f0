//! Behavioral primitives (Sec. 5): each maps the robot state to task coordinates x_k, their
//! Jacobian J_k, the drift J̇_k v and a reference ẍ_ref,k from the PD with velocity
//! saturation of Eq. 27–28 on the potential of Eq. 25–26.

use crate::model::{kinematics, spatial, Data, FrameId, Model};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Gains of the PD of Eq. 27–28.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    pub kp: f64,
    pub kv: f64,
    /// Saturation of the desired velocity ‖ẋ_des‖ (m/s or rad/s).
    pub v_max: f64,
}

/// What a primitive controls.
#[derive(Clone, Debug, PartialEq)]
pub enum PrimitiveKind {
    /// Joint-limit constraint (JLC): a row for each joint within `activation + buffer` of a
    /// limit, pushed back to `activation + buffer / 3` (never towards the limit: beyond that
    /// it only damps). The row is engaged in full within `activation` of the limit and fades
    /// out over the `buffer` beyond ([`TaskRows::activation`], a smoothstep of the
    /// distance), so that the torque is continuous as joints come and go. A joint moving
    /// towards its limit at speed v is engaged by the distance it has left after `lead`
    /// seconds, d − v·lead: a fast joint's row engages early (0: by position alone). The
    /// row's brake, u·kv·v at engagement u, changes that distance at v·(kv·lead·u − 1) (the
    /// levels below aside), so the engagement settles towards u = 1/(kv·lead) while the row
    /// brakes: its own braking never drops it to zero, as a lead by the stopping distance
    /// v²/(2a) did (docs/continuity.md, "Engaged by a lead").
    JointLimits {
        activation: f64,
        buffer: f64,
        lead: f64,
        /// Each row's ẍ_ref bounded at ±brake (rad/s² or m/s²; ∞: unbounded), so that a fast
        /// joint's brake, kv·v, ramps in no steeper than this allows. The behavior file checks
        /// that it still stops every joint from its velocity limit within the zone.
        brake: f64,
        /// Seconds a row's engagement takes at least to fall from 1 to 0 (0 or ∞: it follows the
        /// state). It rises as the state says; it falls no faster than this, so that a joint
        /// whose speed engaged it (the lead, the speed zone) and that brakes hard — a
        /// self-motion stopping in a few cycles — hands its motion back to the levels below
        /// over this time, not in those cycles (docs/continuity.md, "A bounded release").
        /// Counted in evaluations of [`Primitive::set_period`]'s period.
        release: f64,
    },
    /// Centre of gravity (Eq. 24): x-y only when `horizontal`, else 3-D.
    Cog { horizontal: bool },
    /// Position of a frame's origin.
    FramePosition { frame: FrameId },
    /// Orientation of a frame (rotation-vector error).
    FrameOrientation { frame: FrameId },
    /// All actuated joints towards a pose (the symmetry posture q_mid of Eq. 26 by default).
    Posture,
}

/// A ball around a frame (a shoulder) that bounds a frame-position goal: see
/// [`Primitive::reach`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    pub from: FrameId,
    /// m.
    pub radius: f64,
}

impl Reach {
    /// `goal` pulled into the ball around `centre`: the nearest point of it (a projection,
    /// 1-Lipschitz in both, so the reference stays a Lipschitz map of the state).
    fn clamp(&self, centre: Vector3<f64>, goal: Vector3<f64>) -> Vector3<f64> {
        let d = goal - centre;
        let norm = d.norm();
        if norm > self.radius {
            centre + d * (self.radius / norm)
        } else {
            goal
        }
    }
}

/// Where a primitive's goal comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum GoalSource {
    /// [`Primitive::goal`] as given.
    Given,
    /// Latched from the state at the first evaluation: hold where it is.
    Current,
    /// COG only: latched at the first evaluation as the mean x-y of these (support) frames;
    /// with contact cones, then the mean of their anchors while every sole is in contact
    /// (it follows soles that crept far enough to drag them: docs/contact.md, "Anchors").
    Between(Vec<FrameId>),
}

/// One primitive: kind, goal, gains, enable flag, and its JLC state.
#[derive(Clone, Debug)]
pub struct Primitive {
    pub name: String,
    pub kind: PrimitiveKind,
    pub gains: Gains,
    /// Saturation of ‖ẍ_ref‖ (m/s² or rad/s², ∞: none, the paper's Eq. 27–28 as they are):
    /// how hard the task may pull, so that a far goal starts as a bounded acceleration and
    /// the rest of the body (and the contacts) are not jolted by the first cycles of Eq. 28's
    /// kv·v_max. A Lipschitz map of the state: the torque stays continuous. Never applied to
    /// the joint-limit constraint.
    pub a_max: f64,
    /// Frame position only: the goal as the task sees it is kept within this ball of the
    /// frame's reach (not in the paper). A goal beyond it is pulled in along the line to
    /// it, so that the chain stops bent instead of straightening at speed into its limits.
    pub reach: Option<Reach>,
    pub enabled: bool,
    /// Goal: a point (3 or 2 values), a rotation matrix row-major (9), or joint positions (n_a).
    pub goal: Vec<f64>,
    /// Where the goal comes from: unless `Given`, from the state at the first evaluation
    /// (of each driver session: `latched` is cleared by the law's activation).
    pub goal_source: GoalSource,
    /// The goal has been taken from the state (for a source other than `Given`).
    pub latched: bool,
    /// JLC: each joint's engagement at the last evaluation, in (0, 1] for a joint with a row
    /// ([`Primitive::active`]), 0 without one; and how far it may fall per evaluation
    /// (`release` in evaluations of the period; ∞ until [`Primitive::set_period`], and with
    /// no `release`: the engagement follows the state).
    engaged: Vec<f64>,
    release_step: f64,
    /// A live change's jump in the reference, fading out ([`Primitive::carry_change`]).
    carry: Carry,
}

/// The jump a live change of a task's goal or gains makes in its ẍ_ref, carried and faded
/// out (a smoothstep over the blend window) in the reference itself: the hierarchy then
/// solves every cycle of the blend as usual, so the levels above the task and the joint
/// limits stay exact through it, which a torque offset (the blend of structural changes,
/// `live.rs`) does not guarantee.
#[derive(Clone, Debug)]
struct Carry {
    /// Goal and gains before the change, until the next evaluation measures the jump.
    goal: Vec<f64>,
    gains: Gains,
    /// A change waits to be measured, to fade out over `window` evaluations.
    pending: bool,
    window: usize,
    /// ẍ_ref before the change (what was still carried included) minus after, per row.
    offset: DVector<f64>,
    cycles: usize,
    left: usize,
}

impl Carry {
    /// How much of the offset this evaluation carries: 1 at the change, then a smoothstep
    /// down to 0 over the window.
    fn weight(&self) -> f64 {
        if self.left == 0 {
            return 0.0;
        }
        let t = 1.0 - self.left as f64 / self.cycles as f64;
        1.0 - t * t * (3.0 - 2.0 * t)
    }
}

/// The rows a primitive contributes this cycle, in joint space.
#[derive(Clone, Debug)]
pub struct TaskRows {
    pub rows: usize,
    /// J (rows × nv).
    pub jacobian: DMatrix<f64>,
    /// J̇ v.
    pub drift: DVector<f64>,
    pub xddot_ref: DVector<f64>,
    /// Goal minus x (the potential's gradient direction).
    pub error: DVector<f64>,
    /// How far each row is engaged, in (0, 1]: 1 for a task row, less for a joint limit
    /// fading in or out. The hierarchy weighs such a row by it, alone at its priority,
    /// after the rows engaged further; the rest is left to the levels below.
    pub activation: DVector<f64>,
    /// The order of a level's rows (descending): the activation while it is below 1, and
    /// beyond, how far the row is engaged past full (1 + its depth into the activation zone
    /// in buffers): a continuous function of the state, so that a row reaching full
    /// engagement keeps its place ([`fading`](super::hierarchy)). 1 for a task row.
    pub key: DVector<f64>,
    /// `Some(j)` for a row that is the unit row of actuated joint j (posture, joint limits):
    /// the reductions then skip the product with J.
    pub unit: Vec<Option<usize>>,
    /// Unit rows measured by their joint's own inertia with the other joints held
    /// (‖row‖² = 1 / A_jj) rather than with them free (Λ⁻¹_jj): see [`TaskRows::unit_norm2`].
    pub held: bool,
    /// 6 × nv scratch for frame Jacobians.
    scratch: DMatrix<f64>,
}

impl TaskRows {
    /// Row `r` ← the unit row of actuated joint `j` (velocity `base_v + j`). A row flagged
    /// `Some(j)` already holds it (every other writer clears the flag), so it is left alone.
    fn set_unit_row(&mut self, r: usize, base_v: usize, j: usize) {
        if self.unit[r] == Some(j) {
            return;
        }
        let ld = self.jacobian.nrows();
        for x in self.jacobian.as_mut_slice()[r..].iter_mut().step_by(ld) {
            *x = 0.0;
        }
        self.jacobian[(r, base_v + j)] = 1.0;
        self.unit[r] = Some(j);
    }

    /// Row `r` of the Jacobian into `out` (nv entries).
    pub(crate) fn row_into(&self, r: usize, out: &mut [f64]) {
        let ld = self.jacobian.nrows();
        for (o, col) in out
            .iter_mut()
            .zip(self.jacobian.as_slice().chunks_exact(ld))
        {
            *o = col[r];
        }
    }

    /// Some row is fading in or out (activation below 1).
    pub fn fading(&self) -> bool {
        self.activation.rows(0, self.rows).iter().any(|&u| u < 1.0)
    }

    /// Append row `i` of `src` (a level's rows, to be taken apart: [`TaskRows::activation`]).
    pub(crate) fn push_row(&mut self, src: &TaskRows, i: usize) {
        let r = self.rows;
        for c in 0..src.jacobian.ncols() {
            self.jacobian[(r, c)] = src.jacobian[(i, c)];
        }
        self.drift[r] = src.drift[i];
        self.xddot_ref[r] = src.xddot_ref[i];
        self.error[r] = src.error[i];
        self.activation[r] = src.activation[i];
        self.key[r] = src.key[i];
        self.unit[r] = src.unit[i];
        self.held = src.held;
        self.rows += 1;
    }

    pub fn new(capacity: usize, nv: usize) -> Self {
        Self {
            rows: 0,
            jacobian: DMatrix::zeros(capacity, nv),
            drift: DVector::zeros(capacity),
            xddot_ref: DVector::zeros(capacity),
            error: DVector::zeros(capacity),
            activation: DVector::from_element(capacity, 1.0),
            key: DVector::from_element(capacity, 1.0),
            unit: vec![None; capacity],
            held: false,
            scratch: DMatrix::zeros(6, nv),
        }
    }

    /// The squared norm a unit row of joint j (velocity `base_v + j`) is scaled by, given its
    /// row of Λ⁻¹ (`free`): 1 / A_jj when `held`. A joint beside a near-massless self-motion
    /// (a shoulder at gimbal lock: pitch and yaw turning together move only the short link
    /// between them) has a huge Λ⁻¹_jj, and scaled by it the row of the other joint looks
    /// nearly dependent on it (row-scaled eigenvalue ≈ the two inertias' ratio) and fades
    /// (Eq. 23), though both joints are held with finite torques. With the others held the
    /// scale is the joint's inertia alone, and a row fades only where it is truly dependent
    /// (a closed chain through the supports: Λ⁻¹ of the row left after the others → 0).
    pub(crate) fn unit_norm2(&self, data: &Data, base_v: usize, j: usize, free: f64) -> f64 {
        let a = data.mass_matrix[(base_v + j, base_v + j)];
        if self.held && a > 0.0 {
            free.min(1.0 / a)
        } else {
            free
        }
    }
}

impl Primitive {
    /// A primitive for `model`, enabled. `goal` as described on [`Primitive::goal`]
    /// (empty for the joint-limit constraint; empty for a posture means the mid-range pose).
    pub fn new(
        model: &Model,
        name: &str,
        kind: PrimitiveKind,
        gains: Gains,
        goal: Vec<f64>,
    ) -> Self {
        let goal = if kind == PrimitiveKind::Posture && goal.is_empty() {
            Self::mid_range(model)
        } else {
            goal
        };
        let goal_copy = goal.clone();
        let mut p = Primitive {
            name: name.to_string(),
            kind,
            gains,
            a_max: f64::INFINITY,
            reach: None,
            enabled: true,
            goal,
            goal_source: GoalSource::Given,
            latched: false,
            engaged: vec![0.0; model.joint_names.len()],
            release_step: f64::INFINITY,
            carry: Carry {
                goal: goal_copy,
                gains,
                pending: false,
                window: 0,
                offset: DVector::zeros(0),
                cycles: 0,
                left: 0,
            },
        };
        p.carry.offset = DVector::zeros(p.max_rows(model));
        p
    }

    /// Before a live change of the goal or the gains (not of the joint-limit constraint,
    /// whose rows come and go): the jump it makes in ẍ_ref, measured at the next
    /// evaluation, fades out over the `window` evaluations from it. Several changes before
    /// that evaluation make one jump; a change during a fade carries what was still carried
    /// along; a window of 0 (or a disabled primitive) drops any carry. No allocation.
    pub fn carry_change(&mut self, window: usize) {
        let held = self.latched || self.goal_source == GoalSource::Given;
        let limits = matches!(self.kind, PrimitiveKind::JointLimits { .. });
        if window == 0 || !held || !self.enabled || limits {
            self.carry.pending = false;
            self.carry.left = 0;
            return;
        }
        if !self.carry.pending {
            self.carry.goal.clear();
            self.carry.goal.extend_from_slice(&self.goal);
            self.carry.gains = self.gains;
            self.carry.pending = true;
        }
        self.carry.window = window;
    }

    /// Evaluated once every `period` seconds from now on: the joint limits' `release` is
    /// counted in those evaluations, from every row released (a new session, a new or
    /// re-enabled primitive).
    pub fn set_period(&mut self, period: f64) {
        self.release_step = match self.kind {
            PrimitiveKind::JointLimits { release, .. }
                if release > 0.0 && release.is_finite() && period > 0.0 =>
            {
                period / release
            }
            _ => f64::INFINITY,
        };
        self.engaged.fill(0.0);
    }

    /// JLC: joint j had a row at the last evaluation (engaged at least in part).
    pub fn active(&self, j: usize) -> bool {
        self.engaged.get(j).is_some_and(|&u| u > 0.0)
    }

    /// JLC: how many joints had a row at the last evaluation.
    pub fn active_rows(&self) -> usize {
        self.engaged.iter().filter(|&&u| u > 0.0).count()
    }

    /// A change's jump is still being carried.
    pub fn carrying(&self) -> bool {
        self.carry.pending || self.carry.left > 0
    }

    /// Length of the goal vector for `kind` on `model`.
    pub fn goal_len(kind: &PrimitiveKind, model: &Model) -> usize {
        match kind {
            PrimitiveKind::JointLimits { .. } => 0,
            PrimitiveKind::Cog { horizontal: true } => 2,
            PrimitiveKind::Cog { horizontal: false } | PrimitiveKind::FramePosition { .. } => 3,
            PrimitiveKind::FrameOrientation { .. } => 9,
            PrimitiveKind::Posture => model.joint_names.len(),
        }
    }

    /// Replace a state-dependent goal by its value now, once (no allocation: the goal has
    /// its length).
    fn latch_goal(&mut self, model: &Model, data: &Data, q: &[f64]) {
        if self.latched {
            return;
        }
        let base_q = model.nq - model.joint_names.len();
        match (&self.goal_source, &self.kind) {
            (GoalSource::Given, _) => return,
            (GoalSource::Between(frames), _) => {
                let w = 1.0 / frames.len().max(1) as f64;
                for k in 0..self.goal.len().min(3) {
                    self.goal[k] = frames
                        .iter()
                        .map(|&f| kinematics::frame_placement(model, data, f).trans[k] * w)
                        .sum();
                }
            }
            (GoalSource::Current, PrimitiveKind::Cog { .. }) => {
                let n = self.goal.len();
                self.goal.copy_from_slice(&data.com.as_slice()[..n]);
            }
            (GoalSource::Current, PrimitiveKind::FramePosition { frame }) => {
                let x = kinematics::frame_placement(model, data, *frame);
                self.goal.copy_from_slice(x.trans.as_slice());
            }
            (GoalSource::Current, PrimitiveKind::FrameOrientation { frame }) => {
                let x = kinematics::frame_placement(model, data, *frame);
                for r in 0..3 {
                    for c in 0..3 {
                        self.goal[3 * r + c] = x.rot[(r, c)];
                    }
                }
            }
            (GoalSource::Current, PrimitiveKind::Posture) => {
                self.goal.copy_from_slice(&q[base_q..]);
            }
            (GoalSource::Current, PrimitiveKind::JointLimits { .. }) => {}
        }
        self.latched = true;
    }

    /// A latched goal between `frames` moved to `centre` (their anchors' mean); other goals
    /// untouched.
    pub fn follow(&mut self, frames: &[FrameId], centre: &Vector3<f64>) {
        if let GoalSource::Between(between) = &self.goal_source {
            if self.latched && between.as_slice() == frames {
                let n = self.goal.len().min(3);
                self.goal[..n].copy_from_slice(&centre.as_slice()[..n]);
            }
        }
    }

    /// Most rows the primitive can produce.
    pub fn max_rows(&self, model: &Model) -> usize {
        match self.kind {
            PrimitiveKind::JointLimits { .. } | PrimitiveKind::Posture => model.joint_names.len(),
            PrimitiveKind::Cog { horizontal: true } => 2,
            _ => 3,
        }
    }

    /// Mid-range of every actuated joint (0 for unbounded ones): the symmetry posture.
    pub fn mid_range(model: &Model) -> Vec<f64> {
        model
            .limits
            .iter()
            .map(|l| {
                if l.lower.is_finite() && l.upper.is_finite() {
                    0.5 * (l.lower + l.upper)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Append this cycle's rows to `out` (from its current `out.rows`), with a live change's
    /// carried jump ([`Primitive::carry_change`]; the law evaluates each primitive once a
    /// cycle). Needs the model terms of
    /// [`compute_all_terms`](crate::model::dynamics::compute_all_terms) in `data`.
    pub fn evaluate(
        &mut self,
        model: &Model,
        data: &Data,
        q: &[f64],
        v: &[f64],
        out: &mut TaskRows,
    ) {
        self.latch_goal(model, data, q);
        let r0 = out.rows;
        if self.carry.pending {
            // ẍ_ref as it was (the goal and gains before, plus what was still carried) ...
            std::mem::swap(&mut self.goal, &mut self.carry.goal);
            std::mem::swap(&mut self.gains, &mut self.carry.gains);
            self.rows(model, data, q, v, out);
            std::mem::swap(&mut self.goal, &mut self.carry.goal);
            std::mem::swap(&mut self.gains, &mut self.carry.gains);
            let w = self.carry.weight();
            let n = out.rows - r0;
            for k in 0..n {
                self.carry.offset[k] = out.xddot_ref[r0 + k] + w * self.carry.offset[k];
            }
            // ... minus as it is now.
            out.rows = r0;
            self.rows(model, data, q, v, out);
            for k in 0..n {
                self.carry.offset[k] -= out.xddot_ref[r0 + k];
            }
            self.carry.pending = false;
            self.carry.cycles = self.carry.window;
            self.carry.left = self.carry.window;
        } else {
            self.rows(model, data, q, v, out);
        }
        if self.carry.left > 0 {
            let w = self.carry.weight();
            for k in r0..out.rows {
                out.xddot_ref[k] += w * self.carry.offset[k - r0];
            }
            self.carry.left -= 1;
        }
    }

    /// The rows of Eq. 27–28 (the joint limits' own) for the goal and gains as they are.
    fn rows(&mut self, model: &Model, data: &Data, q: &[f64], v: &[f64], out: &mut TaskRows) {
        let r0 = out.rows;
        let base_q = model.nq - model.joint_names.len();
        let base_v = model.base_nv();
        match self.kind {
            PrimitiveKind::JointLimits {
                activation,
                buffer,
                lead,
                ..
            } => {
                out.held = true;
                for (j, l) in model.limits.iter().enumerate() {
                    let x = q[base_q + j];
                    // Distance to the nearer limit, the goal on that side and the
                    // direction towards it. The goal a third into the buffer; beyond it
                    // the row only damps (the error is never towards the limit).
                    let reach = activation + buffer / 3.0;
                    let (d, err, towards) = if x - l.lower <= l.upper - x {
                        (x - l.lower, (l.lower + reach - x).max(0.0), -1.0)
                    } else {
                        (l.upper - x, (l.upper - reach - x).min(0.0), 1.0)
                    };
                    // Also engaged by speed, from SPEED_FROM to SPEED_FULL of the joint's
                    // velocity limit (a self-motion near a singularity can spin a joint
                    // faster than any limit row at its position would catch).
                    let speed = if l.velocity.is_finite() && l.velocity > 0.0 {
                        let w = v[base_v + j].abs() / l.velocity;
                        let b = SPEED_FULL - SPEED_FROM;
                        engagement(SPEED_FULL - w, 0.0, b)
                    } else {
                        0.0
                    };
                    // The distance left after `lead` seconds, when moving towards the limit.
                    let closing = (towards * v[base_v + j]).max(0.0);
                    let left = d - closing * lead;
                    // Falling no faster than `release` allows.
                    let key = engagement(left, activation, buffer)
                        .max(speed)
                        .max(self.engaged[j] - self.release_step);
                    let u = key.min(1.0);
                    let bounded = l.lower.is_finite() && l.upper.is_finite();
                    self.engaged[j] = if bounded { u } else { 0.0 };
                    if !self.active(j) {
                        continue;
                    }
                    let r = out.rows;
                    out.set_unit_row(r, base_v, j);
                    out.drift[r] = 0.0;
                    out.error[r] = err;
                    out.xddot_ref[r] = v[base_v + j];
                    out.activation[r] = u;
                    out.key[r] = key;
                    out.rows += 1;
                }
            }
            PrimitiveKind::Posture => {
                for j in 0..model.joint_names.len() {
                    let r = out.rows;
                    out.set_unit_row(r, base_v, j);
                    out.drift[r] = 0.0;
                    out.error[r] = self.goal[j] - q[base_q + j];
                    out.xddot_ref[r] = v[base_v + j];
                    out.rows += 1;
                }
            }
            PrimitiveKind::Cog { horizontal } => {
                let n = if horizontal { 2 } else { 3 };
                for k in 0..n {
                    let r = out.rows;
                    for c in 0..model.nv {
                        out.jacobian[(r, c)] = data.com_jacobian[(k, c)];
                    }
                    out.unit[r] = None;
                    out.drift[r] = data.com_drift[k];
                    out.error[r] = self.goal[k] - data.com[k];
                    out.xddot_ref[r] = data.com_velocity[k];
                    out.rows += 1;
                }
            }
            PrimitiveKind::FramePosition { frame } | PrimitiveKind::FrameOrientation { frame } => {
                let angular = matches!(self.kind, PrimitiveKind::FrameOrientation { .. });
                let nv = model.nv;
                kinematics::frame_jacobian(
                    model,
                    data,
                    frame,
                    out.scratch.view_mut((0, 0), (6, nv)),
                );
                let x = kinematics::frame_placement(model, data, frame);
                let vel = kinematics::frame_velocity(model, data, frame);
                let drift = kinematics::frame_drift(model, data, frame);
                let err = if angular {
                    let goal = Matrix3::from_row_slice(&self.goal[..9]);
                    // ω-direction error: log(R_goal Rᵀ) in world axes (finite at the goal).
                    spatial::log3(&(goal * x.rot.transpose()))
                } else {
                    let goal = Vector3::new(self.goal[0], self.goal[1], self.goal[2]);
                    let goal = match &self.reach {
                        Some(reach) => {
                            let centre = kinematics::frame_placement(model, data, reach.from);
                            reach.clamp(centre.trans, goal)
                        }
                        None => goal,
                    };
                    goal - x.trans
                };
                let (off, d, s) = if angular {
                    (3, drift.ang, vel.ang)
                } else {
                    (0, drift.lin, vel.lin)
                };
                for k in 0..3 {
                    let r = out.rows;
                    for c in 0..nv {
                        out.jacobian[(r, c)] = out.scratch[(off + k, c)];
                    }
                    out.unit[r] = None;
                    out.drift[r] = d[k];
                    out.error[r] = err[k];
                    out.xddot_ref[r] = s[k];
                    out.rows += 1;
                }
            }
        }
        if !matches!(self.kind, PrimitiveKind::JointLimits { .. }) {
            out.activation.rows_mut(r0, out.rows - r0).fill(1.0);
        }
        // Until here xddot_ref held ẋ; now Eq. 27–28 on the primitive's rows as one vector.
        let g = self.gains;
        let n = out.rows - r0;
        let ratio = g.kp / g.kv;
        let norm = (0..n)
            .map(|k| (ratio * out.error[r0 + k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let nu = if norm > g.v_max { g.v_max / norm } else { 1.0 };
        for k in r0..out.rows {
            let xdot = out.xddot_ref[k];
            out.xddot_ref[k] = -g.kv * (xdot - nu * ratio * out.error[k]);
        }
        if let PrimitiveKind::JointLimits { brake, .. } = self.kind {
            for x in out.xddot_ref.rows_mut(r0, n).iter_mut() {
                *x = x.clamp(-brake, brake);
            }
        }
        if self.a_max.is_finite() && !matches!(self.kind, PrimitiveKind::JointLimits { .. }) {
            let mut refs = out.xddot_ref.rows_mut(r0, n);
            let norm = refs.norm();
            if norm > self.a_max {
                refs *= self.a_max / norm;
            }
        }
    }
}

/// A joint's limit row also engages by its speed, between these fractions of its velocity
/// limit.
const SPEED_FROM: f64 = 0.6;
const SPEED_FULL: f64 = 0.8;

/// A joint limit's engagement at distance `d` from the limit as its ordering key
/// ([`TaskRows::key`]): 0 from `activation + buffer` on, a smoothstep up to 1 at
/// `activation` (continuous with its derivative), and beyond 1 + the depth into the
/// activation zone in buffers (a zero buffer: a step to 1, then the depth in radians).
/// The activation is its minimum with 1.
fn engagement(d: f64, activation: f64, buffer: f64) -> f64 {
    if d <= activation {
        1.0 + (activation - d) / if buffer > 0.0 { buffer } else { 1.0 }
    } else if d >= activation + buffer {
        0.0
    } else {
        let t = (activation + buffer - d) / buffer;
        t * t * (3.0 - 2.0 * t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{builtin, configuration, dynamics, BaseKind};

    /// The paper files' hand gains.
    const HAND: Gains = Gains {
        kp: 100.0,
        kv: 20.0,
        v_max: 0.3,
    };

    /// `a_max` scales ẍ_ref down to its bound along the same direction, and leaves it alone
    /// below the bound; a far goal's Eq. 28 reference (kv·v_max = 6 m/s² here) is the case.
    #[test]
    fn a_max_bounds_the_reference_along_its_direction() {
        let model = builtin::humanoid(BaseKind::Floating);
        let mut data = Data::new(&model);
        let q = configuration::neutral(&model);
        let v = vec![0.0; model.nv];
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let frame = model.frame_id("r_palm").expect("built-in frame");
        let gains = HAND;
        let mut rows = TaskRows::new(3, model.nv);
        let kind = PrimitiveKind::FramePosition { frame };
        let mut hand = Primitive::new(&model, "hand", kind, gains, vec![1.0, -1.0, 2.0]);
        hand.evaluate(&model, &data, &q, &v, &mut rows);
        let free = rows.xddot_ref.rows(0, 3).into_owned();
        assert!((free.norm() - 6.0).abs() < 1e-9, "{free}");
        for (a_max, expect) in [(1.0, 1.0), (10.0, 6.0)] {
            hand.a_max = a_max;
            rows.rows = 0;
            hand.evaluate(&model, &data, &q, &v, &mut rows);
            let bounded = rows.xddot_ref.rows(0, 3);
            assert!((bounded.norm() - expect).abs() < 1e-9, "{bounded}");
            assert!((bounded.dot(&free) / (bounded.norm() * free.norm()) - 1.0).abs() < 1e-12);
        }
    }

    /// An orientation held within 1e-8 rad of its goal has a finite error of that size:
    /// nalgebra's `scaled_axis` read acos((tr − 1)/2) of a product whose trace rounds above
    /// 3 there and gave NaN for about a quarter of random orientations (a NaN torque: the
    /// law's error, the output SAFE).
    #[test]
    fn an_orientation_at_its_goal_has_a_finite_error() {
        let model = builtin::humanoid(BaseKind::Floating);
        let mut data = Data::new(&model);
        let v = vec![0.0; model.nv];
        let frame = model.frame_id("r_palm").expect("built-in frame");
        let gains = HAND;
        let mut rows = TaskRows::new(3, model.nv);
        let mut seed = 7u64;
        for _ in 0..200 {
            let q = configuration::random_configuration(&model, || {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 11) as f64 / (1u64 << 53) as f64
            });
            dynamics::compute_all_terms(&model, &mut data, &q, &v);
            let r = kinematics::frame_placement(&model, &data, frame).rot;
            let tilt = crate::model::spatial::axis_angle(&Vector3::new(0.6, 0.0, 0.8), 1e-8);
            let goal = tilt * r;
            let mut hand = Primitive::new(
                &model,
                "hand",
                PrimitiveKind::FrameOrientation { frame },
                gains,
                goal.transpose().as_slice().to_vec(),
            );
            rows.rows = 0;
            hand.evaluate(&model, &data, &q, &v, &mut rows);
            let err = rows.error.rows(0, 3);
            assert!((err.norm() - 1e-8).abs() < 1e-12, "{err}");
        }
    }

    /// The paper files' joint-limit primitive (activation 0.12, buffer 0.2, kp 400, kv 40)
    /// with `lead`, `brake` and `release`.
    fn paper_limits(model: &Model, lead: f64, brake: f64, release: f64) -> Primitive {
        let gains = Gains {
            kp: 400.0,
            kv: 40.0,
            v_max: 1.0,
        };
        let kind = PrimitiveKind::JointLimits {
            activation: 0.12,
            buffer: 0.2,
            lead,
            brake,
            release,
        };
        Primitive::new(model, "jlc", kind, gains, vec![])
    }

    /// The humanoid at its neutral pose (every joint out of its position zone), a workspace,
    /// the right shoulder's yaw, its velocity limit and rows to fill.
    fn neutral_shoulder_yaw() -> (Model, Data, Vec<f64>, usize, f64, TaskRows) {
        let model = builtin::humanoid(BaseKind::Floating);
        let data = Data::new(&model);
        let q = configuration::neutral(&model);
        let j = model.joint_index("r_shoulder_yaw").expect("built-in joint");
        let vmax = model.limits[j].velocity;
        let rows = TaskRows::new(model.joint_names.len(), model.nv);
        (model, data, q, j, vmax, rows)
    }

    /// [`paper_limits`] with `lead` and `brake`, evaluated at q with joint j moving at
    /// `speed`: its row for j, if any.
    fn limit_row(
        model: &Model,
        data: &mut Data,
        q: &[f64],
        j: usize,
        speed: f64,
        (lead, brake): (f64, f64),
        rows: &mut TaskRows,
    ) -> Option<usize> {
        let mut jlc = paper_limits(model, lead, brake, 0.0);
        let mut v = vec![0.0; model.nv];
        v[model.base_nv() + j] = speed;
        dynamics::compute_all_terms(model, data, q, &v);
        rows.rows = 0;
        jlc.evaluate(model, data, q, &v, rows);
        (0..rows.rows).find(|&r| rows.unit[r] == Some(j))
    }

    /// A joint far from its limits gets a limit row by its speed alone: none below 0.6 of
    /// its velocity limit, half engaged at 0.7, fully from 0.8, the row braking it (ẍ_ref
    /// against q̇), no harder than `brake`; the neutral pose keeps every joint out of the
    /// position zones here.
    #[test]
    fn a_fast_joint_engages_its_limit_row() {
        let (model, mut data, q, j, vmax, mut rows) = neutral_shoulder_yaw();
        for (fraction, expect) in [
            (0.0, None),
            (0.55, None),
            (0.7, Some(0.5)),
            (0.9, Some(1.0)),
        ] {
            let row = limit_row(
                &model,
                &mut data,
                &q,
                j,
                fraction * vmax,
                (0.0, f64::INFINITY),
                &mut rows,
            );
            match expect {
                None => assert!(row.is_none(), "at {fraction}: a row"),
                Some(u) => {
                    let r = row.unwrap_or_else(|| panic!("at {fraction}: no row"));
                    assert!(
                        (rows.activation[r] - u).abs() < 1e-12,
                        "{}",
                        rows.activation[r]
                    );
                    assert!(
                        rows.xddot_ref[r] < 0.0,
                        "not braking: {}",
                        rows.xddot_ref[r]
                    );
                }
            }
        }
        // `brake` bounds the row's ẍ_ref (here −kv·q̇ = −256 rad/s²) at ±brake, and leaves
        // a reference below the bound alone.
        let speed = 0.8 * vmax;
        for (brake, want) in [(70.0, -70.0), (300.0, -40.0 * speed)] {
            let r = limit_row(&model, &mut data, &q, j, speed, (0.0, brake), &mut rows)
                .expect("engaged by speed");
            let got = rows.xddot_ref[r];
            assert!(
                (got - want).abs() < 1e-9,
                "brake {brake}: {got}, not {want}"
            );
        }
    }

    /// `release`: a row engaged by speed rises with it at once and falls no faster than 1 per
    /// `release` seconds of evaluations: a joint braking from 0.8 of its velocity limit to 0.4
    /// in 5 ms (the state's own engagement 1 → 0 in 3 cycles) keeps its row for 0.1 s, losing
    /// 0.01 a cycle; the same primitive without a period follows the state.
    #[test]
    fn a_row_is_released_no_faster_than_its_release() {
        let (model, mut data, q, j, vmax, mut rows) = neutral_shoulder_yaw();
        let mut free = paper_limits(&model, 0.0, f64::INFINITY, 0.1);
        let mut held = paper_limits(&model, 0.0, f64::INFINITY, 0.1);
        held.set_period(1e-3);
        let mut v = vec![0.0; model.nv];
        let mut engaged = |p: &mut Primitive, speed: f64| {
            v[model.base_nv() + j] = speed;
            dynamics::compute_all_terms(&model, &mut data, &q, &v);
            rows.rows = 0;
            p.evaluate(&model, &data, &q, &v, &mut rows);
            (0..rows.rows)
                .find(|&r| rows.unit[r] == Some(j))
                .map_or(0.0, |r| rows.activation[r])
        };
        // Rising: the same as the state's.
        for fraction in [0.5, 0.65, 0.7, 0.75, 0.9] {
            let (a, b) = (
                engaged(&mut free, fraction * vmax),
                engaged(&mut held, fraction * vmax),
            );
            assert_eq!(a.to_bits(), b.to_bits(), "at {fraction}: {a} and {b}");
        }
        // Falling: 0.8 → 0.4 of the limit over 5 cycles, then to rest.
        let mut last = 1.0;
        for k in 1..=120 {
            let fraction = (0.8 - 0.08 * k as f64).max(0.0);
            let state = engaged(&mut free, fraction * vmax);
            let u = engaged(&mut held, fraction * vmax);
            let want = (1.0 - 0.01 * k as f64).max(0.0);
            assert!((u - want).abs() < 1e-9, "cycle {k}: {u}, not {want}");
            assert!(state <= u, "cycle {k}: below the state's {state}");
            assert!(last - u <= 0.01 + 1e-12, "cycle {k}: fell {}", last - u);
            last = u;
        }
        assert_eq!(last, 0.0);
        // A new period starts released.
        engaged(&mut held, 0.9 * vmax);
        held.set_period(1e-3);
        assert_eq!(engaged(&mut held, 0.0), 0.0);
    }

    /// `lead`: a joint moving towards its limit is engaged by the distance it has left after
    /// `lead` seconds, d − v·lead; moving away, or with no lead, by its position alone.
    /// Here 0.45 rad from the upper limit, outside the
    /// zone and buffer (0.32 rad), at speeds well below the speed engagement.
    #[test]
    fn a_joint_closing_on_its_limit_engages_by_its_lead() {
        let model = builtin::humanoid(BaseKind::Floating);
        let mut data = Data::new(&model);
        let mut q = configuration::neutral(&model);
        let j = model.joint_index("r_elbow").expect("built-in joint");
        let (l, at) = (model.limits[j], model.nq - model.joint_names.len() + j);
        q[at] = l.upper - 0.45;
        let (activation, buffer) = (0.12, 0.2);
        let mut rows = TaskRows::new(model.joint_names.len(), model.nv);
        for (lead, speed, left) in [
            (0.06, 2.0_f64, None),
            (0.06, 3.0, Some(0.45 - 3.0 * 0.06)),
            (0.06, -3.0, None),
            (0.0, 3.0, None),
        ] {
            assert!(speed.abs() < SPEED_FROM * l.velocity, "engaged by speed");
            let row = limit_row(
                &model,
                &mut data,
                &q,
                j,
                speed,
                (lead, f64::INFINITY),
                &mut rows,
            );
            match left {
                None => assert!(row.is_none(), "lead {lead}, speed {speed}: a row"),
                Some(d) => {
                    let r = row.unwrap_or_else(|| panic!("lead {lead}, speed {speed}: no row"));
                    let t: f64 = (activation + buffer - d) / buffer;
                    let want = t * t * (3.0 - 2.0 * t);
                    assert!(
                        (rows.activation[r] - want).abs() < 1e-12,
                        "{}",
                        rows.activation[r]
                    );
                }
            }
        }
    }

    /// `reach`: a goal beyond the ball around `from` is replaced by the ball's nearest point
    /// (the error points there, at the ball's radius from the centre); a goal inside is left
    /// as it is. The map is 1-Lipschitz: goals 1 mm apart stay within 1 mm.
    #[test]
    fn reach_pulls_a_far_goal_onto_the_ball() {
        let model = builtin::humanoid(BaseKind::Floating);
        let mut data = Data::new(&model);
        let q = configuration::neutral(&model);
        let v = vec![0.0; model.nv];
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        let (palm, chest) = (
            model.frame_id("r_palm").expect("built-in frame"),
            model.frame_id("chest").expect("built-in frame"),
        );
        let centre = kinematics::frame_placement(&model, &data, chest).trans;
        let x = kinematics::frame_placement(&model, &data, palm).trans;
        let gains = Gains {
            kp: 100.0,
            kv: 20.0,
            v_max: 0.3,
        };
        let mut rows = TaskRows::new(3, model.nv);
        let kind = PrimitiveKind::FramePosition { frame: palm };
        let mut hand = Primitive::new(&model, "hand", kind, gains, vec![]);
        hand.reach = Some(Reach {
            from: chest,
            radius: 0.7,
        });
        let far = centre + Vector3::new(1.5, -0.5, 0.3);
        let near = centre + Vector3::new(0.2, -0.3, -0.1);
        for (goal, expect) in [
            (far, centre + (far - centre).normalize() * 0.7),
            (near, near),
        ] {
            hand.goal = goal.as_slice().to_vec();
            rows.rows = 0;
            hand.evaluate(&model, &data, &q, &v, &mut rows);
            let error = Vector3::new(rows.error[0], rows.error[1], rows.error[2]);
            assert!((x + error - expect).norm() < 1e-12, "{error} {expect}");
        }
        let r = Reach {
            from: chest,
            radius: 0.7,
        };
        let mut rng = crate::linalg::SplitMix64::new(7);
        for _ in 0..1000 {
            let a = Vector3::from_fn(|_, _| 2.0 * rng.uniform() - 1.0);
            let b = a + Vector3::from_fn(|_, _| 1e-3 * (2.0 * rng.uniform() - 1.0));
            let (ca, cb) = (r.clamp(Vector3::zeros(), a), r.clamp(Vector3::zeros(), b));
            assert!((ca - cb).norm() <= (a - b).norm() * (1.0 + 1e-12));
            assert!(ca.norm() <= 0.7 + 1e-12);
        }
    }
}
