//! Plain-data configuration of the plant: step, supports, contact gains and the realism
//! knobs, with the ranges each value must respect.

use crate::floor::FloorConfig;
use crate::support::SoleRect;
use crate::PlantError;

/// Everything [`Plant::new`](crate::Plant::new) needs besides the model.
/// `PlantConfig::default()` is the ideal plant at 1 kHz: no knobs, default supports.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantConfig {
    /// Control period: one [`Plant::step`](crate::Plant::step) advances time by `dt` seconds.
    pub dt: f64,
    /// Integration substeps per control period (each of `dt / substeps`), ≥ 1.
    pub substeps: usize,
    /// The sole frames that meet the ground. `None`: `l_sole` and `r_sole` for a floating
    /// base, none for a fixed base.
    pub supports: Option<Vec<String>>,
    /// Sole rectangles given explicitly (frame name, rectangle in the sole frame), for
    /// URDFs without the corner frames `<sole>_fl/_fr/_bl/_br`; they override the corners.
    pub sole_rects: Vec<(String, SoleRect)>,
    /// How the soles meet the ground.
    pub ground: Ground,
    /// Drift correction of anchored supports.
    pub baumgarte: Baumgarte,
    /// Coulomb friction coefficient μ of the floor (anchored: of the friction-cone
    /// check), ≥ 0.
    pub friction_coefficient: f64,
    /// Realism knobs, all off by default.
    pub knobs: Knobs,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            substeps: 1,
            supports: None,
            sole_rects: Vec::new(),
            ground: Ground::default(),
            baumgarte: Baumgarte::default(),
            friction_coefficient: 0.7,
            knobs: Knobs::default(),
        }
    }
}

/// How the soles meet the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ground {
    /// A rigid floor: unilateral contact with Coulomb friction at each sole's corners
    /// (see the `floor` module). Feet lift, tip and slide as physics says.
    Floor(FloorConfig),
    /// Each sole held where it is at reset by a rigid bilateral constraint (the ground can
    /// pull): the model the control law assumes, for testing the law in its own terms.
    Anchored,
}

impl Default for Ground {
    fn default() -> Self {
        Ground::Floor(FloorConfig::default())
    }
}

impl Ground {
    /// "floor" or "anchored".
    pub fn name(&self) -> &'static str {
        match self {
            Ground::Floor(_) => "floor",
            Ground::Anchored => "anchored",
        }
    }
}

/// Baumgarte stabilisation: anchored supports are asked for the constraint acceleration
/// `J_s q̈ + J̇_s v = −kp e − kd ė`, with e the position and orientation error of each
/// support frame from its anchor, so the drift obeys ë + kd ė + kp e = 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Baumgarte {
    /// Position gain (1/s²), ≥ 0.
    pub kp: f64,
    /// Velocity gain (1/s), ≥ 0.
    pub kd: f64,
}

impl Default for Baumgarte {
    /// Critically damped at ω = 100 rad/s: ω·dt = 0.1 at 1 ms, well inside the stable range
    /// of the discrete error dynamics (ω·dt ≲ 1). Keep ω·dt about this size at other steps.
    fn default() -> Self {
        Self {
            kp: 1.0e4,
            kd: 200.0,
        }
    }
}

/// The realism knobs. Every one is off by default; the random ones draw from one
/// SplitMix64 seeded with `seed`, so a run is reproducible bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct Knobs {
    /// Seed of the sensor-noise generator (re-seeded at every reset).
    pub seed: u64,
    /// Model mismatch: every link's mass and rotational inertia scaled by this (> 0).
    pub mass_scale: f64,
    /// Model mismatch: a point mass added to one link.
    pub payload: Option<Payload>,
    /// Joint friction on every actuated joint.
    pub friction: JointFriction,
    /// Gaussian noise on the measured state.
    pub noise: SensorNoise,
    /// The torque applied at cycle k is the command received at cycle k − delay_cycles
    /// (zero torque until then).
    pub delay_cycles: usize,
    /// Clip each torque to its URDF effort limit (joints with effort ≤ 0 or infinite are
    /// not clipped) and count the cycles clipped.
    pub torque_limits: bool,
}

impl Default for Knobs {
    fn default() -> Self {
        Self {
            seed: 0,
            mass_scale: 1.0,
            payload: None,
            friction: JointFriction::default(),
            noise: SensorNoise::default(),
            delay_cycles: 0,
            torque_limits: false,
        }
    }
}

/// A point mass rigidly attached to a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Payload {
    /// URDF link name (any link, also one merged into its parent by a fixed joint).
    pub link: String,
    /// Mass in kg, ≥ 0.
    pub mass: f64,
    /// Position in the link's frame, m.
    pub offset: [f64; 3],
}

/// Joint friction on every actuated joint: a viscous torque −viscous·q̇ and Coulomb
/// friction of magnitude up to `coulomb` that opposes motion. Both are solved implicitly at
/// each substep as impulses between the joint's links (see the `response` module), so
/// they are stable on light links at any step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointFriction {
    /// Viscous coefficient, N·m·s/rad (N·s/m), ≥ 0.
    pub viscous: f64,
    /// Coulomb friction torque, N·m (N), ≥ 0.
    pub coulomb: f64,
    /// Creep zone, rad/s (m/s), ≥ 0. At 0, ideal stiction: a joint pushed by less than
    /// `coulomb` stays exactly still. Above 0, Coulomb friction ramps linearly through zero
    /// below this speed, so a joint creeps under small torques (a regularised model).
    pub coulomb_velocity: f64,
}

/// Standard deviations of the Gaussian noise added to the measured state (0: exact).
/// Base terms apply to a floating base only; base velocities are in the base frame like v.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorNoise {
    /// Joint positions, rad (m).
    pub joint_position: f64,
    /// Joint velocities, rad/s (m/s).
    pub joint_velocity: f64,
    /// Base position, m.
    pub base_position: f64,
    /// Base orientation: angle of a random rotation per axis, rad.
    pub base_orientation: f64,
    /// Base linear velocity, m/s.
    pub base_linear_velocity: f64,
    /// Base angular velocity, rad/s.
    pub base_angular_velocity: f64,
}

impl SensorNoise {
    /// True when any standard deviation is non-zero.
    pub fn enabled(&self) -> bool {
        self.stds().iter().any(|s| *s != 0.0)
    }

    fn stds(&self) -> [f64; 6] {
        [
            self.joint_position,
            self.joint_velocity,
            self.base_position,
            self.base_orientation,
            self.base_linear_velocity,
            self.base_angular_velocity,
        ]
    }
}

/// `Err` unless `ok(value)`.
fn require(
    what: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), PlantError> {
    if ok {
        Ok(())
    } else {
        Err(PlantError::InvalidConfig {
            what,
            value,
            expected,
        })
    }
}

fn non_negative(what: &'static str, x: f64) -> Result<(), PlantError> {
    require(what, x, x.is_finite() && x >= 0.0, "finite and ≥ 0")
}

impl PlantConfig {
    /// Check every numeric range (frame and link names are checked against the model by
    /// [`Plant::new`](crate::Plant::new)).
    pub fn validate(&self) -> Result<(), PlantError> {
        require(
            "dt",
            self.dt,
            self.dt.is_finite() && self.dt > 0.0,
            "finite and > 0",
        )?;
        require("substeps", self.substeps as f64, self.substeps >= 1, "≥ 1")?;
        non_negative("baumgarte.kp", self.baumgarte.kp)?;
        non_negative("baumgarte.kd", self.baumgarte.kd)?;
        non_negative("friction_coefficient", self.friction_coefficient)?;
        if let Ground::Floor(f) = &self.ground {
            require("floor.height", f.height, f.height.is_finite(), "finite")?;
            require("floor.erp", f.erp, f.erp > 0.0 && f.erp <= 1.0, "in (0, 1]")?;
            require(
                "floor.iterations",
                f.iterations as f64,
                f.iterations >= 1,
                "≥ 1",
            )?;
            require(
                "floor.tolerance",
                f.tolerance,
                f.tolerance.is_finite() && f.tolerance > 0.0,
                "finite and > 0",
            )?;
            non_negative("floor.creep", f.creep)?;
            if let Some(b) = f.fall.base_height {
                non_negative("floor.fall.base_height", b)?;
            }
            require(
                "floor.fall.sole_tilt",
                f.fall.sole_tilt,
                f.fall.sole_tilt > 0.0 && f.fall.sole_tilt <= std::f64::consts::PI,
                "in (0, π]",
            )?;
        }
        let k = &self.knobs;
        require(
            "knobs.mass_scale",
            k.mass_scale,
            k.mass_scale.is_finite() && k.mass_scale > 0.0,
            "finite and > 0",
        )?;
        if let Some(p) = &k.payload {
            non_negative("knobs.payload.mass", p.mass)?;
            for x in p.offset {
                require("knobs.payload.offset", x, x.is_finite(), "finite")?;
            }
        }
        let f = &k.friction;
        non_negative("knobs.friction.viscous", f.viscous)?;
        non_negative("knobs.friction.coulomb", f.coulomb)?;
        non_negative("knobs.friction.coulomb_velocity", f.coulomb_velocity)?;
        for s in k.noise.stds() {
            non_negative("knobs.noise", s)?;
        }
        Ok(())
    }
}
