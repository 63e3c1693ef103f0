//! `wbc model` and `wbc control bench` as a user runs them: JSON oracle output, every part
//! of the cycle timed, and bad input as one clear error line.

use std::process::Command;

fn wbc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_wbc"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn dynamics_prints_one_json_object() {
    let out = wbc(&[
        "model",
        "dynamics",
        "--floating",
        "--frames",
        "r_palm,l_sole",
        "--a",
        &vec!["0.1"; 30].join(","),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["nq"].as_u64(), v["nv"].as_u64()), (Some(31), Some(30)));
    assert_eq!(v["joint_names"].as_array().unwrap().len(), 24);
    assert_eq!(v["mass_matrix"].as_array().unwrap().len(), 30);
    assert_eq!(v["rnea"].as_array().unwrap().len(), 30);
    assert_eq!(v["com_jacobian"].as_array().unwrap().len(), 3);
    assert_eq!(
        v["frames"]["r_palm"]["jacobian"].as_array().unwrap().len(),
        6
    );
}

#[test]
fn bad_input_is_one_error_line_and_a_failure_code() {
    let dir = std::env::temp_dir().join(format!("wbc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.urdf");
    std::fs::write(&bad, "<robot name='x'><link name='a'></robot>").unwrap();
    let ball = dir.join("ball.urdf");
    std::fs::write(
        &ball,
        "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='ball'><parent link='a'/><child link='b'/></joint></robot>",
    )
    .unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "model".into(),
                "info".into(),
                "--urdf".into(),
                bad.display().to_string(),
            ],
            "malformed URDF",
        ),
        (
            vec![
                "model".into(),
                "info".into(),
                "--urdf".into(),
                ball.display().to_string(),
            ],
            "'j'",
        ),
        (
            vec![
                "model".into(),
                "info".into(),
                "--urdf".into(),
                "/nonexistent.urdf".into(),
            ],
            "cannot read",
        ),
        (
            vec![
                "model".into(),
                "dynamics".into(),
                "--q".into(),
                "1,2".into(),
            ],
            "q has 2 entries",
        ),
        (
            vec!["model".into(), "dynamics".into(), "--q".into(), "x".into()],
            "'x' is not a number",
        ),
        (
            vec![
                "model".into(),
                "dynamics".into(),
                "--frames".into(),
                "nope".into(),
            ],
            "no frame named 'nope'",
        ),
    ];
    for (args, needle) in cases {
        let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let out = wbc(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "{args:?}: not one line: {err}"
        );
        assert!(
            err.starts_with("wbc: error:") && err.contains(needle),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `wbc control bench` prints every part of the cycle for both paper behaviors, each with
/// four positive figures (what the numbers are is the benchmark's business, not a test's).
#[test]
fn control_bench_prints_every_part_of_the_cycle() {
    let out = wbc(&["control", "bench", "--cycles", "200"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for order in ["CogFirst", "Shared"] {
        for part in [
            "model update",
            "hierarchy",
            "of which: to the torque",
            "of which: level spectra",
            "of which: supports (timed apart)",
            "whole cycle",
            "state → torque",
        ] {
            let label = format!("{order}: ");
            let line = text
                .lines()
                .find(|l| l.contains(&label) && l.contains(part))
                .unwrap_or_else(|| panic!("no line for {order} {part}:\n{text}"));
            let figures: Vec<f64> = line
                .split_whitespace()
                .rev()
                .take(4)
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect();
            assert!(figures.iter().all(|x| *x > 0.0), "{line}");
        }
        assert!(
            text.contains(&format!("{order}: hierarchy / model update")),
            "{text}"
        );
    }
}

/// The humanoid's mutations as a user meets them in `wbc model info`: an implausible
/// inertia prints one warning and loads; what is wrong is one error line naming it.
#[test]
fn model_info_warns_once_or_refuses_naming_the_element() {
    use controller::model::builtin::HUMANOID24_URDF as H;
    let dir = std::env::temp_dir().join(format!("wbc-cli-mut-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, from: &str, to: &str| {
        assert!(H.contains(from), "{from}");
        let path = dir.join(name);
        std::fs::write(&path, H.replacen(from, to, 1)).unwrap();
        path.display().to_string()
    };
    let triangle = write(
        "triangle.urdf",
        r#"iyy="1.920000e-04" iyz="0" izz="1.920000e-04"/>"#,
        r#"iyy="1.920000e-04" iyz="0" izz="9.0e-04"/>"#,
    );
    let out = wbc(&["model", "info", "--urdf", &triangle]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    assert!(
        err.starts_with("warning:")
            && err.contains("'l_hip_roll_link'")
            && err.contains("triangle"),
        "{err}"
    );
    let refused = [
        (
            write(
                "dup.urdf",
                r#"<joint name="l_hip_roll" type="revolute">"#,
                r#"<joint name="l_hip_yaw" type="revolute">"#,
            ),
            "two joints are named 'l_hip_yaw'",
        ),
        (
            write(
                "effort.urdf",
                r#"<limit lower="-0.4" upper="0.6" effort="150""#,
                r#"<limit lower="-0.4" upper="0.6" effort="-150""#,
            ),
            "joint 'l_hip_roll' has a negative effort limit",
        ),
        (
            write(
                "far.urdf",
                r#"<origin xyz="0 0.09 0" rpy="0 0 0"/>"#,
                r#"<origin xyz="0 1e308 0" rpy="0 0 0"/>"#,
            ),
            "origin of 'l_hip_yaw' is 1e308",
        ),
    ];
    for (path, needle) in &refused {
        let out = wbc(&["model", "info", "--urdf", path]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{path}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
        assert!(err.contains(needle), "{path}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Both fixed-base COM conventions, named: the whole robot's (the default) and Pinocchio's
/// moving bodies, which leaves out the links welded to the world.
#[test]
fn dynamics_offers_both_fixed_base_com_conventions() {
    let com = |which: &str| {
        let out = wbc(&["model", "dynamics", "--com", which]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["com_convention"], which);
        let c: Vec<f64> = v["com"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        c
    };
    let whole = com("whole-robot");
    let moving = com("moving-bodies");
    // The welded pelvis counts in one and not the other.
    let gap: f64 = whole
        .iter()
        .zip(&moving)
        .map(|(a, b)| (a - b).powi(2))
        .sum();
    assert!(gap.sqrt() > 1e-3, "{moving:?} vs {whole:?}");
    let out = wbc(&["model", "dynamics"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["com_convention"], "whole-robot", "the default");
}
