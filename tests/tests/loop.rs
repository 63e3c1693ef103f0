//! End-to-end: wbc-plant, wbc-controller and the mirror driver as real processes, each test
//! in its own iceoryx2 domain. Time bounds below are liveness limits, never assertions on
//! how fast anything ran.

use anyhow::Result;
use e2e::{summary_value, Proc, TestDomain, PATIENCE};
use std::time::Duration;

const PLANT: &str = "wbc-plant";
const CONTROLLER: &str = "wbc-controller";

fn pause(ms: u64) {
    std::thread::sleep(Duration::from_millis(ms));
}

/// Lockstep plant for `cycles` with a log, against a fresh controller; returns the log and
/// the controller's output. `stalls`: the plant is stopped that many times for 80 ms, from
/// when it accepts the controller.
fn lockstep_run(test: &str, cycles: u64, stalls: usize) -> Result<(Vec<u8>, String)> {
    let d = TestDomain::new(test);
    let log = std::env::temp_dir().join(format!("{}.csv", d.name));
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let n = cycles.to_string();
    let mut p = Proc::start(
        PLANT,
        &d,
        &["--cycles", &n, "--log", log.to_str().unwrap_or_default()],
    )?;
    if stalls > 0 {
        p.wait_for("accepted controller", PATIENCE)?;
    }
    for _ in 0..stalls {
        p.signal(libc::SIGSTOP)?;
        pause(80);
        p.signal(libc::SIGCONT)?;
        pause(20);
    }
    assert!(p.wait_exit(PATIENCE)?.success(), "{}", p.output());
    c.wait_for("driver is shutting down", PATIENCE)?;
    assert!(c.terminate()?.success(), "{}", c.output());
    assert_eq!(summary_value(&p.output(), "cycles")?, cycles);
    assert_eq!(summary_value(&p.output(), "misses")?, 0);
    assert_eq!(
        summary_value(&c.output(), "normal")?,
        cycles,
        "{}",
        c.output()
    );
    let bytes = std::fs::read(&log)?;
    let _ = std::fs::remove_file(&log);
    Ok((bytes, c.output()))
}

#[test]
fn lockstep_two_seconds_twice_bit_identical() -> Result<()> {
    let (a, _) = lockstep_run("lockstep_a", 2000, 0)?;
    let (b, _) = lockstep_run("lockstep_b", 2000, 0)?;
    let rows = a.iter().filter(|&&c| c == b'\n').count();
    assert_eq!(rows, 2001, "header + one row per cycle");
    assert!(a == b, "two lockstep runs produced different logs");
    Ok(())
}

/// A lockstep plant that stalls (here stopped for 80 ms, longer than the wake deadline
/// and the missing-state limit) changes nothing: the controller skips those checks for a
/// lockstep driver (shm-types/README.md, timing contract), so no safe command can overtake
/// its answer, and the log is the one of an undisturbed run. The only SAFE commands are the
/// answer to the shutdown notice and the final one at stop.
#[test]
fn lockstep_with_a_stalling_plant_is_bit_identical() -> Result<()> {
    let (a, _) = lockstep_run("lockstep_calm", 4000, 0)?;
    let (b, co) = lockstep_run("lockstep_stalls", 4000, 3)?;
    assert!(
        !co.contains("wake deadline") && !co.contains("SAFE: "),
        "{co}"
    );
    assert_eq!(summary_value(&co, "unprompted")?, 1, "{co}");
    assert_eq!(summary_value(&co, "safe_episodes")?, 1, "{co}");
    assert!(a == b, "a stalled lockstep run produced a different log");
    Ok(())
}

#[test]
fn realtime_two_seconds_at_1khz_reports_misses() -> Result<()> {
    let d = TestDomain::new("realtime");
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let mut p = Proc::start(
        PLANT,
        &d,
        &[
            "--mode",
            "realtime",
            "--period-us",
            "1000",
            "--cycles",
            "2000",
        ],
    )?;
    assert!(p.wait_exit(PATIENCE)?.success(), "{}", p.output());
    assert!(c.terminate()?.success(), "{}", c.output());
    let out = p.output();
    let misses = summary_value(&out, "misses")?;
    let skipped = summary_value(&out, "skipped_periods")?;
    eprintln!("realtime 2 s at 1 kHz: misses={misses} skipped_periods={skipped}");
    for line in out.lines().filter(|l| l.contains("hist ")) {
        eprintln!("{line}");
    }
    assert_eq!(summary_value(&out, "cycles")?, 2000);
    assert!(
        misses < 2000,
        "some commands must have arrived in time:\n{out}"
    );
    assert!(summary_value(&c.output(), "normal")? > 0);
    Ok(())
}

#[test]
fn plant_killed_controller_goes_safe_and_picks_up_a_new_plant() -> Result<()> {
    let d = TestDomain::new("kill_plant");
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let rt = ["--mode", "realtime"];
    let mut p1 = Proc::start(PLANT, &d, &rt)?;
    c.wait_for("accepted driver", PATIENCE)?;
    pause(300);
    p1.kill9()?;
    c.wait_for("SAFE", PATIENCE)?;
    let p2 = Proc::start(PLANT, &d, &rt)?;
    c.wait_for_nth("accepted driver", 2, PATIENCE)?;
    c.wait_for("resumed normal control", PATIENCE)?;
    pause(200);
    assert!(c.terminate()?.success(), "{}", c.output());
    assert_eq!(summary_value(&c.output(), "drivers")?, 2);
    drop(p2);
    Ok(())
}

#[test]
fn controller_killed_plant_falls_back_and_recovers() -> Result<()> {
    let d = TestDomain::new("kill_controller");
    let mut p = Proc::start(PLANT, &d, &["--mode", "realtime"])?;
    let mut c1 = Proc::start(CONTROLLER, &d, &[])?;
    p.wait_for("accepted controller", PATIENCE)?;
    pause(300);
    c1.kill9()?;
    p.wait_for("fallback: safe damping", PATIENCE)?;
    let mut c2 = Proc::start(CONTROLLER, &d, &[])?;
    p.wait_for_nth("accepted controller", 2, PATIENCE)?;
    p.wait_for_nth("commands back at state seq", 1, PATIENCE)?;
    pause(200);
    assert!(p.terminate()?.success(), "{}", p.output());
    assert!(c2.terminate()?.success(), "{}", c2.output());
    let out = p.output();
    assert!(summary_value(&out, "misses")? > 0, "{out}");
    assert_eq!(summary_value(&out, "controllers")?, 2);
    Ok(())
}

#[test]
fn sigstop_of_the_controller_for_50ms_is_counted_and_survived() -> Result<()> {
    let d = TestDomain::new("sigstop");
    let mut p = Proc::start(PLANT, &d, &["--mode", "realtime"])?;
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    p.wait_for("accepted controller", PATIENCE)?;
    pause(300);
    c.signal(libc::SIGSTOP)?;
    pause(50);
    c.signal(libc::SIGCONT)?;
    pause(300);
    assert!(p.terminate()?.success(), "{}", p.output());
    assert!(c.terminate()?.success(), "{}", c.output());
    let (po, co) = (p.output(), c.output());
    assert!(summary_value(&po, "misses")? > 0, "{po}");
    assert!(summary_value(&co, "normal")? > 0, "{co}");
    assert!(!po.contains("NaN") && !co.contains("NaN"), "{po}\n{co}");
    Ok(())
}

/// The hybrid wait (sleep on the clock, then poll) through a plant that stalls for 50 ms:
/// the controller goes safe on the missing states, falls back to the event while none
/// come, and resumes normal control on the clock when they flow again.
#[test]
fn hybrid_wait_survives_a_stalled_plant() -> Result<()> {
    let d = TestDomain::new("hybrid_stall");
    let hybrid = ["--hybrid-us", "100"];
    let mut p = Proc::start(PLANT, &d, &["--mode", "realtime", "--hybrid-us", "100"])?;
    let mut c = Proc::start(CONTROLLER, &d, &hybrid)?;
    p.wait_for("accepted controller", PATIENCE)?;
    pause(300);
    p.signal(libc::SIGSTOP)?;
    pause(50);
    p.signal(libc::SIGCONT)?;
    c.wait_for("resumed normal control", PATIENCE)?;
    pause(300);
    assert!(p.terminate()?.success(), "{}", p.output());
    assert!(c.terminate()?.success(), "{}", c.output());
    let co = c.output();
    assert!(co.contains("wait: sleep until 100 µs"), "{co}");
    assert!(co.contains("SAFE"), "the stall is noticed: {co}");
    assert!(summary_value(&co, "normal")? > 0, "{co}");
    Ok(())
}

/// The controller exits with code 2 and says what differs; the plant refuses it too.
fn assert_refused(test: &str, plant_args: &[&str], expect: &str) -> Result<()> {
    let d = TestDomain::new(test);
    let p = Proc::start(PLANT, &d, plant_args)?;
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let status = c.wait_exit(PATIENCE)?;
    let out = c.output();
    assert_eq!(status.code(), Some(2), "{out}");
    assert!(out.contains("refusing driver"), "{out}");
    assert!(out.contains(expect), "expected {expect:?} in:\n{out}");
    p.wait_for("refusing controller", PATIENCE)?;
    Ok(())
}

#[test]
fn mismatched_dof_is_refused_with_the_difference() -> Result<()> {
    assert_refused("dof", &["--robot", "arm7"], "dof: peer 7, ours 24")
}

#[test]
fn mismatched_joint_names_are_refused_with_the_difference() -> Result<()> {
    let urdf = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../controller/robots/humanoid24.urdf"
    ))?;
    let renamed = urdf.replace("\"l_knee\"", "\"l_knee_pitch\"");
    assert_ne!(renamed, urdf);
    let path = std::env::temp_dir().join(format!("e2e_renamed_{}.urdf", std::process::id()));
    std::fs::write(&path, renamed)?;
    let r = assert_refused(
        "joint_names",
        &["--urdf", path.to_str().unwrap_or_default()],
        "peer 'l_knee_pitch', ours 'l_knee'",
    );
    let _ = std::fs::remove_file(&path);
    r
}

#[test]
fn nan_state_gives_safe_output_and_an_error_line() -> Result<()> {
    let d = TestDomain::new("nan");
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let mut p = Proc::start(PLANT, &d, &["--cycles", "1000", "--inject-nan-at", "500"])?;
    assert!(p.wait_exit(PATIENCE)?.success(), "{}", p.output());
    let err = c.wait_for("SAFE at state seq 500", PATIENCE)?;
    assert!(
        err.contains("error: invalid state: q[0] is not finite"),
        "{err}"
    );
    c.wait_for("resumed normal control at state seq 501", PATIENCE)?;
    c.wait_for("driver is shutting down", PATIENCE)?;
    assert!(c.terminate()?.success());
    let out = c.output();
    assert_eq!(summary_value(&out, "invalid")?, 1, "{out}");
    assert_eq!(summary_value(&out, "normal")?, 999, "{out}");
    Ok(())
}

#[test]
fn mirror_driver_runs_the_loop_against_the_unchanged_controller() -> Result<()> {
    let d = TestDomain::new("mirror");
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let mut cmd = std::process::Command::new(e2e::binary("examples/mirror_driver")?);
    cmd.args(["--domain", &d.name, "--cycles", "1000"]);
    let mut m = Proc::spawn("mirror_driver", cmd)?;
    assert!(m.wait_exit(PATIENCE)?.success(), "{}", m.output());
    assert!(c.terminate()?.success(), "{}", c.output());
    let (mo, co) = (m.output(), c.output());
    assert_eq!(summary_value(&mo, "cycles")?, 1000);
    assert!(summary_value(&mo, "commands")? > 0, "{mo}");
    assert!(summary_value(&co, "normal")? > 0, "{co}");
    assert_eq!(summary_value(&co, "drivers")?, 1);
    assert!(co.contains("accepted driver 'humanoid24'"), "{co}");
    Ok(())
}
