//! The realism knobs at work: model mismatch (the plant's true inertias), joint friction,
//! sensor noise and command delay. Everything random draws from one seeded SplitMix64.

use crate::config::{JointFriction, Knobs, SensorNoise};
use crate::response::{Dynamics, ImpulseResponse};
use crate::PlantError;
use controller::model::configuration::SplitMix64;
use controller::model::{Inertia, Model};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The plant's true model: a clone of the nominal one with every link's inertia scaled by
/// `mass_scale` and the payload's point mass merged into its link's body.
pub(crate) fn true_model(nominal: &Model, knobs: &Knobs) -> Result<Model, PlantError> {
    let mut model = nominal.clone();
    if knobs.mass_scale != 1.0 {
        for b in &mut model.bodies {
            b.inertia.mass *= knobs.mass_scale;
            b.inertia.inertia_com *= knobs.mass_scale;
        }
    }
    if let Some(p) = &knobs.payload {
        let frame = model
            .frame_id(&p.link)
            .ok_or_else(|| PlantError::UnknownPayloadLink(p.link.clone()))?;
        let f = &model.frames[frame];
        let point = Inertia {
            mass: p.mass,
            com: f.placement.act_point(&Vector3::from(p.offset)),
            inertia_com: Matrix3::zeros(),
        };
        let body = &mut model.bodies[f.body];
        body.inertia = body.inertia.merged(&point);
    }
    model.total_mass = model.bodies.iter().map(|b| b.inertia.mass).sum();
    Ok(model)
}

/// Projected Gauss–Seidel sweeps of the friction solve: enough for the coupling of a
/// humanoid's joints to settle at 1 ms, and a fixed number keeps runs deterministic.
const FRICTION_SWEEPS: usize = 8;

/// The joint friction solve with its preallocated impulses. It also carries a step's
/// implicit joint damping (a drive's damping mode), solved as extra viscous friction.
#[derive(Clone, Debug)]
pub(crate) struct Friction {
    params: JointFriction,
    /// Velocity index of joint 0.
    v0: usize,
    impulse: Vec<f64>,
    /// The damping's share of the last substep's impulse per joint, N·m·s.
    damping_impulse: Vec<f64>,
}

impl Friction {
    pub(crate) fn new(model: &Model, params: JointFriction) -> Self {
        let na = model.joint_names.len();
        Self {
            params,
            v0: model.nv - na,
            impulse: vec![0.0; na],
            damping_impulse: vec![0.0; na],
        }
    }

    /// The implicit damping's impulse per joint in the last [`apply`](Self::apply), N·m·s
    /// (zero when it had no damping).
    pub(crate) fn damping_impulse(&self) -> &[f64] {
        &self.damping_impulse
    }

    /// Apply the friction impulses of one substep of length `h` to the new velocity `v`.
    /// Joint by joint, with u the joint's velocity without its own friction impulse and
    /// g = (G)_jj, the new velocity v' = u + g p and the impulse p = −h φ(v') (φ the friction
    /// law) are solved exactly: stick (or creep in the linear zone) if that needs no more
    /// than the Coulomb bound, otherwise slide with the bound.
    ///
    /// `damping` (N·m·s/rad, ≥ 0) adds −damping·v' to every joint's viscous friction: the
    /// damping on the new velocity, (A + h·damping·SᵀS) v' = A u in the limit of the
    /// sweeps. Each joint's update minimises ½ v'ᵀA v' + (h/2) c v'_j² exactly over its
    /// impulse, so every sweep takes kinetic energy out, whatever the gain.
    pub(crate) fn apply(
        &mut self,
        response: &mut ImpulseResponse,
        dynamics: &Dynamics,
        v: &mut [f64],
        h: f64,
        damping: f64,
    ) {
        let JointFriction {
            coulomb,
            coulomb_velocity,
            ..
        } = self.params;
        // Exactly the configured coefficient without damping (x + 0.0 == x for x ≥ 0).
        let viscous = self.params.viscous + damping;
        self.damping_impulse.fill(0.0);
        if viscous == 0.0 && coulomb == 0.0 {
            return;
        }
        let bound = h * coulomb;
        self.impulse.fill(0.0);
        for _ in 0..FRICTION_SWEEPS {
            for j in 0..self.impulse.len() {
                let iv = self.v0 + j;
                let col = response.column(dynamics, j);
                let g = col[iv];
                let u = v[iv] - g * self.impulse[j];
                // The velocity the friction law lets through: inside the stick (or creep)
                // zone if it can hold there, else sliding against the full bound.
                let held = if coulomb_velocity > 0.0 {
                    u / (1.0 + g * h * (viscous + coulomb / coulomb_velocity))
                } else {
                    0.0
                };
                let sticks = if coulomb_velocity > 0.0 {
                    held.abs() <= coulomb_velocity
                } else {
                    u.abs() <= g * bound
                };
                let vj = if sticks {
                    held
                } else {
                    (u - g * bound * u.signum()) / (1.0 + g * h * viscous)
                };
                let p = (vj - u) / g;
                if damping > 0.0 {
                    // p = −h (coulomb part + viscous·vj): the damping's share is −h·damping·vj.
                    self.damping_impulse[j] = -h * damping * vj;
                }
                let dp = p - self.impulse[j];
                for (x, c) in v.iter_mut().zip(col) {
                    *x += c * dp;
                }
                self.impulse[j] = p;
            }
        }
    }
}

/// Gaussian sensor noise from a seeded generator.
#[derive(Clone, Debug)]
pub(crate) struct Noise {
    std: SensorNoise,
    seed: u64,
    rng: SplitMix64,
}

impl Noise {
    pub(crate) fn new(std: SensorNoise, seed: u64) -> Self {
        Self {
            std,
            seed,
            rng: SplitMix64::new(seed),
        }
    }

    /// Restart the generator from the seed.
    pub(crate) fn reseed(&mut self) {
        self.rng = SplitMix64::new(self.seed);
    }

    /// A standard normal sample (Box–Muller, one of the pair).
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.rng.uniform(); // (0, 1]: ln is finite
        let u2 = self.rng.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn noisy(&mut self, x: f64, std: f64) -> f64 {
        if std == 0.0 {
            x
        } else {
            x + std * self.normal()
        }
    }

    /// Measured (q, v) from the true ones: a copy, plus noise where enabled. Joints come
    /// after a floating base's 7 (q) and 6 (v) coordinates.
    pub(crate) fn measure(
        &mut self,
        floating: bool,
        q: &[f64],
        v: &[f64],
        q_meas: &mut [f64],
        v_meas: &mut [f64],
    ) {
        q_meas.copy_from_slice(q);
        v_meas.copy_from_slice(v);
        if !self.std.enabled() {
            return;
        }
        let s = self.std;
        let (jq, jv) = if floating { (7, 6) } else { (0, 0) };
        if floating {
            for k in 0..3 {
                q_meas[k] = self.noisy(q[k], s.base_position);
                v_meas[k] = self.noisy(v[k], s.base_linear_velocity);
                v_meas[3 + k] = self.noisy(v[3 + k], s.base_angular_velocity);
            }
            if s.base_orientation != 0.0 {
                let mut d = [0.0; 3];
                for x in &mut d {
                    *x = s.base_orientation * self.normal();
                }
                let rot = UnitQuaternion::from_quaternion(Quaternion::new(q[6], q[3], q[4], q[5]));
                let r = (rot * UnitQuaternion::from_scaled_axis(Vector3::from(d))).into_inner();
                q_meas[3..7].copy_from_slice(&[r.i, r.j, r.k, r.w]);
            }
        }
        for (m, &x) in q_meas[jq..].iter_mut().zip(&q[jq..]) {
            *m = self.noisy(x, s.joint_position);
        }
        for (m, &x) in v_meas[jv..].iter_mut().zip(&v[jv..]) {
            *m = self.noisy(x, s.joint_velocity);
        }
    }
}

/// A ring of the last `delay` commands, preallocated: the command applied at cycle k is
/// the one received at cycle k − delay (zero before any was received).
#[derive(Clone, Debug)]
pub(crate) struct CommandDelay {
    na: usize,
    delay: usize,
    slots: Vec<f64>,
    head: usize,
}

impl CommandDelay {
    pub(crate) fn new(na: usize, delay: usize) -> Self {
        Self {
            na,
            delay,
            slots: vec![0.0; na * delay],
            head: 0,
        }
    }

    /// The torque to apply this cycle when `tau` is received (nothing is stored yet).
    pub(crate) fn applied<'a>(&'a self, tau: &'a [f64]) -> &'a [f64] {
        if self.delay == 0 {
            tau
        } else {
            &self.slots[self.head * self.na..(self.head + 1) * self.na]
        }
    }

    /// The cycle succeeded: store `tau` in place of the command just applied.
    pub(crate) fn commit(&mut self, tau: &[f64]) {
        if self.delay > 0 {
            self.slots[self.head * self.na..(self.head + 1) * self.na].copy_from_slice(tau);
            self.head = (self.head + 1) % self.delay;
        }
    }

    /// Forget every command (reset).
    pub(crate) fn clear(&mut self) {
        self.slots.fill(0.0);
        self.head = 0;
    }
}
