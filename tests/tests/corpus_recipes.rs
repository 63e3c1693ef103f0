//! The recipes of docs/corpus.md, run as written: robots of example-robot-data 6.0.0 (the
//! corpus, fetched by tools/pinocchio/fetch_corpus.sh) under `wbc-plant --urdf F` and
//! `wbc-controller --urdf F`, lockstep, on the floor: a fixed-base arm (Panda) with a
//! posture-only behavior, and Talos standing with a COG-first one.

use anyhow::{ensure, Context, Result};
use e2e::{summary_value, Proc, TestDomain, PATIENCE};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The corpus's robots/ folder, fetched once per run.
fn corpus() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        if let Ok(dir) = std::env::var("WBC_CORPUS") {
            return PathBuf::from(dir);
        }
        let status = std::process::Command::new("bash")
            .arg(repo().join("tools/pinocchio/fetch_corpus.sh"))
            .status()
            .expect("running tools/pinocchio/fetch_corpus.sh");
        assert!(status.success(), "fetch_corpus.sh: {status}");
        repo().join("target/corpus/robots")
    })
    .clone()
}

/// Runs the recipe for `cycles` and returns the plant's log (header, rows).
fn recipe(
    tag: &str,
    urdf: &Path,
    plant: &[&str],
    behavior: &str,
    cycles: u64,
) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let d = TestDomain::new(tag);
    let urdf = urdf.to_str().context("path")?;
    let behavior = repo().join(behavior);
    let behavior = behavior.to_str().context("path")?;
    let log = std::env::temp_dir().join(format!("wbc-recipe-{tag}-{}.csv", std::process::id()));
    let mut c = Proc::start(
        "wbc-controller",
        &d,
        &["--urdf", urdf, "--behavior", behavior],
    )?;
    c.wait_for("waiting for a driver", PATIENCE)?;
    let n = cycles.to_string();
    let logs = log.to_str().context("path")?;
    let mut args = vec!["--urdf", urdf, "--cycles", &n, "--log", logs];
    args.extend_from_slice(&["--log-max-cycles", &n]);
    args.extend_from_slice(plant);
    let mut p = Proc::start("wbc-plant", &d, &args)?;
    let status = p.wait_exit(PATIENCE)?;
    ensure!(status.success(), "plant: {}", p.output());
    c.wait_for("driver is shutting down", PATIENCE)?;
    ensure!(c.terminate()?.success(), "controller: {}", c.output());
    let out = c.output();
    ensure!(summary_value(&out, "normal")? == cycles, "{out}");
    ensure!(summary_value(&p.output(), "misses")? == 0, "{}", p.output());
    let rows = e2e::read_csv(&log);
    let _ = std::fs::remove_file(&log);
    rows
}

#[test]
fn panda_takes_the_posture_of_a_posture_only_behavior() -> Result<()> {
    let urdf = corpus().join("panda_description/urdf/panda.urdf");
    let (head, rows) = recipe("panda", &urdf, &[], "docs/corpus/arm_posture.toml", 4000)?;
    let col = |name: &str| head.iter().position(|h| h == name).expect(name);
    let last = rows.last().context("no rows")?;
    // Every joint at the middle of its range: joint 4 [-3.0718, -0.0698], joint 6
    // [-0.0175, 3.7525], the fingers [0, 0.04]; the others symmetric about 0.
    let mid = |lo: f64, hi: f64| (lo + hi) / 2.0;
    let want = [
        0.0,
        0.0,
        0.0,
        mid(-3.0718, -0.0698),
        0.0,
        mid(-0.0175, 3.7525),
        0.0,
        mid(0.0, 0.04),
        mid(0.0, 0.04),
    ];
    for (i, w) in want.iter().enumerate() {
        let q = last[col(&format!("q{i}"))];
        ensure!((q - w).abs() < 2e-3, "q{i} = {q}, want {w}");
    }
    Ok(())
}

#[test]
fn talos_stands_on_the_floor_cog_first() -> Result<()> {
    let urdf = corpus().join("talos_data/robots/talos_reduced.urdf");
    let soles = [
        "--sole",
        "left_sole_link:-0.105,0.105,-0.065,0.065",
        "--sole",
        "right_sole_link:-0.105,0.105,-0.065,0.065",
    ];
    let (head, rows) = recipe("talos", &urdf, &soles, "docs/corpus/talos_stand.toml", 5000)?;
    let col = |name: &str| head.iter().position(|h| h == name).expect(name);
    let (first, last) = (&rows[0], rows.last().context("no rows")?);
    // Still standing: the base within a few millimetres of where it started.
    for (i, tol) in [(0, 0.02), (1, 0.02), (2, 0.005)] {
        let (a, b) = (first[col(&format!("q{i}"))], last[col(&format!("q{i}"))]);
        ensure!((a - b).abs() < tol, "base q{i}: {a} → {b}");
    }
    Ok(())
}
