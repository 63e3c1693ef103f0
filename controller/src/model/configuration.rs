//! Configuration space: neutral configuration, integration on the free-flyer's Lie group,
//! validation of q and v, random configurations for tests.

use super::{JointKind, Model};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// A rejected configuration or velocity vector.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    #[error("{what} has {got} entries, the model needs {expected}")]
    Length {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("{what}[{index}] is not finite")]
    NotFinite { what: &'static str, index: usize },
    #[error("the base quaternion q[3..7] has norm {0}, expected 1")]
    Quaternion(f64),
}

/// q at rest: zero joints, identity base orientation.
pub fn neutral(model: &Model) -> Vec<f64> {
    let mut q = vec![0.0; model.nq];
    if model.is_floating() {
        q[6] = 1.0;
    }
    q
}

/// Check a vector's length and that it is finite.
pub fn check_vector(what: &'static str, x: &[f64], expected: usize) -> Result<(), ConfigError> {
    if x.len() != expected {
        return Err(ConfigError::Length {
            what,
            got: x.len(),
            expected,
        });
    }
    match x.iter().position(|e| !e.is_finite()) {
        Some(index) => Err(ConfigError::NotFinite { what, index }),
        None => Ok(()),
    }
}

/// Check q (length, finite, unit base quaternion to 1e-6).
pub fn check_configuration(model: &Model, q: &[f64]) -> Result<(), ConfigError> {
    check_vector("q", q, model.nq)?;
    if model.is_floating() {
        let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        if (n - 1.0).abs() > 1e-6 {
            return Err(ConfigError::Quaternion(n));
        }
    }
    Ok(())
}

/// q_out = q ⊕ v dt: joints add, the free-flyer moves along the twist (v_lin, ω) held
/// constant in the base frame for dt (SE(3) exponential), quaternion renormalised.
pub fn integrate(model: &Model, q: &[f64], v: &[f64], dt: f64, q_out: &mut [f64]) {
    for b in &model.bodies {
        match b.joint {
            JointKind::Fixed => {}
            JointKind::FreeFlyer => {
                let (iq, iv) = (b.idx_q, b.idx_v);
                let rot = UnitQuaternion::from_quaternion(Quaternion::new(
                    q[iq + 6],
                    q[iq + 3],
                    q[iq + 4],
                    q[iq + 5],
                ));
                let lin = Vector3::new(v[iv], v[iv + 1], v[iv + 2]) * dt;
                let ang = Vector3::new(v[iv + 3], v[iv + 4], v[iv + 5]) * dt;
                let (dp, drot) = se3_exp(&lin, &ang);
                let p = Vector3::new(q[iq], q[iq + 1], q[iq + 2]) + rot * dp;
                let r = (rot * drot).into_inner().normalize();
                q_out[iq..iq + 3].copy_from_slice(p.as_slice());
                q_out[iq + 3] = r.i;
                q_out[iq + 4] = r.j;
                q_out[iq + 5] = r.k;
                q_out[iq + 6] = r.w;
            }
            JointKind::Revolute { .. } | JointKind::Prismatic { .. } => {
                q_out[b.idx_q] = q[b.idx_q] + v[b.idx_v] * dt;
            }
        }
    }
}

/// exp of the twist (v, ω) in se(3): translation V(ω) v and rotation exp(ω).
fn se3_exp(v: &Vector3<f64>, w: &Vector3<f64>) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let rot = UnitQuaternion::from_scaled_axis(*w);
    let th = w.norm();
    let (a, b) = if th < 1e-6 {
        (0.5 - th * th / 24.0, 1.0 / 6.0 - th * th / 120.0)
    } else {
        (
            (1.0 - th.cos()) / (th * th),
            (th - th.sin()) / (th * th * th),
        )
    };
    let wv = w.cross(v);
    (v + wv * a + w.cross(&wv) * b, rot)
}

/// A random configuration inside the joint limits (unbounded joints in [−π, π]), base
/// position in [−1, 1]³ and a random unit quaternion; `uniform` yields numbers in [0, 1).
pub fn random_configuration(model: &Model, mut uniform: impl FnMut() -> f64) -> Vec<f64> {
    let mut q = neutral(model);
    let mut j = 0;
    for b in &model.bodies {
        match b.joint {
            JointKind::Fixed => {}
            JointKind::FreeFlyer => {
                for k in 0..3 {
                    q[b.idx_q + k] = 2.0 * uniform() - 1.0;
                }
                let mut quat = [0.0; 4];
                for e in &mut quat {
                    *e = 2.0 * uniform() - 1.0;
                }
                let n = quat.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-9);
                for k in 0..4 {
                    q[b.idx_q + 3 + k] = quat[k] / n;
                }
            }
            _ => {
                let l = &model.limits[j];
                let (lo, hi) = if l.lower.is_finite() && l.upper.is_finite() {
                    (l.lower, l.upper)
                } else {
                    (-std::f64::consts::PI, std::f64::consts::PI)
                };
                q[b.idx_q] = lo + (hi - lo) * uniform();
                j += 1;
            }
        }
    }
    q
}

pub use crate::linalg::SplitMix64;
