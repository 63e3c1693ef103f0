//! The per-cycle state log of `--log`: rows kept in memory preallocated (no I/O in the
//! loop) and written as CSV at exit, floats in shortest round-trip form so two runs compare
//! bit for bit with `cmp`.

use std::io::Write;

/// Rows of `cols` numbers, at most `max_rows` of them.
pub struct StateLog {
    header: String,
    cols: usize,
    data: Vec<f64>,
    dropped: u64,
}

impl StateLog {
    /// `names` are the column names; storage for `max_rows` rows is allocated now.
    pub fn new(names: &[String], max_rows: usize) -> StateLog {
        StateLog {
            header: names.join(","),
            cols: names.len(),
            data: Vec::with_capacity(names.len() * max_rows),
            dropped: 0,
        }
    }

    /// Appends one row (`row.len()` must be the column count); a full log counts the row
    /// as dropped instead of growing.
    #[inline]
    pub fn push(&mut self, row: impl Iterator<Item = f64>) {
        if self.data.len() + self.cols > self.data.capacity() {
            self.dropped += 1;
            return;
        }
        let before = self.data.len();
        self.data.extend(row.take(self.cols));
        self.data.resize(before + self.cols, f64::NAN);
    }

    /// Rows that did not fit.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(out, "{}", self.header)?;
        for row in self.data.chunks(self.cols.max(1)) {
            for (i, x) in row.iter().enumerate() {
                if i > 0 {
                    out.write_all(b",")?;
                }
                write!(out, "{x:?}")?;
            }
            out.write_all(b"\n")?;
        }
        out.flush()
    }
}
