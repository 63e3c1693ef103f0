//! The statistics `wbc-plant` and `wbc-controller` dump at exit (`--stats-out FILE`,
//! written by `controller::rt::stats::write_dump`), as `wbc latency` reads them: JSON with
//! the real-time setup, named counters and lossless histograms,
//!
//! ```json
//! {"process": "wbc-plant", "pid": 1234, "rt_setup": ["pinned to CPU 0", ...],
//!  "counters": {"cycles": 30000, "deadline_misses": 2, "lost_commands": 0, ...},
//!  "histograms": {"round_trip": {"unit": "ns", "buckets": [[value_ns, count], ...]}}}
//! ```
//!
//! where `buckets` lists every recorded value (HdrHistogram's `iter_recorded`) with its count.

use super::floor::histogram;
use anyhow::{bail, Context, Result};
use hdrhistogram::Histogram;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Deserialize)]
struct Dump {
    #[serde(default)]
    rt_setup: Vec<String>,
    #[serde(default)]
    counters: BTreeMap<String, u64>,
    #[serde(default)]
    histograms: BTreeMap<String, DumpHistogram>,
}

#[derive(Debug, Deserialize)]
struct DumpHistogram {
    unit: String,
    buckets: Vec<(u64, u64)>,
}

/// One process's counters and histograms (ns).
#[derive(Debug)]
pub struct ProcessStats {
    pub rt_setup: Vec<String>,
    pub counters: BTreeMap<String, u64>,
    pub histograms: Vec<(String, Histogram<u64>)>,
}

/// Parse a stats dump.
pub fn parse(text: &str) -> Result<ProcessStats> {
    let dump: Dump = serde_json::from_str(text).context("not a stats dump")?;
    let mut histograms = Vec::new();
    for (name, d) in dump.histograms {
        if d.unit != "ns" {
            bail!("histogram '{name}' is in '{}', expected ns", d.unit);
        }
        let mut h = histogram();
        for (value, count) in d.buckets {
            h.saturating_record_n(value.max(1), count);
        }
        histograms.push((name, h));
    }
    Ok(ProcessStats {
        rt_setup: dump.rt_setup,
        counters: dump.counters,
        histograms,
    })
}

/// Read the dump a process wrote to `path`.
pub fn read(path: &Path) -> Result<ProcessStats> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    parse(&text).with_context(|| format!("in {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_counters_and_lossless_histograms() {
        let mut h = histogram();
        for v in [1_000u64, 1_000, 2_500, 1_000_000] {
            h.record(v).unwrap();
        }
        let buckets: Vec<String> = h
            .iter_recorded()
            .map(|v| format!("[{},{}]", v.value_iterated_to(), v.count_at_value()))
            .collect();
        let text = format!(
            r#"{{"process":"wbc-plant","pid":1,"rt_setup":["wait: busy-poll"],"counters":{{"cycles":4}},
               "histograms":{{"round_trip":{{"unit":"ns","buckets":[{}]}}}}}}"#,
            buckets.join(",")
        );
        let s = parse(&text).unwrap();
        assert_eq!(s.counters["cycles"], 4);
        assert_eq!(s.rt_setup, ["wait: busy-poll"]);
        let (name, back) = &s.histograms[0];
        assert_eq!(name, "round_trip");
        assert_eq!(back.len(), 4);
        for q in [0.0, 0.5, 0.75, 1.0] {
            assert_eq!(back.value_at_quantile(q), h.value_at_quantile(q));
        }
        assert!(parse(r#"{"histograms":{"x":{"unit":"us","buckets":[]}}}"#).is_err());
        assert!(parse("not json").is_err());
    }
}
