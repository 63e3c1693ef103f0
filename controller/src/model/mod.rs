//! The robot model: an immutable kinematic tree built once from a URDF ([`Model`]) and the
//! workspace its algorithms write into ([`Data`]), after Pinocchio's Model/Data split.
//!
//! Conventions (docs/architecture.md, "Model conventions"): fixed joints are merged into
//! their parent body; bodies and generalised coordinates are numbered depth-first in URDF
//! order; a floating base uses
//! Pinocchio's free-flyer layout `q = [p, quat xyzw, q_joints]`, `v = [v_lin, ω, q̇_joints]`
//! with the base twist in the base frame. Every algorithm is a function
//! `f(&Model, &mut Data, q, v, ...)` that allocates nothing.

pub mod builtin;
pub mod cholesky;
pub mod com;
pub mod configuration;
pub mod contact;
pub mod data;
pub mod dynamics;
pub mod kinematics;
pub mod spatial;
mod urdf;

pub use data::Data;
pub use spatial::{Force, Inertia, Motion, Se3, WorldInertia};
pub use urdf::MAX_MAGNITUDE;

use nalgebra::Vector3;

/// Standard gravity, along −z of the world.
pub const GRAVITY: f64 = 9.81;

/// How a body moves relative to its parent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// The root of a fixed-base robot: welded to the world.
    Fixed,
    /// The root of a floating-base robot: 7 coordinates, 6 velocities.
    FreeFlyer,
    /// Rotation about a unit axis of the child frame (revolute and continuous URDF joints).
    Revolute { axis: Vector3<f64> },
    /// Translation along a unit axis of the child frame.
    Prismatic { axis: Vector3<f64> },
}

impl JointKind {
    pub fn nq(&self) -> usize {
        match self {
            JointKind::Fixed => 0,
            JointKind::FreeFlyer => 7,
            _ => 1,
        }
    }

    pub fn nv(&self) -> usize {
        match self {
            JointKind::Fixed => 0,
            JointKind::FreeFlyer => 6,
            _ => 1,
        }
    }
}

/// One rigid body of the tree: a moving URDF link plus every link fixed to it.
#[derive(Clone, Debug)]
pub struct Body {
    /// Name of the URDF link that starts the body.
    pub name: String,
    /// Index of the parent body (`None` for the root).
    pub parent: Option<usize>,
    /// Name of the URDF joint that moves the body (`None` for the root).
    pub joint_name: Option<String>,
    pub joint: JointKind,
    /// Joint frame in the parent body's frame at zero joint position.
    pub placement: Se3,
    /// Inertia in the body's own frame, fixed children included.
    pub inertia: Inertia,
    /// First index of this body's coordinates in q and in v.
    pub idx_q: usize,
    pub idx_v: usize,
}

/// Limits of one actuated joint, in SI units (rad or m, per second, N·m or N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
}

/// A named frame rigidly attached to a body (every URDF link is one).
#[derive(Clone, Debug)]
pub struct Frame {
    pub name: String,
    pub body: usize,
    /// The frame in its body's frame.
    pub placement: Se3,
}

/// Index of a frame in [`Model::frames`].
pub type FrameId = usize;

/// An immutable kinematic tree with its inertias and limits.
#[derive(Clone, Debug)]
pub struct Model {
    pub name: String,
    pub nq: usize,
    pub nv: usize,
    pub bodies: Vec<Body>,
    /// Names of the 1-dof joints in generalised-coordinate order (the free-flyer excluded).
    pub joint_names: Vec<String>,
    /// Limits of the joints in `joint_names`, same order.
    pub limits: Vec<JointLimits>,
    pub frames: Vec<Frame>,
    /// For each velocity index, the body it moves.
    pub dof_body: Vec<usize>,
    /// For each velocity index, the nearest velocity index up the tree (`None` at the top).
    /// Ancestors always have smaller indices, which the tree-sparse Cholesky relies on.
    pub dof_parent: Vec<Option<usize>>,
    /// Every velocity's ancestors, nearest first, flattened: see [`Model::ancestors`].
    pub(crate) ancestors: Vec<usize>,
    pub(crate) ancestors_start: Vec<usize>,
    /// Mass of every link (those welded to the world included).
    pub total_mass: f64,
    /// Gravity in the world frame.
    pub gravity: Vector3<f64>,
    /// Which bodies the COM algorithms count (set it to compare with Pinocchio on a fixed
    /// base).
    pub com_convention: ComConvention,
    /// What the loader found implausible but accepted, one entry per element.
    pub warnings: Vec<ModelWarning>,
}

/// What can be wrong with a robot description.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("malformed URDF: {0}")]
    Xml(String),
    #[error("joint '{joint}' has type '{kind}', which is not supported (revolute, continuous, prismatic and fixed are)")]
    UnsupportedJoint { joint: String, kind: String },
    #[error("joint '{joint}' refers to link '{link}', which does not exist")]
    UnknownLink { joint: String, link: String },
    #[error("link '{link}' has two parent joints: '{first}' and '{second}'")]
    TwoParents {
        link: String,
        first: String,
        second: String,
    },
    #[error("the URDF has no root link (every link is a child): the joints form a cycle")]
    NoRoot,
    #[error("the URDF has several root links: {0}")]
    SeveralRoots(String),
    #[error("links not reachable from the root '{root}' (a cycle among them): {links}")]
    Unreachable { root: String, links: String },
    #[error("two {what}s are named '{name}': names must be unique")]
    DuplicateName { what: &'static str, name: String },
    #[error("link '{link}' has mass {mass}: masses must not be negative")]
    NegativeMass { link: String, mass: f64 },
    #[error("nothing moves: a fixed base and no moving joints (try a floating base)")]
    NothingMoves,
    #[error("the mass matrix is singular: {velocities} move no inertia about their axis (massless links, or their mass on the axis), so their accelerations are undefined; give those links an <inertial>, or make the joints fixed")]
    SingularMassMatrix { velocities: String },
    #[error("joint '{joint}' has lower limit {lower} above upper limit {upper}")]
    LimitsInverted {
        joint: String,
        lower: f64,
        upper: f64,
    },
    #[error("joint '{joint}' has a zero or non-finite axis")]
    BadAxis { joint: String },
    #[error("joint '{joint}' has a negative {what} limit ({value})")]
    NegativeLimit {
        joint: String,
        what: &'static str,
        value: f64,
    },
    #[error("{what} of '{name}' is not finite")]
    NotFinite { what: &'static str, name: String },
    #[error("{what} of '{name}' is {value:e}, beyond ±{max:e} (SI units): not a plausible robot", max = urdf::MAX_MAGNITUDE)]
    OutOfRange {
        what: &'static str,
        name: String,
        value: f64,
    },
}

/// Something implausible in a robot description that still loads (printed by the binaries).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelWarning {
    #[error("link '{link}' has principal moments of inertia {moments:?} that break the triangle inequality (I1 + I2 >= I3): no rigid body has them")]
    TriangleInequality { link: String, moments: [f64; 3] },
    #[error("link '{link}' has a negative principal moment of inertia ({moments:?}): no rigid body has it")]
    NegativeMoment { link: String, moments: [f64; 3] },
    /// Loads (Pinocchio loads it, and kinematics, inverse dynamics and the mass matrix are
    /// fine), but forward dynamics and the controller need an invertible mass matrix:
    /// [`Model::check_invertible`] refuses it.
    #[error("the mass matrix is singular: {velocities} move no inertia about their axis; kinematics and inverse dynamics work, simulation and control do not")]
    SingularMassMatrix { velocities: String },
}

/// Which bodies the centre of mass counts ([`com`]'s algorithms follow
/// [`Model::com_convention`]). They differ on a fixed base only: links welded to the world
/// (the root and links fixed to it) never move, so they shift the COM by a constant and
/// scale its velocity and Jacobian by the moving fraction of the mass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ComConvention {
    /// Every link, including those welded to the world (the default): the COM of the whole
    /// robot, with [`Model::total_mass`].
    #[default]
    WholeRobot,
    /// Only the bodies that move, as Pinocchio's `centerOfMass` (its universe body, which
    /// holds the links welded to the world, is left out), with [`Model::moving_mass`].
    /// A model with no moving mass (no joints) falls back to the whole robot.
    MovingBodies,
}

/// Base of the robot: welded to the world, or free-floating (Pinocchio's free-flyer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseKind {
    Fixed,
    Floating,
}

impl Model {
    /// Build a model from URDF text.
    pub fn from_urdf_str(xml: &str, base: BaseKind) -> Result<Model, ModelError> {
        urdf::build(xml, base)
    }

    /// Build a model from a URDF file.
    pub fn from_urdf_file(path: &std::path::Path, base: BaseKind) -> Result<Model, ModelError> {
        let xml = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_urdf_str(&xml, base)
    }

    pub fn is_floating(&self) -> bool {
        self.bodies[0].joint == JointKind::FreeFlyer
    }

    /// Number of velocities belonging to the base (6 floating, 0 fixed).
    pub fn base_nv(&self) -> usize {
        self.bodies[0].joint.nv()
    }

    /// Mass of the bodies that move: [`Model::total_mass`] less, on a fixed base, the links
    /// welded to the world.
    pub fn moving_mass(&self) -> f64 {
        if self.is_floating() {
            self.total_mass
        } else {
            // Summed, not subtracted: a light arm on a heavy root keeps its digits.
            self.bodies[1..].iter().map(|b| b.inertia.mass).sum()
        }
    }

    /// Refuses a model whose mass matrix is singular (see
    /// [`ModelWarning::SingularMassMatrix`]): forward dynamics, the plant and the
    /// controller invert it.
    pub fn check_invertible(&self) -> Result<(), ModelError> {
        let singular = urdf::singular_velocities(self);
        if singular.is_empty() {
            Ok(())
        } else {
            Err(ModelError::SingularMassMatrix {
                velocities: singular.join(", "),
            })
        }
    }

    /// Index of a frame by name.
    pub fn frame_id(&self, name: &str) -> Option<FrameId> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// The frames a robot stands on, as a user's URDF names them: every frame whose name
    /// contains `sole` (any case; `l_sole`, `left_sole_link`), in frame order, less the
    /// corner frames `<sole>_fl/_fr/_bl/_br` of another of them. Empty: no soles.
    pub fn sole_frames(&self) -> Vec<FrameId> {
        let soles: Vec<FrameId> = (0..self.frames.len())
            .filter(|&f| self.frames[f].name.to_ascii_lowercase().contains("sole"))
            .collect();
        let is_corner = |f: FrameId| {
            let name = &self.frames[f].name;
            soles.iter().any(|&s| {
                let sole = &self.frames[s].name;
                s != f
                    && name
                        .strip_prefix(sole.as_str())
                        .is_some_and(|rest| ["_fl", "_fr", "_bl", "_br"].contains(&rest))
            })
        };
        soles.iter().copied().filter(|&f| !is_corner(f)).collect()
    }

    /// The names of [`Model::sole_frames`].
    pub fn sole_frame_names(&self) -> Vec<&str> {
        self.sole_frames()
            .into_iter()
            .map(|f| self.frames[f].name.as_str())
            .collect()
    }

    /// The velocity indices above `d` in the tree, nearest first (the tail of this list from
    /// any position is that ancestor's own list).
    #[inline]
    pub fn ancestors(&self, d: usize) -> &[usize] {
        &self.ancestors[self.ancestors_start[d]..self.ancestors_start[d + 1]]
    }

    /// Index in `joint_names`/`limits` of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|j| j == name)
    }
}
