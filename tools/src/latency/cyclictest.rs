//! The OS floor: cyclictest (Debian package rt-tests) at the same period, priority and
//! core as the loops, its latency histogram read into an hdrhistogram.

use super::floor::histogram;
use anyhow::{bail, Context, Result};
use hdrhistogram::Histogram;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Largest latency cyclictest bins, µs (200 ms: beyond the host's freezes); above it
/// cyclictest only counts overflows, recorded here at its reported maximum.
pub const HIST_MAX_US: u64 = 200_000;

/// Where cyclictest is on `PATH`, if it is installed.
pub fn find() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join("cyclictest"))
        .find(|p| p.is_file())
}

/// How to run cyclictest: one measurement thread, like one of our loops.
#[derive(Clone, Debug)]
pub struct Run {
    pub period_us: u64,
    pub duration: Duration,
    pub cpu: Option<usize>,
    pub fifo: Option<i32>,
    /// Let cyclictest write 0 to /dev/cpu_dma_latency (its default); off, it runs with
    /// `--default-system` like loops that leave power management alone.
    pub cpu_dma_latency: bool,
}

/// What cyclictest measured.
#[derive(Debug)]
pub struct Outcome {
    /// Wake-up latency, ns (bins of 1 µs at their centre).
    pub latency: Histogram<u64>,
    /// Samples above [`HIST_MAX_US`].
    pub overflows: u64,
}

/// The cyclictest command line for `run`, its histogram written to `histfile`.
pub fn command(exe: &Path, run: &Run, histfile: &Path) -> Command {
    let mut cmd = Command::new(exe);
    cmd.args(["-m", "-q", "-t1"])
        .arg(format!("-i{}", run.period_us))
        .arg(format!("-D{}", run.duration.as_secs().max(1)))
        .arg(format!("-h{HIST_MAX_US}"))
        .arg(format!("--histfile={}", histfile.display()));
    if let Some(cpu) = run.cpu {
        cmd.arg(format!("-a{cpu}"));
    }
    match run.fifo {
        Some(prio) => cmd.arg(format!("-p{prio}")),
        None => cmd.arg("--policy=other"),
    };
    if !run.cpu_dma_latency {
        cmd.arg("--default-system");
    }
    cmd
}

/// Read the histogram a finished cyclictest wrote to `histfile`.
pub fn collect(histfile: &Path) -> Result<Outcome> {
    let text = std::fs::read_to_string(histfile)
        .with_context(|| format!("cyclictest wrote no histogram to {}", histfile.display()))?;
    let (latency, overflows) = parse_histogram(&text)?;
    Ok(Outcome { latency, overflows })
}

/// Parse cyclictest's `-h` output: `bin count [count ...]` rows (one count column per
/// thread, summed) and `# Key: value` lines, of which `Max Latencies` and `Histogram
/// Overflows` place the overflow samples (at the maximum: an upper bound) and `Total`
/// (binned samples only) is checked.
pub fn parse_histogram(text: &str) -> Result<(Histogram<u64>, u64)> {
    let mut h = histogram();
    let mut overflows = 0u64;
    let mut max_us = 0u64;
    let mut total = None;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if let Some(comment) = line.strip_prefix('#') {
            if let Some((key, values)) = comment.split_once(':') {
                let sum: Option<u64> = values
                    .split_whitespace()
                    .map(|v| v.parse::<u64>().ok())
                    .sum();
                let max = values
                    .split_whitespace()
                    .filter_map(|v| v.parse::<u64>().ok())
                    .max();
                match key.trim() {
                    "Histogram Overflows" => overflows = sum.unwrap_or(0),
                    "Max Latencies" => max_us = max.unwrap_or(0),
                    "Total" => total = sum,
                    _ => {}
                }
            }
            continue;
        }
        if line.is_empty() {
            continue;
        }
        let mut fields = line.split_whitespace().map(str::parse::<u64>);
        let (Some(Ok(bin)), counts) = (fields.next(), fields) else {
            bail!(
                "cyclictest histogram line {}: {line:?} is not `bin count...`",
                i + 1
            );
        };
        let mut n = 0u64;
        for c in counts {
            n += c.with_context(|| format!("cyclictest histogram line {}: bad count", i + 1))?;
        }
        if n > 0 {
            h.saturating_record_n(bin * 1000 + 500, n);
        }
    }
    // cyclictest's total counts the binned samples only, not the overflows.
    if let Some(total) = total {
        if total != h.len() {
            bail!(
                "cyclictest reports {total} samples but its histogram holds {}",
                h.len()
            );
        }
    }
    if overflows > 0 {
        h.saturating_record_n(max_us.max(HIST_MAX_US) * 1000, overflows);
    }
    Ok((h, overflows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_bins_threads_and_overflows() {
        let text =
            "# Histogram\n000000 000000\t000000\n000001 000003\t000001\n000002 000000 000002\n\
                    # Total: 000000003 000000003\n# Min Latencies: 00001 00001\n\
                    # Max Latencies: 00250 00002\n# Histogram Overflows: 00001 00000\n";
        let (h, overflows) = parse_histogram(text).unwrap();
        assert_eq!(overflows, 1);
        assert_eq!(h.len(), 7);
        assert_eq!(h.count_at(1500), 4);
        assert_eq!(h.count_at(2500), 2);
        assert!(h.equivalent(h.max(), HIST_MAX_US * 1000));
    }

    #[test]
    fn refuses_garbage_and_miscounts() {
        assert!(parse_histogram("000001 xyz\n").is_err());
        assert!(parse_histogram("hello\n").is_err());
        let err = parse_histogram("000001 000002\n# Total: 000000003\n").unwrap_err();
        assert!(err.to_string().contains("3 samples"), "{err}");
    }
}
