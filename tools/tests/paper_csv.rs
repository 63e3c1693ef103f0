//! The paper scenario is deterministic: two runs of `wbc scenario paper-sec5` write
//! bit-identical eq29.csv and eq31.csv, but for `compute_us` (the wall-clock time of each
//! step). Before/after a refactor: `tools/check_paper_csv.sh`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The column that measures time, not the law.
const TIMING: &str = "compute_us";

/// Runs the scenario with its defaults into a fresh directory.
fn run(tag: &str) -> PathBuf {
    let out = std::env::temp_dir().join(format!("wbc-paper-csv-{tag}-{}", std::process::id()));
    let run = Command::new(env!("CARGO_BIN_EXE_wbc"))
        .args(["scenario", "paper-sec5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    out
}

/// The CSV's text without the timing column.
fn without_timing(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let header = text.lines().next().unwrap_or_default();
    let skip = header.split(',').position(|c| c == TIMING);
    let keep = |line: &str| {
        let fields = line.split(',').enumerate();
        let kept: Vec<&str> = fields
            .filter(|(i, _)| Some(*i) != skip)
            .map(|(_, f)| f)
            .collect();
        kept.join(",") + "\n"
    };
    text.lines().map(keep).collect()
}

#[test]
fn paper_sec5_csvs_are_bit_identical_across_runs() {
    let (a, b) = (run("a"), run("b"));
    for f in ["eq29.csv", "eq31.csv"] {
        let (x, y) = (without_timing(&a.join(f)), without_timing(&b.join(f)));
        assert!(
            x.lines().count() > 1 && x == y,
            "{f} differs between two runs"
        );
    }
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}
