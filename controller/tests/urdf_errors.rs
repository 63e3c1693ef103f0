//! Bad robot descriptions give an error that names the offending element, never a panic;
//! valid corner cases (massless frames, point masses welded by fixed joints) are accepted
//! and fixed links become frames at the composed joint origins.

use controller::model::{kinematics, BaseKind, Data, Model, ModelError, Se3};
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
fn moving_link_without_inertial() {
    let xml = robot(&[link("base"), bare_link("a"), joint("j1", "base", "a")]);
    let (err, _) = fails(&xml, &["'a'", "j1", "<inertial>"]);
    assert!(
        matches!(&err, ModelError::MissingInertial { link, joint } if link == "a" && joint == "j1"),
        "{err:?}"
    );
    // Deeper in a chain, after a valid joint.
    let xml = robot(&[
        link("base"),
        link("a"),
        bare_link("forearm"),
        joint("j1", "base", "a"),
        joint_full("elbow", "continuous", "a", "forearm", "0 1 0", ""),
    ]);
    let (err, _) = fails(&xml, &["forearm", "elbow"]);
    assert!(matches!(err, ModelError::MissingInertial { .. }), "{err:?}");
}

#[test]
fn non_positive_mass() {
    for mass in ["0", "-1", "-0.5"] {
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
            matches!(&err, ModelError::NonPositiveMass { link, mass: m }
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
    assert!(matches!(err, ModelError::NonPositiveMass { .. }), "{err:?}");
}

#[test]
fn inertia_not_positive_definite() {
    for (ixx, iyy, izz) in [
        ("-1", "0.01", "0.01"),
        ("0", "0.01", "0.01"),
        ("0", "0", "0"),
    ] {
        let xml = robot(&[
            link("base"),
            inertial_link("shank", "2", ixx, iyy, izz),
            joint("knee", "base", "shank"),
        ]);
        let (err, _) = fails(&xml, &["'shank'", "not positive definite"]);
        assert!(
            matches!(&err, ModelError::InertiaNotPositive { link, .. } if link == "shank"),
            "{err:?}"
        );
    }
    // Positive diagonal but indefinite: ixy too large.
    let xml = robot(&[
        link("base"),
        r#"<link name="plate"><inertial><mass value="1"/>
           <inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#
            .to_string(),
        joint("j1", "base", "plate"),
    ]);
    let (err, _) = fails(&xml, &["'plate'"]);
    assert!(
        matches!(&err, ModelError::InertiaNotPositive { moments, .. } if moments.iter().any(|&x| x < 0.0)),
        "{err:?}"
    );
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
    let xml = robot(&[
        link("base"),
        bare_link("a"),
        joint_full("weld", "fixed", "base", "a", "1 0 0", ""),
    ]);
    let (err, _) = fails(&xml, &["no moving joints"]);
    assert!(matches!(err, ModelError::NoJoints), "{err:?}");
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
