//! End-to-end regressions of the adversarial campaign (issue 20): absurd flags, a device
//! loaded as a behavior, the exit counts after a peer's death, and a seeded campaign of
//! process faults on either side. Time bounds are liveness limits, not assertions on speed.
//! One file over 600 lines: the campaign's tests share its fault helpers and stay together.

use anyhow::{bail, Result};
use e2e::{binary, summary_value, Proc, TestDomain, PATIENCE};
use std::process::Command;
use std::time::{Duration, Instant};

const PLANT: &str = "wbc-plant";
const CONTROLLER: &str = "wbc-controller";

fn pause(ms: u64) {
    std::thread::sleep(Duration::from_millis(ms));
}

/// Runs `bin args` to its end (they all fail before touching iceoryx2) and returns its exit
/// code and stderr.
fn run_to_end(bin: &str, args: &[&str]) -> Result<(Option<i32>, String)> {
    let out = Command::new(binary(bin)?)
        .args(args)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()?;
    Ok((
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    ))
}

/// Issue 20 item 3: every numeric flag of every binary refuses what it cannot use with a
/// usage error (exit code 2, one `error:` line naming the flag), never a panic (101).
#[test]
fn absurd_numeric_flags_are_usage_errors_not_panics() -> Result<()> {
    let max = "18446744073709551615";
    let cases: &[(&str, &[&str])] = &[
        (CONTROLLER, &["--handshake-timeout-s", "inf"]),
        (CONTROLLER, &["--handshake-timeout-s", "1e300"]),
        (CONTROLLER, &["--handshake-timeout-s", "nan"]),
        (CONTROLLER, &["--handshake-timeout-s=-1"]),
        (CONTROLLER, &["--period-us", max]),
        (CONTROLLER, &["--period-us", "5"]),
        (CONTROLLER, &["--stale-us", max]),
        (CONTROLLER, &["--missing-ms", max]),
        (CONTROLLER, &["--kp", "nan"]),
        (CONTROLLER, &["--kd=-inf"]),
        (CONTROLLER, &["--hybrid-us", max]),
        (CONTROLLER, &["--fifo", "1000"]),
        (PLANT, &["--period-us", "0"]),
        (PLANT, &["--period-us", max]),
        (PLANT, &["--budget-us", max]),
        (PLANT, &["--damping", "nan"]),
        (PLANT, &["--damping=-1"]),
        (PLANT, &["--log-max-cycles", max]),
        (PLANT, &["--substeps", "0"]),
        (PLANT, &["--substeps", max]),
        (PLANT, &["--delay-cycles", max]),
        (PLANT, &["--mass-scale", "inf"]),
        (PLANT, &["--mass-scale", "0"]),
        (PLANT, &["--friction-viscous", "nan"]),
        (PLANT, &["--friction-coulomb=-1"]),
        (PLANT, &["--noise-q", "1e300"]),
        (PLANT, &["--noise-v", "nan"]),
        (PLANT, &["--hold-cycles", max]),
        (PLANT, &["--floor-height", "1e300"]),
        (PLANT, &["--mu", "nan"]),
        (PLANT, &["--fall-height", "inf"]),
        (PLANT, &["--fall-tilt=-1"]),
        (PLANT, &["--hybrid-us", max]),
        (PLANT, &["--inject-nan-at", "18446744073709551616"]),
        (PLANT, &["--cycles=-1"]),
        ("wbc", &["ctl", "--timeout", "1e300s", "show"]),
        ("wbc", &["ctl", "--timeout", "infs", "show"]),
        ("wbc", &["record", "--buffer", max]),
        ("wbc", &["record", "--buffer", "0"]),
        ("wbc", &["control", "bench", "--cycles", max]),
        ("wbc", &["model", "bench", "--calls", max]),
        ("wbc", &["model", "bench", "--reps", "0"]),
        ("wbc", &["latency", "--duration", "nan"]),
        ("wbc", &["latency", "--period-us", "0"]),
        ("wbc", &["scenario", "reach", "--duration", "1e300"]),
        ("wbc", &["scenario", "passive", "--dt", "1"]),
        ("wbc", &["plot", "x", "--frames", "18446744073709551616"]),
    ];
    let mut wrong = Vec::new();
    for (bin, args) in cases {
        let (code, err) = run_to_end(bin, args)?;
        // The last flag, without an `=value` (negative values are passed so, or clap
        // takes them for flags).
        let flag = args
            .iter()
            .rev()
            .find(|a| a.starts_with("--"))
            .map(|a| a.split('=').next().unwrap_or(a));
        let named = flag.is_none_or(|f| err.contains(f));
        // One readable line: a value is quoted as given, never 1e300 in 301 digits.
        let short = err.lines().all(|l| l.len() < 200);
        if code != Some(2)
            || err.contains("panicked")
            || !err.contains("error:")
            || !named
            || !short
        {
            wrong.push(format!("{bin} {}: exit {code:?}\n{err}", args.join(" ")));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // A payload mass is parsed at run time: an error line and exit 1.
    let (code, err) = run_to_end(PLANT, &["--payload", "torso:nan", "--cycles", "1"])?;
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("--payload mass") && !err.contains("panicked"),
        "{err}"
    );
    Ok(())
}

/// Issue 20 items 1 and 8: `wbc ctl load /dev/zero` is refused at once and the controller
/// keeps answering and stops on SIGINT; `load hold` on the floating humanoid is refused
/// with what it is for; so is `--behavior hold` at start.
#[test]
fn loading_a_device_is_refused_and_the_controller_stays_responsive() -> Result<()> {
    let d = TestDomain::new("load_dev_zero");
    let mut p = Proc::start(PLANT, &d, &["--mode", "realtime"])?;
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    c.wait_for("accepted driver", PATIENCE)?;
    let ctl = |args: &[&str]| -> Result<(bool, String)> {
        let out = Command::new(binary("wbc")?)
            .args(["ctl", "--domain", &d.name, "--timeout", "10s"])
            .args(args)
            .env("IOX2_LOG_LEVEL", "Error")
            .output()?;
        let text = String::from_utf8_lossy(&out.stdout).into_owned()
            + &String::from_utf8_lossy(&out.stderr);
        Ok((out.status.success(), text))
    };
    let t0 = Instant::now();
    let (ok, text) = ctl(&["load", "/dev/zero"])?;
    assert!(!ok, "{text}");
    assert!(text.contains("/dev/zero: not a regular file"), "{text}");
    let (ok, text) = ctl(&["load", "hold"])?;
    assert!(!ok && text.contains("is for a fixed-base robot"), "{text}");
    let (ok, text) = ctl(&["show"])?;
    assert!(ok && text.contains("behavior 'paper-eq31"), "{text}");
    assert!(t0.elapsed() < PATIENCE, "{:?}", t0.elapsed());
    // SIGINT stops it, as before the load.
    c.signal(libc::SIGINT)?;
    assert!(c.wait_exit(PATIENCE)?.success(), "{}", c.output());
    assert!(p.terminate()?.success(), "{}", p.output());

    let (code, err) = run_to_end(CONTROLLER, &["--behavior", "hold", "--domain", &d.name])?;
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("hold: the built-in 'hold'"), "{err}");
    Ok(())
}

/// The controller's exit counts add up: every command once, every new state once, every
/// safe command by its cause.
fn assert_counts_add_up(out: &str) -> Result<()> {
    let v = |k| summary_value(out, k);
    assert_eq!(
        v("commands")?,
        v("normal")? + v("safe")? + v("repeats")?,
        "{out}"
    );
    assert_eq!(
        v("cycles")?,
        v("normal")? + v("invalid")? + v("stale")? + v("shutdown")?,
        "{out}"
    );
    assert_eq!(
        v("safe")?,
        v("invalid")? + v("stale")? + v("shutdown")? + v("unprompted")?,
        "{out}"
    );
    Ok(())
}

/// Issue 20 item 9: the SAFE command sent when the peer died is in `safe` (as `unprompted`,
/// with the final one at stop), and the counts add up.
#[test]
fn safe_counts_include_the_command_sent_when_the_peer_died() -> Result<()> {
    let d = TestDomain::new("safe_counts");
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let mut p = Proc::start(PLANT, &d, &["--mode", "realtime"])?;
    c.wait_for("accepted driver", PATIENCE)?;
    pause(300);
    p.kill9()?;
    // The death noticed (the controller is the only one left to clean it up).
    c.wait_for("peer node 'wbc-plant'", PATIENCE)?;
    pause(100);
    assert!(c.terminate()?.success(), "{}", c.output());
    let out = c.output();
    assert_counts_add_up(&out)?;
    assert!(summary_value(&out, "normal")? > 0, "{out}");
    // Safe when it stopped: the silence or the death sent a SAFE, unless a stale or invalid
    // last state had already made the output safe.
    let lines: Vec<&str> = out.lines().collect();
    let last = |needle: &str| lines.iter().rposition(|l| l.contains(needle));
    assert!(
        last("SAFE").is_some_and(|s| last("resumed normal control").is_none_or(|r| r < s)),
        "{out}"
    );
    // Every unprompted SAFE sent (each one starts an episode: `SAFE: why`) and the final one.
    let unprompted = lines.iter().filter(|l| l.contains(" SAFE: ")).count() as u64;
    assert_eq!(summary_value(&out, "unprompted")?, unprompted + 1, "{out}");
    assert!(
        summary_value(&out, "safe")? >= summary_value(&out, "safe_episodes")?,
        "{out}"
    );
    // The counts' meaning is in --help too.
    let help = Command::new(binary(CONTROLLER)?).arg("--help").output()?;
    let help = String::from_utf8_lossy(&help.stdout)
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    for sum in [
        "commands = normal + safe + repeats",
        "cycles = normal + invalid + stale + shutdown",
        "safe = invalid + stale + shutdown + unprompted",
    ] {
        assert!(help.contains(sum), "{sum}: {help}");
    }
    Ok(())
}

/// Issue 20 item 9, the peer's death alone: a lockstep driver has no clock, so only the
/// dead-node scan can see it die (kill -9). The SAFE command sent then and the final one
/// at stop are the run's only safe commands, and both are in `safe`.
#[test]
fn the_safe_sent_when_a_lockstep_peer_died_is_counted() -> Result<()> {
    let d = TestDomain::new("safe_on_death");
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let mut p = Proc::start(PLANT, &d, &["--cycles", "100000000"])?;
    c.wait_for("accepted driver", PATIENCE)?;
    pause(300);
    p.kill9()?;
    c.wait_for("SAFE: a peer node died", PATIENCE)?;
    pause(100);
    assert!(c.terminate()?.success(), "{}", c.output());
    let out = c.output();
    assert_counts_add_up(&out)?;
    assert!(summary_value(&out, "normal")? > 0, "{out}");
    for (k, n) in [
        ("unprompted", 2),
        ("safe", 2),
        ("safe_episodes", 1),
        ("shutdown", 0),
    ] {
        assert_eq!(summary_value(&out, k)?, n, "{k}: {out}");
    }
    Ok(())
}

/// A dead node that is not the driver (`wbc record` killed with -9) is cleaned up without
/// a SAFE command, and the driver's own death still is one. The driver is the rogue peer's
/// lockstep one, which does not scan for dead nodes (wbc-plant might clean the recorder up
/// before the controller sees it).
#[test]
fn a_dead_recorder_is_not_taken_for_the_driver() -> Result<()> {
    let d = TestDomain::new("dead_recorder");
    let dir = std::env::temp_dir().join(format!("{}-rec", d.name));
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    c.wait_for("waiting for a driver", PATIENCE)?;
    // Before the driver: the rogue one publishes its handshake once.
    let mut rec = Command::new(binary("wbc")?);
    rec.args(["record", "--domain", &d.name, "--out"]).arg(&dir);
    let mut rec = Proc::spawn("wbc record", rec)?;
    rec.wait_for("waiting for a driver", PATIENCE)?;
    let mut r = rogue(&d, &["driver", "--fault", "none", "--cycles", "100000000"])?;
    c.wait_for("accepted driver", PATIENCE)?;
    rec.wait_for("recording to", PATIENCE)?;
    rec.kill9()?;
    c.wait_for("peer node 'wbc-record'", PATIENCE)?;
    pause(300);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        r.running() && !c.output().contains("SAFE"),
        "{}",
        c.output()
    );
    r.kill9()?;
    c.wait_for("SAFE: a peer node died", PATIENCE)?;
    assert!(c.terminate()?.success(), "{}", c.output());
    let out = c.output();
    assert_counts_add_up(&out)?;
    assert_eq!(summary_value(&out, "safe_episodes")?, 1, "{out}");
    Ok(())
}

/// The deliberately broken peer (shm-types/examples/rogue_peer.rs).
fn rogue(d: &TestDomain, args: &[&str]) -> Result<Proc> {
    let mut cmd = Command::new(binary("examples/rogue_peer")?);
    cmd.args(args).args(["--domain", &d.name]);
    Proc::spawn("rogue_peer", cmd)
}

/// Issue 20 item 2: a controller answering every state with finite torques of ±1e9 (right
/// seq, session and stamps) does not end the plant: every command is applied saturated to
/// the URDF efforts and counted, and the plant runs its cycles and exits cleanly.
#[test]
fn huge_finite_command_torques_are_saturated_and_the_plant_runs_on() -> Result<()> {
    let d = TestDomain::new("huge_torque");
    let mut p = Proc::start(PLANT, &d, &["--cycles", "400"])?;
    let mut r = rogue(&d, &["controller", "--torque", "1e9"])?;
    let status = p.wait_exit(PATIENCE)?;
    let out = p.output();
    assert!(status.success(), "{out}\n{}", r.output());
    assert!(
        out.contains("exceeds the effort limits: applied saturated"),
        "{out}"
    );
    assert_eq!(summary_value(&out, "cycles")?, 400, "{out}");
    assert_eq!(summary_value(&out, "answered")?, 400, "{out}");
    assert_eq!(summary_value(&out, "saturated_commands")?, 400, "{out}");
    assert!(!out.contains("NaN") && !out.contains("panicked"), "{out}");
    assert!(r.wait_exit(PATIENCE)?.success(), "{}", r.output());
    Ok(())
}

/// Issue 20 item 5: states that are finite but cannot come from a robot (a stamp 10 s in
/// the future, 1e300 in every q, a 1e300 base position and twist) are answered SAFE with
/// one error line each episode, counted as invalid, and control resumes after them.
#[test]
fn implausible_states_are_answered_safe_with_an_error_line() -> Result<()> {
    for (i, (fault, line)) in [
        ("future-stamp", "error: invalid state: stamp_ns is "),
        (
            "huge-q",
            "error: invalid state: q[0] = 1e300 is outside its plausible range",
        ),
        (
            "huge-base",
            "error: invalid state: base_pose[0] = 1e300 is outside",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let d = TestDomain::new(&format!("implausible{i}"));
        let mut c = Proc::start(CONTROLLER, &d, &[])?;
        c.wait_for("waiting for a driver", PATIENCE)?;
        let args = [
            "driver", "--fault", fault, "--cycles", "200", "--from", "50",
        ];
        let mut r = rogue(&d, &args)?;
        assert!(r.wait_exit(PATIENCE)?.success(), "{}", r.output());
        c.wait_for("driver is shutting down", PATIENCE)?;
        assert!(c.terminate()?.success(), "{}", c.output());
        let (ro, co) = (r.output(), c.output());
        assert_eq!(
            summary_value(&ro, "safe_faulty")?,
            10,
            "{fault}: {ro}\n{co}"
        );
        assert_eq!(summary_value(&ro, "safe_good")?, 0, "{fault}: {ro}\n{co}");
        assert_eq!(summary_value(&ro, "normal")?, 190, "{fault}: {ro}\n{co}");
        let safe_line = c.wait_for("SAFE at state seq 50", PATIENCE)?;
        assert!(safe_line.contains(line), "{fault}: {safe_line}");
        c.wait_for("resumed normal control at state seq 60", PATIENCE)?;
        assert_eq!(summary_value(&co, "invalid")?, 10, "{fault}: {co}");
        assert_counts_add_up(&co)?;
    }
    Ok(())
}

/// Issue 20 item 6: a driver announcing period 0 or 2^64 - 1 ns, or a robot name that is
/// not UTF-8, is refused with a line that says which, and the controller exits with 2.
#[test]
fn absurd_handshakes_are_refused_with_a_clear_line() -> Result<()> {
    for (i, (fault, line)) in [
        (
            "period-zero",
            "period: peer announces 0 ns, a driver's must be",
        ),
        (
            "period-max",
            "period: peer announces 18446744073709551615 ns, a driver's must be",
        ),
        ("bad-name", "robot name: peer's is not NUL-padded UTF-8"),
    ]
    .into_iter()
    .enumerate()
    {
        let d = TestDomain::new(&format!("handshake{i}"));
        let mut c = Proc::start(CONTROLLER, &d, &[])?;
        c.wait_for("waiting for a driver", PATIENCE)?;
        let _r = rogue(&d, &["driver", "--fault", fault])?;
        let status = c.wait_exit(PATIENCE)?;
        let out = c.output();
        assert_eq!(status.code(), Some(2), "{fault}: {out}");
        assert!(
            out.contains("error: refusing driver") && out.contains(line),
            "{fault}: {out}"
        );
    }
    Ok(())
}

/// Issue 20 item 7: the law blends over the driver's period from the handshake, not the
/// controller's default: a 2 ms plant and a controller started without `--period-us`.
#[test]
fn the_law_takes_the_period_from_the_handshake() -> Result<()> {
    let d = TestDomain::new("law_period");
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    let mut p = Proc::start(PLANT, &d, &["--mode", "realtime", "--period-us", "2000"])?;
    c.wait_for("accepted driver", PATIENCE)?;
    let out = Command::new(binary("wbc")?)
        .args(["ctl", "--domain", &d.name, "--timeout", "10s", "show"])
        .env("IOX2_LOG_LEVEL", "Error")
        .output()?;
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    // paper-eq31 blends over 0.05 s: 25 cycles of 2 ms.
    assert!(
        text.contains("blend 0.05 s (25 cycles at the period 2000 us)"),
        "{text}"
    );
    assert!(c.terminate()?.success(), "{}", c.output());
    assert!(p.terminate()?.success(), "{}", p.output());
    Ok(())
}

/// `wbc ctl --domain D ARGS`: whether it succeeded, and its stdout and stderr.
fn wbc_ctl(d: &TestDomain, args: &[&str]) -> Result<(bool, String)> {
    let out = Command::new(binary("wbc")?)
        .args(["ctl", "--domain", &d.name, "--timeout", "10s"])
        .args(args)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()?;
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    Ok((out.status.success(), text))
}

/// Issue 20 item 4: `wbc ctl set-gains hand --kp nan` (NaN keeps a gain: every gain kept)
/// sent while a lockstep run goes on is answered "applied", is not counted as a change, and
/// the run's log is bit-identical to the undisturbed run's. An applied change is applied at
/// a cycle boundary right before the law runs, so at least that cycle's torque went out with
/// it.
#[test]
fn a_noop_live_change_leaves_the_lockstep_run_bit_identical() -> Result<()> {
    let run = |test: &str, noop: bool| -> Result<Vec<u8>> {
        let d = TestDomain::new(test);
        let log = std::env::temp_dir().join(format!("{}.csv", d.name));
        let log_arg = log.to_str().unwrap_or_default();
        let mut c = Proc::start(CONTROLLER, &d, &[])?;
        let mut p = Proc::start(PLANT, &d, &["--cycles", "5000", "--log", log_arg])?;
        if noop {
            p.wait_for("accepted controller", PATIENCE)?;
            let (ok, text) = wbc_ctl(&d, &["set-gains", "hand", "--kp", "nan"])?;
            assert!(ok && text.contains("applied: set gains"), "{text}");
            let (ok, text) = wbc_ctl(&d, &["show"])?;
            assert!(ok && text.contains(", 0 changes"), "{text}");
        }
        assert!(p.wait_exit(PATIENCE)?.success(), "{}", p.output());
        c.wait_for("driver is shutting down", PATIENCE)?;
        assert!(c.terminate()?.success(), "{}", c.output());
        assert_eq!(
            summary_value(&c.output(), "normal")?,
            5000,
            "{}",
            c.output()
        );
        let bytes = std::fs::read(&log)?;
        let _ = std::fs::remove_file(&log);
        Ok(bytes)
    };
    let calm = run("noop_calm", false)?;
    let touched = run("noop_touched", true)?;
    assert_eq!(calm.iter().filter(|&&b| b == b'\n').count(), 5001);
    assert!(
        calm == touched,
        "a no-op live change altered the lockstep run"
    );
    Ok(())
}

/// The contract page's sentences on the simulator (shm-types/README.md), read off the wire
/// by `wbc record` as any peer sees the states: `wbc-plant` with the built-in humanoid
/// starts at rest in the stance the page gives (knees 0.4 rad, elbows 0.3 rad, hip and
/// ankle pitches 0.2 + δ and 0.2 − δ, every other joint 0; the base level at x = y = 0),
/// and a foot's wrench is the ground's on the foot: standing still, both vertical forces
/// are positive and add up to the robot's weight (`wbc model info`'s mass × 9.81).
#[test]
fn the_plant_starts_in_the_documented_stance_and_reports_the_grounds_force() -> Result<()> {
    let d = TestDomain::new("stance");
    let dir = std::env::temp_dir().join(format!("{}-rec", d.name));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)?;
    // paper-eq31 with the hand held where it starts: the robot stands still.
    let eq31 = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../controller/behaviors/paper_eq31.toml"),
    )?;
    let goal = "goal = [0.55, -0.25, 0.25]";
    assert!(eq31.contains(goal));
    let behavior = dir.join("stand.toml");
    std::fs::write(&behavior, eq31.replace(goal, "goal = \"current\""))?;
    let info = Command::new(binary("wbc")?)
        .args(["model", "info"])
        .output()?;
    let info = String::from_utf8_lossy(&info.stdout).into_owned();
    let mass: f64 = info
        .lines()
        .find_map(|l| {
            l.strip_prefix("mass")?
                .trim()
                .strip_suffix("kg")?
                .trim()
                .parse()
                .ok()
        })
        .ok_or_else(|| anyhow::anyhow!("no mass in wbc model info:\n{info}"))?;
    let weight = mass * 9.81;

    let mut rec = Command::new(binary("wbc")?);
    rec.args(["record", "--domain", &d.name, "--timeout", "30", "--out"])
        .arg(dir.join("rec"));
    let mut rec = Proc::spawn("wbc record", rec)?;
    rec.wait_for("waiting for a driver", PATIENCE)?;
    let behavior = behavior.to_str().unwrap_or_default();
    let mut c = Proc::start(CONTROLLER, &d, &["--behavior", behavior])?;
    c.wait_for("waiting for a driver", PATIENCE)?;
    let mut p = Proc::start(PLANT, &d, &["--cycles", "1000"])?;
    assert!(p.wait_exit(PATIENCE)?.success(), "{}", p.output());
    assert!(rec.wait_exit(PATIENCE)?.success(), "{}", rec.output());
    assert!(c.terminate()?.success(), "{}", c.output());

    let text = std::fs::read_to_string(dir.join("rec").join("state.csv"))?;
    let _ = std::fs::remove_dir_all(&dir);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| anyhow::anyhow!("no column {name} in {header:?}"))
    };
    let first = rows
        .first()
        .ok_or_else(|| anyhow::anyhow!("no state recorded"))?;
    assert_eq!(first[col("seq")?], 0.0, "the recorder missed state 0");
    let at = |name: &str| -> Result<f64> { Ok(first[col(name)?]) };
    for (name, x) in [
        ("base_x_m", 0.0),
        ("base_y_m", 0.0),
        ("base_qx", 0.0),
        ("base_qy", 0.0),
        ("base_qz", 0.0),
        ("base_qw", 1.0),
    ] {
        assert_eq!(at(name)?, x, "{name}");
    }
    assert!(at("base_z_m")? > 0.0);
    let mut joints = 0;
    for (i, h) in header.iter().enumerate() {
        if h.starts_with("base_v") || h.starts_with("base_w") || h.starts_with("v_") {
            assert_eq!(first[i], 0.0, "{h}: the plant starts at rest");
        }
        let Some(joint) = h.strip_prefix("q_").and_then(|j| j.strip_suffix("_rad")) else {
            continue;
        };
        joints += 1;
        let side = joint
            .strip_prefix("l_")
            .or_else(|| joint.strip_prefix("r_"));
        let expected = match side {
            Some("knee") => Some(0.4),
            Some("elbow") => Some(0.3),
            Some("hip_pitch" | "ankle_pitch") => None,
            _ => Some(0.0),
        };
        match expected {
            Some(x) => assert_eq!(first[i], x, "{joint}"),
            None => assert!((first[i] - 0.2).abs() < 0.2, "{joint} = {}", first[i]),
        }
    }
    assert_eq!(joints, 24);
    for s in ["l_", "r_"] {
        let (hip, ankle) = (
            at(&format!("q_{s}hip_pitch_rad"))?,
            at(&format!("q_{s}ankle_pitch_rad"))?,
        );
        assert!(
            (hip + ankle - 0.4).abs() < 1e-12,
            "{s}: hip {hip}, ankle {ankle}"
        );
    }
    // Standing still: the last 100 states.
    let (lz, rz) = (col("left_foot_fz_N")?, col("right_foot_fz_N")?);
    let tail = &rows[rows.len().saturating_sub(100)..];
    assert!(tail.len() == 100, "{} states recorded", rows.len());
    for r in tail {
        assert!(
            r[lz] > 0.0 && r[rz] > 0.0,
            "seq {}: {} {}",
            r[0],
            r[lz],
            r[rz]
        );
        let sum = r[lz] + r[rz];
        assert!(
            (sum - weight).abs() < 0.01 * weight,
            "seq {}: vertical forces {sum} N, weight {weight} N",
            r[0]
        );
    }
    Ok(())
}

/// `wbc ctl` is answered when no cycle of the law runs: before any driver, and while every
/// state is answered SAFE (a driver sending implausible states); a change is applied then
/// too, and the states stay answered SAFE.
#[test]
fn ctl_is_answered_while_the_loop_is_safe() -> Result<()> {
    let d = TestDomain::new("ctl_safe");
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    c.wait_for("waiting for a driver", PATIENCE)?;
    let (ok, text) = wbc_ctl(&d, &["show"])?;
    assert!(
        ok && text.contains("behavior 'paper-eq31"),
        "no driver: {text}"
    );
    let args = [
        "driver",
        "--fault",
        "huge-q",
        "--cycles",
        "100000000",
        "--from",
        "0",
        "--count",
        "100000000",
    ];
    let mut r = rogue(&d, &args)?;
    c.wait_for("SAFE at state seq 0: error: invalid state", PATIENCE)?;
    let (ok, text) = wbc_ctl(&d, &["set-gains", "hand", "--kp", "55"])?;
    assert!(ok && text.contains("applied: set gains"), "safe: {text}");
    let (ok, text) = wbc_ctl(&d, &["show"])?;
    assert!(ok && text.contains(", 1 changes"), "safe: {text}");
    assert!(r.running(), "{}", r.output());
    r.kill9()?;
    assert!(c.terminate()?.success(), "{}", c.output());
    let out = c.output();
    assert_eq!(summary_value(&out, "normal")?, 0, "{out}");
    assert_counts_add_up(&out)?;
    Ok(())
}

/// SplitMix64: the campaign's faults from one seed.
struct Mix(u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[derive(Debug, Clone, Copy)]
enum Fault {
    Kill,
    Stop(u64),
    Term,
}

/// Lines that show the loop is back after a fault: the controller's end of a safe episode,
/// and the plant's end of a run of missed commands.
const CONTROLLER_BACK: &str = "resumed normal control";
const PLANT_BACK: &str = "commands back at state seq";

/// How many printed lines of `p` contain `needle`.
fn count(p: &Proc, needle: &str) -> usize {
    p.output().lines().filter(|l| l.contains(needle)).count()
}

/// A seeded fault campaign: `WBC_CAMPAIGN_TRIALS` (default 30) faults, each kill -9,
/// SIGSTOP for 20-300 ms then SIGCONT, or SIGTERM, of the plant or the controller at a
/// random time, with a restart of what ended. After every fault the other side is still
/// running, a restarted side is accepted, and the loop comes back: the side that was not
/// hit prints that normal operation resumed (the controller after a plant fault, the plant
/// after a controller fault). At the end a fresh plant is answered by the surviving
/// controller, everything stops cleanly, no process of the campaign panicked or printed a
/// NaN, and the controller's counts add up. `WBC_CAMPAIGN_SEED` replays a campaign.
#[test]
fn seeded_fault_campaign_on_either_side() -> Result<()> {
    let seed = std::env::var("WBC_CAMPAIGN_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20u64);
    let trials: usize = std::env::var("WBC_CAMPAIGN_TRIALS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    println!("fault campaign: seed {seed}, {trials} trials");
    let mut r = Mix(seed);
    let d = TestDomain::new("campaign");
    let plant_args = ["--mode", "realtime"];
    let mut p = Proc::start(PLANT, &d, &plant_args)?;
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    p.wait_for("accepted controller", PATIENCE)?;
    c.wait_for("accepted driver", PATIENCE)?;
    let start = Instant::now();
    let mut log = Vec::new();
    // Output of every process the campaign ended, checked at the end.
    let mut ended_outputs = Vec::new();
    for trial in 0..trials {
        pause(50 + r.below(250));
        let plant_side = r.below(2) == 0;
        let fault = match r.below(3) {
            0 => Fault::Kill,
            1 => Fault::Stop(20 + r.below(280)),
            _ => Fault::Term,
        };
        // The side not hit says when the loop is back; count its lines before the fault.
        let back_before = if plant_side {
            count(&c, CONTROLLER_BACK)
        } else {
            count(&p, PLANT_BACK)
        };
        let (victim, other) = if plant_side {
            (&mut p, &mut c)
        } else {
            (&mut c, &mut p)
        };
        let who = victim.name.clone();
        log.push(format!("trial {trial}: {fault:?} of {who}"));
        let context = |log: &[String]| log.join("\n");
        let ended = match fault {
            Fault::Kill => {
                victim.kill9()?;
                true
            }
            Fault::Stop(ms) => {
                victim.signal(libc::SIGSTOP)?;
                pause(ms);
                victim.signal(libc::SIGCONT)?;
                false
            }
            Fault::Term => {
                let status = victim.terminate()?;
                if !status.success() {
                    bail!(
                        "{}: {who} exited {status} on SIGTERM:\n{}",
                        context(&log),
                        victim.output()
                    );
                }
                true
            }
        };
        if ended {
            ended_outputs.push(victim.output());
        } else if !victim.running() {
            bail!(
                "{}: {who} did not survive SIGCONT:\n{}",
                context(&log),
                victim.output()
            );
        }
        if !other.running() {
            bail!(
                "{}: the {} ended:\n{}",
                context(&log),
                other.name,
                other.output()
            );
        }
        let restarted = if !ended {
            Ok(String::new())
        } else if plant_side {
            p = Proc::start(PLANT, &d, &plant_args)?;
            p.wait_for("accepted controller", PATIENCE)
        } else {
            c = Proc::start(CONTROLLER, &d, &[])?;
            c.wait_for("accepted driver", PATIENCE)
        };
        let back = restarted.and_then(|_| {
            if plant_side {
                c.wait_for_nth(CONTROLLER_BACK, back_before + 1, PATIENCE)
            } else {
                p.wait_for_nth(PLANT_BACK, back_before + 1, PATIENCE)
            }
        });
        if let Err(e) = back {
            bail!(
                "{}: the loop did not come back: {e}\nplant:\n{}\ncontroller:\n{}",
                context(&log),
                p.output(),
                c.output()
            );
        }
    }
    println!(
        "{}\n{trials} faults in {:?}",
        log.join("\n"),
        start.elapsed()
    );
    // The loop is back: a fresh plant, after a clean stop of the campaign's last one, runs
    // against whatever controller survived it and gets answers.
    assert!(p.terminate()?.success(), "{}", p.output());
    ended_outputs.push(p.output());
    c.wait_for("driver is shutting down", PATIENCE)?;
    let mut fresh = Proc::start(PLANT, &d, &["--mode", "realtime", "--cycles", "500"])?;
    let fs = fresh.wait_exit(PATIENCE)?;
    let cs = c.terminate()?;
    let (po, co) = (fresh.output(), c.output());
    assert!(fs.success() && cs.success(), "{po}\n{co}");
    ended_outputs.push(po.clone());
    ended_outputs.push(co.clone());
    for out in &ended_outputs {
        assert!(!out.contains("panicked") && !out.contains("NaN"), "{out}");
    }
    assert_eq!(summary_value(&po, "cycles")?, 500, "{po}");
    assert!(summary_value(&po, "answered")? > 0, "{po}");
    assert!(summary_value(&co, "normal")? > 0, "{co}");
    assert_counts_add_up(&co)?;
    Ok(())
}
