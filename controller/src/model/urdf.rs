//! URDF → [`Model`]: validation with errors that name the element, fixed-joint merging,
//! depth-first numbering.
//!
//! The policy (docs/architecture.md, "Model conventions"): accept what Pinocchio accepts
//! whenever the model is physically usable. Raw links may be massless, have no `<inertial>`
//! or a singular inertia
//! (dummy roots, virtual links between the joints of a spherical hip); what is checked is
//! that every number is finite and of a plausible size, that no mass or principal moment
//! is negative, and that the *merged* model has a positive-definite mass matrix (every
//! joint moves some inertia about its axis). An inertia that breaks the triangle
//! inequality loads with a warning. Visual, collision and material elements are never
//! read, so whatever they hold cannot refuse a robot.

use super::spatial::{Inertia, Se3};
use super::{
    BaseKind, Body, ComConvention, Frame, JointKind, JointLimits, Model, ModelError, ModelWarning,
    GRAVITY,
};
use nalgebra::{Matrix3, Vector3};
use std::collections::{HashMap, HashSet};

const SUPPORTED: [&str; 4] = ["revolute", "continuous", "prismatic", "fixed"];

/// The largest magnitude accepted for a length (m), an angle (rad), a mass (kg) or a moment
/// of inertia (kg·m²): beyond it a number is a typo or a corrupt file, not a robot, and
/// its products (m·d², compositions of placements) would overflow or lose every digit.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// A principal moment this far below zero, relative to the largest, plus
/// [`ABS_MOMENT_TOL`], is taken as the rounding of the URDF's printed digits (and accepted
/// silently); below it, a warning. The same margin applies to the triangle inequality.
const NEGATIVE_MOMENT_TOL: f64 = 1e-6;
/// kg·m²: the moments of an all-but-zero inertia (iCub's 1e-20) are rounding noise.
const ABS_MOMENT_TOL: f64 = 1e-15;

/// A Cholesky pivot of the mass matrix below this fraction of its diagonal entry means the
/// joint moves no inertia of its own (the matrix is singular).
const PIVOT_TOL: f64 = 1e-9;

pub(super) fn build(xml: &str, base: BaseKind) -> Result<Model, ModelError> {
    let scan = prescan(xml)?;
    let robot =
        urdf_rs::read_from_string(&scan.kinematics).map_err(|e| ModelError::Xml(e.to_string()))?;

    let link_index: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    let mut parent_joint: HashMap<&str, &str> = HashMap::new();
    let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
    for (ji, j) in robot.joints.iter().enumerate() {
        for link in [&j.parent.link, &j.child.link] {
            if !link_index.contains_key(link.as_str()) {
                return Err(ModelError::UnknownLink {
                    joint: j.name.clone(),
                    link: link.clone(),
                });
            }
        }
        if let Some(first) = parent_joint.insert(&j.child.link, &j.name) {
            return Err(ModelError::TwoParents {
                link: j.child.link.clone(),
                first: first.to_string(),
                second: j.name.clone(),
            });
        }
        children.entry(j.parent.link.as_str()).or_default().push(ji);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let root = match roots.as_slice() {
        [] => return Err(ModelError::NoRoot),
        [r] => *r,
        many => return Err(ModelError::SeveralRoots(many.join(", "))),
    };

    let mut b = Builder {
        robot: &robot,
        link_index: &link_index,
        children: &children,
        with_inertial: &scan.with_inertial,
        bodies: Vec::new(),
        frames: Vec::new(),
        joint_names: Vec::new(),
        limits: Vec::new(),
        warnings: Vec::new(),
        visited: HashSet::new(),
        nq: 0,
        nv: 0,
    };
    let root_joint = match base {
        BaseKind::Fixed => JointKind::Fixed,
        BaseKind::Floating => JointKind::FreeFlyer,
    };
    b.push_body(root, None, None, root_joint, Se3::identity())?;
    b.visit(root, 0, Se3::identity())?;

    if b.visited.len() != robot.links.len() {
        let unreached: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| !b.visited.contains(l))
            .collect();
        return Err(ModelError::Unreachable {
            root: root.to_string(),
            links: unreached.join(", "),
        });
    }

    let mut dof_body = Vec::with_capacity(b.nv);
    let mut dof_parent = Vec::with_capacity(b.nv);
    for (i, body) in b.bodies.iter().enumerate() {
        for k in 0..body.joint.nv() {
            dof_body.push(i);
            let up = if k > 0 {
                Some(body.idx_v + k - 1)
            } else {
                last_dof_above(&b.bodies, body.parent)
            };
            dof_parent.push(up);
        }
    }
    let mut ancestors = Vec::new();
    let mut ancestors_start = vec![0];
    for d in 0..b.nv {
        let mut up = dof_parent[d];
        while let Some(a) = up {
            ancestors.push(a);
            up = dof_parent[a];
        }
        ancestors_start.push(ancestors.len());
    }
    let total_mass = b.bodies.iter().map(|x| x.inertia.mass).sum();
    let model = Model {
        name: robot.name.clone(),
        nq: b.nq,
        nv: b.nv,
        bodies: b.bodies,
        joint_names: b.joint_names,
        limits: b.limits,
        frames: b.frames,
        dof_body,
        dof_parent,
        ancestors,
        ancestors_start,
        total_mass,
        gravity: Vector3::new(0.0, 0.0, -GRAVITY),
        com_convention: ComConvention::WholeRobot,
        warnings: b.warnings,
    };
    let mut model = model;
    let singular = singular_velocities(&model);
    if !singular.is_empty() {
        model.warnings.push(ModelWarning::SingularMassMatrix {
            velocities: singular.join(", "),
        });
    }
    Ok(model)
}

/// The last velocity index of the nearest body at or above `body` that has any.
fn last_dof_above(bodies: &[Body], mut body: Option<usize>) -> Option<usize> {
    while let Some(i) = body {
        let nv = bodies[i].joint.nv();
        if nv > 0 {
            return Some(bodies[i].idx_v + nv - 1);
        }
        body = bodies[i].parent;
    }
    None
}

/// The velocities (named: a joint, or the floating base's root link) whose pivot of the
/// mass matrix vanishes at a generic configuration (seeded, inside the limits): they move
/// nothing that has inertia about their axis (massless subtrees, a mass on the axis), so
/// the mass matrix is singular and their acceleration undefined. Structural defects show
/// at any generic q. Empty: positive definite.
pub(super) fn singular_velocities(model: &Model) -> Vec<String> {
    let n = model.nv;
    let mut out: Vec<String> = Vec::new();
    if n == 0 {
        return out;
    }
    let mut rng = super::configuration::SplitMix64::new(0x0005_eed0_fa11_0bad);
    let q = super::configuration::random_configuration(model, || rng.uniform());
    let mut data = super::Data::new(model);
    super::dynamics::crba(model, &mut data, &q);
    // Dense LDLᵀ, column by column, a vanishing pivot's column dropped (so the rest is
    // judged on its own); nv is at most a few hundred and this runs once.
    let m = &data.mass_matrix;
    let mut l = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut d = vec![0.0; n];
    for j in 0..n {
        let mut dj = m[(j, j)];
        for k in 0..j {
            dj -= l[(j, k)] * l[(j, k)] * d[k];
        }
        let diag = m[(j, j)];
        if !(diag > 0.0 && dj > PIVOT_TOL * diag) {
            let body = &model.bodies[model.dof_body[j]];
            let name = match &body.joint_name {
                Some(joint) => format!("joint '{joint}'"),
                None => format!("the floating base '{}'", body.name),
            };
            if !out.contains(&name) {
                out.push(name);
            }
            continue;
        }
        d[j] = dj;
        l[(j, j)] = 1.0;
        for i in j + 1..n {
            let mut x = m[(i, j)];
            for k in 0..j {
                x -= l[(i, k)] * l[(j, k)] * d[k];
            }
            l[(i, j)] = x / dj;
        }
    }
    out
}

/// What the raw text tells before urdf-rs reads it.
struct Scan {
    /// Links that carry an `<inertial>` element (urdf-rs defaults a missing one to zero).
    with_inertial: HashSet<String>,
    /// The robot reduced to its links' names and inertials and its joints: the only
    /// elements the model uses, so visual, collision, material, gazebo and transmission
    /// elements (which urdf-rs may be stricter about than other parsers) are never parsed.
    kinematics: String,
}

/// Checks that urdf-rs does not make: well-formed XML with a position in the message,
/// joint types we support (named), unique link and joint names.
fn prescan(xml: &str) -> Result<Scan, ModelError> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| ModelError::Xml(e.to_string()))?;
    let robot = doc.root_element();
    if robot.tag_name().name() != "robot" {
        return Err(ModelError::Xml(format!(
            "root element is <{}>, expected <robot>",
            robot.tag_name().name()
        )));
    }
    let mut with_inertial = HashSet::new();
    let mut links = HashSet::new();
    let mut joints = HashSet::new();
    let mut out = format!(
        "<robot name=\"{}\">\n",
        escape(robot.attribute("name").unwrap_or(""))
    );
    for node in robot.children().filter(|n| n.is_element()) {
        let name = node.attribute("name").unwrap_or("");
        match node.tag_name().name() {
            "joint" => {
                let kind = node.attribute("type").unwrap_or("");
                if !SUPPORTED.contains(&kind) {
                    return Err(ModelError::UnsupportedJoint {
                        joint: name.to_string(),
                        kind: kind.to_string(),
                    });
                }
                if !joints.insert(name) {
                    return Err(ModelError::DuplicateName {
                        what: "joint",
                        name: name.to_string(),
                    });
                }
                out.push_str(&xml[node.range()]);
                out.push('\n');
            }
            "link" => {
                if !links.insert(name) {
                    return Err(ModelError::DuplicateName {
                        what: "link",
                        name: name.to_string(),
                    });
                }
                out.push_str(&format!("<link name=\"{}\">", escape(name)));
                if let Some(inertial) = node.children().find(|c| c.has_tag_name("inertial")) {
                    with_inertial.insert(name.to_string());
                    out.push_str(&xml[inertial.range()]);
                }
                out.push_str("</link>\n");
            }
            _ => {}
        }
    }
    out.push_str("</robot>\n");
    Ok(Scan {
        with_inertial,
        kinematics: out,
    })
}

/// A string as an XML attribute value.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('"', "&quot;")
}

struct Builder<'a> {
    robot: &'a urdf_rs::Robot,
    link_index: &'a HashMap<&'a str, usize>,
    children: &'a HashMap<&'a str, Vec<usize>>,
    with_inertial: &'a HashSet<String>,
    bodies: Vec<Body>,
    frames: Vec<Frame>,
    joint_names: Vec<String>,
    limits: Vec<JointLimits>,
    warnings: Vec<ModelWarning>,
    visited: HashSet<&'a str>,
    nq: usize,
    nv: usize,
}

impl<'a> Builder<'a> {
    fn push_body(
        &mut self,
        link: &'a str,
        parent: Option<usize>,
        joint_name: Option<String>,
        joint: JointKind,
        placement: Se3,
    ) -> Result<usize, ModelError> {
        let idx = self.bodies.len();
        self.bodies.push(Body {
            name: link.to_string(),
            parent,
            joint_name,
            joint,
            placement,
            inertia: Inertia::zero(),
            idx_q: self.nq,
            idx_v: self.nv,
        });
        self.nq += joint.nq();
        self.nv += joint.nv();
        self.attach_link(link, idx, Se3::identity())?;
        Ok(idx)
    }

    /// Add `link` (at `placement` in body `body`) as a frame and its inertia to the body.
    fn attach_link(
        &mut self,
        link: &'a str,
        body: usize,
        placement: Se3,
    ) -> Result<(), ModelError> {
        self.visited.insert(link);
        let l = &self.robot.links[self.link_index[link]];
        if self.with_inertial.contains(link) {
            let local = link_inertia(l, &mut self.warnings)?;
            let inertia = &mut self.bodies[body].inertia;
            *inertia = inertia.merged(&local.transformed(&placement));
        }
        self.frames.push(Frame {
            name: link.to_string(),
            body,
            placement,
        });
        Ok(())
    }

    fn visit(&mut self, link: &'a str, body: usize, in_body: Se3) -> Result<(), ModelError> {
        let Some(joints) = self.children.get(link) else {
            return Ok(());
        };
        for &ji in joints {
            let j = &self.robot.joints[ji];
            let origin = pose(&j.origin, "origin", &j.name)?;
            let placement = in_body.compose(&origin);
            let child = j.child.link.as_str();
            if j.joint_type == urdf_rs::JointType::Fixed {
                self.attach_link(child, body, placement)?;
                self.visit(child, body, placement)?;
                continue;
            }
            let axis = Vector3::from(j.axis.xyz.0);
            let n = axis.norm();
            if !n.is_finite() || n < 1e-12 {
                return Err(ModelError::BadAxis {
                    joint: j.name.clone(),
                });
            }
            let axis = axis / n;
            let (kind, limits) = match j.joint_type {
                urdf_rs::JointType::Prismatic => (JointKind::Prismatic { axis }, limits(j, true)?),
                urdf_rs::JointType::Revolute => (JointKind::Revolute { axis }, limits(j, true)?),
                _ => (JointKind::Revolute { axis }, limits(j, false)?),
            };
            self.joint_names.push(j.name.clone());
            self.limits.push(limits);
            let nb = self.push_body(child, Some(body), Some(j.name.clone()), kind, placement)?;
            self.visit(child, nb, Se3::identity())?;
        }
        Ok(())
    }
}

/// The joint's limits; `bounded`: the position range counts (revolute, prismatic), else it
/// is (−∞, ∞) (continuous). Velocity and effort must not be negative (0: not given).
fn limits(j: &urdf_rs::Joint, bounded: bool) -> Result<JointLimits, ModelError> {
    let l = &j.limit;
    for (what, x) in [
        ("lower limit", l.lower),
        ("upper limit", l.upper),
        ("velocity limit", l.velocity),
        ("effort limit", l.effort),
    ] {
        if x.is_nan() {
            return Err(ModelError::NotFinite {
                what,
                name: j.name.clone(),
            });
        }
    }
    for (what, value) in [("velocity", l.velocity), ("effort", l.effort)] {
        if value < 0.0 {
            return Err(ModelError::NegativeLimit {
                joint: j.name.clone(),
                what,
                value,
            });
        }
    }
    if !bounded {
        return Ok(JointLimits {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: l.velocity,
            effort: l.effort,
        });
    }
    if l.lower > l.upper {
        return Err(ModelError::LimitsInverted {
            joint: j.name.clone(),
            lower: l.lower,
            upper: l.upper,
        });
    }
    Ok(JointLimits {
        lower: l.lower,
        upper: l.upper,
        velocity: l.velocity,
        effort: l.effort,
    })
}

/// A number that must be finite and within ±[`MAX_MAGNITUDE`].
fn plausible(x: f64, what: &'static str, name: &str) -> Result<f64, ModelError> {
    if !x.is_finite() {
        return Err(ModelError::NotFinite {
            what,
            name: name.to_string(),
        });
    }
    if x.abs() > MAX_MAGNITUDE {
        return Err(ModelError::OutOfRange {
            what,
            name: name.to_string(),
            value: x,
        });
    }
    Ok(x)
}

fn pose(p: &urdf_rs::Pose, what: &'static str, name: &str) -> Result<Se3, ModelError> {
    for &x in p.xyz.0.iter().chain(p.rpy.0.iter()) {
        plausible(x, what, name)?;
    }
    Ok(Se3::from_xyz_rpy(p.xyz.0, p.rpy.0))
}

fn link_inertia(
    l: &urdf_rs::Link,
    warnings: &mut Vec<ModelWarning>,
) -> Result<Inertia, ModelError> {
    let i = &l.inertial;
    let mass = plausible(i.mass.value, "mass", &l.name)?;
    if mass < 0.0 {
        return Err(ModelError::NegativeMass {
            link: l.name.clone(),
            mass,
        });
    }
    let t = &i.inertia;
    for x in [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz] {
        plausible(x, "inertia", &l.name)?;
    }
    let m = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    let e = m.symmetric_eigenvalues();
    let mut moments = [e[0], e[1], e[2]];
    moments.sort_by(f64::total_cmp);
    // Singular is fine (point masses, thin rods, dummy links merged into real ones). A
    // negative moment (beyond the rounding of printed digits) or a broken triangle
    // inequality is no rigid body, but real files have them on links welded to others
    // (Tiago's antennas) and Pinocchio loads them: one warning; what must hold is that
    // the merged model's mass matrix is positive definite (`mass_matrix_warning`).
    let round = NEGATIVE_MOMENT_TOL * moments[2].abs() + ABS_MOMENT_TOL;
    if moments[0] < -round {
        warnings.push(ModelWarning::NegativeMoment {
            link: l.name.clone(),
            moments,
        });
    } else if moments[0] + moments[1] < moments[2] - round {
        warnings.push(ModelWarning::TriangleInequality {
            link: l.name.clone(),
            moments,
        });
    }
    let origin = pose(&i.origin, "inertial origin", &l.name)?;
    Ok(Inertia {
        mass,
        com: origin.trans,
        inertia_com: origin.rot * m * origin.rot.transpose(),
    })
}
