//! Sequence accounting of a recorded stream: gaps, duplicates and restarts in `seq`.

use serde::{Deserialize, Serialize};

/// Sequence accounting of one stream: every sample should carry the previous `seq` + 1.
/// A driver publishes every cycle, so a state gap is a loss in the recorder's queue. A
/// command (or diagnostics) gap is a cycle with no command seen: lost as well, or, in
/// realtime, never sent (a controller that fell behind answers only the newest state).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SeqReport {
    /// Rows written (one per distinct cycle).
    pub rows: u64,
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
    /// Number of gaps, and samples missing in them.
    pub gaps: u64,
    pub missing: u64,
    /// The missing seq ranges, inclusive (the first [`MAX_LISTED_GAPS`]).
    pub gap_ranges: Vec<[u64; 2]>,
    /// Samples repeating the previous seq (a lockstep driver re-sends its state while no
    /// controller answers, and the controller answers it again); not written.
    pub duplicates: u64,
    /// Times seq went backwards or the driver's session changed (a restarted driver).
    pub restarts: u64,
}

/// Gap ranges kept in [`SeqReport::gap_ranges`]; later gaps are only counted.
pub const MAX_LISTED_GAPS: usize = 100;

impl SeqReport {
    /// Accounts one sample; true when it is a new cycle to write (not a duplicate).
    /// `new_session`: the driver's session changed since the previous sample.
    pub fn observe(&mut self, seq: u64, new_session: bool) -> bool {
        match self.last_seq {
            None => self.first_seq = Some(seq),
            Some(last) if new_session || seq < last => self.restarts += 1,
            Some(last) if seq == last => {
                self.duplicates += 1;
                return false;
            }
            Some(last) if seq > last + 1 => {
                self.gaps += 1;
                self.missing += seq - last - 1;
                if self.gap_ranges.len() < MAX_LISTED_GAPS {
                    self.gap_ranges.push([last + 1, seq - 1]);
                }
            }
            Some(_) => {}
        }
        self.last_seq = Some(seq);
        self.rows += 1;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consecutive_seqs_have_no_gap() {
        let mut r = SeqReport::default();
        assert!((5..10).all(|k| r.observe(k, false)));
        assert_eq!((r.rows, r.gaps, r.missing, r.duplicates), (5, 0, 0, 0));
        assert_eq!((r.first_seq, r.last_seq), (Some(5), Some(9)));
    }

    #[test]
    fn gaps_are_counted_with_their_ranges() {
        let mut r = SeqReport::default();
        for k in [0, 1, 4, 5, 9] {
            assert!(r.observe(k, false));
        }
        assert_eq!((r.gaps, r.missing), (2, 5));
        assert_eq!(r.gap_ranges, vec![[2, 3], [6, 8]]);
    }

    #[test]
    fn duplicates_are_not_written_and_restarts_are_not_gaps() {
        let mut r = SeqReport::default();
        assert!(r.observe(0, false));
        assert!(!r.observe(0, false));
        assert!(r.observe(1, false));
        // seq back to 0: a restarted driver.
        assert!(r.observe(0, false));
        // A new session jumping forward is a restart too, not a gap.
        assert!(r.observe(100, true));
        assert_eq!((r.rows, r.duplicates, r.restarts, r.gaps), (4, 1, 2, 0));
    }

    #[test]
    fn gap_list_is_bounded() {
        let mut r = SeqReport::default();
        for k in 0..(3 * MAX_LISTED_GAPS as u64) {
            r.observe(2 * k, false);
        }
        assert_eq!(r.gaps, 3 * MAX_LISTED_GAPS as u64 - 1);
        assert_eq!(r.gap_ranges.len(), MAX_LISTED_GAPS);
    }
}
