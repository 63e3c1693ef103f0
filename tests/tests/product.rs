//! The product as a user meets it: `wbc demo` runs the loop and cleans up after itself, and
//! `wbc ctl` changes a running controller's hierarchy with a bounded torque step. Time
//! bounds are liveness limits, never assertions on speed.

use e2e::{binary, Proc, TestDomain};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const PATIENCE: Duration = Duration::from_secs(60);

/// The demo runs in real time: the other test's plant and controller on the same two cores
/// would starve it (missed commands, then the plant's hold-and-damp), so the tests of this
/// file take turns.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn turn() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn scratch(test: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("wbc-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

#[test]
fn demo_runs_the_loop_and_leaves_nothing_behind() {
    let _turn = turn();
    let domain = TestDomain::new("demo");
    let out = scratch("demo");
    let run = Command::new(binary("wbc").unwrap())
        .args(["demo", "--duration", "3", "--domain", &domain.name, "--out"])
        .arg(&out)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("summary:"), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let f = |k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    assert!(s["last_plant_seq"].as_u64().unwrap() > 1000, "{s}");
    assert_eq!(s["nan_seen"].as_bool(), Some(false));
    // The hand went toward the far target, and the COG stayed over the feet.
    assert!(
        f("hand_to_target_min_m") < f("hand_to_target_start_m") - 0.1,
        "{s}"
    );
    assert!(f("cog_error_max_m") < 0.01, "{s}");
    assert_eq!(s["children_exited"].as_bool(), Some(true));
    for pid in s["child_pids"].as_array().unwrap() {
        let pid = pid.as_u64().unwrap() as u32;
        assert!(!alive(pid), "child {pid} still running");
    }
    for f in [
        "state.csv",
        "command.csv",
        "diagnostics.csv",
        "plots/filmstrip.png",
    ] {
        assert!(out.join("recording").join(f).exists(), "{f} missing");
    }
    let _ = std::fs::remove_dir_all(&out);
}

fn ctl(domain: &TestDomain, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(binary("wbc").unwrap())
        .args(["ctl", "--domain", &domain.name])
        .args(args)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Live changes through `wbc ctl` with the torque blended over `blend` seconds: the largest
/// per-cycle step of the commanded torque over the run.
fn live_changes_step(blend: f64) -> f64 {
    let tag = if blend > 0.0 { "ctl" } else { "ctl0" };
    let domain = TestDomain::new(tag);
    let out = scratch(tag);
    let mut rec_cmd = Command::new(binary("wbc").unwrap());
    rec_cmd
        .args([
            "record",
            "--domain",
            &domain.name,
            "--timeout",
            "30",
            "--out",
        ])
        .arg(&out);
    let mut recorder = Proc::spawn("wbc record", rec_cmd).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    // The paper's Eq. 31 with the hand holding where it starts: the robot stands still, so
    // every torque step in the run is the live changes' own.
    std::fs::create_dir_all(&out).unwrap();
    let behavior = out.join("stand.toml");
    let eq31 = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../controller/behaviors/paper_eq31.toml"),
    )
    .unwrap();
    let goal = "goal = [0.55, -0.25, 0.25]";
    assert!(eq31.contains(goal));
    let text = eq31
        .replace(goal, "goal = \"current\"")
        .replace("blend = 0.05", &format!("blend = {blend}"));
    std::fs::write(&behavior, text).unwrap();
    let controller = Proc::start(
        "wbc-controller",
        &domain,
        &["--behavior", behavior.to_str().unwrap()],
    )
    .unwrap();
    let mut plant = Proc::start(
        "wbc-plant",
        &domain,
        &["--mode", "lockstep", "--cycles", "25000"],
    )
    .unwrap();
    controller.wait_for("accepted driver", PATIENCE).unwrap();
    // Let the loop run first: a goal set before the first cycle is no change at all.
    std::thread::sleep(Duration::from_millis(500));

    let (ok, text, _) = ctl(&domain, &["show"]);
    assert!(ok && text.contains("4 levels"), "{text}");
    assert!(text.contains("a_max 1"), "the file's a_max shown: {text}");
    assert!(
        text.contains("reach 0.72 from chest"),
        "the file's reach shown: {text}"
    );
    // 7 cm from where the hand stands: no joint limit engages.
    let (ok, text, err) = ctl(&domain, &["set-goal", "hand", "0.15,-0.2,0.85"]);
    assert!(ok, "{text}{err}");
    let (ok, text, err) = ctl(&domain, &["move", "hand", "1"]);
    assert!(ok && text.contains("applied"), "{text}{err}");
    let (ok, text, _) = ctl(&domain, &["show"]);
    assert!(ok && text.contains("3 levels"), "{text}");
    // Wrong names or values: one clear error line, the loop untouched.
    let (ok, text, err) = ctl(&domain, &["set-goal", "hnad", "1,2,3"]);
    assert!(!ok && text.is_empty(), "{text}");
    assert!(
        err.contains("no primitive named 'hnad'") && err.lines().count() == 1,
        "{err}"
    );
    let (ok, _, err) = ctl(&domain, &["set-gains", "cog", "--kp", "-5"]);
    assert!(
        !ok && err.contains("kp must be finite and positive"),
        "{err}"
    );
    let (ok, _, err) = ctl(&domain, &["load", "/nonexistent/b.toml"]);
    assert!(!ok && err.contains("/nonexistent/b.toml"), "{err}");

    plant.wait_exit(PATIENCE).unwrap();
    recorder.signal(libc::SIGINT).unwrap();
    recorder.wait_exit(PATIENCE).unwrap();
    drop(controller);

    // The diagnostics show the hierarchy going from 4 levels to 3.
    let (h, rows) = e2e::read_csv(&out.join("diagnostics.csv")).unwrap();
    let col = h.iter().position(|c| c == "n_levels").unwrap();
    let first3 = rows
        .iter()
        .position(|r| r[col] == 3.0)
        .expect("never 3 levels");
    assert!(rows[..first3].iter().any(|r| r[col] == 4.0));
    // Both changes landed while the loop ran: the hand (primitive 2) saw its new goal.
    let hand = h.iter().position(|c| c == "task2_error").unwrap();
    let far = rows.iter().map(|r| r[hand]).fold(0.0, f64::max);
    assert!(
        far > 0.05,
        "the goal change did not reach the loop ({far} m)"
    );
    // Cycles where the joint-limit level gains or loses a row are left out: a row entering
    // the top level changes every torque below it at once (README: known limits).
    let jlc = h.iter().position(|c| c == "level0_dim").unwrap();
    let dseq = h.iter().position(|c| c == "seq").unwrap();
    let constraint_switch: std::collections::HashSet<u64> = rows
        .windows(2)
        .filter(|w| w[0][jlc] != w[1][jlc])
        .map(|w| w[1][dseq] as u64)
        .collect();
    // The commanded torque's largest step per cycle through both changes.
    let (h, rows) = e2e::read_csv(&out.join("command.csv")).unwrap();
    let taus: Vec<usize> = (0..h.len()).filter(|&i| h[i].starts_with("tau_")).collect();
    let (seq, mode) = (
        h.iter().position(|c| c == "seq").unwrap(),
        h.iter().position(|c| c == "mode").unwrap(),
    );
    let mut worst: f64 = 0.0;
    for w in rows.windows(2) {
        let normal = w[0][mode] == 0.0 && w[1][mode] == 0.0;
        if w[0][seq] < 200.0 || w[1][seq] != w[0][seq] + 1.0 || !normal {
            continue;
        }
        let k = w[1][seq] as u64;
        if (k.saturating_sub(2)..=k + 2).any(|c| constraint_switch.contains(&c)) {
            continue;
        }
        for &i in &taus {
            worst = worst.max((w[1][i] - w[0][i]).abs());
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    worst
}

#[test]
fn ctl_changes_the_running_hierarchy_with_a_bounded_torque_step() {
    let _turn = turn();
    let blended = live_changes_step(0.05);
    let abrupt = live_changes_step(0.0);
    println!(
        "largest per-cycle torque step through the live changes: {blended:.3} N·m blended \
         over 50 ms, {abrupt:.3} N·m switched at once"
    );
    // The blend spreads the jump J over 50 cycles (steepest step 1.5 J / 50 = 0.03 J) on top
    // of the loop's own steps: far below the jump itself, however the commands fall. (The
    // jump at once is about 1 N·m since the references are bounded by `a_max`, 1.0 to 1.15
    // on this machine; it was 6–7 N·m before: a change is seen above 0.5.)
    assert!(
        blended > 0.0 && abrupt > 0.5,
        "{blended} / {abrupt} N·m: no change seen"
    );
    assert!(
        blended < 0.15 * abrupt,
        "the blend does not bound the step: {blended} vs {abrupt} N·m"
    );
}
