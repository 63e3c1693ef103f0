//! Joint hard stops (the URDF position limits as physical end stops) and torque limits
//! (the URDF efforts), each counted per joint.
//!
//! A stop is an inelastic impact. After a substep's velocity update, every joint whose
//! next position would cross its limit gets a stop impulse, a torque impulse between its
//! two links acting through the support-consistent inverse inertia G (see the
//! `response` module): momentum is conserved and the supports are untouched.
//! The impulses p of the active stops solve E G Eᵀ p = v_land − E v, where v_land lands
//! each joint exactly on its limit. A stop can only push: an active set drops any stop
//! that would pull and adds any joint the other impulses drive into its own stop.
//! The joint then rests on the limit with zero velocity into it. Every cycle in which a
//! stop acted is counted, with the overshoot the joint would have had without it.
//!
//! On the floor the stops are rows of the floor's contact problem instead
//! ([`JointLimits::stops`], [`JointLimits::record_stops`]): the same inelastic landing on
//! the limit, solved together with the soles' contact.

use crate::floor::Stop;
use crate::response::{Dynamics, ImpulseResponse};
use controller::model::Model;
use nalgebra::DMatrix;

/// Per-joint counters, in the model's joint order (`model.joint_names`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointCounters {
    /// Cycles in which the joint met its hard stop (in at least one substep).
    pub hard_stop_cycles: Vec<u64>,
    /// Largest overshoot beyond the limit that a stop prevented, rad (m).
    pub max_overshoot: Vec<f64>,
    /// Cycles in which the joint's torque command was clipped to its effort limit.
    pub torque_clip_cycles: Vec<u64>,
}

impl JointCounters {
    fn new(na: usize) -> Self {
        Self {
            hard_stop_cycles: vec![0; na],
            max_overshoot: vec![0.0; na],
            torque_clip_cycles: vec![0; na],
        }
    }

    /// Cycles summed over joints with a hard-stop contact (0 when the controller kept
    /// every joint off its stops).
    pub fn total_hard_stops(&self) -> u64 {
        self.hard_stop_cycles.iter().sum()
    }

    /// Cycles summed over joints with a clipped torque.
    pub fn total_torque_clips(&self) -> u64 {
        self.torque_clip_cycles.iter().sum()
    }
}

/// Which side of its range a stop holds a joint on.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Side {
    Lower,
    Upper,
}

/// The stops and effort limits of the actuated joints, the preallocated workspace of
/// the stop impulse, and this cycle's tentative events (committed to the counters only
/// when the whole step succeeds).
#[derive(Clone, Debug)]
pub(crate) struct JointLimits {
    /// First joint index in q and in v.
    q0: usize,
    v0: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Effort limits (infinite where the URDF gives none); `None`: clipping off.
    effort: Option<Vec<f64>>,
    // Impulse workspace.
    /// E G Eᵀ of the active set, then its factor.
    schur: DMatrix<f64>,
    impulse: Vec<f64>,
    /// Active stops: joint and side, in order of activation.
    active: Vec<(usize, Side)>,
    v_free: Vec<f64>,
    /// Overshoot each joint would have had when its stop was activated.
    pending: Vec<f64>,
    // Tentative events of this cycle.
    stopped: Vec<bool>,
    overshoot: Vec<f64>,
    clipped: Vec<bool>,
    counters: JointCounters,
    /// Each joint's stop impulse of the last substep on the floor (its warm start).
    warm: Vec<f64>,
}

/// Joints nearer than this to a stop (after the substep's free motion) join the floor's
/// problem, rad or m.
const STOP_REACH: f64 = 0.05;

impl JointLimits {
    /// Limits of `model`'s joints.
    pub(crate) fn new(model: &Model, torque_limits: bool) -> Self {
        let na = model.joint_names.len();
        let nv = model.nv;
        let effort = torque_limits.then(|| {
            model
                .limits
                .iter()
                .map(|l| {
                    if l.effort > 0.0 {
                        l.effort
                    } else {
                        f64::INFINITY
                    }
                })
                .collect()
        });
        Self {
            q0: model.nq - na,
            v0: nv - na,
            lower: model.limits.iter().map(|l| l.lower).collect(),
            upper: model.limits.iter().map(|l| l.upper).collect(),
            effort,
            schur: DMatrix::zeros(na, na),
            impulse: vec![0.0; na],
            active: Vec::with_capacity(na),
            v_free: vec![0.0; nv],
            pending: vec![0.0; na],
            stopped: vec![false; na],
            overshoot: vec![0.0; na],
            clipped: vec![false; na],
            counters: JointCounters::new(na),
            warm: vec![0.0; na],
        }
    }

    pub(crate) fn counters(&self) -> &JointCounters {
        &self.counters
    }

    /// Index of the first joint of q outside its limits, if any.
    pub(crate) fn first_outside(&self, q: &[f64]) -> Option<usize> {
        (0..self.lower.len()).find(|&j| !(self.lower[j]..=self.upper[j]).contains(&q[self.q0 + j]))
    }

    /// Start a cycle: forget the tentative events of a failed one.
    pub(crate) fn begin(&mut self) {
        self.stopped.fill(false);
        self.overshoot.fill(0.0);
        self.clipped.fill(false);
    }

    /// Clip the actuated torques in place to the effort limits (if enabled).
    pub(crate) fn clip(&mut self, tau: &mut [f64]) {
        let Some(effort) = &self.effort else {
            return;
        };
        for ((t, &e), c) in tau.iter_mut().zip(effort).zip(&mut self.clipped) {
            if t.abs() > e {
                *t = t.clamp(-e, e);
                *c = true;
            }
        }
    }

    /// The stop a joint's next position `x` would meet, with the overshoot.
    fn crossing(&self, j: usize, x: f64) -> Option<(Side, f64)> {
        if x > self.upper[j] {
            Some((Side::Upper, x - self.upper[j]))
        } else if x < self.lower[j] {
            Some((Side::Lower, self.lower[j] - x))
        } else {
            None
        }
    }

    /// Apply the stop impulses to a substep's new velocity `v` before q is integrated
    /// with it over `h`.
    pub(crate) fn impulse(
        &mut self,
        response: &mut ImpulseResponse,
        dynamics: &Dynamics,
        q: &[f64],
        v: &mut [f64],
        h: f64,
    ) {
        self.active.clear();
        self.v_free.copy_from_slice(v);
        // Each round adds or drops at least one stop; the bound only guards against cycling.
        for _ in 0..2 * self.lower.len() + 2 {
            let mut added = false;
            for j in 0..self.lower.len() {
                if self.active.iter().any(|&(a, _)| a == j) {
                    continue;
                }
                if let Some((side, over)) = self.crossing(j, q[self.q0 + j] + h * v[self.v0 + j]) {
                    self.active.push((j, side));
                    self.pending[j] = over;
                    added = true;
                }
            }
            if !added {
                break;
            }
            while !self.active.is_empty() {
                self.solve_active(response, dynamics, q, h);
                // Drop the stop that pulls hardest, if any, and solve again.
                let pulling = self
                    .active
                    .iter()
                    .enumerate()
                    .map(|(a, &(_, side))| match side {
                        Side::Upper => self.impulse[a],
                        Side::Lower => -self.impulse[a],
                    })
                    .enumerate()
                    .filter(|&(_, pull)| pull > 0.0)
                    .max_by(|x, y| x.1.total_cmp(&y.1));
                match pulling {
                    Some((a, _)) => {
                        self.active.remove(a);
                    }
                    None => break,
                }
            }
            v.copy_from_slice(&self.v_free);
            for (a, &(j, _)) in self.active.iter().enumerate() {
                for (x, g) in v.iter_mut().zip(response.column(dynamics, j)) {
                    *x += g * self.impulse[a];
                }
            }
        }
        for &(j, _) in &self.active {
            self.stopped[j] = true;
            self.overshoot[j] = self.overshoot[j].max(self.pending[j]);
        }
    }

    /// Impulses of the active stops into `impulse`, from the velocity before any stop.
    fn solve_active(
        &mut self,
        response: &mut ImpulseResponse,
        dynamics: &Dynamics,
        q: &[f64],
        h: f64,
    ) {
        let n = self.active.len();
        let mut largest = 0.0f64;
        for a in 0..n {
            let ja = self.active[a].0;
            for b in 0..=a {
                // G is symmetric: (G e_jb)[ja] = e_jaᵀ G e_jb.
                self.schur[(a, b)] = response.column(dynamics, self.active[b].0)[self.v0 + ja];
            }
            largest = largest.max(self.schur[(a, a)]);
            let limit = match self.active[a].1 {
                Side::Upper => self.upper[ja],
                Side::Lower => self.lower[ja],
            };
            self.impulse[a] = (limit - q[self.q0 + ja]) / h - self.v_free[self.v0 + ja];
        }
        // A tiny compliance keeps the solve defined when the stops and supports together
        // lock more directions than the robot has (E G Eᵀ singular).
        let eps = 1e-12 * largest + f64::MIN_POSITIVE;
        for a in 0..n {
            self.schur[(a, a)] += eps;
        }
        if controller::linalg::dense_decompose(&mut self.schur, n) {
            controller::linalg::dense_solve(&self.schur, n, &mut self.impulse[..n]);
        } else {
            self.impulse[..n].fill(0.0);
        }
    }

    /// The stops a substep on the floor may meet, as rows for the floor's problem: every
    /// joint whose next position q + h v would come within `STOP_REACH` of a limit.
    pub(crate) fn stops(&mut self, q: &[f64], v: &[f64], h: f64, rows: &mut Vec<Stop>) {
        rows.clear();
        for j in 0..self.lower.len() {
            let (x, w) = (q[self.q0 + j], v[self.v0 + j]);
            let next = x + h * w;
            let (side, sign, limit) = if next - self.lower[j] < self.upper[j] - next {
                (Side::Lower, 1.0, self.lower[j])
            } else {
                (Side::Upper, -1.0, self.upper[j])
            };
            if sign * (next - limit) >= STOP_REACH {
                self.warm[j] = 0.0;
                continue;
            }
            self.pending[j] = self.crossing(j, next).map_or(0.0, |(_, over)| over);
            debug_assert!(self.crossing(j, next).is_none_or(|(s, _)| s == side));
            rows.push(Stop {
                dof: self.v0 + j,
                sign,
                bound: sign * (limit - x) / h,
                impulse: self.warm[j],
            });
        }
    }

    /// The floor solved the `rows` from [`stops`](Self::stops): the stops that pushed are
    /// this substep's active stops (landed on their limit, counted).
    pub(crate) fn record_stops(&mut self, rows: &[Stop]) {
        self.active.clear();
        for r in rows {
            let j = r.dof - self.v0;
            self.warm[j] = r.impulse;
            if r.impulse > 0.0 {
                let side = if r.sign > 0.0 {
                    Side::Lower
                } else {
                    Side::Upper
                };
                self.active.push((j, side));
                self.stopped[j] = true;
                self.overshoot[j] = self.overshoot[j].max(self.pending[j]);
            }
        }
    }

    /// After integration, put every joint whose stop acted exactly on its limit (its
    /// impulse got it there up to rounding), and back on its limit any other joint left
    /// beyond it (only if the active set gave up; then it counts as a contact too).
    pub(crate) fn clamp(&mut self, q: &mut [f64]) {
        for &(j, side) in &self.active {
            q[self.q0 + j] = match side {
                Side::Upper => self.upper[j],
                Side::Lower => self.lower[j],
            };
        }
        for j in 0..self.lower.len() {
            let x = &mut q[self.q0 + j];
            if let Some((_, over)) = self.crossing(j, *x) {
                *x = x.clamp(self.lower[j], self.upper[j]);
                self.stopped[j] = true;
                self.overshoot[j] = self.overshoot[j].max(over);
            }
        }
    }

    /// The step succeeded: count its events.
    pub(crate) fn commit(&mut self) {
        let c = &mut self.counters;
        for j in 0..self.lower.len() {
            c.hard_stop_cycles[j] += u64::from(self.stopped[j]);
            c.max_overshoot[j] = c.max_overshoot[j].max(self.overshoot[j]);
            c.torque_clip_cycles[j] += u64::from(self.clipped[j]);
        }
    }

    /// Clear the counters (reset).
    pub(crate) fn clear(&mut self) {
        self.begin();
        self.warm.fill(0.0);
        let c = &mut self.counters;
        c.hard_stop_cycles.fill(0);
        c.max_overshoot.fill(0.0);
        c.torque_clip_cycles.fill(0);
    }
}
