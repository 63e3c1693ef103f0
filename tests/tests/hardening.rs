//! End-to-end regressions of the adversarial campaign (issue 20): absurd flags, a device
//! loaded as a behavior, the exit counts after a peer's death, and a seeded campaign of
//! process faults on either side. Time bounds are liveness limits, not assertions on speed.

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
        (PLANT, &["--cycles=-1"]),
        ("wbc", &["ctl", "--timeout", "1e300s", "show"]),
        ("wbc", &["ctl", "--timeout", "infs", "show"]),
        ("wbc", &["record", "--buffer", max]),
        ("wbc", &["record", "--buffer", "0"]),
        ("wbc", &["control", "bench", "--cycles", max]),
        ("wbc", &["model", "bench", "--calls", max]),
        ("wbc", &["model", "bench", "--reps", "0"]),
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
        if code != Some(2) || err.contains("panicked") || !err.contains("error:") || !named {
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
/// keeps answering and stops on SIGTERM; `load hold` on the floating humanoid is refused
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
    assert!(c.terminate()?.success(), "{}", c.output());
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
    c.wait_for("SAFE", PATIENCE)?;
    pause(100);
    assert!(c.terminate()?.success(), "{}", c.output());
    let out = c.output();
    assert_counts_add_up(&out)?;
    assert!(summary_value(&out, "normal")? > 0, "{out}");
    // The SAFE sent on the death (or the silence before it was noticed) and the final one.
    assert!(summary_value(&out, "unprompted")? >= 2, "{out}");
    assert!(
        summary_value(&out, "safe")? >= summary_value(&out, "safe_episodes")?,
        "{out}"
    );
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

/// A seeded fault campaign: `WBC_CAMPAIGN_TRIALS` (default 12) faults, each kill -9,
/// SIGSTOP for 20-300 ms then SIGCONT, or SIGTERM, of the plant or the controller at a
/// random time, with a restart of what ended. After every fault the other side is still
/// running and a restarted side is accepted; at the end a fresh plant is answered by the
/// surviving controller, everything stops cleanly, no NaN was printed and the counts add
/// up.
/// `WBC_CAMPAIGN_SEED` replays a campaign.
#[test]
fn seeded_fault_campaign_on_either_side() -> Result<()> {
    let seed = std::env::var("WBC_CAMPAIGN_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20u64);
    let trials: usize = std::env::var("WBC_CAMPAIGN_TRIALS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12);
    println!("fault campaign: seed {seed}, {trials} trials");
    let mut r = Mix(seed);
    let d = TestDomain::new("campaign");
    let plant_args = ["--mode", "realtime"];
    let mut p = Proc::start(PLANT, &d, &plant_args)?;
    let mut c = Proc::start(CONTROLLER, &d, &[])?;
    p.wait_for("accepted controller", PATIENCE)?;
    let start = Instant::now();
    let mut log = Vec::new();
    for trial in 0..trials {
        pause(100 + r.below(300));
        let plant_side = r.below(2) == 0;
        let fault = match r.below(3) {
            0 => Fault::Kill,
            1 => Fault::Stop(20 + r.below(280)),
            _ => Fault::Term,
        };
        let (victim, other) = if plant_side {
            (&mut p, &mut c)
        } else {
            (&mut c, &mut p)
        };
        let who = victim.name.clone();
        log.push(format!("trial {trial}: {fault:?} of {who}"));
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
                        log.join("\n"),
                        victim.output()
                    );
                }
                true
            }
        };
        if !other.running() {
            bail!(
                "{}: the {} ended:\n{}",
                log.join("\n"),
                other.name,
                other.output()
            );
        }
        if ended {
            if plant_side {
                p = Proc::start(PLANT, &d, &plant_args)?;
                p.wait_for("accepted controller", PATIENCE)?;
            } else {
                c = Proc::start(CONTROLLER, &d, &[])?;
                c.wait_for("accepted driver", PATIENCE)?;
            }
        } else if !victim_running(&mut p, &mut c) {
            bail!(
                "{}: a stopped process did not survive SIGCONT",
                log.join("\n")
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
    c.wait_for("driver is shutting down", PATIENCE)?;
    let mut fresh = Proc::start(PLANT, &d, &["--mode", "realtime", "--cycles", "500"])?;
    let fs = fresh.wait_exit(PATIENCE)?;
    let cs = c.terminate()?;
    let (po, co) = (fresh.output(), c.output());
    assert!(fs.success() && cs.success(), "{po}\n{co}");
    assert!(
        !po.contains("panicked") && !co.contains("panicked"),
        "{po}\n{co}"
    );
    assert!(!po.contains("NaN") && !co.contains("NaN"), "{po}\n{co}");
    assert_eq!(summary_value(&po, "cycles")?, 500, "{po}");
    assert!(summary_value(&po, "answered")? > 0, "{po}");
    assert!(summary_value(&co, "normal")? > 0, "{co}");
    assert_counts_add_up(&co)?;
    Ok(())
}

fn victim_running(p: &mut Proc, c: &mut Proc) -> bool {
    p.running() && c.running()
}
