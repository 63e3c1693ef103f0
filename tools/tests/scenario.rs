//! `wbc scenario`: paper-sec5 runs both hierarchies, writes every output, and on bolted soles
//! with the published law (no contact cones: the law's own model) has the paper's shape: COG first holds the COG within 2 mm while
//! the hand stops short of a target beyond reach, the shared level lets the COG drift more,
//! no hard limit touched. `passive` proves the floor is real: with zero torque the humanoid
//! collapses on it, and on bolted soles it does not count as fallen.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `wbc scenario <args> --out DIR` and returns DIR and its summary.json.
fn scenario(name: &str, args: &[&str]) -> (PathBuf, Vec<serde_json::Value>) {
    let out = std::env::temp_dir().join(format!("wbc-{name}-{}", std::process::id()));
    let run = Command::new(env!("CARGO_BIN_EXE_wbc"))
        .arg("scenario")
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    (out, summary.as_array().unwrap().clone())
}

/// A reach scenario, both hierarchies: neither falls nor touches a hard stop, and with
/// `step` = (summary field, N·m) that largest one-cycle torque step stays within it.
fn reach_stands(name: &str, args: &[&str], step: Option<(&str, f64)>) -> Vec<serde_json::Value> {
    let (out, runs) = scenario(name, args);
    assert_eq!(runs.len(), 2);
    for r in &runs {
        assert_eq!(r["fell"].as_bool(), Some(false), "{r}");
        assert_eq!(r["hard_limit_contacts"].as_u64(), Some(0), "{r}");
        if let Some((key, max)) = step {
            let s = r[key].as_f64().unwrap();
            assert!(s <= max, "{key} {s} N·m, more than {max}: {r}");
        }
    }
    let _ = std::fs::remove_dir_all(out);
    runs
}

/// [`reach_stands`] for one right-hand target (`X,Y,Z`).
fn reach_one(name: &str, target: &str, step: Option<(&str, f64)>) -> Vec<serde_json::Value> {
    reach_stands(name, &["reach", "--target", target], step)
}

#[test]
fn a_passive_humanoid_collapses_on_the_floor() {
    let (out, runs) = scenario("passive", &["passive", "--duration", "2"]);
    let r = &runs[0];
    assert_eq!(r["contact_model"].as_str(), Some("floor"));
    assert_eq!(r["fell"].as_bool(), Some(true), "{r}");
    assert!(r["fell_at_s"].as_f64().unwrap() < 2.0);
    assert!(r["base_height_final_m"].as_f64() < r["base_height_start_m"].as_f64());
    let (out_a, runs) = scenario(
        "passive-anchored",
        &["passive", "--duration", "2", "--supports", "anchored"],
    );
    assert_eq!(runs[0]["contact_model"].as_str(), Some("anchored"));
    assert_eq!(runs[0]["fell"].as_bool(), Some(false));
    for d in [out, out_a] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn paper_sec5_reproduces_the_shape_of_the_paper() {
    let out = std::env::temp_dir().join(format!("wbc-sec5-{}", std::process::id()));
    let run = Command::new(env!("CARGO_BIN_EXE_wbc"))
        .args([
            "scenario",
            "paper-sec5",
            "--duration",
            "4",
            "--supports",
            "anchored",
            "--cones",
            "false",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("COG error max x (mm)"), "{stdout}");
    for f in [
        "summary.json",
        "eq29.csv",
        "eq31.csv",
        "eq29.png",
        "eq31.png",
        "cog_error.png",
        "eq29_filmstrip.png",
        "eq31_filmstrip.png",
    ] {
        let len = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 1000, "{f} missing or empty");
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let runs = summary.as_array().unwrap();
    let get = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    let (eq29, eq31) = (&runs[0], &runs[1]);
    assert_eq!(
        (eq29["hierarchy"].as_str(), eq31["hierarchy"].as_str()),
        (Some("eq29"), Some("eq31"))
    );
    for r in runs {
        assert_eq!(r["contact_model"].as_str(), Some("anchored"));
        assert_eq!(r["fell"].as_bool(), Some(false));
        assert_eq!(r["cycles"].as_u64(), Some(4000));
        assert_eq!(r["nan"].as_bool(), Some(false));
        assert_eq!(
            r["hard_limit_contacts"].as_u64(),
            Some(0),
            "a hard limit was touched"
        );
        assert!(get(r, "hand_distance_final_m") < 0.5 * get(r, "hand_distance_start_m"));
        // Beyond reach: the hand stops short.
        assert!(get(r, "hand_distance_final_m") > 0.05);
        let engaged: Vec<&str> = r["joint_limits_engaged"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["joint"].as_str().unwrap())
            .collect();
        for j in ["hip_pitch", "knee", "elbow"] {
            assert!(
                engaged.iter().any(|e| e.ends_with(j)),
                "no {j} limit engaged: {engaged:?}"
            );
        }
        let csv =
            std::fs::read_to_string(out.join(format!("{}.csv", r["hierarchy"].as_str().unwrap())))
                .unwrap();
        assert_eq!(csv.lines().count(), 4001);
    }
    let cog = |r| get(r, "cog_error_max_x_m").max(get(r, "cog_error_max_y_m"));
    assert!(cog(eq31) < 2e-3, "COG first: {} m", cog(eq31));
    assert!(
        cog(eq29) > 10.0 * cog(eq31),
        "shared {} vs COG first {}",
        cog(eq29),
        cog(eq31)
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_arguments_are_one_error_line() {
    for args in [
        &["scenario", "paper-sec5", "--duration", "-1"][..],
        &["scenario", "paper-sec5", "--duration", "1e300"][..],
        &["scenario", "reach", "--dt", "0"][..],
        &["scenario", "paper-sec5", "--target", "1,2"][..],
        &["scenario", "paper-sec5", "--target", "1,nan,2"][..],
        &["scenario", "paper-sec5", "--out", "/proc/forbidden/x"][..],
        &["scenario", "paper-sec5", "--mu", "-0.5"][..],
        &["scenario", "passive", "--fall-height", "5"][..],
        &["scenario", "passive", "--supports", "glue"][..],
    ] {
        let run = Command::new(env!("CARGO_BIN_EXE_wbc"))
            .args(args)
            .output()
            .unwrap();
        assert!(!run.status.success(), "{args:?} accepted");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(err.contains("error"), "{args:?}: {err}");
    }
    assert!(!Path::new("/proc/forbidden").exists());
}

/// Eq. 31 on the real floor (the default): stands, COG within 5 mm, no foot slips 1 mm;
/// both hierarchies change no joint's torque by more than 1 N·m in a 1 ms cycle after the
/// first 50 ms (issue 22's bound).
#[test]
fn paper_sec5_stands_on_the_floor() {
    let (out, runs) = scenario("paper-floor", &["paper-sec5"]);
    for r in &runs {
        assert_eq!(r["contact_model"].as_str(), Some("floor"));
        assert_eq!(r["fell"].as_bool(), Some(false), "{r}");
        assert_eq!(r["hard_limit_contacts"].as_u64(), Some(0), "{r}");
        let step = r["max_torque_step_nm"].as_f64().unwrap();
        assert!(step <= 1.0, "torque step {step} N·m: {r}");
    }
    let eq31 = runs.iter().find(|r| r["hierarchy"] == "eq31").unwrap();
    for k in ["cog_error_max_x_m", "cog_error_max_y_m"] {
        assert!(eq31[k].as_f64().unwrap() <= 5e-3, "{k}: {eq31}");
    }
    assert!(eq31["max_slip_m"].as_f64().unwrap() <= 1e-3, "{eq31}");
    let _ = std::fs::remove_dir_all(out);
}

/// Reaches far outside the workspace (high, behind, across the body, to the floor, far to
/// the side) with both hierarchies: nobody falls, and every run reports its contact.
#[test]
fn far_reaches_do_not_tip_the_robot() {
    let targets = [
        "0.3,-0.3,2.3",
        "-1.0,-0.3,0.8",
        "0.2,0.9,0.6",
        "0.3,-0.2,0.0",
        "0.0,-1.3,0.9",
    ];
    let mut args = vec!["reach"];
    for t in &targets {
        args.extend(["--target", t]);
    }
    let (out, runs) = scenario("reach", &args);
    assert_eq!(runs.len(), 2 * targets.len());
    for r in &runs {
        assert_eq!(r["contact_model"].as_str(), Some("floor"));
        assert_eq!(r["fell"].as_bool(), Some(false), "{r}");
        for k in [
            "hand_distance_final_m",
            "cog_error_max_x_m",
            "min_normal_force_n",
            "min_cop_margin_m",
            "max_slip_m",
            "max_hierarchy_step_nm",
        ] {
            assert!(r[k].as_f64().is_some_and(f64::is_finite), "{k}: {r}");
        }
        assert!(r["max_slip_m"].as_f64().unwrap() < 0.01, "{r}");
    }
    assert!(out.join("eq31_final_poses.png").exists());
    let _ = std::fs::remove_dir_all(out);
}

/// Far beyond reach, to the right and in front (random targets that, before the paper files
/// bounded the hand's goal with `reach`, spun the arm up: one fell, the others stepped the
/// torque by 148–287 N·m and drove joints into their hard stops): the goal is pulled onto
/// the ball around the chest, so the hand stops there gently.
#[test]
fn goals_far_out_of_reach_are_bounded_not_chased() {
    let targets = ["0.47,-0.98,1.13", "0.4,-0.99,0.93", "0.86,-0.25,1.33"];
    let mut args = vec!["reach"];
    for t in &targets {
        args.extend(["--target", t]);
    }
    let (out, runs) = scenario("bounded", &args);
    assert_eq!(runs.len(), 2 * targets.len());
    for r in &runs {
        assert_eq!(r["fell"].as_bool(), Some(false), "{r}");
        assert_eq!(r["hard_limit_contacts"].as_u64(), Some(0), "{r}");
        let step = r["max_torque_step_nm"].as_f64().unwrap();
        assert!(step <= 1.0, "largest step {step} N·m after 50 ms: {r}");
        assert!(r["max_slip_m"].as_f64().unwrap() < 1e-3, "{r}");
    }
    let _ = std::fs::remove_dir_all(out);
}

/// Behind and high (`behind_high` of the built-in set): the COG+hand level loses a direction
/// through its fade band as the arm reaches back. Handed over to the posture whole or not
/// at all (hierarchy/handover.rs), the levels' torque, before the contact step, changes by
/// at most 2.5 N·m a cycle; scaled by √(1 − w) it stepped 13.6 N·m.
#[test]
fn a_fading_direction_is_handed_over_smoothly() {
    reach_one(
        "handover",
        "-0.30,-0.10,1.50",
        Some(("max_hierarchy_step_nm", 3.0)),
    );
}

/// Low, far and behind to the right (seed 101's worst for the contact step): the internal
/// forces alone would run down a needle of the feasible set (x₂ 0.07 → −170 N in one cycle,
/// a 92 N·m step when lever 1 and lever 2 were separate problems). With both levers in one
/// QP, each part's scale at its price, the posture gives way instead: the torque, contact
/// step included, changes by at most 10 N·m a cycle (8.4 measured), and nothing falls.
#[test]
fn the_contact_step_gives_way_before_a_needle() {
    reach_one(
        "needle",
        "-0.40,-0.89,0.30",
        Some(("max_torque_step_nm", 10.0)),
    );
}

/// Far behind, high and to the right (seed 202's hardest): the arm ends with the shoulder's
/// pitch and yaw in their zones, rows the inertia couples closely. The paper files' wider
/// fade (`[fade]`, for the tasks) would fade one of those joint-limit directions out, and
/// the hand then drove the shoulder into its stops (293–444 cycles); the joint-limit level
/// keeps the default band, and no stop is touched.
#[test]
fn a_wide_fade_never_fades_a_joint_limit_into_its_stop() {
    reach_one("stops", "-0.76,-0.33,1.88", None);
}

/// A far target behind and above (seed 4 of docs/continuity.md): the right shoulder's
/// limit rows engage in full one after the other. When the engaged rows were solved as one
/// part (regrouped as each reached full engagement), the torque stepped 3.81 N·m there;
/// the joint-limit level now keeps every row in the order of its key, and the largest step
/// is within 1 N·m.
#[test]
fn a_limit_row_engaging_in_full_keeps_its_place() {
    reach_one(
        "engaging",
        "-0.58,-0.15,1.55",
        Some(("max_torque_step_nm", 1.0)),
    );
}

/// Seed 202's far target behind and high: the right shoulder's pitch and yaw rows reach
/// full engagement within a cycle of each other. Solved as one part once engaged, the
/// levels' torque stepped 6.4 N·m a cycle, and still 6.3 at a 4× shorter period (a switch);
/// in the order of their keys it is a slope: the largest step shrinks with the period.
#[test]
fn limit_rows_engaging_together_leave_the_torque_lipschitz() {
    let target = ["reach", "--target", "-0.76,-0.33,1.88"];
    let step = |name: &str, dt: &str| -> f64 {
        let mut args = target.to_vec();
        args.extend(["--dt", dt]);
        let runs = reach_stands(name, &args, None);
        runs.iter()
            .map(|r| r["max_hierarchy_step_nm"].as_f64().unwrap())
            .fold(0.0, f64::max)
    };
    let (h, h4) = (
        step("lipschitz-h", "0.001"),
        step("lipschitz-h4", "0.00025"),
    );
    assert!(
        h4 * 3.0 <= h,
        "{h} N·m at 1 ms, {h4} at 0.25 ms: not shrinking with the period"
    );
}

/// Seed 9's (−0.08, 0.02, 0.19) (docs/continuity.md), Eq. 31: l_hip_roll and r_knee,
/// dependent through the feet's closed chain, trade places in the order while torso_yaw
/// and r_elbow, independent, are closer to a tie of their own. Blending the closest pair
/// only, the dependent one went unblended: 1.48 N·m (0.74 at a 4× shorter period, a
/// switch). The pair with the most to blend is chosen now: within 1 N·m.
#[test]
fn an_independent_tie_does_not_hide_a_dependent_one() {
    reach_one("ties", "-0.08,0.02,0.19", Some(("max_torque_step_nm", 1.0)));
}

/// The built-in targets as one tour, the hand's goal changed live every second (the path
/// `wbc ctl goal` takes, its blend included), both hierarchies: nothing falls, no hard stop,
/// and no goal change steps the torque by more than 1 N·m a cycle (0.75 measured).
#[test]
fn a_tour_of_live_goal_changes_keeps_the_robot_standing() {
    let runs = reach_stands(
        "tour",
        &["reach", "--tour", "1.0"],
        Some(("max_torque_step_nm", 1.0)),
    );
    for r in &runs {
        assert_eq!(r["target_name"].as_str(), Some("tour"));
        assert_eq!(r["cycles"].as_u64(), Some(16000), "{r}");
    }
}

/// Forty goals drawn at random (seed 202 of docs/continuity.md), many far outside the
/// workspace.
const SEED_202: [&str; 40] = [
    "0.57,0.03,0.82",
    "-0.44,0.08,1.94",
    "-0.03,0.36,0.07",
    "0.15,-0.68,0.99",
    "0.30,0.37,1.05",
    "0.76,-0.48,0.26",
    "0.04,0.14,1.42",
    "-0.73,-0.60,0.51",
    "0.05,0.38,0.54",
    "-0.72,0.44,1.74",
    "0.59,-0.94,0.52",
    "-0.48,0.46,0.25",
    "-0.57,-0.65,1.58",
    "-0.44,0.57,0.62",
    "0.37,-0.69,0.58",
    "0.76,0.60,0.48",
    "-0.17,-0.91,0.39",
    "-0.11,-0.17,1.15",
    "-0.17,-0.75,1.11",
    "-0.17,-0.45,1.95",
    "0.26,-0.98,1.91",
    "0.95,-0.38,1.96",
    "-0.61,0.47,0.34",
    "0.76,0.08,1.92",
    "-0.26,0.05,1.88",
    "-0.57,-0.70,1.11",
    "-0.56,-0.91,0.03",
    "-0.18,0.04,0.93",
    "0.29,-0.96,0.20",
    "0.22,-0.75,0.03",
    "-0.69,0.04,1.92",
    "0.09,-0.99,0.39",
    "0.43,0.27,0.41",
    "0.04,-0.94,1.08",
    "0.56,-0.20,1.57",
    "-0.38,0.07,0.94",
    "0.29,-0.88,0.91",
    "0.32,-0.63,1.11",
    "-0.76,-0.33,1.88",
    "0.36,-0.19,1.74",
];

/// [`SEED_202`] changed live every 0.5 s, both hierarchies: nothing falls and no hard stop is
/// touched. Before the joints' limit rows also engaged by speed, the hand drove the right
/// shoulder's pitch and yaw, lined up by its roll near −π/2, into a self-motion of 30
/// rad/s that ended on the pitch's stop.
#[test]
fn a_tour_of_random_far_goals_touches_no_stop() {
    tour("random-tour", "0.5", &SEED_202, None);
}

/// [`SEED_202`] every 1 s on a floor whose friction creeps (`--floor-creep 1e-3`, about
/// MuJoCo's soft friction at these soles), both hierarchies: the anchors push the soles
/// back (0.039 rad, 4 mm measured), the robot stands, every step after 50 ms within 1 N·m
/// (0.31). With the anchors off (`anchor_force = anchor_moment = 0`) the soles turned
/// round and both fell at 35–38 s, as in MuJoCo (docs/contact.md, "Anchors").
#[test]
fn soles_on_a_creeping_floor_are_pushed_back() {
    let mut args = vec![
        "reach",
        "--tour",
        "1.0",
        "--duration",
        "1",
        "--floor-creep",
        "1e-3",
    ];
    for g in &SEED_202 {
        args.extend(["--target", g]);
    }
    for r in reach_stands("creep", &args, Some(("max_torque_step_nm", 1.0))) {
        let turn = r["max_sole_turn_rad"].as_f64().unwrap();
        let drift = r["max_support_drift_m"].as_f64().unwrap();
        assert!(
            turn < 0.06 && drift < 0.01,
            "turned {turn} rad, moved {drift} m: {r}"
        );
    }
}

/// Forty goals of seed 8 (docs/continuity.md), changed live every 0.5 s, both hierarchies:
/// every one-cycle step after 50 ms within 1 N·m (0.70 measured). Joints that reach their
/// buffers fast got their rows late and hard: with the limit rows engaged by position alone
/// the tour stepped 2.44 N·m (10.2 before the cone's yaw bound was the whole sole's); they
/// now engage by the distance they have left after `lead` seconds.
#[test]
fn a_tour_closing_fast_on_joint_limits_keeps_the_torque_smooth() {
    let goals = [
        "-0.39,0.54,0.25",
        "0.47,-0.86,0.49",
        "1.00,-0.66,1.28",
        "0.03,-0.27,0.99",
        "-0.45,0.33,0.18",
        "-0.38,-0.97,0.53",
        "-0.07,0.44,0.76",
        "-0.60,-0.59,1.98",
        "-0.69,-0.01,0.75",
        "0.39,-0.46,1.38",
        "0.10,0.04,1.80",
        "0.25,-0.77,0.13",
        "0.90,-0.22,0.39",
        "0.90,-0.07,1.46",
        "0.79,-0.54,0.71",
        "0.78,-0.78,1.53",
        "-0.62,0.10,1.40",
        "0.91,0.35,1.01",
        "-0.44,-0.76,1.06",
        "0.12,-0.89,1.81",
        "0.11,0.12,0.44",
        "-0.36,-0.98,0.69",
        "-0.32,-0.32,0.75",
        "0.70,0.43,0.35",
        "-0.09,-0.73,1.33",
        "0.95,-0.68,1.53",
        "-0.26,-0.98,1.53",
        "-0.18,-0.73,0.87",
        "-0.38,-0.34,0.89",
        "-0.05,-0.06,0.58",
        "-0.63,-0.86,0.21",
        "0.14,-0.42,1.62",
        "0.11,0.13,1.96",
        "-0.69,-0.97,0.28",
        "-0.10,-0.08,1.49",
        "-0.17,0.54,0.01",
        "0.70,-0.66,1.75",
        "-0.74,0.54,1.52",
        "0.98,-0.07,0.36",
        "0.95,-0.29,0.17",
    ];
    tour(
        "seed8-tour",
        "0.5",
        &goals,
        Some(("max_torque_step_nm", 1.0)),
    );
}

/// A tour through `goals`, changed live every `period` s, 1 s after the last.
fn tour(name: &str, period: &str, goals: &[&str], step: Option<(&str, f64)>) {
    let mut args = vec!["reach", "--tour", period, "--duration", "1"];
    for g in goals {
        args.extend(["--target", g]);
    }
    reach_stands(name, &args, step);
}

/// The hand to the floor in front: nine joint-limit rows fade, five on the legs, dependent
/// through the closed chain of the feet, and two of them (l_hip_roll, l_hip_pitch) trade
/// places in the blend's order at 1.59 s. With both orders blended near such a tie the
/// torque changes by at most 1 N·m a cycle (0.73 measured); with the order switched at once
/// it stepped 2.95 N·m, and still 2.99 at a 4× shorter period (a discontinuity).
#[test]
fn dependent_joint_limit_rows_trade_places_smoothly() {
    reach_one("tie", "0.3,-0.2,0.0", Some(("max_torque_step_nm", 1.0)));
}
