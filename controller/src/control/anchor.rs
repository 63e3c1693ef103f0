//! Where the soles were set down, and the friction that brings a creeping sole back.
//!
//! A rigid floor holds a sole wherever the law's wrench puts it. A soft or compliant one
//! (MuJoCo's soft friction, rubber soles) lets it creep, at a rate that grows with the
//! tangential load: under the internal twist the hierarchy leaves to chance the feet turned
//! 0.2 rad in two minutes, the hips met their limits and the robot fell (docs/contact.md,
//! "Creep"). Each sole keeps the pose it had when it was set down (its anchor), and asks the
//! floor for the tangential wrench that makes it creep back:
//!
//! ```text
//! w* = (k_f (p − p_a), k_m log(R R_aᵀ))    (world axes; the untwist takes the sole's
//!                                           tangential force and normal moment of it)
//! ```
//!
//! The floor's friction on a sole opposes its creep, so a sole pushed back towards its anchor
//! feels the floor push it away: w* points from the anchor. The untwist
//! ([`Contact`](super::contact::Contact)) moves the internal wrench towards w* instead of
//! towards zero: the motion is unchanged (only internal forces), and on a rigid floor p = p_a,
//! R = R_a and w* = 0. w* is smooth in the state, so the torque stays continuous. A sole the
//! driver reports lost takes its anchor where it is, every cycle, until it is back.

use crate::model::{kinematics, Data, FrameId, Model, Se3};
use nalgebra::{Matrix3, Vector3};

/// The soles' anchors, the stiffness of the wrench that brings them back, and that wrench.
#[derive(Clone, Debug)]
pub struct Anchors {
    /// N per m of creep, and N·m per rad of turn (0: the untwist aims at zero).
    pub force: f64,
    pub moment: f64,
    poses: Vec<Option<Se3>>,
    lost: Vec<bool>,
    /// w*, six entries a sole (force then moment, world axes).
    wrench: Vec<f64>,
}

impl Anchors {
    /// For `soles` soles, none set down yet (the first cycle anchors each where it is).
    pub fn new(soles: usize, force: f64, moment: f64) -> Self {
        Self {
            force,
            moment,
            poses: vec![None; soles],
            lost: vec![false; soles],
            wrench: vec![0.0; 6 * soles],
        }
    }

    /// Sole `i` out of contact (its anchor follows it) or back (it stays where it is set
    /// down). Out of range: ignored.
    pub fn set_lost(&mut self, i: usize, lost: bool) {
        if let Some(l) = self.lost.get_mut(i) {
            *l = lost;
        }
    }

    /// w* this cycle for the soles at `frames` (after the kinematics of `data`).
    pub fn update(&mut self, model: &Model, data: &Data, frames: impl Iterator<Item = FrameId>) {
        for (i, f) in frames.enumerate() {
            let x = kinematics::frame_placement(model, data, f);
            let anchor = match &mut self.poses[i] {
                Some(a) if !self.lost[i] => a,
                slot => slot.insert(x),
            };
            let moved = x.trans - anchor.trans;
            let turned = log(&(x.rot * anchor.rot.transpose()));
            let w = &mut self.wrench[6 * i..6 * i + 6];
            for k in 0..3 {
                w[k] = self.force * moved[k];
                w[3 + k] = self.moment * turned[k];
            }
        }
    }

    /// w* of the last [`Anchors::update`], six entries a sole.
    pub fn wrench(&self) -> &[f64] {
        &self.wrench
    }

    /// Each sole's anchor (None before the first cycle).
    pub fn poses(&self) -> &[Option<Se3>] {
        &self.poses
    }
}

/// The rotation vector of a rotation matrix (log, axis × angle), well defined at and near
/// the identity where a sole turns little: θ = atan2(|s|, (tr − 1) / 2) with s the axis
/// scaled by sin θ, so a trace a rounding above 3 gives 0, not acos(> 1) = NaN.
fn log(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = 0.5
        * Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
    let sin = s.norm();
    let angle = sin.atan2(0.5 * (r.trace() - 1.0));
    if sin < 1e-12 {
        s
    } else {
        s * (angle / sin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn log_inverts_the_rotation_vector_and_is_finite_at_the_identity() {
        for v in [
            Vector3::new(0.3, -0.2, 0.1),
            Vector3::new(0.0, 0.0, 1e-9),
            Vector3::new(0.0, 0.0, 3.0),
            Vector3::new(-1.2, 0.4, 0.9),
        ] {
            let r = Rotation3::from_scaled_axis(v);
            assert!((log(r.matrix()) - v).norm() < 1e-12, "{v}");
        }
        // The identity with its trace rounded above 3.
        let r = Matrix3::identity() * (1.0 + 1e-15);
        assert_eq!(log(&r), Vector3::zeros());
    }
}
