//! `wbc record` and `wbc plot` end to end: a lockstep run of `wbc-plant` and
//! `wbc-controller` in a private iceoryx2 domain is recorded with no sequence gap, then
//! plotted. Time bounds are liveness limits, never assertions on speed.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, Once};
use std::time::{Duration, Instant};

/// Generous bound on each step of a test.
const PATIENCE: Duration = Duration::from_secs(60);

fn target_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_wbc"))
        .parent()
        .expect("wbc lives in target/<profile>")
        .to_path_buf()
}

/// `cargo test -p tools` builds only `wbc`: build the loop's binaries once, same profile.
fn loop_binary(name: &str) -> PathBuf {
    static BUILD: Once = Once::new();
    BUILD.call_once(|| {
        let release = target_dir().file_name().is_some_and(|n| n == "release");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-p", "plant", "-p", "controller", "--bins"]);
        if release {
            cmd.arg("--release");
        }
        if !cmd.status().is_ok_and(|s| s.success()) {
            eprintln!("building wbc-plant and wbc-controller failed; using what exists");
        }
    });
    let path = target_dir().join(name);
    assert!(
        path.is_file(),
        "{} missing: cargo build --release --workspace",
        path.display()
    );
    path
}

/// A private iceoryx2 domain; its files are removed on drop (after the processes).
struct TestDomain(String);

impl TestDomain {
    fn new(test: &str) -> TestDomain {
        TestDomain(format!("rec_{test}_{}", std::process::id()))
    }
}

impl Drop for TestDomain {
    fn drop(&mut self) {
        let prefix = shm_types::domain_prefix(&self.0);
        let mut dirs = vec![PathBuf::from("/dev/shm"), PathBuf::from("/tmp/iceoryx2")];
        while let Some(dir) = dirs.pop() {
            for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
                let path = e.path();
                if path.is_dir() {
                    dirs.push(path);
                } else if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(&path);
                }
            }
        }
    }
}

/// A child whose output lines are collected; killed and reaped on drop.
struct Proc {
    name: String,
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
}

impl Proc {
    fn start(exe: &Path, args: &[&str]) -> Proc {
        let mut child = Command::new(exe)
            .args(args)
            .env("IOX2_LOG_LEVEL", "Error")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("starting {}: {e}", exe.display()));
        let lines = Arc::new(Mutex::new(Vec::new()));
        let out: Vec<Box<dyn std::io::Read + Send>> = vec![
            Box::new(child.stdout.take().expect("piped stdout")),
            Box::new(child.stderr.take().expect("piped stderr")),
        ];
        for stream in out {
            let lines = lines.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    lines.lock().expect("lines").push(line);
                }
            });
        }
        let name = exe.file_name().map(|n| n.to_string_lossy().into_owned());
        Proc {
            name: name.unwrap_or_default(),
            child,
            lines,
        }
    }

    fn output(&self) -> String {
        self.lines.lock().expect("lines").join("\n")
    }

    fn wait_for(&self, needle: &str) {
        let start = Instant::now();
        while !self.output().contains(needle) {
            assert!(
                start.elapsed() < PATIENCE,
                "{} never printed {needle:?}:\n{}",
                self.name,
                self.output()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits for the exit; true on success. Gives the readers a moment to finish.
    fn wait_exit(&mut self) -> bool {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                std::thread::sleep(Duration::from_millis(50));
                return status.success();
            }
            assert!(
                start.elapsed() < PATIENCE,
                "{} did not exit:\n{}",
                self.name,
                self.output()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn terminate(&mut self) -> bool {
        // SAFETY: signalling our own child.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        self.wait_exit()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

fn out_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wbc-record-test-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn wbc(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wbc"))
        .args(args)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .expect("wbc runs");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

/// The `seq` column of a recorded CSV.
fn seqs(path: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(path).expect("csv written");
    let mut lines = text.lines();
    assert_eq!(lines.next().and_then(|h| h.split(',').next()), Some("seq"));
    lines
        .map(|l| {
            l.split(',')
                .next()
                .and_then(|s| s.parse().ok())
                .expect("seq")
        })
        .collect()
}

const CYCLES: u64 = 2000;

#[test]
fn lockstep_run_is_recorded_without_gaps_and_plotted() {
    let (plant, controller) = (loop_binary("wbc-plant"), loop_binary("wbc-controller"));
    let domain = TestDomain::new("lockstep");
    let dir = out_dir("lockstep");
    let dir_s = dir.to_str().expect("utf-8 temp dir");
    let d = domain.0.as_str();
    // The recorder first: it creates the services with its deep queues.
    let wbc_exe = PathBuf::from(env!("CARGO_BIN_EXE_wbc"));
    let mut rec = Proc::start(
        &wbc_exe,
        &["record", "--domain", d, "--out", dir_s, "--timeout", "60"],
    );
    rec.wait_for("waiting for a driver");
    assert!(
        rec.output()
            .contains("queue depth: state 2048, command 2048, diagnostics 2048"),
        "{}",
        rec.output()
    );
    let mut c = Proc::start(&controller, &["--domain", d, "--no-mlock"]);
    let n = CYCLES.to_string();
    let mut p = Proc::start(
        &plant,
        &[
            "--domain",
            d,
            "--no-mlock",
            "--mode",
            "lockstep",
            "--cycles",
            &n,
        ],
    );
    assert!(p.wait_exit(), "{}", p.output());
    assert!(rec.wait_exit(), "{}", rec.output());
    assert!(c.terminate(), "{}", c.output());
    let out = rec.output();
    assert!(out.contains("stopped: the driver shut down"), "{out}");

    let json: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("recording.json")).expect("recording.json written"),
    )
    .expect("recording.json parses");
    assert_eq!(json["domain"], d);
    assert_eq!(json["robot"], "humanoid24");
    assert_eq!(json["lockstep"], true);
    assert_eq!(json["joint_names"].as_array().map(Vec::len), Some(24));
    // Cycles 0..CYCLES-1 and the driver's final (shutting-down) state CYCLES.
    let rows = CYCLES + 1;
    for stream in ["state", "command", "diagnostics"] {
        let s = &json[stream];
        assert_eq!(s["gaps"], 0, "{stream}: {s}\n{out}");
        assert_eq!(s["missing"], 0, "{stream}: {s}");
        assert_eq!(s["restarts"], 0, "{stream}: {s}");
        assert_eq!(s["queue_depth"], 2048, "{stream}: {s}");
        assert_eq!(s["rows"], rows, "{stream}: {s}\n{out}");
        assert_eq!(
            (s["first_seq"].as_u64(), s["last_seq"].as_u64()),
            (Some(0), Some(CYCLES))
        );
        let file = dir.join(s["file"].as_str().expect("file named"));
        assert_eq!(seqs(&file), (0..=CYCLES).collect::<Vec<_>>(), "{stream}");
    }

    // Columns carry names with units; lockstep plant time is k × period exactly.
    let state = std::fs::read_to_string(dir.join("state.csv")).expect("state.csv");
    let header: Vec<&str> = state.lines().next().expect("header").split(',').collect();
    for name in [
        "t_s",
        "stamp_ns",
        "base_qw",
        "q_l_hip_pitch_rad",
        "v_r_knee_rad_s",
    ] {
        assert!(header.contains(&name), "{name} missing from {header:?}");
    }
    let t_col = header.iter().position(|h| *h == "t_s").expect("t_s");
    let last = state.lines().last().expect("rows");
    let t_last: f64 = last
        .split(',')
        .nth(t_col)
        .and_then(|t| t.parse().ok())
        .expect("t");
    assert!((t_last - CYCLES as f64 * 1e-3).abs() < 1e-9, "t_s {t_last}");
    let command = std::fs::read_to_string(dir.join("command.csv")).expect("command.csv");
    assert!(command.starts_with("seq,stamp_ns,state_stamp_ns,state_received_ns,mode,tau_"));

    let (ok, text) = wbc(&["plot", dir_s]);
    assert!(ok, "{text}");
    for png in [
        "task_errors.png",
        "joint_positions.png",
        "torques.png",
        "timing.png",
        "filmstrip.png",
    ] {
        let bytes = std::fs::read(dir.join("plots").join(png)).unwrap_or_default();
        assert!(
            bytes.starts_with(b"\x89PNG") && bytes.len() > 1000,
            "{png}: {text}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Attached to a running realtime loop (its services keep their shallow queues), stopped by
/// Ctrl-C: everything is flushed and every cycle is a row or counted missing.
#[test]
fn attached_recording_stops_on_ctrl_c_and_accounts_for_every_cycle() {
    let (plant, controller) = (loop_binary("wbc-plant"), loop_binary("wbc-controller"));
    let domain = TestDomain::new("attached");
    let dir = out_dir("attached");
    let dir_s = dir.to_str().expect("utf-8 temp dir");
    let d = domain.0.as_str();
    let c = Proc::start(&controller, &["--domain", d, "--no-mlock"]);
    let _p = Proc::start(&plant, &["--domain", d, "--no-mlock", "--mode", "realtime"]);
    c.wait_for("accepted driver");
    let wbc_exe = PathBuf::from(env!("CARGO_BIN_EXE_wbc"));
    let mut rec = Proc::start(&wbc_exe, &["record", "--domain", d, "--out", dir_s]);
    rec.wait_for("recording to");
    assert!(rec.output().contains("shallower queue"), "{}", rec.output());
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(rec.child.id() as libc::pid_t, libc::SIGINT) };
    assert!(rec.wait_exit(), "{}", rec.output());

    let json: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("recording.json")).expect("recording.json written"),
    )
    .expect("recording.json parses");
    assert_eq!(json["stopped_by"], "interrupted (SIGINT/SIGTERM)");
    assert_eq!(json["lockstep"], false);
    for stream in ["state", "command", "diagnostics"] {
        let s = &json[stream];
        assert_eq!(s["queue_depth"], 4, "{stream}: {s}");
        assert_eq!(s["restarts"], 0, "{stream}: {s}");
        let n = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("{stream}.{k}: {s}"));
        assert!(n("rows") > 0, "{stream}: {s}");
        assert_eq!(
            n("rows") + n("missing"),
            n("last_seq") - n("first_seq") + 1,
            "{stream}: {s}"
        );
        let file = dir.join(s["file"].as_str().expect("file named"));
        let seqs = seqs(&file);
        assert_eq!(seqs.len() as u64, n("rows"), "{stream}");
        assert!(
            seqs.windows(2).all(|w| w[0] < w[1]),
            "{stream}: seq increases"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn record_without_a_driver_says_so() {
    let domain = TestDomain::new("nodriver");
    let dir = out_dir("nodriver");
    let (ok, text) = wbc(&[
        "record",
        "--domain",
        &domain.0,
        "--out",
        dir.to_str().expect("utf-8"),
        "--timeout",
        "0.5",
    ]);
    assert!(!ok);
    assert!(
        text.contains("no driver handshake in domain") && text.contains("--domain"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plot_of_a_missing_or_corrupt_recording_is_one_clear_error() {
    let dir = out_dir("corrupt");
    let dir_s = dir.to_str().expect("utf-8");
    let (ok, text) = wbc(&["plot", dir_s]);
    assert!(!ok);
    assert!(text.contains("a directory written by wbc record"), "{text}");

    std::fs::create_dir_all(&dir).expect("mkdir");
    std::fs::write(dir.join("recording.json"), "{\"domain\": 3}").expect("write");
    let (ok, text) = wbc(&["plot", dir_s]);
    assert!(!ok);
    assert!(text.contains("is not a wbc record summary"), "{text}");

    let stream = |file: &str| {
        serde_json::json!({"file": file, "queue_depth": 4, "rows": 1, "first_seq": 0,
            "last_seq": 0, "gaps": 0, "missing": 0, "gap_ranges": [], "duplicates": 0,
            "restarts": 0})
    };
    let rec = serde_json::json!({
        "domain": "x", "robot": "arm7", "floating_base": false, "lockstep": true,
        "period_ns": 1000000, "driver_sessions": [], "stopped_by": "test",
        "duration_s": 0.0, "plant_time_s": [0.0, 0.0],
        "joint_names": ["j1", "j2", "j3", "j4", "j5", "j6", "j7"],
        "state": stream("state.csv"), "command": stream("command.csv"),
        "diagnostics": stream("diagnostics.csv"), "diagnostics_truncated": 0, "notes": ""
    });
    std::fs::write(dir.join("recording.json"), rec.to_string()).expect("write");
    std::fs::write(dir.join("state.csv"), "seq,t_s\n0,0.0\n1\n").expect("write");
    let (ok, text) = wbc(&["plot", dir_s]);
    assert!(!ok);
    assert!(
        text.contains("state.csv:3: 1 fields, the header has 2"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
