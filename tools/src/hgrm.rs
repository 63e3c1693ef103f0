//! HdrHistogram percentile-distribution text (`.hgrm`), the table HdrHistogram's
//! `outputPercentileDistribution` prints and its online plotter reads:
//! `Value Percentile TotalCount 1/(1-Percentile)` rows (5 ticks per half distance) and a
//! `#[Mean ...]`, `#[Max ...]`, `#[Buckets ...]` footer.
//!
//! Self-contained (std + hdrhistogram) so integration tests can include it by path.

// `wbc latency` writes with this file and its tests include it by path to parse: each
// side leaves the other's half unused.
#![allow(dead_code)]

use hdrhistogram::Histogram;
use std::io::{self, Write};
use std::path::Path;

/// Histograms hold nanoseconds; `.hgrm` files are written in microseconds.
pub const NS_PER_US: f64 = 1000.0;

/// Write `h`'s percentile distribution with values divided by `scale`.
pub fn write_distribution(out: &mut impl Write, h: &Histogram<u64>, scale: f64) -> io::Result<()> {
    let d = usize::from(h.sigfig());
    writeln!(
        out,
        "{:>12} {:>14} {:>10} {:>14}\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    )?;
    let mut total = 0u64;
    if !h.is_empty() {
        for v in h.iter_quantiles(5) {
            total += v.count_since_last_iteration();
            let value = v.value_iterated_to() as f64 / scale;
            let q = v.quantile_iterated_to();
            if q < 1.0 {
                writeln!(
                    out,
                    "{value:12.d$} {q:2.12} {total:10} {:14.2}",
                    1.0 / (1.0 - q)
                )?;
            } else {
                writeln!(out, "{value:12.d$} {q:2.12} {total:10}")?;
            }
        }
    }
    let (mean, sd, max) = if h.is_empty() {
        (0.0, 0.0, 0.0)
    } else {
        (h.mean() / scale, h.stdev() / scale, h.max() as f64 / scale)
    };
    writeln!(
        out,
        "#[Mean    = {mean:12.d$}, StdDeviation   = {sd:12.d$}]"
    )?;
    writeln!(
        out,
        "#[Max     = {max:12.d$}, Total count    = {:12}]",
        h.len()
    )?;
    writeln!(
        out,
        "#[Buckets = {:12}, SubBuckets     = {:12}]",
        h.buckets(),
        sub_buckets(h.sigfig())
    )
}

/// Sub-buckets per bucket of a histogram with `sigfig` significant digits (2048 for 3).
fn sub_buckets(sigfig: u8) -> u64 {
    let largest = 2.0 * 10f64.powi(i32::from(sigfig));
    1u64 << (largest.log2().ceil() as u32)
}

/// Write a histogram of nanoseconds to `path` as a `.hgrm` file in microseconds.
pub fn save(path: &Path, h: &Histogram<u64>) -> io::Result<()> {
    let mut out = io::BufWriter::new(std::fs::File::create(path)?);
    write_distribution(&mut out, h, NS_PER_US)?;
    out.flush()
}

/// A parsed `.hgrm` file.
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution {
    pub rows: Vec<Row>,
    pub mean: f64,
    pub std_deviation: f64,
    pub max: f64,
    pub total_count: u64,
    pub buckets: u64,
    pub sub_buckets: u64,
}

/// One row of the table: the value at or below which `quantile` of the samples lie.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub value: f64,
    pub quantile: f64,
    pub total_count: u64,
}

/// What is wrong with a `.hgrm` text, and on which line (1-based; 0: the whole file).
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    pub line: usize,
    pub message: String,
}

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

impl std::error::Error for ParseError {}

/// Parse a `.hgrm` text and check it is consistent: quantiles and counts never decrease,
/// the 1/(1-p) column matches the percentile, the last row holds the total count and the max.
pub fn parse(text: &str) -> Result<Distribution, ParseError> {
    let err = |line: usize, message: String| ParseError { line, message };
    let mut rows = Vec::new();
    let mut footer: Vec<(String, f64)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with("Value") {
            continue;
        }
        if let Some(inner) = line.strip_prefix("#[").and_then(|l| l.strip_suffix(']')) {
            for pair in inner.split(',') {
                let (key, value) = pair
                    .split_once('=')
                    .ok_or_else(|| err(n, format!("footer entry without '=': {pair:?}")))?;
                let value: f64 = value.trim().parse().map_err(|_| {
                    err(
                        n,
                        format!("footer value {:?} is not a number", value.trim()),
                    )
                })?;
                footer.push((key.trim().to_string(), value));
            }
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        if !(3..=4).contains(&fields.len()) {
            return Err(err(
                n,
                format!("expected 3 or 4 columns, found {}", fields.len()),
            ));
        }
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| err(n, format!("{s:?} is not a number")))
        };
        let row = Row {
            value: num(fields[0])?,
            quantile: num(fields[1])?,
            total_count: fields[2]
                .parse()
                .map_err(|_| err(n, format!("{:?} is not a count", fields[2])))?,
        };
        if !(0.0..=1.0).contains(&row.quantile) {
            return Err(err(
                n,
                format!("percentile {} outside [0, 1]", row.quantile),
            ));
        }
        if let Some(inv) = fields.get(3) {
            let inv = num(inv)?;
            let expected = 1.0 / (1.0 - row.quantile);
            if (inv - expected).abs() > 0.01 + 1e-6 * expected {
                return Err(err(
                    n,
                    format!("1/(1-Percentile) is {inv}, expected {expected:.2}"),
                ));
            }
        }
        if let Some(prev) = rows.last() {
            let prev: &Row = prev;
            if row.quantile < prev.quantile
                || row.total_count < prev.total_count
                || row.value < prev.value
            {
                return Err(err(n, "row decreases from the one before".into()));
            }
        }
        rows.push(row);
    }
    let get = |key: &str| {
        footer
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| *v)
            .ok_or_else(|| err(0, format!("footer has no '{key}'")))
    };
    let d = Distribution {
        mean: get("Mean")?,
        std_deviation: get("StdDeviation")?,
        max: get("Max")?,
        total_count: get("Total count")? as u64,
        buckets: get("Buckets")? as u64,
        sub_buckets: get("SubBuckets")? as u64,
        rows,
    };
    if let Some(last) = d.rows.last() {
        if last.total_count != d.total_count {
            return Err(err(
                0,
                format!(
                    "last row counts {} samples, the footer {}",
                    last.total_count, d.total_count
                ),
            ));
        }
        if last.quantile != 1.0 {
            return Err(err(
                0,
                format!("last row is at percentile {}, not 1", last.quantile),
            ));
        }
    } else if d.total_count != 0 {
        return Err(err(0, format!("no rows but {} samples", d.total_count)));
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(h: &Histogram<u64>) -> String {
        let mut buf = Vec::new();
        write_distribution(&mut buf, h, NS_PER_US).unwrap();
        String::from_utf8(buf).unwrap()
    }

    #[test]
    fn round_trip() {
        let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).unwrap();
        for i in 1..=10_000u64 {
            h.record(i * 1000).unwrap(); // 1 µs .. 10 ms
        }
        let t = text(&h);
        assert!(t.starts_with("       Value     Percentile TotalCount 1/(1-Percentile)\n\n"));
        let d = parse(&t).unwrap();
        assert_eq!(d.total_count, 10_000);
        assert_eq!(d.sub_buckets, 2048);
        assert_eq!(d.buckets, u64::from(h.buckets()));
        assert!((d.mean - h.mean() / 1e3).abs() < 1e-3);
        assert!((d.max - h.max() as f64 / 1e3).abs() < 1e-3);
        assert!((d.rows[0].value - 1.0).abs() < 1e-9 && d.rows[0].quantile == 0.0);
        let p50 = d.rows.iter().find(|r| r.quantile >= 0.5).unwrap();
        assert!((p50.value - 5000.0).abs() < 5.0, "{p50:?}");
        // 5 ticks per half distance: 5 rows in [0, 0.5), 5 more in each halving after.
        assert_eq!(d.rows.iter().filter(|r| r.quantile < 0.5).count(), 5);
        assert_eq!(
            d.rows
                .iter()
                .filter(|r| (0.5..0.75).contains(&r.quantile))
                .count(),
            5
        );
        assert_eq!(d.rows.last().unwrap().value, d.max);
    }

    #[test]
    fn empty_histogram() {
        let h = Histogram::<u64>::new(3).unwrap();
        let d = parse(&text(&h)).unwrap();
        assert!(d.rows.is_empty());
        assert_eq!((d.total_count, d.max), (0, 0.0));
    }

    #[test]
    fn inconsistent_files_are_refused() {
        let mut h = Histogram::<u64>::new(3).unwrap();
        for v in [1000, 2000, 3000] {
            h.record(v).unwrap();
        }
        let good = text(&h);
        assert!(parse(&good).is_ok());
        let wrong_total = good.replace(
            "Total count    =            3",
            "Total count    =            4",
        );
        assert!(parse(&wrong_total)
            .unwrap_err()
            .message
            .contains("footer 4"));
        let no_footer: String = good
            .lines()
            .filter(|l| !l.starts_with("#[Max"))
            .collect::<Vec<_>>()
            .join("\n");
        assert!(parse(&no_footer).unwrap_err().message.contains("'Max'"));
        let bad_row = good.replacen("0.000000000000", "x", 1);
        assert_eq!(parse(&bad_row).unwrap_err().line, 3);
    }
}
