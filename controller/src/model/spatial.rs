//! Spatial algebra in world-aligned coordinates (Featherstone, "Rigid Body Dynamics
//! Algorithms", ch. 2), with Pinocchio's ordering: linear part first, angular second.
//!
//! A motion vector `(v, ω)` is expressed at the world origin, so the velocity of a point
//! `p` of the body is `v + ω × p`. Forces `(f, n)` are likewise moments about the origin.
//! Working at one fixed point lets the composite-body quantities of CRBA and the COM sum
//! without any change of frame.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A rigid transform: `x_parent = rot * x_child + trans`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    pub rot: Matrix3<f64>,
    pub trans: Vector3<f64>,
}

impl Se3 {
    pub fn identity() -> Self {
        Self {
            rot: Matrix3::identity(),
            trans: Vector3::zeros(),
        }
    }

    /// URDF `<origin xyz rpy>`: R = Rz(yaw) Ry(pitch) Rx(roll).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let rot = *nalgebra::Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).matrix();
        Self {
            rot,
            trans: Vector3::from(xyz),
        }
    }

    /// Free-flyer placement from `[x, y, z, qx, qy, qz, qw]`; the quaternion is normalised.
    pub fn from_free_flyer(q: &[f64]) -> Self {
        let quat = nalgebra::Quaternion::new(q[6], q[3], q[4], q[5]);
        let rot = *UnitQuaternion::from_quaternion(quat)
            .to_rotation_matrix()
            .matrix();
        Self {
            rot,
            trans: Vector3::new(q[0], q[1], q[2]),
        }
    }

    /// `self * other`.
    #[inline]
    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            rot: self.rot * other.rot,
            trans: self.trans + self.rot * other.trans,
        }
    }

    #[inline]
    pub fn act_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.trans + self.rot * p
    }
}

/// Rotation by `angle` about the unit `axis` (Rodrigues' formula).
#[inline]
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// The rotation vector (axis × angle, |·| ≤ π) of a rotation matrix: the inverse of
/// [`axis_angle`]. θ = atan2(|s|, (tr − 1)/2) with s = axis sin θ from the skew part, so a
/// product R Rᵀ whose trace rounds above 3 gives ≈ 0, not acos(> 1) = NaN; near π, where s
/// vanishes, the axis comes from the symmetric part (R + Rᵀ)/2 = cos θ I + (1 − cos θ) a aᵀ.
pub fn log3(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = 0.5
        * Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
    let (sin, cos) = (s.norm(), (0.5 * (r.trace() - 1.0)).clamp(-1.0, 1.0));
    let angle = sin.atan2(cos);
    if cos > 0.0 || sin > 1e-6 {
        // θ / sin θ, → 1 at the identity.
        return if sin < 1e-12 { s } else { s * (angle / sin) };
    }
    let k = (0..3)
        .max_by(|&i, &j| r[(i, i)].total_cmp(&r[(j, j)]))
        .unwrap_or(0);
    let b = 0.5 * (r + r.transpose());
    let mut axis = Vector3::new(b[(0, k)], b[(1, k)], b[(2, k)]);
    axis[k] -= cos;
    let n = axis.norm();
    if n == 0.0 || !n.is_finite() {
        return Vector3::zeros();
    }
    axis /= n;
    if axis.dot(&s) < 0.0 {
        axis = -axis;
    }
    axis * angle
}

/// A spatial motion (twist or acceleration) at the world origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    pub lin: Vector3<f64>,
    pub ang: Vector3<f64>,
}

impl Motion {
    pub fn zero() -> Self {
        Self::default()
    }

    #[inline]
    pub fn new(lin: Vector3<f64>, ang: Vector3<f64>) -> Self {
        Self { lin, ang }
    }

    /// Linear velocity (or spatial acceleration) of the point `p`: `lin + ang × p`.
    #[inline]
    pub fn at_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.lin + self.ang.cross(p)
    }

    /// `self × m` (motion cross product).
    #[inline]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion {
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
            ang: self.ang.cross(&m.ang),
        }
    }

    /// `self ×* f` (force cross product).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            lin: self.ang.cross(&f.lin),
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
        }
    }

    /// The power pairing `self · f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.lin.dot(&f.lin) + self.ang.dot(&f.ang)
    }

    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            lin: self.lin * s,
            ang: self.ang * s,
        }
    }
}

impl std::ops::Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}

impl std::ops::AddAssign for Motion {
    #[inline]
    fn add_assign(&mut self, o: Motion) {
        self.lin += o.lin;
        self.ang += o.ang;
    }
}

/// A spatial force (wrench or momentum) about the world origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    pub lin: Vector3<f64>,
    pub ang: Vector3<f64>,
}

impl std::ops::Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}

impl std::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.lin += o.lin;
        self.ang += o.ang;
    }
}

/// Inertia of a body in its own frame: mass, centre of mass, rotational inertia about it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia_com: Matrix3<f64>,
}

impl Inertia {
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia_com: Matrix3::zeros(),
        }
    }

    /// The same body seen from the frame `x` (its frame expressed in `x`'s parent).
    pub fn transformed(&self, x: &Se3) -> Inertia {
        Inertia {
            mass: self.mass,
            com: x.act_point(&self.com),
            inertia_com: x.rot * self.inertia_com * x.rot.transpose(),
        }
    }

    /// Sum of two rigidly attached bodies expressed in the same frame (parallel axis theorem).
    pub fn merged(&self, other: &Inertia) -> Inertia {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertia::zero();
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |i: &Inertia| {
            let d = i.com - com;
            i.inertia_com + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
        };
        Inertia {
            mass,
            com,
            inertia_com: shift(self) + shift(other),
        }
    }
}

/// Spatial inertia about the world origin in its summable form:
/// mass `m`, first moment `mc = m c` and rotational inertia `io` about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldInertia {
    pub m: f64,
    pub mc: Vector3<f64>,
    pub io: Matrix3<f64>,
}

impl WorldInertia {
    pub fn zero() -> Self {
        Self {
            m: 0.0,
            mc: Vector3::zeros(),
            io: Matrix3::zeros(),
        }
    }

    /// The body inertia `local` carried by a body placed at `omi`.
    #[inline]
    pub fn from_body(local: &Inertia, omi: &Se3) -> Self {
        let c = omi.act_point(&local.com);
        let ic = omi.rot * local.inertia_com * omi.rot.transpose();
        let io = ic + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * local.mass;
        Self {
            m: local.mass,
            mc: c * local.mass,
            io,
        }
    }

    /// Momentum `I v` of a motion `v` (both at the world origin).
    #[inline]
    pub fn mul(&self, v: &Motion) -> Force {
        Force {
            lin: v.lin * self.m + v.ang.cross(&self.mc),
            ang: self.mc.cross(&v.lin) + self.io * v.ang,
        }
    }
}

impl std::ops::AddAssign for WorldInertia {
    #[inline]
    fn add_assign(&mut self, o: WorldInertia) {
        self.m += o.m;
        self.mc += o.mc;
        self.io += o.io;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log3_inverts_axis_angle_over_the_whole_range() {
        let axes = [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.6, -0.8, 0.0),
            Vector3::new(1.0, 2.0, -2.0) / 3.0,
            Vector3::new(-0.36, 0.48, 0.8),
        ];
        let pi = std::f64::consts::PI;
        for a in axes {
            for angle in [1e-12, 1e-7, 0.04, 0.3, 1.5, 3.0, pi - 1e-5, pi - 1e-8] {
                let got = log3(&axis_angle(&a, angle));
                assert!((got - a * angle).norm() < 1e-7, "{a} {angle}: {got}");
            }
            // At π both signs are the same rotation.
            let got = log3(&axis_angle(&a, pi));
            assert!((got.norm() - pi).abs() < 1e-9 && got.normalize().dot(&a).abs() > 1.0 - 1e-9);
        }
        // The identity with its trace rounded above 3, and R Rᵀ of a rotation.
        assert_eq!(
            log3(&(Matrix3::identity() * (1.0 + 1e-15))),
            Vector3::zeros()
        );
        let r = axis_angle(&axes[2], 0.7);
        assert!(log3(&(r * r.transpose())).norm() < 1e-15);
    }
}
