//! In-process latency histograms: allocated once before the loop, recorded without
//! allocation, printed at exit.

use hdrhistogram::Histogram;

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
}
