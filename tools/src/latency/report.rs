//! What `wbc latency` prints and writes: the percentile table, ours/floor ratios,
//! `.hgrm` files, `summary.json` and the percentile plot.

use crate::{hgrm, plot};
use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The percentiles of the table, ratios and summary (max is added after them).
pub const PERCENTILES: [(&str, f64); 5] = [
    ("p50", 0.5),
    ("p90", 0.9),
    ("p99", 0.99),
    ("p99.9", 0.999),
    ("p99.99", 0.9999),
];

/// A histogram of ours compared with its floor percentile by percentile, and the issue's
/// targets: (percentile, largest acceptable ratio).
pub struct Comparison {
    pub ours: &'static str,
    pub floor: &'static str,
    pub targets: &'static [(&'static str, f64)],
}

pub const COMPARISONS: [Comparison; 3] = [
    Comparison {
        ours: "plant.round_trip_excl_compute",
        floor: "floor.round_trip",
        targets: &[("p50", 1.3), ("p99", 1.3)],
    },
    Comparison {
        ours: "controller.wake_lateness",
        floor: "cyclictest.latency",
        targets: &[("p99", 1.5)],
    },
    Comparison {
        ours: "plant.wake_lateness",
        floor: "cyclictest.latency",
        targets: &[],
    },
];

/// The curves of `latency.png`: ours (started, or attached: "wire.*") against the floors;
/// the table has every histogram.
pub const PLOTTED: [&str; 10] = [
    "wire.state_to_command",
    "wire.state_age",
    "wire.controller_compute",
    "plant.round_trip",
    "plant.round_trip_excl_compute",
    "floor.round_trip",
    "controller.wake_lateness",
    "plant.wake_lateness",
    "cyclictest.latency",
    "controller.compute",
];

/// Everything measured in one run, in the order it was measured.
#[derive(Debug, Default)]
pub struct Report {
    /// Named latency histograms in ns ("floor.round_trip", "plant.wake_lateness", ...).
    pub histograms: Vec<(String, Histogram<u64>)>,
    /// Counters per source ("floor", "plant", "controller").
    pub counters: BTreeMap<String, BTreeMap<String, u64>>,
    /// Phases not run, and why.
    pub skipped: BTreeMap<String, String>,
    /// What the real-time options achieved, per process or thread.
    pub rt_setup: BTreeMap<String, Vec<String>>,
    /// Resident memory (KiB) of each process at the start and the end of its phase.
    pub rss_kib: BTreeMap<String, [Option<u64>; 2]>,
    /// Exact commands run (cyclictest, the binaries).
    pub commands: BTreeMap<String, String>,
    /// Sequence-accounting checks: name → whether the counts add up.
    pub accounting: BTreeMap<String, bool>,
    /// The run's settings, echoed into the summary.
    pub config: Value,
    /// Ctrl-C ended the run early.
    pub interrupted: bool,
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// p50 .. p99.99 and max of a non-empty histogram, µs.
fn quantiles_us(h: &Histogram<u64>) -> Vec<(&'static str, f64)> {
    let mut v: Vec<_> = PERCENTILES
        .iter()
        .map(|&(n, q)| (n, us(h.value_at_quantile(q))))
        .collect();
    v.push(("max", us(h.max())));
    v
}

impl Report {
    /// Sample count of histogram `name`, if measured.
    pub fn histogram_len(&self, name: &str) -> Option<u64> {
        self.histograms
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, h)| h.len())
    }

    pub fn histogram(&self, name: &str) -> Option<&Histogram<u64>> {
        self.histograms
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, h)| h)
            .filter(|h| !h.is_empty())
    }

    /// The table of every histogram: count, percentiles and max in µs.
    pub fn table(&self) -> String {
        let mut t = String::new();
        let _ = write!(t, "{:<34} {:>9}", "histogram [µs]", "n");
        for (p, _) in PERCENTILES {
            let _ = write!(t, " {p:>9}");
        }
        let _ = writeln!(t, " {:>9}", "max");
        for (name, h) in &self.histograms {
            let _ = write!(t, "{name:<34} {:>9}", h.len());
            if h.is_empty() {
                let _ = writeln!(t, "  (no samples)");
                continue;
            }
            for (_, v) in quantiles_us(h) {
                let _ = write!(t, " {v:>9.1}");
            }
            t.push('\n');
        }
        t
    }

    /// ours/floor per percentile for each comparison whose both histograms have samples.
    pub fn ratios(&self) -> Vec<Ratio> {
        COMPARISONS
            .iter()
            .filter_map(|c| {
                let (o, f) = (self.histogram(c.ours)?, self.histogram(c.floor)?);
                let values = quantiles_us(o)
                    .into_iter()
                    .zip(quantiles_us(f))
                    .map(|((p, a), (_, b))| (p, if b > 0.0 { a / b } else { f64::INFINITY }))
                    .collect();
                Some(Ratio {
                    ours: c.ours,
                    floor: c.floor,
                    values,
                    targets: c.targets,
                })
            })
            .collect()
    }

    /// The ratio table with each target met or not.
    pub fn ratio_table(&self) -> String {
        let mut t = String::new();
        for r in self.ratios() {
            let _ = write!(t, "{} / {}:", r.ours, r.floor);
            for (p, v) in &r.values {
                let _ = write!(t, " {p} {v:.2}×");
            }
            t.push('\n');
            for (p, limit, ok) in r.verdicts() {
                let _ = writeln!(
                    t,
                    "  target {p} ≤ {limit}×: {}",
                    if ok { "met" } else { "NOT met" }
                );
            }
        }
        for c in self.caveats() {
            let _ = writeln!(t, "note: {c}");
        }
        t
    }

    /// What the percentiles of ours do not show: states without their command in time
    /// have no sample in the plant's round-trip histograms (a late command is seen only
    /// in a later cycle, so its round trip is not measured).
    pub fn caveats(&self) -> Vec<String> {
        let Some(p) = self.counters.get("plant") else {
            return Vec::new();
        };
        let (Some(&states), Some(&misses)) = (p.get("states"), p.get("deadline_misses")) else {
            return Vec::new();
        };
        if misses == 0 || states == 0 {
            return Vec::new();
        }
        let pct = 100.0 * misses as f64 / states as f64;
        let budget = p
            .get("budget_ns")
            .map_or(String::new(), |b| format!(" {} µs", b / 1000));
        vec![format!(
            "plant: {misses} of {states} states ({pct:.2} %) missed the{budget} budget and have no \
             sample in plant.round_trip*: its percentiles above p{:.2} describe the answered states only",
            100.0 - pct
        )]
    }

    /// One line per sequence-accounting check.
    pub fn accounting_table(&self) -> String {
        self.accounting
            .iter()
            .map(|(check, ok)| format!("{} {check}\n", if *ok { "ok    " } else { "FAILED" }))
            .collect()
    }

    pub fn summary(&self) -> Value {
        let mut hists = Map::new();
        for (name, h) in &self.histograms {
            let mut e = Map::new();
            e.insert("unit".into(), json!("us"));
            e.insert("count".into(), json!(h.len()));
            e.insert("hgrm".into(), json!(hgrm_file(name)));
            if !h.is_empty() {
                for (p, v) in quantiles_us(h) {
                    e.insert(p.into(), json!(v));
                }
                e.insert("mean".into(), json!(h.mean() / 1e3));
            }
            hists.insert(name.clone(), Value::Object(e));
        }
        let ratios: Vec<Value> = self
            .ratios()
            .iter()
            .map(|r| {
                let targets: Vec<Value> = r
                    .verdicts()
                    .iter()
                    .map(|(p, limit, ok)| json!({"percentile": p, "max_ratio": limit, "met": ok}))
                    .collect();
                let values: Map<String, Value> = r
                    .values
                    .iter()
                    .map(|(p, v)| (p.to_string(), json!(v)))
                    .collect();
                json!({"ours": r.ours, "floor": r.floor, "ratio": values, "targets": targets})
            })
            .collect();
        let rss: Map<String, Value> = self
            .rss_kib
            .iter()
            .map(|(k, [a, b])| (k.clone(), json!({"start": a, "end": b})))
            .collect();
        json!({
            "config": self.config,
            "interrupted": self.interrupted,
            "histograms": hists,
            "counters": self.counters,
            "accounting": self.accounting,
            "caveats": self.caveats(),
            "ratios": ratios,
            "skipped": self.skipped,
            "rt_setup": self.rt_setup,
            "rss_kib": rss,
            "commands": self.commands,
        })
    }

    /// Write `<name>.hgrm` per histogram, `summary.json`, `table.txt` and `latency.png`
    /// into `dir` (which exists). A plot failure (no font) is reported in the summary, not fatal.
    pub fn write(&mut self, dir: &Path) -> Result<()> {
        for (name, h) in &self.histograms {
            let path = dir.join(hgrm_file(name));
            hgrm::save(&path, h).with_context(|| format!("cannot write {}", path.display()))?;
        }
        let curves: Vec<(&str, &Histogram<u64>)> = PLOTTED
            .iter()
            .filter_map(|&n| Some((n, self.histogram(n)?)))
            .collect();
        if curves.is_empty() {
            self.skipped.insert(
                "plot".into(),
                "none of the plotted histograms has samples".into(),
            );
        } else if let Err(e) = plot::percentile_curves(
            &dir.join("latency.png"),
            "latency by percentile: ours against the floors (iceoryx2 ping-pong, cyclictest)",
            &curves,
        ) {
            self.skipped.insert("plot".into(), format!("{e:#}"));
        }
        let table = format!(
            "{}\n{}{}",
            self.table(),
            self.ratio_table(),
            self.accounting_table()
        );
        std::fs::write(dir.join("table.txt"), table).context("cannot write table.txt")?;
        let json = serde_json::to_string_pretty(&self.summary())?;
        std::fs::write(dir.join("summary.json"), json + "\n")
            .context("cannot write summary.json")?;
        Ok(())
    }
}

/// File name of a histogram's `.hgrm`.
pub fn hgrm_file(name: &str) -> String {
    format!("{name}.hgrm")
}

/// ours/floor at each percentile and max.
#[derive(Debug)]
pub struct Ratio {
    pub ours: &'static str,
    pub floor: &'static str,
    pub values: Vec<(&'static str, f64)>,
    pub targets: &'static [(&'static str, f64)],
}

impl Ratio {
    /// (percentile, limit, met) for each target.
    pub fn verdicts(&self) -> Vec<(&'static str, f64, bool)> {
        self.targets
            .iter()
            .filter_map(|&(p, limit)| {
                let v = self.values.iter().find(|(q, _)| *q == p)?.1;
                Some((p, limit, v <= limit))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latency::floor::histogram;

    fn filled(scale: u64) -> Histogram<u64> {
        let mut h = histogram();
        for v in 1..=1000 {
            h.record(v * scale).unwrap();
        }
        h
    }

    #[test]
    fn ratios_and_targets() {
        let mut r = Report::default();
        r.histograms.push(("floor.round_trip".into(), filled(1000)));
        r.histograms
            .push(("plant.round_trip_excl_compute".into(), filled(1200)));
        r.histograms
            .push(("cyclictest.latency".into(), filled(1000)));
        r.histograms
            .push(("controller.wake_lateness".into(), filled(2000)));
        let ratios = r.ratios();
        assert_eq!(ratios.len(), 2, "plant.wake_lateness is absent");
        for (p, v) in &ratios[0].values {
            assert!((v - 1.2).abs() < 0.01, "{p} {v}");
        }
        assert!(ratios[0].verdicts().iter().all(|v| v.2));
        assert_eq!(ratios[1].verdicts(), vec![("p99", 1.5, false)]);
        let table = r.ratio_table();
        assert!(table.contains("target p99 ≤ 1.5×: NOT met"), "{table}");
    }

    #[test]
    fn deadline_misses_are_a_caveat_of_the_round_trip() {
        let mut r = Report::default();
        assert!(r.caveats().is_empty());
        let plant = [
            ("states", 1000),
            ("deadline_misses", 10),
            ("budget_ns", 500_000),
        ];
        r.counters.insert(
            "plant".into(),
            plant.iter().map(|&(k, v)| (k.to_string(), v)).collect(),
        );
        let c = r.caveats();
        assert_eq!(c.len(), 1);
        assert!(
            c[0].contains("10 of 1000 states (1.00 %) missed the 500 µs budget"),
            "{}",
            c[0]
        );
        assert!(c[0].contains("above p99.00"), "{}", c[0]);
        assert!(r.ratio_table().contains("note: plant: 10 of 1000"));
        assert_eq!(r.summary()["caveats"][0], c[0]);
    }

    #[test]
    fn table_and_summary_list_every_histogram() {
        let mut r = Report::default();
        r.histograms.push(("floor.round_trip".into(), filled(1000)));
        r.histograms
            .push(("cyclictest.latency".into(), histogram()));
        let t = r.table();
        assert!(t.lines().nth(1).unwrap().starts_with("floor.round_trip"));
        assert!(t.contains("(no samples)"));
        let s = r.summary();
        assert_eq!(s["histograms"]["floor.round_trip"]["count"], 1000);
        let p50 = s["histograms"]["floor.round_trip"]["p50"].as_f64().unwrap();
        assert!((p50 - 500.0).abs() < 1.0, "{p50}");
        assert_eq!(s["histograms"]["cyclictest.latency"]["count"], 0);
        assert!(s["histograms"]["cyclictest.latency"].get("p50").is_none());
    }
}
