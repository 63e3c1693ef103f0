//! In-process latency histograms: allocated once before the loop, recorded without
//! allocation, printed at exit and dumped as JSON for `wbc latency` ([`write_dump`]).

use hdrhistogram::Histogram;
use std::fmt::Write as _;
use std::path::Path;

/// Values above this (ns) are recorded as this: 100 s.
const HIGHEST_NS: u64 = 100_000_000_000;

/// One named histogram of nanosecond durations.
#[derive(Debug, Clone)]
pub struct Hist {
    pub name: &'static str,
    h: Histogram<u64>,
}

impl Hist {
    /// A histogram of 1 ns .. 100 s at 3 significant digits.
    pub fn new(name: &'static str) -> Self {
        let h = Histogram::new_with_bounds(1, HIGHEST_NS, 3)
            .unwrap_or_else(|_| unreachable!("constant bounds are valid"));
        Self { name, h }
    }

    /// Records one duration (clamped into range; never allocates).
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.h.saturating_record(ns.max(1));
    }

    pub fn len(&self) -> u64 {
        self.h.len()
    }

    pub fn is_empty(&self) -> bool {
        self.h.is_empty()
    }

    /// The value (ns) at quantile q in [0, 1].
    pub fn quantile(&self, q: f64) -> u64 {
        self.h.value_at_quantile(q)
    }

    /// One line: count and p50/p90/p99/p99.9/max in µs.
    pub fn summary(&self) -> String {
        let us = |ns: u64| ns as f64 / 1e3;
        if self.h.is_empty() {
            return format!("hist {}: n=0", self.name);
        }
        format!(
            "hist {}: n={} p50={:.1}us p90={:.1}us p99={:.1}us p99.9={:.1}us max={:.1}us",
            self.name,
            self.h.len(),
            us(self.quantile(0.5)),
            us(self.quantile(0.9)),
            us(self.quantile(0.99)),
            us(self.quantile(0.999)),
            us(self.h.max()),
        )
    }
}

/// A JSON string literal of `s`.
fn json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if u32::from(c) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", u32::from(c));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// What one process dumps (`--stats-out`): its real-time setup lines, named counters
/// and histograms.
#[derive(Debug, Clone, Copy)]
pub struct Dump<'a> {
    pub process: &'a str,
    /// What the real-time options achieved ([`super::options::RtSetup::report`]).
    pub rt_setup: &'a [String],
    pub counters: &'a [(&'a str, u64)],
    pub hists: &'a [&'a Hist],
}

/// The dump as JSON: `{"process": .., "pid": .., "rt_setup": [..], "counters": {name: n,
/// ..}, "histograms": {name: {"unit": "ns", "buckets": [[value_ns, count], ..]}, ..}}`,
/// where `buckets` lists every recorded value with its count (lossless: reading them back
/// gives the same histogram).
pub fn dump_json(d: &Dump) -> String {
    let mut out = format!(
        "{{\"process\":{},\"pid\":{},\"rt_setup\":[",
        json_string(d.process),
        std::process::id()
    );
    for (i, line) in d.rt_setup.iter().enumerate() {
        let sep = if i > 0 { "," } else { "" };
        let _ = write!(out, "{sep}{}", json_string(line));
    }
    out.push_str("],\"counters\":{");
    let (counters, hists) = (d.counters, d.hists);
    for (i, (name, n)) in counters.iter().enumerate() {
        let sep = if i > 0 { "," } else { "" };
        let _ = write!(out, "{sep}{}:{n}", json_string(name));
    }
    out.push_str("},\"histograms\":{");
    for (i, h) in hists.iter().enumerate() {
        let sep = if i > 0 { "," } else { "" };
        let _ = write!(
            out,
            "{sep}{}:{{\"unit\":\"ns\",\"buckets\":[",
            json_string(h.name)
        );
        for (j, v) in h.h.iter_recorded().enumerate() {
            let sep = if j > 0 { "," } else { "" };
            let _ = write!(
                out,
                "{sep}[{},{}]",
                v.value_iterated_to(),
                v.count_at_value()
            );
        }
        out.push_str("]}");
    }
    out.push_str("}}\n");
    out
}

/// Writes [`dump_json`] to `path`.
pub fn write_dump(path: &Path, dump: &Dump) -> std::io::Result<()> {
    std::fs::write(path, dump_json(dump))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_summary() {
        let mut h = Hist::new("x");
        assert!(h.summary().ends_with("n=0"));
        for v in 1..=1000u64 {
            h.record(v * 1000);
        }
        h.record(u64::MAX);
        assert_eq!(h.len(), 1001);
        let p50 = h.quantile(0.5);
        assert!((499_000..=502_000).contains(&p50), "{p50}");
        assert!(h.summary().starts_with("hist x: n=1001 p50=50"));
    }

    #[test]
    fn dump_is_json_and_lossless() {
        let mut a = Hist::new("round_trip");
        for v in [1_000u64, 1_000, 2_500, 7_000_000] {
            a.record(v);
        }
        let b = Hist::new("empty");
        let text = dump_json(&Dump {
            process: "wbc-\"plant\"",
            rt_setup: &["pinned to CPU 0".into(), "wait: busy-poll".into()],
            counters: &[("cycles", 4), ("lost", 0)],
            hists: &[&a, &b],
        });
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["process"], "wbc-\"plant\"");
        assert_eq!(v["rt_setup"][1], "wait: busy-poll");
        assert_eq!(v["pid"], std::process::id());
        assert_eq!(v["counters"]["cycles"], 4);
        assert_eq!(v["counters"]["lost"], 0);
        assert_eq!(v["histograms"]["empty"]["buckets"], serde_json::json!([]));
        let rt = &v["histograms"]["round_trip"];
        assert_eq!(rt["unit"], "ns");
        let mut back = Hist::new("back");
        for pair in rt["buckets"].as_array().unwrap() {
            let (value, n) = (pair[0].as_u64().unwrap(), pair[1].as_u64().unwrap());
            back.h.record_n(value, n).unwrap();
        }
        assert_eq!(back.len(), 4);
        for q in [0.0, 0.5, 0.75, 1.0] {
            assert_eq!(back.quantile(q), a.quantile(q));
        }
        assert_eq!(json_string("a\nb"), "\"a\\u000ab\"");
    }
}
