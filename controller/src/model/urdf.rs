//! URDF → [`Model`]: validation with errors that name the element, fixed-joint merging,
//! depth-first numbering.

use super::spatial::{Inertia, Se3};
use super::{BaseKind, Body, Frame, JointKind, JointLimits, Model, ModelError, GRAVITY};
use nalgebra::{Matrix3, Vector3};
use std::collections::{HashMap, HashSet};

const SUPPORTED: [&str; 4] = ["revolute", "continuous", "prismatic", "fixed"];

pub(super) fn build(xml: &str, base: BaseKind) -> Result<Model, ModelError> {
    let with_inertial = prescan(xml)?;
    let robot = urdf_rs::read_from_string(xml).map_err(|e| ModelError::Xml(e.to_string()))?;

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
        with_inertial: &with_inertial,
        bodies: Vec::new(),
        frames: Vec::new(),
        joint_names: Vec::new(),
        limits: Vec::new(),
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
    if b.joint_names.is_empty() {
        return Err(ModelError::NoJoints);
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
    Ok(Model {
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
    })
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

/// Checks that urdf-rs does not make: well-formed XML with a position in the message,
/// joint types we support (named), and which links carry an `<inertial>` element at all
/// (urdf-rs defaults a missing one to zero mass).
fn prescan(xml: &str) -> Result<HashSet<String>, ModelError> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| ModelError::Xml(e.to_string()))?;
    let robot = doc.root_element();
    if robot.tag_name().name() != "robot" {
        return Err(ModelError::Xml(format!(
            "root element is <{}>, expected <robot>",
            robot.tag_name().name()
        )));
    }
    let mut with_inertial = HashSet::new();
    for node in robot.children().filter(|n| n.is_element()) {
        let name = node.attribute("name").unwrap_or("").to_string();
        match node.tag_name().name() {
            "joint" => {
                let kind = node.attribute("type").unwrap_or("");
                if !SUPPORTED.contains(&kind) {
                    return Err(ModelError::UnsupportedJoint {
                        joint: name,
                        kind: kind.to_string(),
                    });
                }
            }
            "link" if node.children().any(|c| c.has_tag_name("inertial")) => {
                with_inertial.insert(name);
            }
            _ => {}
        }
    }
    Ok(with_inertial)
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
        // A fixed base's root is welded to the world: a massless root is fine there.
        self.attach_link(link, idx, Se3::identity(), joint != JointKind::Fixed)?;
        Ok(idx)
    }

    /// Add `link` (at `placement` in body `body`) as a frame and its inertia to the body.
    /// `moving`: the link starts a moving body (strictly positive mass and inertia needed);
    /// links welded on by fixed joints may be massless frames or point masses.
    fn attach_link(
        &mut self,
        link: &'a str,
        body: usize,
        placement: Se3,
        moving: bool,
    ) -> Result<(), ModelError> {
        self.visited.insert(link);
        let l = &self.robot.links[self.link_index[link]];
        if self.with_inertial.contains(link) {
            let local = link_inertia(l, moving)?;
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
                self.attach_link(child, body, placement, false)?;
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
                urdf_rs::JointType::Prismatic => (JointKind::Prismatic { axis }, bounded(j)?),
                urdf_rs::JointType::Revolute => (JointKind::Revolute { axis }, bounded(j)?),
                _ => (
                    JointKind::Revolute { axis },
                    JointLimits {
                        lower: f64::NEG_INFINITY,
                        upper: f64::INFINITY,
                        velocity: j.limit.velocity,
                        effort: j.limit.effort,
                    },
                ),
            };
            if !self.with_inertial.contains(child) {
                return Err(ModelError::MissingInertial {
                    link: child.to_string(),
                    joint: j.name.clone(),
                });
            }
            self.joint_names.push(j.name.clone());
            self.limits.push(limits);
            let nb = self.push_body(child, Some(body), Some(j.name.clone()), kind, placement)?;
            self.visit(child, nb, Se3::identity())?;
        }
        Ok(())
    }
}

fn bounded(j: &urdf_rs::Joint) -> Result<JointLimits, ModelError> {
    let l = &j.limit;
    if l.lower > l.upper {
        return Err(ModelError::LimitsInverted {
            joint: j.name.clone(),
            lower: l.lower,
            upper: l.upper,
        });
    }
    if l.lower.is_nan() || l.upper.is_nan() || l.velocity.is_nan() || l.effort.is_nan() {
        return Err(ModelError::NotFinite {
            what: "limit",
            name: j.name.clone(),
        });
    }
    Ok(JointLimits {
        lower: l.lower,
        upper: l.upper,
        velocity: l.velocity,
        effort: l.effort,
    })
}

fn pose(p: &urdf_rs::Pose, what: &'static str, name: &str) -> Result<Se3, ModelError> {
    if p.xyz.0.iter().chain(p.rpy.0.iter()).any(|x| !x.is_finite()) {
        return Err(ModelError::NotFinite {
            what,
            name: name.to_string(),
        });
    }
    Ok(Se3::from_xyz_rpy(p.xyz.0, p.rpy.0))
}

fn link_inertia(l: &urdf_rs::Link, moving: bool) -> Result<Inertia, ModelError> {
    let i = &l.inertial;
    let mass = i.mass.value;
    if !mass.is_finite() || mass < 0.0 || (moving && mass == 0.0) {
        return Err(ModelError::NonPositiveMass {
            link: l.name.clone(),
            mass,
        });
    }
    let t = &i.inertia;
    let m = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    if m.iter().any(|x| !x.is_finite()) {
        return Err(ModelError::NotFinite {
            what: "inertia",
            name: l.name.clone(),
        });
    }
    let e = m.symmetric_eigenvalues();
    // Positive definite for a moving link; a welded point mass may have zero moments,
    // within rounding of the URDF's printed digits.
    let bad = if moving {
        e.iter().any(|&x| x <= 0.0)
    } else {
        e.iter().any(|&x| x < -1e-12 * e.amax())
    };
    if bad {
        return Err(ModelError::InertiaNotPositive {
            link: l.name.clone(),
            moments: [e[0], e[1], e[2]],
        });
    }
    let origin = pose(&i.origin, "inertial origin", &l.name)?;
    Ok(Inertia {
        mass,
        com: origin.trans,
        inertia_com: origin.rot * m * origin.rot.transpose(),
    })
}
