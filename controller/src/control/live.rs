//! The whole-body controller as the RT loop runs it: a behavior, changed live without
//! stopping. A change takes effect at a cycle boundary and stays continuous: a new goal or
//! new gains reach the task as a jump in its reference that fades out over the behavior's
//! blend window (smoothstep; `Primitive::carry_change`), so every level keeps its priority
//! through it; a structural change (enable, move, load, the joint limits' gains) carries
//! the jump in the torque instead, so the first cycle after it repeats the last torque
//! exactly.

use super::behavior::Behavior;
use super::hierarchy::Hierarchy;
use super::primitive::Primitive;
use crate::control::law::{Law, LawError};
use crate::model::{dynamics, Data, Model};
use nalgebra::DVector;

/// A change to the running behavior.
pub enum Change {
    /// New goal of a primitive (same length as its current goal).
    Goal { primitive: String, goal: Vec<f64> },
    /// New gains of a primitive; `None` keeps a value.
    Gains {
        primitive: String,
        kp: Option<f64>,
        kv: Option<f64>,
        v_max: Option<f64>,
    },
    /// Enable or disable a primitive.
    Enable { primitive: String, enabled: bool },
    /// Move a primitive to level `level` (0 = top); with `insert`, into a new level placed
    /// there, else sharing that level (Eq. 30). Emptied levels disappear.
    Move {
        primitive: String,
        level: usize,
        insert: bool,
    },
    /// Run another behavior.
    Load(Box<Behavior>),
}

/// A change that was refused; the running behavior is untouched.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ChangeError {
    #[error("no primitive named '{name}' (the behavior has: {known})")]
    UnknownPrimitive { name: String, known: String },
    #[error("primitive '{name}' takes a goal of {expected} numbers, got {got}")]
    GoalLength {
        name: String,
        expected: usize,
        got: usize,
    },
    #[error("primitive '{name}': {what} must be finite{positive}, got {value}")]
    BadValue {
        name: String,
        what: &'static str,
        positive: &'static str,
        value: f64,
    },
    #[error("level {level} does not exist (the behavior has {levels} levels; insert may also use {levels})")]
    NoLevel { level: usize, levels: usize },
    #[error("the behavior is for another model: {0}")]
    OtherModel(String),
}

/// The control law run by `wbc-controller`: model update, hierarchy, torque limits, blend.
pub struct WholeBody {
    pub behavior: Behavior,
    /// Control period (s), to turn the blend window into cycles.
    pub period: f64,
    /// The torque of the last cycle.
    pub torque: DVector<f64>,
    /// Offset carried since the last change, fading out.
    offset: DVector<f64>,
    blend_cycles: usize,
    blend_left: usize,
    /// Set by a change: the next cycle measures the jump and starts the blend.
    switched: bool,
    /// Cycles run.
    pub cycles: u64,
    /// Changes applied that changed something (a no-op change is accepted and not counted).
    pub changes: u64,
    /// Supports the driver reports out of contact (behavior order), applied every cycle so
    /// that a rebuilt hierarchy keeps them.
    supports_lost: [bool; shm_types::MAX_FEET],
}

fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl WholeBody {
    /// Run `behavior` on `model` at `period` seconds per cycle.
    pub fn new(model: &Model, mut behavior: Behavior, period: f64) -> Self {
        if behavior.torque_limits {
            behavior.hierarchy.limit_to_efforts(model);
        }
        behavior.hierarchy.set_period(period);
        let n = behavior.hierarchy.torque.len();
        WholeBody {
            behavior,
            period,
            torque: DVector::zeros(n),
            offset: DVector::zeros(n),
            blend_cycles: 0,
            blend_left: 0,
            switched: false,
            cycles: 0,
            changes: 0,
            supports_lost: [false; shm_types::MAX_FEET],
        }
    }

    pub fn hierarchy(&self) -> &Hierarchy {
        &self.behavior.hierarchy
    }

    /// Norm of each primitive's error (goal − x) in the last cycle, behavior order; 0 for a
    /// disabled primitive or a joint-limit constraint with no joint in its zone.
    pub fn task_errors(&self, out: &mut [f64]) {
        out.fill(0.0);
        let h = &self.behavior.hierarchy;
        for (l, level) in h.levels.iter().enumerate() {
            let task = &h.tasks[l];
            let mut row = 0;
            for &p in level {
                let prim = &h.primitives[p];
                if !prim.enabled {
                    continue;
                }
                let rows = match prim.kind {
                    super::PrimitiveKind::JointLimits { .. } => prim.active_rows(),
                    super::PrimitiveKind::Posture => prim.goal.len(),
                    _ => prim.goal.len().min(3),
                };
                let end = (row + rows).min(task.rows);
                let e2 = (row..end).fold(0.0, |a, r| a + task.error[r] * task.error[r]);
                if let Some(o) = out.get_mut(p) {
                    *o = e2.sqrt();
                }
                row = end;
            }
        }
    }

    /// A blend is in progress (of the torque, or a change's jump carried in a reference).
    pub fn blending(&self) -> bool {
        self.switched
            || self.blend_left > 0
            || self
                .behavior
                .hierarchy
                .primitives
                .iter()
                .any(|p| p.carrying())
    }

    fn index(&self, name: &str) -> Result<usize, ChangeError> {
        let h = &self.behavior.hierarchy;
        h.find(name).ok_or_else(|| ChangeError::UnknownPrimitive {
            name: name.to_string(),
            known: h
                .primitives
                .iter()
                .map(|p| p.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// Apply `change` before the next cycle. Goal, gain and enable changes work in place
    /// and allocate nothing; a move builds a new hierarchy (it allocates, once); a load
    /// swaps the behaviors, so afterwards `change` holds the one replaced. Nothing is
    /// freed here: the caller drops `change` where it likes (off the RT thread). A change
    /// that changes nothing (the same goal, gains, flag or levels) is accepted and leaves
    /// the torque bit-identical: no blend starts and `changes` stays.
    pub fn apply(&mut self, model: &Model, change: &mut Change) -> Result<(), ChangeError> {
        let check = |name: &str, what, value: f64, positive: bool| {
            if value.is_finite() && (!positive || value > 0.0) {
                Ok(value)
            } else {
                Err(ChangeError::BadValue {
                    name: name.to_string(),
                    what,
                    positive: if positive { " and positive" } else { "" },
                    value,
                })
            }
        };
        let same = |a: &[f64], b: &[f64]| {
            a.iter()
                .map(|x| x.to_bits())
                .eq(b.iter().map(|x| x.to_bits()))
        };
        // A goal or gains change is carried in the task's reference (`Primitive::
        // carry_change`); the others blend the torque.
        let window = if self.cycles > 0 {
            (self.behavior.blend / self.period).round().max(0.0) as usize
        } else {
            0
        };
        let mut carried = false;
        let changed = match change {
            Change::Goal { primitive, goal } => {
                let i = self.index(primitive)?;
                let p = &mut self.behavior.hierarchy.primitives[i];
                if goal.len() != p.goal.len() {
                    return Err(ChangeError::GoalLength {
                        name: primitive.clone(),
                        expected: p.goal.len(),
                        got: goal.len(),
                    });
                }
                for &g in goal.iter() {
                    check(primitive, "goal", g, false)?;
                }
                let noop = same(&p.goal, goal)
                    && (p.latched || matches!(p.goal_source, super::GoalSource::Given));
                if !noop {
                    p.carry_change(window);
                }
                p.goal.copy_from_slice(goal);
                p.goal_source = super::GoalSource::Given;
                carried = true;
                !noop
            }
            Change::Gains {
                primitive,
                kp,
                kv,
                v_max,
            } => {
                let i = self.index(primitive)?;
                let mut g = self.behavior.hierarchy.primitives[i].gains;
                if let Some(x) = *kp {
                    g.kp = check(primitive, "kp", x, true)?;
                }
                if let Some(x) = *kv {
                    g.kv = check(primitive, "kv", x, true)?;
                }
                if let Some(x) = *v_max {
                    g.v_max = check(primitive, "v_max", x, true)?;
                }
                let p = &mut self.behavior.hierarchy.primitives[i];
                let changed = !same(
                    &[p.gains.kp, p.gains.kv, p.gains.v_max],
                    &[g.kp, g.kv, g.v_max],
                );
                // The joint limits' rows come and go: their change blends the torque.
                carried = !matches!(p.kind, super::PrimitiveKind::JointLimits { .. });
                if changed && carried {
                    p.carry_change(window);
                }
                p.gains = g;
                changed
            }
            Change::Enable { primitive, enabled } => {
                let i = self.index(primitive)?;
                let p = &mut self.behavior.hierarchy.primitives[i];
                let was = std::mem::replace(&mut p.enabled, *enabled);
                if !*enabled {
                    // Not evaluated while disabled: nothing left to carry.
                    p.carry_change(0);
                } else if !was {
                    // Nor engaged: its joint limits start released.
                    p.set_period(self.period);
                }
                was != *enabled
            }
            Change::Move {
                primitive,
                level,
                insert,
            } => {
                let (i, level, insert) = (self.index(primitive)?, *level, *insert);
                let h = &mut self.behavior.hierarchy;
                let count = h.levels.len();
                if level > count || (level == count && !insert) {
                    return Err(ChangeError::NoLevel {
                        level,
                        levels: count,
                    });
                }
                let mut levels = h.levels.clone();
                if insert {
                    levels.insert(level, Vec::new());
                }
                for members in levels.iter_mut() {
                    members.retain(|&p| p != i);
                }
                levels[level].push(i);
                levels.retain(|members| !members.is_empty());
                let moved = levels != h.levels;
                if moved {
                    self.rebuild(model, levels);
                }
                moved
            }
            Change::Load(behavior) => {
                let n = behavior.hierarchy.torque.len();
                if n != self.torque.len() {
                    return Err(ChangeError::OtherModel(format!(
                        "it drives {n} joints, this controller {}",
                        self.torque.len()
                    )));
                }
                if behavior.torque_limits && behavior.hierarchy.effort.is_empty() {
                    behavior.hierarchy.limit_to_efforts(model);
                }
                std::mem::swap(&mut self.behavior, behavior.as_mut());
                self.behavior.hierarchy.set_period(self.period);
                true
            }
        };
        if changed {
            self.changes += 1;
            self.switched |= !carried;
        }
        Ok(())
    }

    /// The same primitives (with their state) in new levels.
    fn rebuild(&mut self, model: &Model, levels: Vec<Vec<usize>>) {
        let old = &mut self.behavior.hierarchy;
        let primitives: Vec<Primitive> = std::mem::take(&mut old.primitives);
        let mut h = Hierarchy::new(model, primitives, levels, old.support.take());
        h.fade = old.fade;
        h.damping = old.damping;
        h.effort = std::mem::take(&mut old.effort);
        h.contact = old.contact.take().map(|mut c| {
            c.resize_parts(h.parts.ncols());
            c
        });
        self.behavior.hierarchy = h;
    }
}

impl Law for WholeBody {
    fn update(
        &mut self,
        model: &Model,
        data: &mut Data,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &mut [f64],
    ) -> Result<(), LawError> {
        dynamics::compute_all_terms(model, data, q.as_slice(), v.as_slice());
        if let Some(c) = &mut self.behavior.hierarchy.contact {
            for (i, &l) in self.supports_lost.iter().enumerate() {
                c.set_lost(i, l);
            }
        }
        let new = self
            .behavior
            .hierarchy
            .control(model, data, q.as_slice(), v.as_slice());
        if let Some(j) = new.iter().position(|x| !x.is_finite()) {
            return Err(LawError::NonFinite(j));
        }
        if self.switched {
            // Carry the jump: this cycle repeats the last torque, then the offset fades.
            self.switched = false;
            if self.cycles > 0 {
                self.offset.copy_from(&self.torque);
                self.offset -= new;
                self.blend_cycles = (self.behavior.blend / self.period).round().max(0.0) as usize;
                self.blend_left = self.blend_cycles;
            }
        }
        self.torque.copy_from(new);
        if self.blend_left > 0 {
            let w = 1.0 - smoothstep(1.0 - self.blend_left as f64 / self.blend_cycles as f64);
            self.torque.axpy(w, &self.offset, 1.0);
            self.blend_left -= 1;
            for (t, e) in self.torque.iter_mut().zip(&self.behavior.hierarchy.effort) {
                *t = t.clamp(-e, *e);
            }
            // The blended torque goes through the contact step too: no change may tip
            // the robot.
            let h = &mut self.behavior.hierarchy;
            if h.contact.is_some() {
                h.torque.copy_from(&self.torque);
                h.contact_step(model, data, false);
                self.torque.copy_from(&h.torque);
            }
        }
        tau.copy_from_slice(self.torque.as_slice());
        self.cycles += 1;
        Ok(())
    }

    /// The blend window and the joint limits' release are counted in cycles of the driver's
    /// period. The period, and goals taken from the state (`current`, `feet_center`) taken again
    /// from the new session's first state.
    fn activate(&mut self, period: f64) {
        if period.is_finite() && period > 0.0 {
            self.period = period;
        }
        self.behavior.hierarchy.set_period(self.period);
        for p in &mut self.behavior.hierarchy.primitives {
            p.latched = false;
        }
        if let Some(c) = &mut self.behavior.hierarchy.contact {
            c.anchors.reset();
        }
    }

    fn set_supports_lost(&mut self, lost: &[bool]) {
        for (s, &l) in self.supports_lost.iter_mut().zip(lost) {
            *s = l;
        }
    }

    /// The levels' spectra are completed here, after the torque went out.
    fn diagnostics(&mut self, out: &mut shm_types::Diagnostics) {
        self.behavior.hierarchy.spectra();
        let h = &self.behavior.hierarchy;
        let n = h.primitives.len().min(out.task_error.len());
        self.task_errors(&mut out.task_error[..n]);
        out.n_tasks = n as u32;
        let levels = h.reports.len().min(out.level_rank.len());
        out.n_levels = levels as u32;
        for (l, r) in h.reports.iter().take(levels).enumerate() {
            out.level_rank[l] = r.rank as u32;
            out.level_dim[l] = r.rows as u32;
            out.level_condition[l] = r.condition;
            out.level_min_eigenvalue[l] = if r.rows > 0 { r.eigenvalues[0] } else { 0.0 };
        }
        let scale = match &h.contact {
            Some(c) => &c.report.scale,
            None => &h.saturation.scale,
        };
        for (l, s) in out.level_scale.iter_mut().enumerate() {
            *s = scale
                .get(l + 1)
                .copied()
                .filter(|_| l < levels)
                .unwrap_or(1.0);
        }
        out.contact = 0;
        out.n_supports = 0;
        if let Some(c) = &h.contact {
            use shm_types::contact as bits;
            let r = &c.report;
            out.contact = (r.internal as u32 * bits::INTERNAL)
                | (r.scaled as u32 * bits::SCALED)
                | (r.infeasible as u32 * bits::INFEASIBLE)
                | (c.lost().any(|l| l) as u32 * bits::SUPPORT_LOST);
            let n = r.soles.len().min(shm_types::MAX_FEET);
            out.n_supports = n as u32;
            for (i, s) in r.soles.iter().take(n).enumerate() {
                out.support_wrench[i] = s.wrench;
                out.support_normal[i] = s.normal;
                out.support_cop_margin[i] = s.cop_margin;
                out.support_friction_ratio[i] = s.friction_ratio;
            }
        }
    }
}
