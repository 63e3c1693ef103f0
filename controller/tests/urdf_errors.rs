//! Bad robot descriptions give an error that names the offending element, never a panic;
//! valid corner cases (massless frames, point masses welded by fixed joints) are accepted
//! and fixed links become frames at the composed joint origins.

// Over 600 lines: one malformed or corner-case URDF per test.

use controller::model::{kinematics, BaseKind, Data, Model, ModelError, ModelWarning, Se3};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// A link with a valid inertial (1 kg, 0.01 kg·m² principal moments).
fn link(name: &str) -> String {
    inertial_link(name, "1", "0.01", "0.01", "0.01")
}

fn inertial_link(name: &str, mass: &str, ixx: &str, iyy: &str, izz: &str) -> String {
    format!(
        r#"<link name="{name}">
  <inertial>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <mass value="{mass}"/>
    <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>
  </inertial>
</link>"#
    )
}

/// A link with no `<inertial>` at all.
fn bare_link(name: &str) -> String {
    format!(r#"<link name="{name}"/>"#)
}

fn joint_full(name: &str, kind: &str, parent: &str, child: &str, axis: &str, lim: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}">
  <parent link="{parent}"/>
  <child link="{child}"/>
  <origin xyz="0 0 0.2" rpy="0 0 0"/>
  <axis xyz="{axis}"/>
  {lim}
</joint>"#
    )
}

/// A revolute joint about z with limits [−1, 1].
fn joint(name: &str, parent: &str, child: &str) -> String {
    joint_full(name, "revolute", parent, child, "0 0 1", LIMIT)
}

const LIMIT: &str = r#"<limit lower="-1" upper="1" effort="10" velocity="2"/>"#;

fn robot(parts: &[String]) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"test\">\n{}\n</robot>\n",
        parts.join("\n")
    )
}

fn build(xml: &str) -> Result<Model, ModelError> {
    Model::from_urdf_str(xml, BaseKind::Fixed)
}

/// The build fails; returns the error and its message, which must name every `names`.
fn fails(xml: &str, names: &[&str]) -> (ModelError, String) {
    for base in [BaseKind::Fixed, BaseKind::Floating] {
        if let Ok(m) = Model::from_urdf_str(xml, base) {
            panic!("accepted ({base:?}) a bad URDF as {:?}:\n{xml}", m.name);
        }
    }
    let err = build(xml).unwrap_err();
    let msg = err.to_string();
    eprintln!("{msg}");
    for n in names {
        assert!(msg.contains(n), "message {msg:?} does not name '{n}'");
    }
    (err, msg)
}

#[test]
fn a_valid_three_link_robot_builds() {
    let xml = robot(&[
        link("base"),
        link("a"),
        link("b"),
        joint("j1", "base", "a"),
        joint("j2", "a", "b"),
    ]);
    let m = build(&xml).unwrap();
    assert_eq!((m.nq, m.nv, m.bodies.len()), (2, 2, 3));
    assert_eq!(m.joint_names, ["j1", "j2"]);
    let f = Model::from_urdf_str(&xml, BaseKind::Floating).unwrap();
    assert_eq!((f.nq, f.nv), (9, 8));
}

#[test]
fn malformed_xml() {
    let xml = r#"<?xml version="1.0"?>
<robot name="test">
  <link name="base">
    <inertial><mass value="1"/></inertial>
</robot>"#;
    let (err, msg) = fails(xml, &["malformed URDF"]);
    assert!(matches!(err, ModelError::Xml(_)), "{err:?}");
    // roxmltree's message says which tag is unclosed and where.
    assert!(msg.contains("link") && msg.contains("robot"), "{msg}");
    assert!(
        msg.chars().any(|c| c.is_ascii_digit()),
        "no position in {msg}"
    );

    // Not a robot at all.
    let (err, msg) = fails("<model name=\"x\"/>", &["<model>", "<robot>"]);
    assert!(matches!(err, ModelError::Xml(_)), "{err:?} {msg}");
    let (err, _) = fails("", &[]);
    assert!(matches!(err, ModelError::Xml(_)), "{err:?}");
}

#[test]
fn unsupported_joint_types() {
    for kind in ["ball", "floating", "planar", ""] {
        let xml = robot(&[
            link("base"),
            link("a"),
            link("b"),
            joint("j1", "base", "a"),
            joint_full("odd_joint", kind, "a", "b", "0 0 1", LIMIT),
        ]);
        let (err, _) = fails(&xml, &["odd_joint", &format!("'{kind}'")]);
        assert!(
            matches!(&err, ModelError::UnsupportedJoint { joint, kind: k } if joint == "odd_joint" && k == kind),
            "{err:?}"
        );
    }
}

#[test]
fn cycles_and_roots() {
    // base → a → b → a: link a gets two parents.
    let xml = robot(&[
        link("base"),
        link("a"),
        link("b"),
        joint("j1", "base", "a"),
        joint("j2", "a", "b"),
        joint("j3", "b", "a"),
    ]);
    let (err, _) = fails(&xml, &["'a'", "j1", "j3"]);
    assert!(
        matches!(&err, ModelError::TwoParents { link, first, second }
            if link == "a" && first == "j1" && second == "j3"),
        "{err:?}"
    );

    // a → b → a and nothing else: every link is a child.
    let xml = robot(&[
        link("a"),
        link("b"),
        joint("j1", "a", "b"),
        joint("j2", "b", "a"),
    ]);
    let (err, _) = fails(&xml, &["cycle"]);
    assert!(matches!(err, ModelError::NoRoot), "{err:?}");

    // A root plus a detached cycle a → b → a.
    let xml = robot(&[
        link("base"),
        link("c"),
        link("a"),
        link("b"),
        joint("j0", "base", "c"),
        joint("j1", "a", "b"),
        joint("j2", "b", "a"),
    ]);
    let (err, _) = fails(&xml, &["'base'", "a, b"]);
    assert!(
        matches!(&err, ModelError::Unreachable { root, links } if root == "base" && links == "a, b"),
        "{err:?}"
    );

    // Two roots.
    let xml = robot(&[
        link("base"),
        link("a"),
        link("island"),
        joint("j1", "base", "a"),
    ]);
    let (err, _) = fails(&xml, &["base", "island"]);
    assert!(
        matches!(&err, ModelError::SeveralRoots(s) if s == "base, island"),
        "{err:?}"
    );
}

#[test]
fn unknown_link() {
    let xml = robot(&[
        link("base"),
        link("a"),
        joint("j1", "base", "a"),
        joint("j2", "a", "ghost"),
    ]);
    let (err, _) = fails(&xml, &["j2", "ghost"]);
    assert!(
        matches!(&err, ModelError::UnknownLink { joint, link } if joint == "j2" && link == "ghost"),
        "{err:?}"
    );
    // Unknown parent too.
    let xml = robot(&[link("base"), link("a"), joint("j1", "phantom", "a")]);
    let (err, _) = fails(&xml, &["j1", "phantom"]);
    assert!(matches!(err, ModelError::UnknownLink { .. }), "{err:?}");
}

#[test]
fn massless_moving_links_load_when_the_merged_model_is_usable() {
    // A virtual link between two joints (a spherical hip's): no <inertial>, then a real one.
    let xml = robot(&[
        link("base"),
        bare_link("virtual"),
        link("thigh"),
        joint("j1", "base", "virtual"),
        joint_full("j2", "revolute", "virtual", "thigh", "1 0 0", LIMIT),
    ]);
    let m = build(&xml).unwrap();
    assert_eq!((m.nv, m.bodies[1].inertia.mass), (2, 0.0));
    // The same with an explicit zero mass, and a floating base.
    let xml = robot(&[
        link("base"),
        inertial_link("virtual", "0", "0", "0", "0"),
        link("thigh"),
        joint("j1", "base", "virtual"),
        joint_full("j2", "revolute", "virtual", "thigh", "1 0 0", LIMIT),
    ]);
    assert_eq!(
        Model::from_urdf_str(&xml, BaseKind::Floating).unwrap().nv,
        8
    );
    // A dummy root (tiny mass, singular inertia) welded to the real trunk.
    let xml = robot(&[
        inertial_link("base", "1e-6", "0", "0", "0"),
        link("trunk"),
        link("leg"),
        joint_full("weld", "fixed", "base", "trunk", "1 0 0", ""),
        joint("hip", "trunk", "leg"),
    ]);
    let m = Model::from_urdf_str(&xml, BaseKind::Floating).unwrap();
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
}

/// Loads with one warning naming `names`; `check_invertible` refuses it naming them too.
fn singular(xml: &str, names: &[&str]) {
    for base in [BaseKind::Fixed, BaseKind::Floating] {
        let m = Model::from_urdf_str(xml, base).unwrap();
        assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
        assert!(matches!(
            m.warnings[0],
            ModelWarning::SingularMassMatrix { .. }
        ));
        let err = m.check_invertible().unwrap_err();
        assert!(
            matches!(err, ModelError::SingularMassMatrix { .. }),
            "{err:?}"
        );
        for msg in [m.warnings[0].to_string(), err.to_string()] {
            for n in names {
                assert!(msg.contains(n), "{msg:?} does not name {n}");
            }
        }
    }
}

#[test]
fn a_joint_that_moves_no_inertia_loads_with_a_warning_but_is_not_invertible() {
    // A massless leaf (Romeo's fingers): its acceleration is undefined.
    let xml = robot(&[link("base"), bare_link("a"), joint("j1", "base", "a")]);
    singular(&xml, &["joint 'j1'", "singular"]);
    // Deeper in a chain, after a valid joint; a zero mass as well as no <inertial>.
    for leaf in [
        bare_link("forearm"),
        inertial_link("forearm", "0", "0", "0", "0"),
    ] {
        let xml = robot(&[
            link("base"),
            link("a"),
            leaf,
            joint("j1", "base", "a"),
            joint_full("elbow", "continuous", "a", "forearm", "0 1 0", ""),
        ]);
        singular(&xml, &["joint 'elbow'"]);
    }
    // A point mass on the joint's axis (COM at 0 0 0.1, axis z through the origin).
    let xml = robot(&[
        link("base"),
        inertial_link("shank", "2", "0", "0", "0"),
        joint("knee", "base", "shank"),
    ]);
    singular(&xml, &["joint 'knee'"]);
    // A floating base with nothing of mass on it.
    let xml = robot(&[bare_link("base")]);
    let m = build(&xml).unwrap();
    assert!(m.warnings.is_empty() && m.check_invertible().is_ok());
    let m = Model::from_urdf_str(&xml, BaseKind::Floating).unwrap();
    let err = m.check_invertible().unwrap_err().to_string();
    assert!(err.contains("floating base 'base'"), "{err}");
    // A usable model is invertible.
    let m = Model::from_urdf_str(
        controller::model::builtin::HUMANOID24_URDF,
        BaseKind::Floating,
    )
    .unwrap();
    m.check_invertible().unwrap();
}

#[test]
fn negative_mass() {
    for mass in ["-1", "-0.5"] {
        let xml = robot(&[
            link("base"),
            inertial_link("thigh", mass, "0.01", "0.01", "0.01"),
            joint("hip", "base", "thigh"),
        ]);
        let (err, _) = fails(
            &xml,
            &["'thigh'", &format!("mass {}", mass.parse::<f64>().unwrap())],
        );
        assert!(
            matches!(&err, ModelError::NegativeMass { link, mass: m }
                if link == "thigh" && *m == mass.parse::<f64>().unwrap()),
            "{err:?}"
        );
    }
    // A negative mass is not acceptable on a welded link either.
    let xml = robot(&[
        link("base"),
        link("a"),
        inertial_link("weight", "-2", "0", "0", "0"),
        joint("j1", "base", "a"),
        joint_full("weld", "fixed", "a", "weight", "1 0 0", ""),
    ]);
    let (err, _) = fails(&xml, &["'weight'"]);
    assert!(matches!(err, ModelError::NegativeMass { .. }), "{err:?}");
}

#[test]
fn inertia_with_a_negative_moment_warns_and_loads() {
    // One warning naming the link; on a fixed base the joint about z still moves inertia
    // (invertible); on a floating base the indefinite body makes the mass matrix singular,
    // which a second warning says.
    let warns = |xml: &str, link: &str| {
        for base in [BaseKind::Fixed, BaseKind::Floating] {
            let m = Model::from_urdf_str(xml, base).unwrap();
            assert!(
                matches!(&m.warnings[0], ModelWarning::NegativeMoment { link: l, .. } if l == link),
                "{:?}",
                m.warnings
            );
            let msg = m.warnings[0].to_string();
            assert!(
                msg.contains(&format!("'{link}'")) && msg.contains("negative"),
                "{msg}"
            );
            if base == BaseKind::Fixed {
                assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
                m.check_invertible().unwrap();
            } else {
                assert!(m.check_invertible().is_err());
            }
        }
    };
    let xml = robot(&[
        link("base"),
        inertial_link("shank", "2", "-1", "0.01", "0.01"),
        joint("knee", "base", "shank"),
    ]);
    warns(&xml, "shank");
    // Positive diagonal but indefinite: ixy too large.
    let xml = robot(&[
        link("base"),
        r#"<link name="plate"><inertial><mass value="1"/>
           <inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#
            .to_string(),
        joint("j1", "base", "plate"),
    ]);
    warns(&xml, "plate");
    // Singular (a thin rod), or all but zero (iCub's 1e-20 noise): no warning.
    for (ixx, ixy) in [("0", "0"), ("1e-20", "1.3e-20")] {
        let xml = robot(&[
            link("base"),
            format!(
                r#"<link name="rod"><inertial><mass value="2"/><origin xyz="0.1 0 0"/>
                   <inertia ixx="{ixx}" ixy="{ixy}" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>"#
            ),
            joint("j1", "base", "rod"),
        ]);
        let m = build(&xml).unwrap();
        assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    }
}

#[test]
fn triangle_inequality_warns_and_loads() {
    let xml = robot(&[
        link("base"),
        inertial_link("odd", "1", "0.01", "0.01", "0.05"),
        joint("j1", "base", "odd"),
    ]);
    for base in [BaseKind::Fixed, BaseKind::Floating] {
        let m = Model::from_urdf_str(&xml, base).unwrap();
        assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
        let msg = m.warnings[0].to_string();
        assert!(msg.contains("'odd'") && msg.contains("triangle"), "{msg}");
    }
    // On the boundary (a thin disc: I1 + I2 = I3) it is a body.
    let xml = robot(&[
        link("base"),
        inertial_link("disc", "1", "0.01", "0.01", "0.02"),
        joint("j1", "base", "disc"),
    ]);
    assert!(build(&xml).unwrap().warnings.is_empty());
}

#[test]
fn duplicate_names() {
    let xml = robot(&[
        link("base"),
        link("a"),
        link("b"),
        joint("j1", "base", "a"),
        joint("j1", "a", "b"),
    ]);
    let (err, msg) = fails(&xml, &["'j1'", "joint"]);
    assert!(
        matches!(&err, ModelError::DuplicateName { what: "joint", name } if name == "j1"),
        "{err:?}"
    );
    assert!(msg.contains("unique"), "{msg}");
    // A fixed joint named like a moving one.
    let xml = robot(&[
        link("base"),
        link("a"),
        link("b"),
        joint("j1", "base", "a"),
        joint_full("j1", "fixed", "a", "b", "1 0 0", ""),
    ]);
    fails(&xml, &["'j1'"]);
    let xml = robot(&[link("base"), link("a"), link("a"), joint("j1", "base", "a")]);
    let (err, _) = fails(&xml, &["'a'", "link"]);
    assert!(
        matches!(&err, ModelError::DuplicateName { what: "link", name } if name == "a"),
        "{err:?}"
    );
}

#[test]
fn negative_effort_or_velocity() {
    for (lim, what, value) in [
        (
            r#"<limit lower="-1" upper="1" effort="-10" velocity="2"/>"#,
            "effort",
            -10.0,
        ),
        (
            r#"<limit lower="-1" upper="1" effort="10" velocity="-2"/>"#,
            "velocity",
            -2.0,
        ),
    ] {
        for kind in ["revolute", "continuous", "prismatic"] {
            let xml = robot(&[
                link("base"),
                link("a"),
                joint_full("wrist", kind, "base", "a", "0 0 1", lim),
            ]);
            let (err, _) = fails(&xml, &["'wrist'", what]);
            assert!(
                matches!(&err, ModelError::NegativeLimit { joint, what: w, value: v }
                    if joint == "wrist" && *w == what && *v == value),
                "{err:?}"
            );
        }
    }
}

#[test]
fn absurd_numbers() {
    let origin = |xyz: &str| {
        format!(
            r#"<joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
               <origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="0 0 1"/>{LIMIT}</joint>"#
        )
    };
    for xyz in ["1e308 0 0", "0 -1e308 0", "0 0 2e6"] {
        let xml = robot(&[link("base"), link("a"), origin(xyz)]);
        let (err, msg) = fails(&xml, &["'j1'", "origin"]);
        assert!(
            matches!(&err, ModelError::OutOfRange { name, .. } if name == "j1"),
            "{err:?}"
        );
        assert!(msg.contains("e"), "{msg}");
    }
    let xml = robot(&[
        link("base"),
        inertial_link("a", "1e300", "0.01", "0.01", "0.01"),
        joint("j1", "base", "a"),
    ]);
    let (err, _) = fails(&xml, &["'a'", "mass"]);
    assert!(matches!(err, ModelError::OutOfRange { .. }), "{err:?}");
    let xml = robot(&[
        link("base"),
        inertial_link("a", "1", "0.01", "1e100", "0.01"),
        joint("j1", "base", "a"),
    ]);
    let (err, _) = fails(&xml, &["'a'", "inertia"]);
    assert!(matches!(err, ModelError::OutOfRange { .. }), "{err:?}");
    let xml = robot(&[
        link("base"),
        link("a"),
        joint_full(
            "j1",
            "revolute",
            "base",
            "a",
            "0 0 1",
            r#"<limit lower="-1" upper="1" effort="NaN" velocity="2"/>"#,
        ),
    ]);
    let (err, _) = fails(&xml, &["'j1'", "effort"]);
    assert!(matches!(err, ModelError::NotFinite { .. }), "{err:?}");
}

#[test]
fn visual_and_material_elements_are_never_read() {
    // urdf-rs would refuse a <texture> without filename and a mesh without one.
    let xml = robot(&[
        r#"<material name="skin"><texture/></material>"#.to_string(),
        r#"<link name="base"><inertial><mass value="1"/>
             <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
           <visual><geometry><mesh/></geometry><material name="x"><texture/></material></visual>
           <collision><geometry><weird/></geometry></collision></link>"#
            .to_string(),
        link("a"),
        joint("j1", "base", "a"),
        r#"<gazebo reference="a"><material>Gazebo/Grey</material></gazebo>"#.to_string(),
        r#"<transmission name="t"><type>x</type></transmission>"#.to_string(),
    ]);
    let m = build(&xml).unwrap();
    assert_eq!(m.nv, 1);
}

#[test]
fn inverted_limits() {
    for kind in ["revolute", "prismatic"] {
        let xml = robot(&[
            link("base"),
            link("a"),
            joint_full(
                "ankle",
                kind,
                "base",
                "a",
                "0 0 1",
                r#"<limit lower="0.5" upper="-0.5" effort="10" velocity="2"/>"#,
            ),
        ]);
        let (err, _) = fails(&xml, &["'ankle'", "0.5", "-0.5"]);
        assert!(
            matches!(&err, ModelError::LimitsInverted { joint, lower, upper }
                if joint == "ankle" && *lower == 0.5 && *upper == -0.5),
            "{err:?}"
        );
    }
    // Equal limits are a (degenerate) valid range.
    let xml = robot(&[
        link("base"),
        link("a"),
        joint_full(
            "j",
            "revolute",
            "base",
            "a",
            "0 0 1",
            r#"<limit lower="0.2" upper="0.2" effort="1" velocity="1"/>"#,
        ),
    ]);
    build(&xml).unwrap();
}

#[test]
fn zero_axis() {
    for kind in ["revolute", "continuous", "prismatic"] {
        let xml = robot(&[
            link("base"),
            link("a"),
            joint_full("wrist", kind, "base", "a", "0 0 0", LIMIT),
        ]);
        let (err, _) = fails(&xml, &["'wrist'", "axis"]);
        assert!(
            matches!(&err, ModelError::BadAxis { joint } if joint == "wrist"),
            "{err:?}"
        );
    }
    // A non-unit axis is normalised, not rejected.
    let xml = robot(&[
        link("base"),
        link("a"),
        joint_full("j", "revolute", "base", "a", "0 0 3", LIMIT),
    ]);
    let m = build(&xml).unwrap();
    assert_eq!(
        m.bodies[1].joint,
        controller::model::JointKind::Revolute { axis: Vector3::z() }
    );
}

#[test]
fn only_fixed_joints() {
    // A rigid robot: nothing moves on a fixed base, six velocities on a floating one
    // (a quadrotor's body).
    let xml = robot(&[
        link("base"),
        bare_link("a"),
        joint_full("weld", "fixed", "base", "a", "1 0 0", ""),
    ]);
    let m = build(&xml).unwrap();
    assert_eq!((m.nq, m.nv), (0, 0));
    let m = Model::from_urdf_str(&xml, BaseKind::Floating).unwrap();
    assert_eq!((m.nq, m.nv), (7, 6));
}

/// URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll), built independently of `Se3::from_xyz_rpy`.
fn origin(xyz: [f64; 3], rpy: [f64; 3]) -> Se3 {
    let r = |axis: Vector3<f64>, a: f64| {
        *Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), a).matrix()
    };
    let rot: Matrix3<f64> =
        r(Vector3::z(), rpy[2]) * r(Vector3::y(), rpy[1]) * r(Vector3::x(), rpy[0]);
    Se3 {
        rot,
        trans: Vector3::from(xyz),
    }
}

fn joint_at(
    name: &str,
    kind: &str,
    parent: &str,
    child: &str,
    xyz: [f64; 3],
    rpy: [f64; 3],
) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}">
  <parent link="{parent}"/>
  <child link="{child}"/>
  <origin xyz="{} {} {}" rpy="{} {} {}"/>
  <axis xyz="0 0 1"/>
  {LIMIT}
</joint>"#,
        xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2]
    )
}

#[test]
fn fixed_links_become_frames_at_composed_origins() {
    let (x1, r1) = ([0.1, 0.2, 0.3], [0.1, -0.2, 0.3]);
    let (x2, r2) = ([0.4, 0.0, 0.1], [0.5, 0.2, -0.1]);
    let (x3, r3) = ([0.0, 0.3, -0.2], [-0.3, 0.4, 0.7]);
    let xml = robot(&[
        link("base"),
        link("arm"),
        // Welded massless frame: no <inertial> at all.
        bare_link("tool"),
        // Welded point mass: positive mass, zero rotational inertia, offset COM.
        r#"<link name="tip"><inertial><origin xyz="0.05 0 0" rpy="0 0 0"/><mass value="0.5"/>
           <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>"#
            .to_string(),
        // Welded link with an explicit zero mass.
        inertial_link("marker", "0", "0", "0", "0"),
        joint_at("j1", "revolute", "base", "arm", x1, r1),
        joint_at("f1", "fixed", "arm", "tool", x2, r2),
        joint_at("f2", "fixed", "tool", "tip", x3, r3),
        joint_at("f3", "fixed", "base", "marker", x3, r1),
    ]);
    let model = build(&xml).unwrap();
    assert_eq!((model.nq, model.nv, model.bodies.len()), (1, 1, 2));
    assert!(
        (model.total_mass - 2.5).abs() < 1e-15,
        "{}",
        model.total_mass
    );
    let id = |n: &str| model.frame_id(n).unwrap_or_else(|| panic!("no frame {n}"));
    assert_eq!(model.frames[id("tool")].body, 1);
    assert_eq!(model.frames[id("tip")].body, 1);
    assert_eq!(model.frames[id("marker")].body, 0);

    let mut data = Data::new(&model);
    let x_j1 = origin(x1, r1);
    let x_f1 = origin(x2, r2);
    let x_f2 = origin(x3, r3);
    for q in [0.0, 0.7] {
        kinematics::forward_kinematics(&model, &mut data, &[q]);
        let joint_rot = Se3 {
            rot: *Rotation3::from_axis_angle(&Vector3::z_axis(), q).matrix(),
            trans: Vector3::zeros(),
        };
        let arm = x_j1.compose(&joint_rot);
        for (name, want) in [
            ("arm", arm),
            ("tool", arm.compose(&x_f1)),
            ("tip", arm.compose(&x_f1).compose(&x_f2)),
            ("marker", origin(x3, r1)),
        ] {
            let got = kinematics::frame_placement(&model, &data, id(name));
            let err = (got.rot - want.rot)
                .amax()
                .max((got.trans - want.trans).amax());
            assert!(
                err < 1e-14,
                "q = {q}: frame {name} off by {err:.3e}: {got:?} vs {want:?}"
            );
        }
    }
    // The point mass is merged into the arm's body: COM at the mass-weighted mean.
    let tip_com = x_f1.compose(&x_f2).act_point(&Vector3::new(0.05, 0.0, 0.0));
    let want = (Vector3::new(0.0, 0.0, 0.1) * 1.0 + tip_com * 0.5) / 1.5;
    let body = &model.bodies[1].inertia;
    assert!((body.mass - 1.5).abs() < 1e-15);
    assert!(
        (body.com - want).amax() < 1e-14,
        "{:?} vs {want:?}",
        body.com
    );
}

/// The built-in humanoid with one mutation: each accepted-though-wrong case is refused
/// with one error naming the element (fixed and floating base); the implausible inertia
/// loads with one warning naming the link.
#[test]
fn mutations_of_the_builtin_humanoid() {
    use controller::model::builtin::HUMANOID24_URDF as H;
    let once = |from: &str, to: &str| {
        assert!(H.contains(from), "{from}");
        H.replacen(from, to, 1)
    };
    let refused: [(&str, String, &[&str]); 5] = [
        (
            "duplicate fixed joint",
            once(
                r#"<joint name="l_sole_fl_fixed" type="fixed">"#,
                r#"<joint name="l_sole_fixed" type="fixed">"#,
            ),
            &["two joints", "'l_sole_fixed'"],
        ),
        (
            "duplicate actuated joint",
            once(
                r#"<joint name="l_hip_roll" type="revolute">"#,
                r#"<joint name="l_hip_yaw" type="revolute">"#,
            ),
            &["two joints", "'l_hip_yaw'"],
        ),
        (
            "negative effort",
            once(
                r#"<limit lower="-0.4" upper="0.6" effort="150""#,
                r#"<limit lower="-0.4" upper="0.6" effort="-150""#,
            ),
            &["'l_hip_roll'", "negative effort"],
        ),
        (
            "origin at 1e308",
            once(
                r#"<origin xyz="0 0.09 0" rpy="0 0 0"/>"#,
                r#"<origin xyz="0 1e308 0" rpy="0 0 0"/>"#,
            ),
            &["'l_hip_yaw'", "origin", "1e308"],
        ),
        (
            "duplicate link",
            once(
                r#"<child link="l_hip_roll_link"/>"#,
                r#"<child link="l_hip_roll_link"/></joint><link name="pelvis"/><joint name="x" type="fixed"><parent link="l_hip_roll_link"/><child link="l_hip_pitch_link"/>"#,
            ),
            &["two links", "'pelvis'"],
        ),
    ];
    for (what, xml, names) in &refused {
        for base in [BaseKind::Fixed, BaseKind::Floating] {
            let err = match Model::from_urdf_str(xml, base) {
                Ok(_) => panic!("{what}: accepted ({base:?})"),
                Err(e) => e.to_string(),
            };
            for n in *names {
                assert!(err.contains(n), "{what}: {err:?} does not name {n}");
            }
        }
    }
    let warned = once(
        r#"<inertia ixx="1.920000e-04" ixy="0" ixz="0" iyy="1.920000e-04" iyz="0" izz="1.920000e-04"/>"#,
        r#"<inertia ixx="1.920000e-04" ixy="0" ixz="0" iyy="1.920000e-04" iyz="0" izz="9.0e-04"/>"#,
    );
    for base in [BaseKind::Fixed, BaseKind::Floating] {
        let m = Model::from_urdf_str(&warned, base).unwrap();
        assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
        let w = m.warnings[0].to_string();
        assert!(
            w.contains("'l_hip_roll_link'") && w.contains("triangle"),
            "{w}"
        );
    }
    // The unmutated file loads without a warning.
    assert!(Model::from_urdf_str(H, BaseKind::Floating)
        .unwrap()
        .warnings
        .is_empty());
}
