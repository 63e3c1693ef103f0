//! Where the soles were set down, and the friction that brings a creeping sole back.
//!
//! A rigid floor holds a sole wherever the law's wrench puts it. A soft or compliant one
//! (MuJoCo's soft friction, rubber soles) lets it creep, at a rate that grows with the
//! tangential load: under the internal twist the hierarchy leaves to chance the feet turned
//! 0.2 rad in two minutes, the hips met their limits and the robot fell (docs/contact.md,
//! "Anchors"). Each sole keeps the pose it had when it was set down (its anchor), and asks the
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
//! driver reports lost takes its anchor where it is, every cycle, until it is back; a new
//! driver session anchors every sole afresh.
//!
//! An anchor is on a leash: a sole more than [`LEASH`] from it (or turned more than
//! [`LEASH_TURN`]) drags it along, so w* stays below k_f · LEASH and k_m · LEASH_TURN. Creep
//! is millimetres; a sole that slid further (a real slip, a state estimate that jumped) is
//! not pushed back with a force growing with the slide, which only friction could refuse.

use crate::model::spatial::log3;
use crate::model::{kinematics, Data, FrameId, Model, Se3};
use nalgebra::Rotation3;

/// How far a sole may be from its anchor before it drags it along, m.
pub const LEASH: f64 = 0.02;
/// How far a sole may be turned from its anchor before it turns it along, rad.
pub const LEASH_TURN: f64 = 0.1;

/// The soles' anchors and the wrench that brings the soles back to them.
#[derive(Clone, Debug)]
pub struct Anchors {
    poses: Vec<Option<Se3>>,
    lost: Vec<bool>,
    /// w*, six entries a sole (force then moment, world axes).
    wrench: Vec<f64>,
}

impl Anchors {
    /// For `soles` soles, none set down yet (the first cycle anchors each where it is).
    pub fn new(soles: usize) -> Self {
        Self {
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

    /// Anchor every sole afresh at the next update (a new driver session).
    pub fn reset(&mut self) {
        self.poses.fill(None);
    }

    /// w* this cycle for the soles at `frames` (after the kinematics of `data`), at `force`
    /// N per m of creep and `moment` N·m per rad of turn (0 and 0: the untwist aims at zero).
    pub fn update(
        &mut self,
        model: &Model,
        data: &Data,
        frames: impl Iterator<Item = FrameId>,
        (force, moment): (f64, f64),
    ) {
        for (i, f) in frames.enumerate() {
            let x = kinematics::frame_placement(model, data, f);
            let anchor = match &mut self.poses[i] {
                Some(a) if !self.lost[i] => a,
                slot => slot.insert(x),
            };
            let mut moved = x.trans - anchor.trans;
            if moved.norm() > LEASH {
                moved *= LEASH / moved.norm();
                anchor.trans = x.trans - moved;
            }
            let mut turned = log3(&(x.rot * anchor.rot.transpose()));
            if turned.norm() > LEASH_TURN {
                turned *= LEASH_TURN / turned.norm();
                anchor.rot = Rotation3::from_scaled_axis(-turned).matrix() * x.rot;
            }
            let w = &mut self.wrench[6 * i..6 * i + 6];
            for k in 0..3 {
                w[k] = force * moved[k];
                w[3 + k] = moment * turned[k];
            }
        }
    }

    /// The mean position of the anchors (None before every sole has one).
    pub fn centre(&self) -> Option<nalgebra::Vector3<f64>> {
        let w = 1.0 / self.poses.len().max(1) as f64;
        self.poses
            .iter()
            .try_fold(nalgebra::Vector3::zeros(), |c, p| {
                Some(c + p.as_ref()?.trans * w)
            })
    }

    /// w* of the last [`Anchors::update`], six entries a sole.
    pub fn wrench(&self) -> &[f64] {
        &self.wrench
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{builtin, BaseKind};

    /// The built-in humanoid's soles after the base moved by `dx` along x and turned by
    /// `yaw` about z from the stance.
    fn aim(anchors: &mut Anchors, model: &Model, dx: f64, yaw: f64) -> Vec<f64> {
        let mut q = builtin::humanoid_stance(model);
        q[0] += dx;
        q[5] = (0.5 * yaw).sin();
        q[6] = (0.5 * yaw).cos();
        let mut data = Data::new(model);
        kinematics::forward_kinematics(model, &mut data, &q);
        let soles = ["l_sole", "r_sole"].map(|f| model.frame_id(f).unwrap());
        anchors.update(model, &data, soles.into_iter(), (3000.0, 600.0));
        anchors.wrench().to_vec()
    }

    #[test]
    fn a_sole_is_pushed_back_by_its_stiffness_and_drags_its_anchor_beyond_the_leash() {
        let model = builtin::humanoid(BaseKind::Floating);
        let mut a = Anchors::new(2);
        assert!(aim(&mut a, &model, 0.0, 0.0).iter().all(|&w| w == 0.0));
        // 5 mm along x: the floor is asked to push each sole along +x (away from its anchor).
        let w = aim(&mut a, &model, 0.005, 0.0);
        for s in 0..2 {
            assert!((w[6 * s] - 3000.0 * 0.005).abs() < 1e-9, "{w:?}");
            assert!(
                w[6 * s + 1].abs() < 1e-9 && w[6 * s + 5].abs() < 1e-9,
                "{w:?}"
            );
        }
        // 0.1 m: held at the leash, the anchors dragged to 0.08 m; back to 0.09 m: 0.01 m.
        let w = aim(&mut a, &model, 0.1, 0.0);
        assert!((w[0] - 3000.0 * LEASH).abs() < 1e-9, "{w:?}");
        let w = aim(&mut a, &model, 0.09, 0.0);
        assert!((w[0] - 3000.0 * 0.01).abs() < 1e-9, "{w:?}");
        // Turned about z: the moment follows k_m θ up to the leash (the soles also moved).
        a.reset();
        aim(&mut a, &model, 0.0, 0.0);
        let w = aim(&mut a, &model, 0.0, 0.02);
        assert!((w[5] - 600.0 * 0.02).abs() < 1e-9, "{w:?}");
        let w = aim(&mut a, &model, 0.0, 0.3);
        assert!((w[5] - 600.0 * LEASH_TURN).abs() < 1e-9, "{w:?}");
        let w = aim(&mut a, &model, 0.0, 0.28);
        assert!((w[5] - 600.0 * (LEASH_TURN - 0.02)).abs() < 1e-9, "{w:?}");
        // Lost: the anchor follows the sole; back, it stays where the sole was set down.
        a.set_lost(0, true);
        assert!(aim(&mut a, &model, 0.0, 0.0)[..6].iter().all(|&w| w == 0.0));
        a.set_lost(0, false);
        let w = aim(&mut a, &model, 0.004, 0.0);
        assert!((w[0] - 3000.0 * 0.004).abs() < 1e-9, "{w:?}");
    }
}
