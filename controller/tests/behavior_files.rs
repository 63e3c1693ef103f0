//! Behavior files: the shipped ones load, and every kind of mistake is an error that names
//! the line and the key.

use controller::control::behavior::{PaperOrder, PAPER_EQ31};
use controller::control::spec::paper_sec5;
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
    assert!(p.latched);
    let l = kinematics::frame_placement(&model, &data, model.frame_id("l_sole").unwrap()).trans;
    let r = kinematics::frame_placement(&model, &data, model.frame_id("r_sole").unwrap()).trans;
    assert!((p.goal[0] - 0.5 * (l.x + r.x)).abs() < 1e-12);
    assert!((p.goal[1] - 0.5 * (l.y + r.y)).abs() < 1e-12);
    assert!(
        p.goal[0] > 0.05,
        "the goal follows the soles, which moved with the base"
    );
    // Soles that crept 50 mm along x drag their anchors 30 mm (the leash is 20 mm): the goal
    // follows the anchors, one cycle behind; not while a sole is lost.
    let start = [p.goal[0], p.goal[1]];
    let goal_after = |b: &mut controller::control::Behavior, dx: f64, cycles: usize| {
        let mut q = q.clone();
        q[0] += dx;
        let mut data = Data::new(&model);
        dynamics::compute_all_terms(&model, &mut data, &q, &v);
        for _ in 0..cycles {
            b.hierarchy.update(&model, &data, &q, &v);
        }
        let g = &b.hierarchy.primitives[cog].goal;
        [g[0], g[1]]
    };
    let drag = 0.05 - controller::control::anchor::LEASH;
    b.hierarchy.contact.as_mut().unwrap().set_lost(1, true);
    let g = goal_after(&mut b, 0.05, 2);
    assert_eq!(g, start, "followed with a sole lost");
    b.hierarchy.contact.as_mut().unwrap().set_lost(1, false);
    let g = goal_after(&mut b, 0.05, 2);
    // The lost sole's anchor followed it the whole 50 mm, the other was dragged 30 mm.
    assert!(
        (g[0] - start[0] - 0.5 * (0.05 + drag)).abs() < 1e-12,
        "{g:?} from {start:?}"
    );
    assert!((g[1] - start[1]).abs() < 1e-12, "{g:?} from {start:?}");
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
fn anchor_stiffness_is_read_from_contact() {
    let model = humanoid();
    let text = PAPER_EQ31.replacen(
        "cop_margin = 0.025",
        "cop_margin = 0.025\nanchor_force = 120.0\nanchor_moment = 0.0",
        1,
    );
    let b = Behavior::from_toml_str(&model, &text, "test.toml").unwrap();
    let c = &b.hierarchy.contact.as_ref().unwrap().spec;
    assert_eq!((c.anchor_force, c.anchor_moment), (120.0, 0.0));
    let b = Behavior::from_toml_str(&model, PAPER_EQ31, "test.toml").unwrap();
    let default = controller::control::contact::ContactSpec::default();
    let c = &b.hierarchy.contact.as_ref().unwrap().spec;
    assert_eq!(
        (c.anchor_force, c.anchor_moment),
        (default.anchor_force, default.anchor_moment)
    );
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
    // The joint-limit keys: each line as shipped, a mistake on it, what the error says.
    let limit_keys: [(&str, &str, &[&str]); 7] = [
        ("buffer = 0.2", "buffer = 0.0", &["buffer", "positive"]),
        (
            "buffer = 0.2",
            "hysteresis = 0.02",
            &["`hysteresis` is gone", "buffer"],
        ),
        ("lead = 0.06", "lead = -0.01", &["lead", "≥ 0"]),
        (
            "lead = 0.06",
            "a_stop = 20.0",
            &["`a_stop` is gone", "lead"],
        ),
        ("brake = 70.0", "brake = 0.0", &["brake", "positive"]),
        (
            "brake = 70.0",
            "brake = 50.0",
            &[
                "`brake` = 50",
                "elbow`",
                "velocity limit 10",
                "at least 69.4",
            ],
        ),
        ("release = 0.1", "release = -0.1", &["release", "≥ 0"]),
    ];
    for (line, mistake, says) in limit_keys {
        expect(line, mistake, line_of(line), says);
    }
    let misplaced = PAPER_EQ31.replacen("horizontal = true", "brake = 70.0", 1);
    let e = error_of(&humanoid(), &misplaced).to_string();
    assert!(
        e.contains("`brake` does not apply") && e.contains("cog"),
        "{e}"
    );
    let misplaced = PAPER_EQ31.replacen("horizontal = true", "release = 0.1", 1);
    let e = error_of(&humanoid(), &misplaced).to_string();
    assert!(
        e.contains("`release` does not apply") && e.contains("cog"),
        "{e}"
    );
    let misplaced = PAPER_EQ31.replacen("horizontal = true", "lead = 0.05", 1);
    let e = error_of(&humanoid(), &misplaced).to_string();
    assert!(
        e.contains("`lead` does not apply") && e.contains("cog"),
        "{e}"
    );
    let twice = format!(
        "{PAPER_EQ31}\n[[level]]\n[[level.primitive]]\nname = \"jlc2\"\n\
         kind = \"joint_limits\"\nactivation = 0.1\nkp = 1.0\nkv = 1.0\n"
    );
    let e = error_of(&humanoid(), &twice);
    let kind = twice
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains("joint_limits"))
        .last()
        .unwrap()
        .0
        + 1;
    assert_eq!(e.line, kind, "{e}");
    assert!(e.to_string().contains("at most one `joint_limits`"), "{e}");
    // Joint limits sharing a level with a task.
    let shared = PAPER_EQ31.replacen(
        "[[level]]\n[[level.primitive]]\nname = \"cog\"",
        "[[level.primitive]]\nname = \"cog\"",
        1,
    );
    assert_ne!(
        shared, PAPER_EQ31,
        "the COG's level header is where the test expects it"
    );
    let e = error_of(&humanoid(), &shared);
    let kind = shared
        .lines()
        .position(|l| l.contains("\"joint_limits\""))
        .unwrap()
        + 1;
    assert_eq!(e.line, kind, "{e}");
    assert!(e.to_string().contains("a level of its own"), "{e}");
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
    let a_max = line_of("a_max = 1.0");
    expect("a_max = 1.0", "a_max = 0.0", a_max, &["a_max", "positive"]);
    // The joint limits are never bounded (their `kv` is the first; `a_max` goes after it).
    expect(
        "kv = 40.0",
        "kv = 40.0\na_max = 1.0",
        line_of("kv = 40.0") + 1,
        &["a_max", "joint_limits"],
    );
    let reach = line_of("reach = 0.72");
    expect(
        "reach = 0.72",
        "reach = -0.7",
        reach,
        &["reach", "positive"],
    );
    let from = line_of("reach_from =");
    expect(
        "reach_from = \"chest\"",
        "reach_from = \"chets\"",
        from,
        &["chets", "no frame"],
    );
    expect(
        "reach_from = \"chest\"",
        "",
        reach,
        &["`reach` needs `reach_from`"],
    );
    expect("reach = 0.72", "", from, &["`reach_from` needs `reach`"]);
    let margin = line_of("cop_margin = 0.025");
    expect(
        "cop_margin = 0.025",
        "cop_margin = 0.025\nanchor_moment = -5.0",
        margin + 1,
        &["anchor_moment", "≥ 0"],
    );
    expect(
        "cop_margin = 0.025",
        "cop_margin = 0.025\nanchor_force = nan",
        margin + 1,
        &["anchor_force", "≥ 0"],
    );
    // Only a frame position has a goal point to bound (the error is at the COG's table).
    expect(
        "a_max = 1.0",
        "a_max = 1.0\nreach = 0.5\nreach_from = \"chest\"",
        line_of("name = \"cog\"") - 1,
        &["`reach` applies to `frame_position` only", "cog"],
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

/// Issue 20 item 1: `wbc ctl load /dev/zero` (and a FIFO, a directory, a huge file) is
/// refused at once by the behavior service's loader instead of reading without end.
#[test]
fn loading_a_device_or_huge_file_is_refused_at_once() {
    use controller::rt::behavior_server::load_behavior;
    let model = humanoid();
    let t0 = std::time::Instant::now();
    for path in ["/dev/zero", "/dev/urandom", "/"] {
        match load_behavior(&model, path) {
            Ok(_) => panic!("{path} loaded"),
            Err(e) => assert!(e.to_string().starts_with(&format!("{path}: ")), "{e}"),
        }
    }
    let err = load_behavior(&model, "/dev/zero")
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("not a regular file"), "{err}");
    let dir = std::env::temp_dir().join(format!("wbc-behavior-load-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let big = dir.join("big.toml");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(controller::rt::input::MAX_TEXT_FILE + 1).unwrap();
    let err = load_behavior(&model, big.to_str().unwrap())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("larger than"), "{err}");
    let good = dir.join("eq31.toml");
    std::fs::write(&good, PAPER_EQ31).unwrap();
    assert!(load_behavior(&model, good.to_str().unwrap()).is_ok());
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(
        t0.elapsed() < std::time::Duration::from_secs(10),
        "{:?}",
        t0.elapsed()
    );
}

/// Issue 20 item 8: `hold` is for a fixed base; on the floating humanoid it is refused with
/// a line that says so and what to run instead.
#[test]
fn hold_says_it_is_for_a_fixed_base() {
    use controller::rt::behavior_server::load_behavior;
    assert!(load_behavior(&builtin::humanoid(BaseKind::Fixed), "hold").is_ok());
    assert!(load_behavior(&builtin::arm7(), "hold").is_ok());
    let err = load_behavior(&humanoid(), "hold")
        .err()
        .unwrap()
        .to_string();
    assert!(err.starts_with("hold: the built-in 'hold'"), "{err}");
    assert!(
        err.contains("fixed-base") && err.contains("paper-eq31"),
        "{err}"
    );
    assert!(load_behavior(&humanoid(), "paper-eq31").is_ok());
}

/// A small deterministic generator (SplitMix64) for the mutation tests.
struct Mix(u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One mutation of `text`: a byte deleted, a token inserted, a line duplicated or dropped,
/// a number replaced by an absurd one, or the text cut short.
fn mutate(text: &str, r: &mut Mix) -> String {
    const TOKENS: [&str; 14] = [
        "nan",
        "inf",
        "-1e300",
        "1e309",
        "0",
        "-0.0",
        "\"\"",
        "[",
        "]]",
        "=",
        "\n[[level]]\n",
        "\u{0}",
        "é",
        "<joint",
    ];
    let mut s = text.to_string();
    for _ in 0..1 + r.below(3) {
        let mut at = r.below(s.len());
        while !s.is_char_boundary(at) {
            at -= 1;
        }
        match r.below(6) {
            0 => {
                if let Some(c) = s[at..].chars().next() {
                    s.replace_range(at..at + c.len_utf8(), "");
                }
            }
            1 => s.insert_str(at, TOKENS[r.below(TOKENS.len())]),
            2 | 3 => {
                let lines: Vec<&str> = s.lines().collect();
                if lines.is_empty() {
                    continue;
                }
                let i = r.below(lines.len());
                let mut out: Vec<&str> = lines.clone();
                if r.below(2) == 0 {
                    out.insert(i, lines[i]);
                } else {
                    out.remove(i);
                }
                s = out.join("\n");
            }
            4 => {
                // Replace the number starting at or after `at`.
                if let Some(off) = s[at..].find(|c: char| c.is_ascii_digit()) {
                    let start = at + off;
                    let end = s[start..]
                        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e'))
                        .map_or(s.len(), |e| start + e);
                    s.replace_range(start..end, TOKENS[r.below(6)]);
                }
            }
            _ => s.truncate(at),
        }
    }
    s
}

/// Mutations of the shipped behavior files: every result is a behavior or one error line,
/// never a panic, and an accepted behavior runs one cycle to finite torques or an error.
#[test]
fn mutated_behavior_files_parse_or_fail_cleanly() {
    use controller::control::behavior::{HOLD, PAPER_EQ29};
    let floating = humanoid();
    let fixed = builtin::humanoid(BaseKind::Fixed);
    let mut r = Mix(20);
    let (mut ok, mut err) = (0, 0);
    for (model, text) in [
        (&floating, PAPER_EQ31),
        (&floating, PAPER_EQ29),
        (&fixed, HOLD),
    ] {
        for i in 0..300 {
            let m = mutate(text, &mut r);
            let parsed = std::panic::catch_unwind(|| Behavior::from_toml_str(model, &m, "m"));
            match parsed {
                Err(_) => panic!("mutation {i} panicked:\n{m}"),
                Ok(Ok(b)) => {
                    ok += 1;
                    let mut law = controller::control::WholeBody::new(model, b, 1e-3);
                    let q = nalgebra::DVector::from_vec(configuration::neutral(model));
                    let v = nalgebra::DVector::zeros(model.nv);
                    let mut tau = vec![0.0; model.joint_names.len()];
                    let mut data = Data::new(model);
                    use controller::control::law::Law;
                    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        law.update(model, &mut data, &q, &v, &mut tau)
                    }));
                    match run {
                        Err(_) => {
                            panic!("mutation {i} parsed, then its first cycle panicked:\n{m}")
                        }
                        Ok(Ok(())) => assert!(tau.iter().all(|t| t.is_finite()), "{m}"),
                        Ok(Err(_)) => {}
                    }
                }
                Ok(Err(e)) => {
                    err += 1;
                    let line = e.to_string();
                    assert!(!line.is_empty() && line.starts_with("m"), "{line}");
                }
            }
        }
    }
    println!("{ok} mutations accepted, {err} refused");
    assert!(
        ok > 0 && err > 0,
        "the mutations test nothing: {ok} ok, {err} errors"
    );
}

/// Mutations of the shipped URDFs (the humanoid floating and fixed, the arm): a model or
/// one error, never a panic, and never a wrong model: an accepted one has, at its neutral
/// configuration, finite dynamics and a symmetric positive definite mass matrix, and
/// ordered joint limits (infinite for a continuous joint, never NaN) with efforts >= 0.
#[test]
fn mutated_urdf_files_build_or_fail_cleanly() {
    use controller::model::Model;
    let mut r = Mix(2020);
    let (mut ok, mut err) = (0, 0);
    for (urdf, base) in [
        (builtin::HUMANOID24_URDF, BaseKind::Floating),
        (builtin::HUMANOID24_URDF, BaseKind::Fixed),
        (builtin::ARM7_URDF, BaseKind::Fixed),
    ] {
        for i in 0..200 {
            let m = mutate(urdf, &mut r);
            let built = std::panic::catch_unwind(|| Model::from_urdf_str(&m, base));
            match built {
                Err(_) => panic!("mutation {i} panicked:\n{m}"),
                Ok(Ok(model)) => {
                    ok += 1;
                    let q = configuration::neutral(&model);
                    let v = vec![0.0; model.nv];
                    let mut data = Data::new(&model);
                    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        dynamics::compute_all_terms(&model, &mut data, &q, &v);
                        kinematics::forward_kinematics(&model, &mut data, &q);
                    }));
                    assert!(
                        run.is_ok(),
                        "mutation {i} built, then its dynamics panicked:\n{m}"
                    );
                    let a = &data.mass_matrix;
                    assert!(
                        a.iter().all(|x| x.is_finite()) && data.nle.iter().all(|x| x.is_finite()),
                        "mutation {i}: non-finite dynamics accepted:\n{m}"
                    );
                    assert!(
                        (a - a.transpose()).amax() <= 1e-9 * a.amax().max(1.0),
                        "mutation {i}: asymmetric mass matrix:\n{m}"
                    );
                    assert!(
                        a.clone().cholesky().is_some(),
                        "mutation {i}: mass matrix not positive definite:\n{m}"
                    );
                    for l in &model.limits {
                        assert!(l.lower <= l.upper, "mutation {i}: limits {l:?}:\n{m}");
                        assert!(l.effort >= 0.0, "{l:?}:\n{m}");
                    }
                }
                Ok(Err(e)) => {
                    err += 1;
                    assert!(!e.to_string().is_empty());
                }
            }
        }
    }
    println!("{ok} mutations accepted, {err} refused");
    assert!(
        ok > 0 && err > 0,
        "the mutations test nothing: {ok} ok, {err} errors"
    );
}
