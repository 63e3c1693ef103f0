//! The soles on the ground: their rectangles, what their wrench and motion say each cycle
//! (contact, centre of pressure, friction), and, for anchored supports (rigid bilateral
//! constraints), their Baumgarte constraint acceleration.
//!
//! The flags mean what a real foot would not survive. On the floor they describe what the
//! foot did: lifted off, pivoted on an edge, slid. Anchored, they describe what the
//! ground had to do to hold it: pull, hold the centre of pressure outside the sole,
//! exceed friction.

use crate::config::Baumgarte;
use crate::PlantError;
use controller::model::{kinematics, Data, FrameId, Model, Se3};
use nalgebra::{Matrix3, Vector3};

/// The sole rectangle in the sole frame (from its corner frames), metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoleRect {
    /// Smallest and largest x of the corners.
    pub x: [f64; 2],
    /// Smallest and largest y of the corners.
    pub y: [f64; 2],
}

impl SoleRect {
    fn contains(&self, p: [f64; 2]) -> bool {
        (self.x[0]..=self.x[1]).contains(&p[0]) && (self.y[0]..=self.y[1]).contains(&p[1])
    }

    /// Signed distance of `p` inside the rectangle from its nearest edge (negative outside).
    pub fn edge_margin(&self, p: [f64; 2]) -> f64 {
        (p[0] - self.x[0])
            .min(self.x[1] - p[0])
            .min(p[1] - self.y[0])
            .min(self.y[1] - p[1])
    }

    /// The four corners (x, y) in the sole frame: back right, front right, front left,
    /// back left.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        [
            [self.x[0], self.y[0]],
            [self.x[1], self.y[0]],
            [self.x[1], self.y[1]],
            [self.x[0], self.y[1]],
        ]
    }

    /// Width times length, m².
    pub fn area(&self) -> f64 {
        (self.x[1] - self.x[0]) * (self.y[1] - self.y[0])
    }
}

/// The centre of pressure counts as on the sole's edge (the foot pivots) within this, m.
pub const EDGE_TOLERANCE: f64 = 1e-3;

/// What a real robot would not survive, from one cycle's support wrench and motion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SupportFlags {
    /// Anchored: the normal force is negative, the ground would have to pull the foot.
    /// Floor: the foot lifted off, it bore load the cycle before and bears none now.
    pub unilateral: bool,
    /// Anchored: the centre of pressure lies outside the sole rectangle (checked only when
    /// the normal force is positive and the sole has a rectangle), the foot would tip.
    /// Floor: the centre of pressure is on the sole's edge (within [`EDGE_TOLERANCE`]):
    /// the foot pivots about an edge or a corner, or is about to.
    pub cop_outside: bool,
    /// Anchored: the tangential force exceeds μ times the (non-negative part of the)
    /// normal force, the foot would slip. Floor: a loaded corner slides, its friction on
    /// the cone's boundary and its speed above 0.1 mm/s.
    pub friction: bool,
}

impl SupportFlags {
    /// True when any flag is raised.
    pub fn any(&self) -> bool {
        self.unilateral || self.cop_outside || self.friction
    }
}

/// How many cycles raised each flag since the last reset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SupportCounters {
    /// Cycles with [`SupportState::in_contact`] false.
    pub airborne: u64,
    /// Cycles with [`SupportFlags::unilateral`].
    pub unilateral: u64,
    /// Cycles with [`SupportFlags::cop_outside`].
    pub cop_outside: u64,
    /// Cycles with [`SupportFlags::friction`].
    pub friction: u64,
}

/// One support's wrench over the last cycle (mean over its substeps) and its checks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SupportState {
    /// Force of the ground on the foot at the sole frame, world axes, N.
    pub force: [f64; 3],
    /// Moment of the ground on the foot about the sole frame's origin, world axes, N·m.
    pub moment: [f64; 3],
    /// Force component along the ground normal (the anchor's z axis), N.
    pub normal_force: f64,
    /// Centre of pressure in the anchor's x-y axes relative to the sole origin, m
    /// (`None` when the normal force is not positive).
    pub cop: Option<[f64; 2]>,
    /// The checks of this cycle.
    pub flags: SupportFlags,
    /// Distance of the frame from its pose at reset (anchored: its anchor) at the end of
    /// the cycle, m.
    pub drift: f64,
    /// Angle the sole turned about the world's z axis since its pose at reset, rad
    /// (counter-clockwise positive).
    pub turn: f64,
    /// Its frame's move from its pose at reset, world axes, m.
    pub moved: [f64; 3],
    /// The ground bears on the foot (anchored supports: always).
    pub in_contact: bool,
    /// Angle between the sole's normal and the world's z axis at the end of the cycle, rad.
    pub tilt: f64,
    /// Floor: largest tangential speed of a loaded corner in the cycle, m/s.
    pub slip_speed: f64,
    /// Floor: deepest penetration of a corner into the floor in the cycle, m.
    pub penetration: f64,
}

/// Extremes of a support since the last reset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportExtremes {
    /// Largest [`SupportState::drift`], m.
    pub drift: f64,
    /// Largest |[`SupportState::turn`]|, rad.
    pub turn: f64,
    /// Floor: distance the loaded sole slid over the ground (its fastest loaded corner's
    /// speed integrated while in contact), m.
    pub slip: f64,
    /// Largest [`SupportState::tilt`], rad.
    pub tilt: f64,
    /// Smallest [`SupportState::normal_force`] of any cycle, N (+∞ before the first step).
    pub normal_force: f64,
    /// Largest [`SupportState::penetration`], m.
    pub penetration: f64,
}

impl Default for SupportExtremes {
    fn default() -> Self {
        Self {
            drift: 0.0,
            turn: 0.0,
            slip: 0.0,
            tilt: 0.0,
            normal_force: f64::INFINITY,
            penetration: 0.0,
        }
    }
}

/// What one cycle of the floor gave a sole (means of its substeps' wrenches, extremes of
/// their speeds).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct FloorCycle {
    pub(crate) force: Vector3<f64>,
    pub(crate) moment: Vector3<f64>,
    pub(crate) slip_speed: f64,
    pub(crate) slip: f64,
    pub(crate) sliding: bool,
    pub(crate) penetration: f64,
}

/// A sole: its frame, rectangle, pose at reset, and what the ground did to it.
#[derive(Clone, Debug)]
pub struct Support {
    name: String,
    frame: FrameId,
    rect: Option<SoleRect>,
    anchor: Se3,
    state: SupportState,
    counters: SupportCounters,
    extremes: SupportExtremes,
}

impl Support {
    /// Resolve a support frame and its rectangle: `rect` if given, else the corner frames
    /// `<name>_fl/_fr/_bl/_br` (a sole without all four has no rectangle: anchored, its CoP
    /// is reported, not checked; the floor needs one).
    pub(crate) fn new(
        model: &Model,
        name: &str,
        rect: Option<SoleRect>,
    ) -> Result<Self, PlantError> {
        let frame = model
            .frame_id(name)
            .ok_or_else(|| PlantError::UnknownContactFrame(name.to_string()))?;
        let sole = &model.frames[frame];
        let mut corners = [[0.0; 2]; 4];
        let mut found = 0;
        for (k, suffix) in ["_fl", "_fr", "_bl", "_br"].iter().enumerate() {
            let corner_name = format!("{name}{suffix}");
            let Some(c) = model.frame_id(&corner_name) else {
                continue;
            };
            let corner = &model.frames[c];
            if corner.body != sole.body {
                return Err(PlantError::CornerOnOtherBody {
                    sole: name.to_string(),
                    corner: corner_name,
                });
            }
            let local =
                sole.placement.rot.transpose() * (corner.placement.trans - sole.placement.trans);
            corners[k] = [local.x, local.y];
            found += 1;
        }
        let rect = rect.or_else(|| {
            (found == 4).then(|| {
                let span = |i: usize| {
                    let lo = corners.iter().map(|c| c[i]).fold(f64::INFINITY, f64::min);
                    let hi = corners
                        .iter()
                        .map(|c| c[i])
                        .fold(f64::NEG_INFINITY, f64::max);
                    [lo, hi]
                };
                SoleRect {
                    x: span(0),
                    y: span(1),
                }
            })
        });
        if let Some(r) = rect {
            let finite = r.x.iter().chain(&r.y).all(|v| v.is_finite());
            if !finite || r.area() <= 0.0 {
                return Err(PlantError::SoleWithoutArea {
                    sole: name.to_string(),
                    x: r.x,
                    y: r.y,
                });
            }
        }
        Ok(Self {
            name: name.to_string(),
            frame,
            rect,
            anchor: Se3::identity(),
            state: SupportState::default(),
            counters: SupportCounters::default(),
            extremes: SupportExtremes::default(),
        })
    }

    /// Name of the support frame.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Index of the support frame in the model.
    pub fn frame(&self) -> FrameId {
        self.frame
    }

    /// The sole rectangle, if the frame has its four corner frames.
    pub fn sole(&self) -> Option<SoleRect> {
        self.rect
    }

    /// The world pose the support holds (the frame's pose at the last reset).
    pub fn anchor(&self) -> &Se3 {
        &self.anchor
    }

    /// Wrench and flags of the last cycle (zero until the first step).
    pub fn state(&self) -> &SupportState {
        &self.state
    }

    /// Cycles with each flag since the last reset.
    pub fn counters(&self) -> &SupportCounters {
        &self.counters
    }

    /// Largest [`SupportState::drift`] since the last reset, m.
    pub fn max_drift(&self) -> f64 {
        self.extremes.drift
    }

    /// Extremes since the last reset.
    pub fn extremes(&self) -> &SupportExtremes {
        &self.extremes
    }

    /// Hold the frame where it is now (needs placements of a kinematics pass); clear state
    /// and counters.
    pub(crate) fn anchor_here(&mut self, model: &Model, data: &Data) {
        self.anchor = kinematics::frame_placement(model, data, self.frame);
        self.state = SupportState::default();
        self.counters = SupportCounters::default();
        self.extremes = SupportExtremes::default();
    }

    /// The Baumgarte constraint acceleration (linear then angular, world axes) into
    /// `gamma` (6 entries); needs a kinematics pass at the current (q, v).
    pub(crate) fn baumgarte(
        &self,
        model: &Model,
        data: &Data,
        gains: &Baumgarte,
        gamma: &mut [f64],
    ) {
        let pose = kinematics::frame_placement(model, data, self.frame);
        let vel = kinematics::frame_velocity(model, data, self.frame);
        let e_lin = pose.trans - self.anchor.trans;
        let e_ang = rotation_log(&(pose.rot * self.anchor.rot.transpose()));
        for k in 0..3 {
            gamma[k] = -gains.kp * e_lin[k] - gains.kd * vel.lin[k];
            gamma[3 + k] = -gains.kp * e_ang[k] - gains.kd * vel.ang[k];
        }
    }

    /// Record an anchored cycle: its wrench (force then moment, world axes), checked and
    /// its flags counted, and the frame's drift (needs placements of a kinematics pass at
    /// the new q).
    pub(crate) fn record(&mut self, model: &Model, data: &Data, wrench: &[f64], mu: f64) {
        let f = Vector3::new(wrench[0], wrench[1], wrench[2]);
        let n = Vector3::new(wrench[3], wrench[4], wrench[5]);
        let w = LocalWrench::new(&self.anchor.rot, &f, &n);
        let flags = SupportFlags {
            unilateral: w.normal < 0.0,
            cop_outside: match (w.cop, self.rect) {
                (Some(p), Some(r)) => !r.contains(p),
                _ => false,
            },
            friction: w.tangential > mu * w.normal.max(0.0),
        };
        self.finish(model, data, &f, &n, w, flags, true, 0.0, 0.0);
    }

    /// Record a floor cycle (needs placements of a kinematics pass at the new q).
    pub(crate) fn record_floor(&mut self, model: &Model, data: &Data, cycle: &FloorCycle) {
        let pose = kinematics::frame_placement(model, data, self.frame);
        let w = LocalWrench::new(&pose.rot, &cycle.force, &cycle.moment);
        let in_contact = w.normal > 0.0;
        let flags = SupportFlags {
            unilateral: self.state.in_contact && !in_contact,
            cop_outside: match (w.cop, self.rect) {
                (Some(p), Some(r)) => r.edge_margin(p) <= EDGE_TOLERANCE,
                _ => false,
            },
            friction: cycle.sliding,
        };
        self.extremes.slip += cycle.slip;
        self.finish(
            model,
            data,
            &cycle.force,
            &cycle.moment,
            w,
            flags,
            in_contact,
            cycle.slip_speed,
            cycle.penetration,
        );
    }

    /// The state, counters and extremes of a recorded cycle.
    #[allow(clippy::too_many_arguments)]
    fn finish(
        &mut self,
        model: &Model,
        data: &Data,
        f: &Vector3<f64>,
        n: &Vector3<f64>,
        w: LocalWrench,
        flags: SupportFlags,
        in_contact: bool,
        slip_speed: f64,
        penetration: f64,
    ) {
        let pose = kinematics::frame_placement(model, data, self.frame);
        let drift = (pose.trans - self.anchor.trans).norm();
        let (x, x0) = (pose.rot.column(0), self.anchor.rot.column(0));
        let turn = (x0.x * x.y - x0.y * x.x).atan2(x0.x * x.x + x0.y * x.y);
        let tilt = pose.rot[(2, 2)].clamp(-1.0, 1.0).acos();
        let e = &mut self.extremes;
        e.drift = e.drift.max(drift);
        e.turn = e.turn.max(turn.abs());
        e.tilt = e.tilt.max(tilt);
        e.normal_force = e.normal_force.min(w.normal);
        e.penetration = e.penetration.max(penetration);
        let c = &mut self.counters;
        c.airborne += u64::from(!in_contact);
        c.unilateral += u64::from(flags.unilateral);
        c.cop_outside += u64::from(flags.cop_outside);
        c.friction += u64::from(flags.friction);
        self.state = SupportState {
            force: (*f).into(),
            moment: (*n).into(),
            normal_force: w.normal,
            cop: w.cop,
            flags,
            drift,
            turn,
            moved: (pose.trans - self.anchor.trans).into(),
            in_contact,
            tilt,
            slip_speed,
            penetration,
        };
    }
}

/// A wrench about the sole origin seen in a sole's axes: normal and tangential force, and
/// the centre of pressure in the sole plane (`None` unless the normal force is positive).
#[derive(Clone, Copy, Debug)]
struct LocalWrench {
    normal: f64,
    tangential: f64,
    cop: Option<[f64; 2]>,
}

impl LocalWrench {
    fn new(rot: &Matrix3<f64>, f: &Vector3<f64>, n: &Vector3<f64>) -> Self {
        let rt = rot.transpose();
        let (fl, nl) = (rt * f, rt * n);
        Self {
            normal: fl.z,
            tangential: fl.x.hypot(fl.y),
            cop: (fl.z > 0.0).then(|| [-nl.y / fl.z, nl.x / fl.z]),
        }
    }
}

/// log of a rotation matrix as a rotation vector (axis × angle), accurate for small angles
/// (atan2 of the skew part's norm and the trace, not acos of the trace).
fn rotation_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let sin = s.norm();
    let cos = 0.5 * (r.trace() - 1.0);
    let angle = sin.atan2(cos);
    if sin < 1e-300 {
        Vector3::zeros()
    } else {
        s * (angle / sin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::model::{builtin, configuration, BaseKind};

    /// `l_sole` anchored at the neutral configuration (sole flat, axes aligned with the world).
    fn left_sole() -> Support {
        let model = builtin::humanoid(BaseKind::Floating);
        let mut data = Data::new(&model);
        kinematics::forward_kinematics(&model, &mut data, &configuration::neutral(&model));
        let mut s = Support::new(&model, "l_sole", None).unwrap();
        s.anchor_here(&model, &data);
        assert!((s.anchor().rot - Matrix3::identity()).norm() < 1e-12);
        s
    }

    impl Support {
        fn record_wrench(&mut self, w: [f64; 6], mu: f64) -> SupportFlags {
            let model = builtin::humanoid(BaseKind::Floating);
            let mut data = Data::new(&model);
            kinematics::forward_kinematics(&model, &mut data, &configuration::neutral(&model));
            self.record(&model, &data, &w, mu);
            self.state.flags
        }
    }

    #[test]
    fn the_sole_rectangle_comes_from_the_corner_frames() {
        let r = left_sole().sole().unwrap();
        // 0.22 m × 0.1 m, the ankle 0.0733 m from the back edge (see the URDF).
        assert!((r.x[1] - r.x[0] - 0.22).abs() < 1e-9, "{r:?}");
        assert!((r.y[1] - r.y[0] - 0.1).abs() < 1e-9, "{r:?}");
        assert!(r.x[0] < 0.0 && r.x[1] > 0.0 && r.y[0] < 0.0 && r.y[1] > 0.0);
    }

    #[test]
    fn flags_follow_the_wrench() {
        let mut s = left_sole();
        let r = s.sole().unwrap();
        let none = SupportFlags::default();
        // Pure normal force at the sole origin: fine, CoP at the origin.
        assert_eq!(s.record_wrench([0.0, 0.0, 100.0, 0.0, 0.0, 0.0], 0.7), none);
        assert_eq!(s.state().cop, Some([0.0, 0.0]));
        assert_eq!(s.state().normal_force, 100.0);
        // CoP at x: the moment about the origin is n_y = −x f_z.
        for (x, outside) in [
            (r.x[1] - 1e-3, false),
            (r.x[1] + 1e-3, true),
            (r.x[0] - 1e-3, true),
        ] {
            let f = s.record_wrench([0.0, 0.0, 100.0, 0.0, -x * 100.0, 0.0], 0.7);
            assert_eq!(f.cop_outside, outside, "x = {x}");
            assert!((s.state().cop.unwrap()[0] - x).abs() < 1e-12);
        }
        // CoP at y: n_x = y f_z.
        let f = s.record_wrench([0.0, 0.0, 100.0, (r.y[1] + 1e-3) * 100.0, 0.0, 0.0], 0.7);
        assert!(f.cop_outside && !f.friction && !f.unilateral);
        // The friction cone |f_t| ≤ μ f_n, in any tangential direction.
        assert!(
            !s.record_wrench([40.0, 50.0, 100.0, 0.0, 0.0, 0.0], 0.7)
                .friction
        );
        assert!(
            s.record_wrench([40.0, 60.0, 100.0, 0.0, 0.0, 0.0], 0.7)
                .friction
        );
        assert!(
            !s.record_wrench([40.0, 60.0, 100.0, 0.0, 0.0, 0.0], 0.8)
                .friction
        );
        // Pulling on the ground: unilateral, no CoP; any shear then exceeds the cone.
        let f = s.record_wrench([0.0, 0.0, -1.0, 0.0, 0.0, 0.0], 0.7);
        assert!(f.unilateral && !f.cop_outside && !f.friction);
        assert_eq!(s.state().cop, None);
        assert!(
            s.record_wrench([0.1, 0.0, -1.0, 0.0, 0.0, 0.0], 0.7)
                .friction
        );
        assert_eq!(
            *s.counters(),
            SupportCounters {
                airborne: 0,
                unilateral: 2,
                cop_outside: 3,
                friction: 2,
            }
        );
    }
}
