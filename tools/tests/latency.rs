//! `wbc latency` end to end: a short run of both floors, then every output is checked for
//! existence and consistency. No latency value is asserted.

#[path = "../src/hgrm.rs"]
mod hgrm;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wbc-latency-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn wbc(args: &[&str]) -> (std::process::Output, u32) {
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

#[test]
fn floors_only_run_writes_every_output() {
    let dir = out_dir("floors");
    let dir_s = dir.to_str().unwrap();
    let (out, pid) = wbc(&[
        "latency",
        "--no-ours",
        "--duration",
        "2s",
        "--period-us",
        "1000",
        "--out",
        dir_s,
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{stderr}");
    let s = summary(&dir);
    assert_eq!(s["interrupted"], false);
    assert_eq!(s["skipped"]["ours"], "disabled by flag");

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
    assert!(
        stdout.contains("floor.round_trip"),
        "the table is printed:\n{stdout}"
    );
    assert!(
        stderr.contains("floor: iceoryx2 ping-pong"),
        "a progress line:\n{stderr}"
    );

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
    let dir = out_dir("interrupt");
    let child = Command::new(env!("CARGO_BIN_EXE_wbc"))
        .args([
            "latency",
            "--no-ours",
            "--no-cyclictest",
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
    // Interrupt once the ping-pong is measuring (its progress line says so).
    std::thread::sleep(std::time::Duration::from_secs(3));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let out = child.wait_with_output().expect("wbc ends");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&dir);
    assert_eq!(s["interrupted"], true);
    assert_eq!(s["config"]["wait"], "spin");
    let n = s["histograms"]["floor.round_trip"]["count"]
        .as_u64()
        .unwrap();
    assert!(n > 0 && n < 60_000, "round trips {n}");
    let floor = &s["counters"]["floor"];
    assert_eq!(
        n + floor["lost"].as_u64().unwrap(),
        floor["sent"].as_u64().unwrap()
    );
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
