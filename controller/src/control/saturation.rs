//! Torque limits that keep the higher levels intact: when the sum of the levels' torques
//! would exceed a joint's effort, the lowest contributions are scaled down first (a lower
//! level's torque lies in the null space of every level above it, Eq. 19–20, so scaling it
//! leaves their accelerations untouched). Only when the top contributions alone exceed the
//! limits is the sum clipped, and that is reported.

use nalgebra::DMatrix;

/// What the limits did this cycle.
#[derive(Clone, Debug, Default)]
pub struct Saturation {
    /// Scale applied to each contribution, top first (1: untouched).
    pub scale: Vec<f64>,
    /// Joints whose unlimited torque exceeded their effort.
    pub joint: Vec<bool>,
    /// How many joints exceeded their effort.
    pub joints_over: usize,
    /// The top contributions alone exceeded the limits: the sum was clipped.
    pub clipped: bool,
}

impl Saturation {
    pub fn new(contributions: usize, n: usize) -> Self {
        Saturation {
            scale: vec![1.0; contributions],
            joint: vec![false; n],
            joints_over: 0,
            clipped: false,
        }
    }

    /// Which joints of `total` exceed their effort, nothing scaled (the contact step keeps
    /// the limits itself, [`Contact::give_way`](super::contact::Contact::give_way)).
    /// Whether any does.
    pub fn flag(&mut self, total: &[f64], effort: &[f64]) -> bool {
        self.scale.fill(1.0);
        self.clipped = false;
        self.joints_over = 0;
        for ((flag, t), e) in self.joint.iter_mut().zip(total).zip(effort) {
            *flag = t.abs() > *e;
            self.joints_over += *flag as usize;
        }
        self.joints_over > 0
    }
}

fn within(x: &[f64], effort: &[f64]) -> bool {
    x.iter().zip(effort).all(|(t, e)| t.abs() <= *e)
}

/// Limit `total` (= Σ of the columns of `parts`, top first) to |τ_j| ≤ `effort[j]` by scaling
/// the lowest columns first; column 0 (the base torque: h for a fixed base) is never scaled.
///
/// Not continuous where removing a part moves another joint over its limit: the first
/// stage that fits can then jump from a low part to a high one as the state moves (a
/// 70 N·m step on the humanoid, docs/continuity.md, "Engaged by a lead").
/// With contact cones the hierarchy leaves the limits to the contact step's QP instead.
pub fn saturate(parts: &DMatrix<f64>, effort: &[f64], total: &mut [f64], out: &mut Saturation) {
    if !out.flag(total, effort) {
        return;
    }
    for k in (1..parts.ncols()).rev() {
        let part = parts.column(k);
        let part = part.as_slice();
        // total − part: what is left with this part removed (the ones below are gone).
        for (t, p) in total.iter_mut().zip(part) {
            *t -= p;
        }
        if within(total, effort) {
            // The largest s in [0, 1] with |rest + s part| ≤ effort on every joint.
            let mut s = 1.0f64;
            for ((r, p), e) in total.iter().zip(part).zip(effort) {
                if *p > 0.0 {
                    s = s.min((e - r) / p);
                } else if *p < 0.0 {
                    s = s.min((-e - r) / p);
                }
            }
            let s = s.clamp(0.0, 1.0);
            for (t, p) in total.iter_mut().zip(part) {
                *t += s * p;
            }
            out.scale[k] = s;
            return;
        }
        out.scale[k] = 0.0;
    }
    for (t, e) in total.iter_mut().zip(effort) {
        *t = t.clamp(-e, *e);
    }
    out.clipped = true;
}
