//! Harness for the end-to-end tests: start the project's binaries as child processes, each
//! test in its own iceoryx2 domain, and reap them.
//!
//! Binaries are found next to the test executable (`target/<profile>/`); the first use
//! builds them with the same cargo and profile (`cargo build -p plant -p controller -p tools
//! --bins`, and the mirror driver example), so `cargo test -p e2e` is enough.

use anyhow::{anyhow, bail, Context, Result};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, Once};
use std::time::{Duration, Instant};

/// `target/<profile>` of this test run.
pub fn target_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe()?;
    // target/<profile>/deps/<test>-<hash>
    exe.parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .ok_or_else(|| anyhow!("cannot locate target dir from {}", exe.display()))
}

static BUILD: Once = Once::new();

/// Builds the binaries once per test process with the profile of this test run.
fn build_binaries() {
    BUILD.call_once(|| {
        let Ok(dir) = target_dir() else { return };
        let release = dir.file_name().is_some_and(|n| n == "release");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let profile: &[&str] = if release { &["--release"] } else { &[] };
        for extra in [
            &["-p", "plant", "-p", "controller", "-p", "tools", "--bins"][..],
            &["-p", "shm-types", "--example", "rogue_peer"][..],
            &["-p", "wbc-driver", "--example", "mirror_driver"][..],
        ] {
            let status = Command::new(&cargo)
                .arg("build")
                .args(profile)
                .args(extra)
                .status();
            if !status.is_ok_and(|s| s.success()) {
                eprintln!("e2e: building {extra:?} failed; tests will use whatever binaries exist");
            }
        }
    });
}

/// Path of a project binary (`wbc-plant`, `wbc-controller`) or example (`examples/...`).
pub fn binary(name: &str) -> Result<PathBuf> {
    build_binaries();
    let path = target_dir()?.join(name);
    if !path.exists() {
        bail!(
            "{} is missing: build it with `cargo build --release -p plant -p controller --bins`",
            path.display()
        );
    }
    Ok(path)
}

/// A unique iceoryx2 domain for one test; its files are removed on drop.
pub struct TestDomain {
    pub name: String,
}

impl TestDomain {
    pub fn new(test: &str) -> TestDomain {
        TestDomain {
            name: format!("e2e_{test}_{}", std::process::id()),
        }
    }

    fn remove_files(&self) {
        let prefix = shm_types::domain_prefix(&self.name);
        for root in ["/dev/shm", "/tmp/iceoryx2"] {
            remove_matching(Path::new(root), &prefix);
        }
    }
}

fn remove_matching(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        let matches = e.file_name().to_string_lossy().starts_with(prefix);
        if path.is_dir() {
            remove_matching(&path, prefix);
        } else if matches {
            let _ = std::fs::remove_file(&path);
        }
    }
}

impl Drop for TestDomain {
    fn drop(&mut self) {
        self.remove_files();
    }
}

/// A child process whose stdout and stderr lines are collected; SIGKILLed and reaped on drop.
pub struct Proc {
    pub name: String,
    child: supervise::Child,
    lines: Arc<Mutex<Vec<String>>>,
    readers: Vec<std::thread::JoinHandle<()>>,
}

fn collect(
    stream: impl Read + Send + 'static,
    lines: Arc<Mutex<Vec<String>>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(|l| l.ok()) {
            if let Ok(mut v) = lines.lock() {
                v.push(line);
            }
        }
    })
}

impl Proc {
    /// Starts `binary` with `args` in `domain` (`--domain` is added) and no memory locking.
    pub fn start(binary: &str, domain: &TestDomain, args: &[&str]) -> Result<Proc> {
        let path = crate::binary(binary)?;
        let mut cmd = Command::new(&path);
        cmd.arg("--domain")
            .arg(&domain.name)
            .arg("--no-mlock")
            .args(args);
        Proc::spawn(binary, cmd)
    }

    /// Starts an arbitrary prepared command.
    pub fn spawn(name: &str, mut cmd: Command) -> Result<Proc> {
        cmd.env("IOX2_LOG_LEVEL", "Error")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = supervise::Child::spawn(name, &mut cmd)
            .with_context(|| format!("starting {name}"))?
            .with_drop_grace(Duration::ZERO);
        let lines = Arc::new(Mutex::new(Vec::new()));
        let mut readers = Vec::new();
        let (out, err) = child.take_pipes();
        if let Some(out) = out {
            readers.push(collect(out, lines.clone()));
        }
        if let Some(err) = err {
            readers.push(collect(err, lines.clone()));
        }
        Ok(Proc {
            name: name.to_string(),
            child,
            lines,
            readers,
        })
    }

    pub fn pid(&self) -> i32 {
        self.child.pid() as i32
    }

    /// Everything printed so far.
    pub fn output(&self) -> String {
        self.lines.lock().map(|v| v.join("\n")).unwrap_or_default()
    }

    /// Waits until a printed line contains `needle` and returns it; fails after `timeout`
    /// (a generous liveness bound, not a timing assertion) with the output so far.
    pub fn wait_for(&self, needle: &str, timeout: Duration) -> Result<String> {
        self.wait_for_nth(needle, 1, timeout)
    }

    /// Like [`wait_for`](Self::wait_for), for the n-th line containing `needle`.
    pub fn wait_for_nth(&self, needle: &str, n: usize, timeout: Duration) -> Result<String> {
        let start = Instant::now();
        loop {
            if let Ok(v) = self.lines.lock() {
                if let Some(l) = v.iter().filter(|l| l.contains(needle)).nth(n - 1) {
                    return Ok(l.clone());
                }
            }
            if start.elapsed() > timeout {
                bail!(
                    "{} did not print {needle:?} (x{n}) within {timeout:?}; output:\n{}",
                    self.name,
                    self.output()
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Sends a signal (libc number).
    pub fn signal(&self, sig: i32) -> Result<()> {
        self.child
            .signal(sig)
            .with_context(|| format!("kill({}, {sig}) failed", self.pid()))
    }

    /// Waits for the process to exit (bounded), then for its output to be fully read.
    pub fn wait_exit(&mut self, timeout: Duration) -> Result<ExitStatus> {
        let status = match self.child.wait_timeout(timeout) {
            Ok(status) => status,
            Err(e) => bail!("{e}; output:\n{}", self.output()),
        };
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
        Ok(status)
    }

    /// Whether the process has not exited yet.
    pub fn running(&mut self) -> bool {
        self.child.running()
    }

    /// SIGKILL and reap.
    pub fn kill9(&mut self) -> Result<ExitStatus> {
        self.signal(libc::SIGKILL)?;
        self.wait_exit(Duration::from_secs(10))
    }

    /// SIGTERM, then the exit status (the binaries end cleanly on it).
    pub fn terminate(&mut self) -> Result<ExitStatus> {
        self.signal(libc::SIGTERM)?;
        self.wait_exit(Duration::from_secs(10))
    }
}

/// The value of `key=` in the line containing `summary`, e.g. `summary_value(out, "misses")`.
pub fn summary_value(output: &str, key: &str) -> Result<u64> {
    let line = output
        .lines()
        .rev()
        .find(|l| l.contains("summary "))
        .ok_or_else(|| anyhow!("no summary line in:\n{output}"))?;
    let pat = format!("{key}=");
    let v = line
        .split_whitespace()
        .find_map(|w| w.strip_prefix(&pat))
        .ok_or_else(|| anyhow!("no {key}= in {line}"))?;
    v.parse().with_context(|| format!("{key}= in {line}"))
}

/// Generous liveness bound for a step of a test (not a timing assertion).
pub const PATIENCE: Duration = Duration::from_secs(30);

/// A numeric CSV file (a plant log, a recording): its header and its rows (a field that
/// is not a number reads as NaN).
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .context("empty CSV file")?
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    Ok((header, rows))
}
