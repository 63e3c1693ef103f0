//! `wbc latency` end to end: a short run of our loop and both floors, then every output is
//! checked for existence and consistency: sample counts against the counters, sequence
//! accounting, files that parse. No latency value is asserted.

#[path = "../src/hgrm.rs"]
mod hgrm;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Once;

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wbc-latency-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `wbc-plant` and `wbc-controller` next to `wbc` (where `wbc latency` finds them), built
/// once per test run with this profile so a stale or missing binary is never measured.
fn loop_binaries() -> [PathBuf; 2] {
    static BUILD: Once = Once::new();
    let wbc = Path::new(env!("CARGO_BIN_EXE_wbc"));
    BUILD.call_once(|| {
        let release = wbc
            .parent()
            .and_then(Path::file_name)
            .is_some_and(|n| n == "release");
        let mut cargo = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
        cargo.args(["build", "-p", "plant", "-p", "controller", "--bins"]);
        if release {
            cargo.arg("--release");
        }
        assert!(
            cargo.status().is_ok_and(|s| s.success()),
            "building the loop's binaries"
        );
    });
    ["wbc-plant", "wbc-controller"].map(|b| wbc.with_file_name(b))
}

/// The loops spin and measure time: one at a time, so that on a 2-core machine no test's
/// loop starves another's (a starved loop misses every deadline and answers nothing).
fn one_loop_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOOPS: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOOPS.lock().unwrap_or_else(|e| e.into_inner())
}

fn wbc(args: &[&str]) -> (std::process::Output, u32) {
    loop_binaries();
    let child = Command::new(env!("CARGO_BIN_EXE_wbc"))
        .args(args)
        .env("IOX2_LOG_LEVEL", "Error")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("wbc starts");
    let pid = child.id();
    (child.wait_with_output().expect("wbc runs"), pid)
}

fn summary(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json parses")
}

/// Every histogram of the summary has a parsing `.hgrm` with the same sample count.
fn check_hgrm_files(dir: &Path, s: &Value) {
    let hists = s["histograms"].as_object().expect("histograms");
    assert!(!hists.is_empty());
    for (name, h) in hists {
        let file = h["hgrm"].as_str().expect("hgrm file named");
        let text =
            std::fs::read_to_string(dir.join(file)).unwrap_or_else(|_| panic!("{file} written"));
        let d = hgrm::parse(&text).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(d.total_count, h["count"].as_u64().unwrap(), "{name}");
        if d.total_count > 0 {
            for p in ["p50", "p90", "p99", "p99.9", "p99.99", "max"] {
                assert!(h[p].as_f64().is_some_and(|v| v >= 0.0), "{name} {p}");
            }
            assert!(
                (d.max - h["max"].as_f64().unwrap()).abs() < 1e-3,
                "{name} max"
            );
        }
    }
}

fn count(s: &Value, histogram: &str) -> u64 {
    s["histograms"][histogram]["count"]
        .as_u64()
        .unwrap_or_else(|| panic!("histogram {histogram} in the summary"))
}

fn counter(s: &Value, source: &str, name: &str) -> u64 {
    s["counters"][source][name]
        .as_u64()
        .unwrap_or_else(|| panic!("counter {source}.{name} in the summary"))
}

/// Our loop's histograms hold one sample per event they time, and its sequence
/// accounting adds up, read from the summary's raw counters (not from wbc's own checks).
fn check_ours(s: &Value) {
    let states = counter(s, "plant", "states");
    let answered = counter(s, "plant", "answered");
    assert!(
        states > 0 && answered > 0,
        "the loop ran: {}",
        s["counters"]
    );
    // Every state the plant sent: answered in time, missed, or nobody owed an answer.
    assert_eq!(
        states,
        answered
            + counter(s, "plant", "deadline_misses")
            + counter(s, "plant", "no_controller")
            + counter(s, "plant", "unanswered_at_stop")
    );
    // Every miss was answered late or never (or overtaken before it was read).
    assert_eq!(
        counter(s, "plant", "deadline_misses"),
        counter(s, "plant", "late_commands") + counter(s, "plant", "lost_commands")
    );
    assert_eq!(count(s, "plant.round_trip"), answered);
    assert_eq!(count(s, "plant.round_trip_excl_compute"), answered);
    assert_eq!(count(s, "plant.wake_lateness"), states);
    assert_eq!(count(s, "plant.cycle_period"), states - 1);
    assert_eq!(count(s, "plant.period_jitter"), states - 1);
    assert_eq!(
        count(s, "plant.physics_step"),
        counter(s, "plant", "cycles")
    );
    assert_eq!(counter(s, "plant", "schedule_error_ns"), 0);

    let cycles = counter(s, "controller", "cycles");
    for h in ["compute", "state_age", "wake_lateness"] {
        assert_eq!(count(s, &format!("controller.{h}")), cycles, "{h}");
    }
    assert!(count(s, "controller.cycle_period") < cycles);
    assert_eq!(counter(s, "controller", "drivers"), 1);
    let (first, last) = (
        counter(s, "controller", "first_seq"),
        counter(s, "controller", "last_seq"),
    );
    // The controller's states span first..=last seq, the gaps counted lost.
    assert_eq!(
        cycles - counter(s, "controller", "out_of_order") + counter(s, "controller", "lost"),
        last - first + 1
    );
    // The plant sent states 0..states − 1, then its shutdown notice as seq `states`.
    assert!(last <= states);
    assert!(answered <= cycles);
    // The controller's counts add up (shm-types/README.md, "Counts at exit"): every new
    // state answered once, every safe command by its cause (`unprompted`: sent without a
    // new state, as the final one at stop), every command once (`duplicated` = repeats).
    let c = |name| counter(s, "controller", name);
    assert_eq!(
        c("normal") + c("invalid") + c("stale") + c("shutdown"),
        cycles
    );
    assert_eq!(
        c("safe"),
        c("invalid") + c("stale") + c("shutdown") + c("unprompted")
    );
    assert!(c("unprompted") >= 1, "the final safe command at stop");
    assert_eq!(c("commands"), c("normal") + c("safe") + c("duplicated"));

    let accounting = s["accounting"].as_object().expect("accounting");
    let ours = accounting
        .keys()
        .filter(|k| !k.starts_with("floor"))
        .count();
    assert_eq!(ours, 8, "{accounting:?}");
    for (check, ok) in accounting {
        assert_eq!(ok, true, "accounting: {check}");
    }
    for role in ["plant", "controller"] {
        assert!(
            s["rss_kib"][role]["end"].as_u64().is_some_and(|k| k > 0),
            "{role} RSS"
        );
        assert!(
            !s["rt_setup"][role].as_array().expect("rt_setup").is_empty(),
            "{role} rt setup"
        );
    }
}

#[test]
fn full_run_writes_every_output() {
    let _loop = one_loop_at_a_time();
    let dir = out_dir("full");
    let dir_s = dir.to_str().unwrap();
    let (out, pid) = wbc(&[
        "latency",
        "--duration",
        "3s",
        "--floor-duration",
        "2s",
        "--period-us",
        "1000",
        "--behavior",
        "paper-eq31",
        "--out",
        dir_s,
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{stderr}");
    let s = summary(&dir);
    assert_eq!(s["interrupted"], false);
    assert!(
        s["skipped"].get("ours").is_none(),
        "ours ran: {}",
        s["skipped"]
    );
    check_ours(&s);
    assert!(s["commands"]["controller"]
        .as_str()
        .unwrap()
        .contains("--behavior paper-eq31"));
    assert!(s["commands"]["plant"]
        .as_str()
        .unwrap()
        .contains("--mode realtime"));
    for f in ["plant.stats.json", "controller.stats.json"] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap_or_else(|_| panic!("{f}"));
        let v: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(v["histograms"].as_object().is_some_and(|h| !h.is_empty()));
    }
    let ratios = s["ratios"].as_array().expect("ratios");
    assert!(ratios
        .iter()
        .any(|r| r["ours"] == "plant.round_trip_excl_compute" && r["floor"] == "floor.round_trip"));

    // The ping-pong: one state per period; every one answered or counted lost.
    let floor = &s["counters"]["floor"];
    let (sent, lost, skipped) = (
        floor["sent"].as_u64().unwrap(),
        floor["lost"].as_u64().unwrap(),
        floor["skipped_periods"].as_u64().unwrap(),
    );
    let round_trips = s["histograms"]["floor.round_trip"]["count"]
        .as_u64()
        .unwrap();
    assert_eq!(round_trips + lost, sent);
    assert_eq!(s["accounting"]["floor: sent = round trips + lost"], true);
    // 2 s at 1 kHz: 2000 releases, each either sent or skipped (± the boundary period).
    assert!(
        (1998..=2001).contains(&(sent + skipped)),
        "sent {sent} skipped {skipped}"
    );
    assert!(
        stdout.contains("ok     plant: states = answered"),
        "{stdout}"
    );

    // cyclictest: measured with its sample count, or skipped saying why.
    match s["histograms"].get("cyclictest.latency") {
        Some(h) => {
            // One sample per period, minus the periods a host freeze swallowed.
            let n = h["count"].as_u64().unwrap();
            assert!((1000..=2001).contains(&n), "cyclictest samples {n}");
            assert!(s["commands"]["cyclictest"]
                .as_str()
                .unwrap()
                .contains("-i1000"));
            assert!(dir.join("cyclictest.hist").is_file());
        }
        None => {
            let why = s["skipped"]["cyclictest"].as_str().unwrap();
            assert!(why.contains("cyclictest not installed"), "{why}");
            assert!(
                stdout.contains("skipped: cyclictest not installed"),
                "{stdout}"
            );
        }
    }

    check_hgrm_files(&dir, &s);
    for f in ["table.txt", "latency.png"] {
        let len = std::fs::metadata(dir.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{f} missing or empty");
    }
    for row in [
        "floor.round_trip",
        "plant.round_trip_excl_compute",
        "controller.wake_lateness",
    ] {
        assert!(stdout.contains(row), "the table is printed:\n{stdout}");
    }
    for phase in ["ours (plant + controller)", "floor: iceoryx2 ping-pong"] {
        assert!(stderr.contains(phase), "a progress line:\n{stderr}");
    }

    // Both domains were cleaned up: no iceoryx2 shared memory left behind.
    let prefix = format!("wbc_wbclat{pid}");
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    assert!(
        !left.iter().any(|f: &String| f.starts_with(&prefix)),
        "{left:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ctrl_c_ends_early_and_still_writes_everything() {
    let _loop = one_loop_at_a_time();
    let dir = out_dir("interrupt");
    loop_binaries();
    let child = Command::new(env!("CARGO_BIN_EXE_wbc"))
        .args([
            "latency",
            "--gravity-pd",
            "--spin",
            "--duration",
            "60s",
            "--out",
        ])
        .arg(&dir)
        .env("IOX2_LOG_LEVEL", "Error")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("wbc starts");
    // Interrupt once our loop runs: the plant has accepted the controller, plus a moment.
    let plant_log = dir.join("plant.err.log");
    let connected = (0..200).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(100));
        std::fs::read_to_string(&plant_log).is_ok_and(|t| t.contains("accepted controller"))
    });
    std::thread::sleep(std::time::Duration::from_millis(500));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let out = child.wait_with_output().expect("wbc ends");
    assert!(connected, "{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&dir);
    assert_eq!(s["interrupted"], true);
    assert_eq!(s["config"]["wait"], "spin");
    assert_eq!(s["config"]["behavior"], "gravity-pd");
    assert!(s["commands"]["controller"]
        .as_str()
        .unwrap()
        .contains("--gravity-pd"));
    // What ours measured until the interrupt is all there; the floors never started.
    check_ours(&s);
    assert!(count(&s, "plant.wake_lateness") < 60_000);
    for phase in ["pingpong", "cyclictest"] {
        assert_eq!(s["skipped"][phase], "interrupted (Ctrl-C)");
    }
    check_hgrm_files(&dir, &s);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The hybrid wait (sleep on the clock, then busy-poll) in the loop and in the ping-pong
/// pong: every sample accounted for, and each process says how it waits.
#[test]
fn hybrid_wait_is_measured_like_the_others() {
    let _loop = one_loop_at_a_time();
    let dir = out_dir("hybrid");
    let (out, _) = wbc(&[
        "latency",
        "--gravity-pd",
        "--hybrid-us",
        "50",
        "--duration",
        "2s",
        "--no-cyclictest",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&dir);
    assert_eq!(s["config"]["wait"], "hybrid 50 µs");
    check_ours(&s);
    for role in ["controller", "pingpong-pong"] {
        let lines = s["rt_setup"][role].as_array().expect("rt_setup");
        assert!(
            lines
                .iter()
                .any(|l| l.as_str().is_some_and(|l| l.contains("sleep until 50 µs"))),
            "{role}: {lines:?}"
        );
    }
    assert!(s["commands"]["controller"]
        .as_str()
        .unwrap()
        .contains("--hybrid-us=50"));
    assert_eq!(s["accounting"]["floor: sent = round trips + lost"], true);
    assert!(count(&s, "floor.round_trip") > 0);
    check_hgrm_files(&dir, &s);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_flags_are_one_error_line() {
    let (out, _) = wbc(&["latency", "--duration", "5 parsecs"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown unit"), "{err}");
}

/// A loop started by the test, stopped with SIGINT and reaped however the test ends.
struct Running(Vec<Child>);

impl Drop for Running {
    fn drop(&mut self) {
        for child in self.0.iter_mut() {
            // SAFETY: signalling our own child.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
            let _ = child.wait();
        }
    }
}

#[test]
fn attaches_to_a_running_loop() {
    let _loop = one_loop_at_a_time();
    let [plant, controller] = loop_binaries();
    let domain = format!("wbclatattach{}", std::process::id());
    let start = |exe: &Path, args: &[&str]| {
        Command::new(exe)
            .args(args)
            .args(["--domain", &domain])
            .env("IOX2_LOG_LEVEL", "Error")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("loop process starts")
    };
    let running = Running(vec![
        start(&plant, &["--mode", "realtime", "--no-mlock"]),
        start(&controller, &["--gravity-pd", "--no-mlock"]),
    ]);
    let dir = out_dir("attach");
    let (out, _) = wbc(&[
        "latency",
        "--domain",
        &domain,
        "--duration",
        "2s",
        "--no-pingpong",
        "--no-cyclictest",
        "--out",
        dir.to_str().unwrap(),
    ]);
    drop(running);
    let prefix = format!("wbc_{domain}_");
    for entry in std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
    {
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("observing domain"),
        "a progress line: {stderr}"
    );
    let s = summary(&dir);
    assert_eq!(s["config"]["attached_domain"], domain.as_str());
    assert!(s["commands"]["ours"]
        .as_str()
        .unwrap()
        .contains("attached to the running driver"));
    // Every new command's stamps give one sample of each; consecutive states one period.
    let seen = counter(&s, "wire", "states_seen");
    let commands = counter(&s, "wire", "commands_seen") - counter(&s, "wire", "commands_repeated");
    assert!(seen > 0 && commands > 0, "{}", s["counters"]);
    for h in ["state_to_command", "controller_compute", "state_age"] {
        assert_eq!(count(&s, &format!("wire.{h}")), commands, "{h}");
    }
    let periods = count(&s, "wire.state_period");
    assert_eq!(count(&s, "wire.state_period_jitter"), periods);
    let new_states = seen - counter(&s, "wire", "states_repeated");
    // One period per consecutive pair: all but the first state and those after a gap.
    assert!(
        periods < new_states
            && periods + counter(&s, "wire", "observer_missed_states") + 1 >= new_states
    );
    assert!(counter(&s, "wire", "commands_for_states_seen") <= commands);
    assert_eq!(counter(&s, "wire", "driver_sessions"), 1);
    check_hgrm_files(&dir, &s);
    let _ = std::fs::remove_dir_all(&dir);
}
