//! Behavior files: the shipped ones load, and every kind of mistake is an error that names
//! the line and the key.

use controller::control::behavior::{paper_sec5, PaperOrder, PAPER_EQ31};
use controller::control::{Behavior, GoalSource, PrimitiveKind, SpecError};
use controller::model::{builtin, configuration, dynamics, kinematics, BaseKind, Data};

fn humanoid() -> controller::model::Model {
    builtin::humanoid(BaseKind::Floating)
}

#[test]
fn the_paper_hierarchies_load() {
    let model = humanoid();
    let shared = paper_sec5(&model, PaperOrder::Shared).unwrap();
    let first = paper_sec5(&model, PaperOrder::CogFirst).unwrap();
    let names = |b: &Behavior| -> Vec<Vec<String>> {
        let h = &b.hierarchy;
        h.levels
            .iter()
            .map(|l| l.iter().map(|&p| h.primitives[p].name.clone()).collect())
            .collect()
    };
    assert_eq!(
        names(&shared),
        [vec!["jlc"], vec!["cog", "hand"], vec!["posture"]]
    );
    assert_eq!(
        names(&first),
        [vec!["jlc"], vec!["cog"], vec!["hand"], vec!["posture"]]
    );
    let h = &first.hierarchy;
    assert_eq!(h.damping, 2.0);
    assert_eq!(first.blend, 0.05);
    assert!(first.torque_limits);
    assert_eq!(h.support.as_ref().unwrap().frames.len(), 2);
    let hand = &h.primitives[h.find("hand").unwrap()];
    assert!(matches!(hand.kind, PrimitiveKind::FramePosition { .. }));
    assert_eq!(hand.goal, [0.55, -0.25, 0.25]);
    assert_eq!(
        (hand.gains.kp, hand.gains.kv, hand.gains.v_max),
        (100.0, 20.0, 0.3)
    );
}

/// "feet_center" latches the COG goal to the mean x-y of the soles at the first cycle.
#[test]
fn feet_center_goal_latches_between_the_soles() {
    let model = humanoid();
    let mut b = paper_sec5(&model, PaperOrder::CogFirst).unwrap();
    let mut q = configuration::neutral(&model);
    q[0] = 0.1;
    q[1] = -0.05;
    let v = vec![0.0; model.nv];
    let mut data = Data::new(&model);
    dynamics::compute_all_terms(&model, &mut data, &q, &v);
    let cog = b.hierarchy.find("cog").unwrap();
    assert!(matches!(
        b.hierarchy.primitives[cog].goal_source,
        GoalSource::Between(_)
    ));
    b.hierarchy.update(&model, &data, &q, &v);
    let p = &b.hierarchy.primitives[cog];
    assert_eq!(p.goal_source, GoalSource::Given);
    let l = kinematics::frame_placement(&model, &data, model.frame_id("l_sole").unwrap()).trans;
    let r = kinematics::frame_placement(&model, &data, model.frame_id("r_sole").unwrap()).trans;
    assert!((p.goal[0] - 0.5 * (l.x + r.x)).abs() < 1e-12);
    assert!((p.goal[1] - 0.5 * (l.y + r.y)).abs() < 1e-12);
    assert!(
        p.goal[0] > 0.05,
        "the goal follows the soles, which moved with the base"
    );
}

fn error_of(model: &controller::model::Model, text: &str) -> SpecError {
    match Behavior::from_toml_str(model, text, "test.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

/// Replace `from` by `to` in the shipped Eq. 31 file and expect an error at `line`
/// mentioning `words`.
fn expect(from: &str, to: &str, line: usize, words: &[&str]) {
    assert!(PAPER_EQ31.contains(from), "{from}");
    let text = PAPER_EQ31.replacen(from, to, 1);
    let e = error_of(&humanoid(), &text);
    let shown = e.to_string();
    assert_eq!(e.line, line, "{shown}");
    assert!(shown.starts_with(&format!("test.toml:{line}:")), "{shown}");
    for w in words {
        assert!(shown.contains(w), "'{w}' not in: {shown}");
    }
}

fn line_of(needle: &str) -> usize {
    PAPER_EQ31.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn mistakes_name_line_and_key() {
    let frame = line_of("frame = \"r_palm\"");
    expect(
        "frame = \"r_palm\"",
        "frame = \"r_plam\"",
        frame,
        &["r_plam", "no frame"],
    );
    let kp = line_of("kp = 100.0");
    expect("kp = 100.0", "kpp = 100.0", kp, &["kpp"]);
    expect("kp = 100.0", "kp = -1.0", kp, &["kp", "positive"]);
    expect("kp = 100.0", "kp = \"fast\"", kp, &["fast"]);
    let kind = line_of("kind = \"cog\"");
    expect(
        "kind = \"cog\"",
        "kind = \"cogg\"",
        kind,
        &["unknown primitive kind", "cogg"],
    );
    let goal = line_of("goal = [0.55");
    expect(
        "goal = [0.55, -0.25, 0.25]",
        "goal = [0.55, -0.25]",
        goal,
        &["goal", "3 numbers"],
    );
    expect("goal = [0.55, -0.25, 0.25]", "goal = \"up\"", goal, &["up"]);
    expect(
        "goal = \"mid_range\"",
        "goal = \"crouch\"",
        line_of("goal = \"mid_range\""),
        &["no pose named 'crouch'"],
    );
    let name = line_of("name = \"posture\"");
    expect(
        "name = \"posture\"",
        "name = \"hand\"",
        name,
        &["'hand' already exists"],
    );
    let act = line_of("activation = 0.12");
    expect(
        "activation = 0.12",
        "activation = 0.0",
        act,
        &["activation"],
    );
    expect(
        "damping = 2.0",
        "damping = -2.0",
        line_of("damping = 2.0"),
        &["damping"],
    );
    expect(
        "supports = [\"l_sole\", \"r_sole\"]",
        "supports = [\"l_sole\", \"r_sol\"]",
        line_of("supports ="),
        &["r_sol"],
    );
    expect(
        "horizontal = true",
        "horizontal = 1",
        line_of("horizontal = true"),
        &["horizontal"],
    );
}

#[test]
fn structural_mistakes() {
    let model = humanoid();
    // TOML syntax.
    let e = error_of(&model, "name = \"x\"\nsupports = [\"l_sole\"\n");
    assert_eq!(e.line, 2, "{e}");
    // No levels; no supports on a floating base; supports on a fixed base.
    let e = error_of(
        &model,
        "name = \"x\"\nsupports = [\"l_sole\"]\nlevel = []\n",
    );
    assert!(e.to_string().contains("at least one level"), "{e}");
    let e = error_of(&model, "name = \"x\"\n[[level]]\n[[level.primitive]]\nname = \"p\"\nkind = \"posture\"\nkp = 1.0\nkv = 1.0\n");
    assert!(e.to_string().contains("needs `supports`"), "{e}");
    let fixed = builtin::arm7();
    let e = error_of(&fixed, "name = \"x\"\nsupports = [\"tool\"]\n[[level]]\n[[level.primitive]]\nname = \"p\"\nkind = \"posture\"\nkp = 1.0\nkv = 1.0\n");
    assert_eq!(e.line, 2, "{e}");
    assert!(e.to_string().contains("floating-base"), "{e}");
    // A key that belongs to another kind.
    let e = error_of(&fixed, "name = \"x\"\n[[level]]\n[[level.primitive]]\nname = \"p\"\nkind = \"posture\"\nframe = \"tool\"\nkp = 1.0\nkv = 1.0\n");
    assert!(e.to_string().contains("`frame` does not apply"), "{e}");
    // Named poses: unknown joint, value outside the limits; a good one is used.
    let pose = |body: &str| {
        format!("name = \"x\"\n[pose.ready]\n{body}\n[[level]]\n[[level.primitive]]\nname = \"p\"\nkind = \"posture\"\ngoal = \"ready\"\nkp = 1.0\nkv = 1.0\n")
    };
    let e = error_of(&fixed, &pose("elbow = 0.1"));
    assert_eq!(e.line, 3, "{e}");
    assert!(e.to_string().contains("no joint 'elbow'"), "{e}");
    let j4 = fixed.joint_names[3].clone();
    let e = error_of(&fixed, &pose(&format!("{j4} = 9.0")));
    assert!(e.to_string().contains("outside the limits"), "{e}");
    let b = Behavior::from_toml_str(&fixed, &pose(&format!("{j4} = -2.0")), "t").unwrap();
    assert_eq!(b.hierarchy.primitives[0].goal[3], -2.0);
    // Orientation goals: rpy or quaternion, anything else refused.
    let orient = |goal: &str| {
        format!("name = \"x\"\n[[level]]\n[[level.primitive]]\nname = \"o\"\nkind = \"frame_orientation\"\nframe = \"tool\"\ngoal = {goal}\nkp = 1.0\nkv = 1.0\n")
    };
    let b =
        Behavior::from_toml_str(&fixed, &orient("[0.0, 0.0, 1.5707963267948966]"), "t").unwrap();
    let g = &b.hierarchy.primitives[0].goal;
    assert!(
        (g[1] + 1.0).abs() < 1e-12 && (g[3] - 1.0).abs() < 1e-12,
        "{g:?}"
    );
    let b = Behavior::from_toml_str(
        &fixed,
        &orient("[0.0, 0.0, 0.7071067811865476, 0.7071067811865476]"),
        "t",
    )
    .unwrap();
    assert!((b.hierarchy.primitives[0].goal[1] + 1.0).abs() < 1e-12);
    let e = error_of(&fixed, &orient("[1.0, 2.0]"));
    assert_eq!(e.line, 7, "{e}");
    // A missing file names the file.
    let Err(e) = Behavior::from_file(&fixed, std::path::Path::new("/nonexistent/b.toml")) else {
        panic!("a missing file was read");
    };
    assert!(e.to_string().contains("/nonexistent/b.toml"), "{e}");
}
