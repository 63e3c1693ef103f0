//! The plant: a rigid-body simulator that stands in for a robot's hardware
//! (docs/architecture.md, "The plant"), on the controller library's model and dynamics.
//!
//! Each [`Plant::step`] applies the actuated joint torques for one control period `dt`,
//! in `substeps` substeps of semi-implicit (symplectic) Euler: q̈ from the dynamics, then
//! v ← v + h q̈, then q ← q ⊕ h v (the base orientation moves on its quaternion).
//!
//! - **The ground** ([`Ground`]; soles `l_sole`, `r_sole` by default on a floating base).
//!   By default a rigid floor ([`FloorConfig`], the `floor` module): unilateral contact
//!   with Coulomb friction at each sole's four corners (sticking exactly, or creeping as
//!   compliant soles do), an impulse problem solved every substep, so feet lift, tip and
//!   slide; a fall (base too low, a sole tipped) is detected ([`Plant::fallen`]). Or
//!   anchored supports, rigid bilateral constraints that hold each sole at its pose at
//!   reset (`controller::model::contact`, Baumgarte drift correction): the model the
//!   control law assumes. Either way each sole reports its
//!   wrench and flags what a real robot would not survive ([`SupportFlags`], counted in
//!   [`SupportCounters`]). Only the soles touch the ground: other links pass through it.
//! - **Hard stops**: the URDF position limits are inelastic end stops, solved as
//!   momentum-conserving impulses that keep the supports; every cycle of contact is
//!   counted per joint with the overshoot it prevented ([`JointCounters`]).
//! - **Realism knobs** ([`Knobs`]): model mismatch (mass scale, payload), joint friction
//!   (implicit viscous and Coulomb; [`Plant::step_damped`] adds a drive's damping the
//!   same way), sensor noise on the measured state, command delay,
//!   torque limits. All off by default; the noise is seeded and re-seeded at reset, so
//!   runs are bit-identical.
//!
//! After [`Plant::new`] nothing allocates, and a failed call changes nothing.
//!
//! ```
//! use controller::model::{builtin, BaseKind};
//! use plant::{Plant, PlantConfig};
//!
//! let model = builtin::humanoid(BaseKind::Floating);
//! let mut plant = Plant::new(&model, PlantConfig::default())?; // l_sole, r_sole on the floor
//! let tau = vec![0.0; plant.na()];
//! for _ in 0..10 {
//!     plant.step_damped(&tau, 5.0)?; // zero torque, a drive's damping at 5 N·m·s/rad
//! }
//! assert_eq!(plant.cycle(), 10);
//! let left = &plant.supports()[0];
//! println!("{}: {:?} N, flags {:?}", left.name(), left.state().force, left.state().flags);
//! println!("hard-stop contacts: {}", plant.joint_counters().total_hard_stops());
//! # Ok::<(), plant::PlantError>(())
//! ```

#![warn(missing_docs)]

pub mod config;
mod error;
pub mod floor;
pub mod ground_args;
mod knobs;
pub mod limits;
mod response;
pub mod support;

pub use config::{Baumgarte, Ground, JointFriction, Knobs, Payload, PlantConfig, SensorNoise};
pub use error::PlantError;
pub use floor::{FallDetection, FloorConfig};
pub use ground_args::{GroundArgs, Supports};
pub use limits::JointCounters;
pub use support::{
    SoleRect, Support, SupportCounters, SupportExtremes, SupportFlags, SupportState,
};

use controller::model::configuration::{self, check_configuration, check_vector};
use controller::model::contact::{constrained_forward_dynamics, ContactData};
use controller::model::{com, dynamics, kinematics, Data, FrameId, Model};
use floor::Floor;
use knobs::{CommandDelay, Friction, Noise};
use response::{Dynamics, ImpulseResponse};
use support::FloorCycle;

/// How deep a sole corner may start inside the floor at reset, m.
const START_PENETRATION: f64 = 1e-3;

/// Shift a floating base's height so that the lowest sole corner is on the floor.
fn on_floor(model: &Model, data: &mut Data, floor: &Floor, q: &mut [f64]) {
    if model.is_floating() {
        kinematics::forward_kinematics(model, data, q);
        if let Some(gap) = floor.lowest_gap(data) {
            q[2] -= gap;
        }
    }
}

/// The simulator: the true model, its state, supports, limits and knobs.
#[derive(Clone, Debug)]
pub struct Plant {
    model: Model,
    data: Data,
    contact_data: ContactData,
    config: PlantConfig,
    supports: Vec<Support>,
    support_frames: Vec<FrameId>,
    /// The floor, or `None` for anchored supports.
    floor: Option<Floor>,
    /// This cycle's floor results per sole (summed over substeps).
    floor_cycle: Vec<FloorCycle>,
    /// Fall threshold of the base height above the floor, m (set at reset).
    fall_height: f64,
    /// First cycle at which the robot was fallen since the last reset.
    fell_at: Option<u64>,
    /// The hard stops of a substep as rows of the floor's problem.
    stop_rows: Vec<floor::Stop>,
    limits: limits::JointLimits,
    response: ImpulseResponse,
    friction: Friction,
    noise: Noise,
    delay: CommandDelay,
    cycle: u64,
    q: Vec<f64>,
    v: Vec<f64>,
    q_meas: Vec<f64>,
    v_meas: Vec<f64>,
    /// The actuated torque applied in the last cycle (after delay and clipping).
    applied: Vec<f64>,
    // Scratch of one step, so a failed step leaves the state untouched.
    tau_cmd: Vec<f64>,
    q_work: Vec<f64>,
    v_work: Vec<f64>,
    q_next: Vec<f64>,
    tau_full: Vec<f64>,
    gamma: Vec<f64>,
    wrench_sum: Vec<f64>,
    /// The implicit damping's impulse per joint summed over a step's substeps, N·m·s.
    damping_sum: Vec<f64>,
}

impl Plant {
    /// A plant on `model`'s kinematics with the true inertias given by the mismatch knobs,
    /// at the neutral configuration (clamped into the joint limits) at rest.
    pub fn new(model: &Model, config: PlantConfig) -> Result<Plant, PlantError> {
        config.validate()?;
        let model = knobs::true_model(model, &config.knobs)?;
        let names: Vec<String> = match &config.supports {
            Some(list) => list.clone(),
            None if model.is_floating() => {
                for n in ["l_sole", "r_sole"] {
                    if model.frame_id(n).is_none() {
                        return Err(PlantError::NoDefaultSupports(n.to_string()));
                    }
                }
                vec!["l_sole".to_string(), "r_sole".to_string()]
            }
            None => Vec::new(),
        };
        let mut supports: Vec<Support> = Vec::with_capacity(names.len());
        for n in &names {
            if supports.iter().any(|s| s.name() == n) {
                return Err(PlantError::DuplicateContactFrame(n.clone()));
            }
            let rect = config
                .sole_rects
                .iter()
                .find(|(name, _)| name == n)
                .map(|(_, r)| *r);
            supports.push(Support::new(&model, n, rect)?);
        }
        for (n, _) in &config.sole_rects {
            if !names.contains(n) {
                return Err(PlantError::UnknownContactFrame(n.clone()));
            }
        }
        let floor = match config.ground {
            // Without soles nothing touches the floor.
            Ground::Floor(f) if !supports.is_empty() => {
                let mut soles = Vec::with_capacity(supports.len());
                for s in &supports {
                    let r = s
                        .sole()
                        .ok_or_else(|| PlantError::NoSoleGeometry(s.name().to_string()))?;
                    soles.push((s.frame(), r.corners()));
                }
                let na = model.joint_names.len();
                Some(Floor::new(
                    &model,
                    f,
                    config.friction_coefficient,
                    &soles,
                    na,
                ))
            }
            _ => None,
        };
        // Anchored supports are constraints of the dynamics; the floor acts by impulses.
        let nc = if floor.is_some() { 0 } else { supports.len() };
        let na = model.joint_names.len();
        let limits = limits::JointLimits::new(&model, config.knobs.torque_limits);
        let mut q0 = configuration::neutral(&model);
        for (j, l) in model.limits.iter().enumerate() {
            let i = model.nq - na + j;
            q0[i] = q0[i].clamp(l.lower, l.upper);
        }
        let mut data = Data::new(&model);
        if let Some(f) = &floor {
            on_floor(&model, &mut data, f, &mut q0);
        }
        let v0 = vec![0.0; model.nv];
        let mut plant = Plant {
            data,
            contact_data: ContactData::new(&model, nc),
            support_frames: supports.iter().map(Support::frame).collect(),
            floor_cycle: vec![FloorCycle::default(); supports.len()],
            floor,
            fall_height: 0.0,
            fell_at: None,
            stop_rows: Vec::with_capacity(na),
            supports,
            limits,
            response: ImpulseResponse::new(&model, nc),
            friction: Friction::new(&model, config.knobs.friction),
            noise: Noise::new(config.knobs.noise, config.knobs.seed),
            delay: CommandDelay::new(na, config.knobs.delay_cycles),
            cycle: 0,
            q: q0.clone(),
            v: v0.clone(),
            q_meas: q0.clone(),
            v_meas: v0.clone(),
            applied: vec![0.0; na],
            tau_cmd: vec![0.0; na],
            q_work: q0.clone(),
            v_work: v0.clone(),
            q_next: q0.clone(),
            tau_full: v0.clone(),
            gamma: vec![0.0; 6 * nc],
            wrench_sum: vec![0.0; 6 * nc],
            damping_sum: vec![0.0; na],
            config,
            model,
        };
        plant.reset(&q0, &v0)?;
        Ok(plant)
    }

    /// Restart at (q0, v0): time and every counter to zero, the supports anchored where
    /// their frames are at q0 (the floor: its warm start forgotten, the fall threshold
    /// set), the command delay emptied, the noise generator re-seeded. q0 must be a valid
    /// configuration inside the joint limits, with the base above the floor.
    pub fn reset(&mut self, q0: &[f64], v0: &[f64]) -> Result<(), PlantError> {
        check_configuration(&self.model, q0)?;
        check_vector("v", v0, self.model.nv)?;
        if let Some(j) = self.limits.first_outside(q0) {
            let l = &self.model.limits[j];
            return Err(PlantError::OutsideLimits {
                joint: self.model.joint_names[j].clone(),
                value: q0[self.model.nq - self.na() + j],
                lower: l.lower,
                upper: l.upper,
            });
        }
        let mut fall_height = 0.0;
        if let (Some(f), true) = (&self.floor, self.model.is_floating()) {
            let (floor, base) = (f.config().height, q0[2]);
            if base < floor {
                return Err(PlantError::FloorAboveBase { floor, base });
            }
            fall_height = f.config().fall.base_height.unwrap_or(0.5 * (base - floor));
            if fall_height >= base - floor {
                let (fall, base) = (fall_height, base - floor);
                return Err(PlantError::FallHeightAboveBase { fall, base });
            }
        }
        kinematics::forward_kinematics(&self.model, &mut self.data, q0);
        if let Some(gap) = self.floor.as_ref().and_then(|f| f.lowest_gap(&self.data)) {
            if gap < -START_PENETRATION {
                // Leave the plant as it was.
                kinematics::forward_kinematics(&self.model, &mut self.data, &self.q);
                return Err(PlantError::SoleBelowFloor { depth: -gap });
            }
        }
        self.fall_height = fall_height;
        self.q.copy_from_slice(q0);
        self.v.copy_from_slice(v0);
        for s in &mut self.supports {
            s.anchor_here(&self.model, &self.data);
        }
        if let Some(f) = &mut self.floor {
            f.clear();
        }
        self.fell_at = None;
        self.cycle = 0;
        self.limits.clear();
        self.delay.clear();
        self.applied.fill(0.0);
        self.noise.reseed();
        self.measure();
        Ok(())
    }

    /// Advance one control period with the actuated joint torques `tau` (nv − base_nv
    /// entries, joint order of the model). On error nothing changes.
    pub fn step(&mut self, tau: &[f64]) -> Result<(), PlantError> {
        self.step_with(tau, 0.0)
    }

    /// [`step`](Self::step) with joint damping −kd·q̇ on every actuated joint added to
    /// `tau`, as a drive's damping mode applies it in its fast local loop: implicitly, on
    /// the new velocity of each substep (A + h·kd·SᵀS), solved with the joint friction
    /// before the stops and the floor. It takes energy out at any gain, where the torque
    /// −kd·q̇ held over the period ([`safe_damping`]) pumps a light joint mode I once
    /// kd > 2 I / h. It acts on the true velocity at once (no sensor noise, no command
    /// delay, no torque limit); [`applied_torque`](Self::applied_torque) includes its mean
    /// torque over the period. kd must be finite and ≥ 0; at kd = 0 this is exactly
    /// [`step`](Self::step).
    pub fn step_damped(&mut self, tau: &[f64], kd: f64) -> Result<(), PlantError> {
        if !(kd.is_finite() && kd >= 0.0) {
            return Err(PlantError::InvalidDamping { kd });
        }
        self.step_with(tau, kd)
    }

    /// One period with the command `tau` and the implicit damping gain `kd` (≥ 0).
    fn step_with(&mut self, tau: &[f64], kd: f64) -> Result<(), PlantError> {
        let na = self.na();
        if tau.len() != na {
            return Err(PlantError::TorqueLength {
                got: tau.len(),
                expected: na,
            });
        }
        if let Some(index) = tau.iter().position(|t| !t.is_finite()) {
            return Err(PlantError::TorqueNotFinite { index });
        }
        self.limits.begin();
        self.tau_cmd.copy_from_slice(self.delay.applied(tau));
        self.limits.clip(&mut self.tau_cmd);
        self.integrate(kd)?;
        if kd > 0.0 {
            let inv = 1.0 / self.config.dt;
            for (t, p) in self.tau_cmd.iter_mut().zip(&self.damping_sum) {
                *t += p * inv;
            }
        }
        std::mem::swap(&mut self.applied, &mut self.tau_cmd);
        std::mem::swap(&mut self.q, &mut self.q_work);
        std::mem::swap(&mut self.v, &mut self.v_work);
        self.cycle += 1;
        self.delay.commit(tau);
        self.limits.commit();
        if !self.supports.is_empty() {
            kinematics::forward_kinematics(&self.model, &mut self.data, &self.q);
        }
        let inv = 1.0 / self.config.substeps as f64;
        for (c, s) in self.supports.iter_mut().enumerate() {
            if self.floor.is_some() {
                let f = &mut self.floor_cycle[c];
                f.force *= inv;
                f.moment *= inv;
                s.record_floor(&self.model, &self.data, f);
            } else {
                let w = &mut self.wrench_sum[6 * c..6 * c + 6];
                w.iter_mut().for_each(|x| *x *= inv);
                s.record(&self.model, &self.data, w, self.config.friction_coefficient);
            }
        }
        if self.fell_at.is_none() && self.fallen() {
            self.fell_at = Some(self.cycle);
        }
        self.measure();
        Ok(())
    }

    /// Shift a floating base's height in `q` so that its lowest sole corner touches the
    /// floor (a pose to [`reset`](Self::reset) to, standing). Unchanged for a fixed base
    /// or anchored supports.
    pub fn place_on_floor(&mut self, q: &mut [f64]) -> Result<(), PlantError> {
        check_configuration(&self.model, q)?;
        if let Some(f) = &self.floor {
            on_floor(&self.model, &mut self.data, f, q);
            kinematics::forward_kinematics(&self.model, &mut self.data, &self.q);
        }
        Ok(())
    }

    /// True when the robot is down on the floor now: its base below the fall height above
    /// the floor, or a sole tipped past the fall angle ([`FallDetection`]). Always false
    /// for anchored supports and a fixed base.
    pub fn fallen(&self) -> bool {
        let Some(f) = &self.floor else {
            return false;
        };
        if !self.model.is_floating() {
            return false;
        }
        let cfg = f.config();
        self.q[2] - cfg.height < self.fall_height
            || self
                .supports
                .iter()
                .any(|s| s.state().tilt > cfg.fall.sole_tilt)
    }

    /// The first cycle (1-based: the cycle count after the step) at which
    /// [`fallen`](Self::fallen) held since the last reset.
    pub fn fell_at(&self) -> Option<u64> {
        self.fell_at
    }

    /// What the soles stand on: "floor", "anchored", or "none" without soles.
    pub fn ground_name(&self) -> &'static str {
        match (&self.floor, self.supports.is_empty()) {
            (Some(_), _) => "floor",
            (None, false) => "anchored",
            (None, true) => "none",
        }
    }

    /// Gauss–Seidel sweeps of the floor's last contact solve (0 without a floor).
    pub fn floor_sweeps(&self) -> usize {
        self.floor.as_ref().map_or(0, Floor::sweeps)
    }

    /// The substeps of one cycle from (q, v) into the scratch (q_work, v_work), summing the
    /// support wrenches into `wrench_sum` and, with damping `kd` > 0, its impulses into
    /// `damping_sum`.
    fn integrate(&mut self, kd: f64) -> Result<(), PlantError> {
        let h = self.config.dt / self.config.substeps as f64;
        let base = self.model.nv - self.tau_cmd.len();
        self.q_work.copy_from_slice(&self.q);
        self.v_work.copy_from_slice(&self.v);
        self.wrench_sum.fill(0.0);
        self.damping_sum.fill(0.0);
        self.floor_cycle.fill(FloorCycle::default());
        for _ in 0..self.config.substeps {
            self.tau_full[..base].fill(0.0);
            self.tau_full[base..].copy_from_slice(&self.tau_cmd);
            if self.floor.is_some() || self.supports.is_empty() {
                dynamics::forward_dynamics(
                    &self.model,
                    &mut self.data,
                    &self.q_work,
                    &self.v_work,
                    &self.tau_full,
                );
            } else {
                kinematics::kinematics(&self.model, &mut self.data, &self.q_work, &self.v_work);
                for (c, s) in self.supports.iter().enumerate() {
                    s.baumgarte(
                        &self.model,
                        &self.data,
                        &self.config.baumgarte,
                        &mut self.gamma[6 * c..6 * c + 6],
                    );
                }
                constrained_forward_dynamics(
                    &self.model,
                    &mut self.data,
                    &mut self.contact_data,
                    &self.q_work,
                    &self.v_work,
                    &self.tau_full,
                    &self.support_frames,
                    Some(&self.gamma),
                )?;
                for (s, w) in self
                    .wrench_sum
                    .iter_mut()
                    .zip(self.contact_data.wrench.iter())
                {
                    *s += w;
                }
            }
            for (v, a) in self.v_work.iter_mut().zip(self.data.ddq.iter()) {
                *v += h * a;
            }
            // Friction and stops act as impulses on the new velocity.
            self.response.invalidate();
            let dynamics = Dynamics {
                model: &self.model,
                data: &self.data,
                support_jacobian: &self.contact_data.jacobian,
            };
            self.friction
                .apply(&mut self.response, &dynamics, &mut self.v_work, h, kd);
            if kd > 0.0 {
                for (s, p) in self
                    .damping_sum
                    .iter_mut()
                    .zip(self.friction.damping_impulse())
                {
                    *s += p;
                }
            }
            if let Some(floor) = &mut self.floor {
                // The stops are solved with the floor (see the floor module).
                self.limits
                    .stops(&self.q_work, &self.v_work, h, &mut self.stop_rows);
                let (model, data, frames) = (&self.model, &self.data, &self.support_frames);
                floor.solve(model, data, &mut self.v_work, h, &mut self.stop_rows, |s| {
                    kinematics::frame_placement(model, data, frames[s]).trans
                });
                self.limits.record_stops(&self.stop_rows);
                for (acc, sole) in self.floor_cycle.iter_mut().zip(floor.soles()) {
                    acc.force += sole.force;
                    acc.moment += sole.moment;
                    acc.slip_speed = acc.slip_speed.max(sole.slip_speed);
                    acc.slip += h * sole.slip_speed;
                    acc.sliding |= sole.sliding;
                    acc.penetration = acc.penetration.max(sole.penetration);
                }
            } else {
                self.limits.impulse(
                    &mut self.response,
                    &dynamics,
                    &self.q_work,
                    &mut self.v_work,
                    h,
                );
            }
            configuration::integrate(&self.model, &self.q_work, &self.v_work, h, &mut self.q_next);
            std::mem::swap(&mut self.q_work, &mut self.q_next);
            self.limits.clamp(&mut self.q_work);
        }
        let finite = |x: &[f64]| x.iter().all(|e| e.is_finite());
        let floor_finite = self
            .floor_cycle
            .iter()
            .all(|f| f.force.iter().chain(&f.moment).all(|e| e.is_finite()));
        if !finite(&self.q_work)
            || !finite(&self.v_work)
            || !finite(&self.wrench_sum)
            || !floor_finite
        {
            return Err(PlantError::Diverged { cycle: self.cycle });
        }
        Ok(())
    }

    /// Measured state from the true one (with noise if enabled).
    fn measure(&mut self) {
        let floating = self.model.is_floating();
        self.noise.measure(
            floating,
            &self.q,
            &self.v,
            &mut self.q_meas,
            &mut self.v_meas,
        );
    }

    /// The plant's true model (the nominal one with the mismatch knobs applied).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The configuration the plant was built with.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// Number of actuated joints: the length of a torque command.
    pub fn na(&self) -> usize {
        self.applied.len()
    }

    /// Control period, s.
    pub fn dt(&self) -> f64 {
        self.config.dt
    }

    /// Cycles stepped since the last reset.
    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// Simulated time since the last reset, s (cycle × dt, no accumulated rounding).
    pub fn time(&self) -> f64 {
        self.cycle as f64 * self.config.dt
    }

    /// True configuration q.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// True velocity v.
    pub fn v(&self) -> &[f64] {
        &self.v
    }

    /// Measured configuration (true q plus sensor noise, if enabled).
    pub fn measured_q(&self) -> &[f64] {
        &self.q_meas
    }

    /// Measured velocity (true v plus sensor noise, if enabled).
    pub fn measured_v(&self) -> &[f64] {
        &self.v_meas
    }

    /// The actuated-joint part of [`measured_v`](Self::measured_v).
    pub fn measured_joint_velocities(&self) -> &[f64] {
        &self.v_meas[self.model.nv - self.na()..]
    }

    /// The actuated torque applied in the last cycle, after delay and clipping, plus the
    /// mean torque of [`step_damped`](Self::step_damped)'s damping (friction not included).
    pub fn applied_torque(&self) -> &[f64] {
        &self.applied
    }

    /// The supports, in configuration order, with their wrenches, flags and counters.
    pub fn supports(&self) -> &[Support] {
        &self.supports
    }

    /// True when any support raised any flag in the last cycle.
    pub fn any_support_flag(&self) -> bool {
        self.supports.iter().any(|s| s.state().flags.any())
    }

    /// Hard-stop and torque-clip counters per joint since the last reset.
    pub fn joint_counters(&self) -> &JointCounters {
        self.limits.counters()
    }

    /// Largest distance of a support frame from its pose at reset after the last cycle, m.
    pub fn support_drift(&self) -> f64 {
        self.supports
            .iter()
            .map(|s| s.state().drift)
            .fold(0.0, f64::max)
    }

    /// Largest distance of any support frame from its pose at reset since the last reset, m.
    pub fn max_support_drift(&self) -> f64 {
        self.supports
            .iter()
            .map(Support::max_drift)
            .fold(0.0, f64::max)
    }

    /// Largest angle any sole turned about the world's z axis from its pose at reset since
    /// the last reset, rad.
    pub fn max_support_turn(&self) -> f64 {
        self.supports
            .iter()
            .map(|s| s.extremes().turn)
            .fold(0.0, f64::max)
    }

    /// Mechanical energy of the true state: ½ vᵀ A(q) v − m g·c, J (potential relative to
    /// the world origin).
    pub fn energy(&mut self) -> f64 {
        let a = dynamics::crba(&self.model, &mut self.data, &self.q);
        let mut kinetic = 0.0;
        for r in 0..self.model.nv {
            for c in 0..self.model.nv {
                kinetic += 0.5 * self.v[r] * a[(r, c)] * self.v[c];
            }
        }
        let c = com::center_of_mass(&self.model, &mut self.data, &self.q);
        kinetic - self.model.total_mass * self.model.gravity.dot(c)
    }
}

/// The safe fallback torque of a driver: pure joint damping `out = −kd · q̇`, from the
/// actuated joint velocities (e.g. [`Plant::measured_joint_velocities`]). Held over a
/// period h it damps only while kd < 2 I / h for the lightest joint mode I: the built-in
/// humanoid's lifted foot rolls on 1.1e-3 kg·m² (2.2 N·m·s/rad at 1 ms), and a fallen
/// one's straight arm spins on about 1e-4 kg·m² (0.2 N·m·s/rad). Above that bound the
/// torque pumps energy into such a mode whenever the robot reaches it, and the state can
/// diverge; [`Plant::step_damped`] applies the damping implicitly, stable at any gain.
pub fn safe_damping(joint_velocities: &[f64], kd: f64, out: &mut [f64]) -> Result<(), PlantError> {
    if out.len() != joint_velocities.len() {
        return Err(PlantError::Length {
            what: "safe_damping output",
            got: out.len(),
            expected: joint_velocities.len(),
        });
    }
    for (o, &qd) in out.iter_mut().zip(joint_velocities) {
        *o = -kd * qd;
    }
    Ok(())
}
