//! What the driver counts during a run: integers only, updated without allocation.

use crate::clock::Tick;

/// Wake-up lateness is averaged over windows of this length (ns) to show drift.
const DRIFT_WINDOW_NS: u64 = 10_000_000_000;

/// Everything the driver counts; the hardware counts its own (saturation, faults).
#[derive(Debug, Clone)]
pub struct Counters {
    /// Cycles stepped.
    pub cycles: u64,
    /// States published by the loop (one per cycle, plus the last one when a stop came
    /// before its command); the final shutting-down state and lockstep re-sends excluded.
    pub states: u64,
    /// States answered in time by their command (= round-trip samples).
    pub answered: u64,
    /// Realtime states of an accepted controller without their command in time.
    pub misses: u64,
    /// States sent before any controller was accepted (nobody owed an answer).
    pub no_controller: u64,
    /// The last state, when a stop came while waiting for its command (0 or 1).
    pub unanswered_at_stop: u64,
    pub consecutive_misses: u64,
    pub skipped_periods: u64,
    pub invalid_commands: u64,
    /// Commands that answer no current state (late + duplicated + mismatched stamps).
    pub stale_commands: u64,
    /// Commands for a missed state, arriving after its deadline.
    pub late_commands: u64,
    /// Commands for a state already answered.
    pub duplicated_commands: u64,
    /// Commands replaced in the queue by a newer one before they were read.
    pub overtaken_commands: u64,
    pub foreign_commands: u64,
    pub resends: u64,
    /// Controller sessions accepted.
    pub controllers: u64,
    /// Seq of the last state answered in time.
    pub last_answered: Option<u64>,
    pub schedule: Schedule,
    /// Realtime: how long after its state a command may arrive.
    pub budget_ns: u64,
}

impl Counters {
    pub fn new(period_ns: u64, budget_ns: u64) -> Self {
        Counters {
            cycles: 0,
            states: 0,
            answered: 0,
            misses: 0,
            no_controller: 0,
            unanswered_at_stop: 0,
            consecutive_misses: 0,
            skipped_periods: 0,
            invalid_commands: 0,
            stale_commands: 0,
            late_commands: 0,
            duplicated_commands: 0,
            overtaken_commands: 0,
            foreign_commands: 0,
            resends: 0,
            controllers: 0,
            last_answered: None,
            schedule: Schedule::new(period_ns),
            budget_ns,
        }
    }

    /// A realtime wake-up.
    pub fn wake(&mut self, tick: &Tick) {
        self.skipped_periods += tick.skipped;
        self.schedule.wake(tick);
    }

    /// A command that answers state `seq` in time.
    pub fn answer(&mut self, seq: u64) {
        self.answered += 1;
        self.last_answered = Some(seq);
    }

    /// A command of our controller for `seq` while the current state is `current`.
    pub fn stale(&mut self, seq: u64, current: u64) {
        self.stale_commands += 1;
        if self.last_answered.is_some_and(|a| seq <= a) {
            self.duplicated_commands += 1;
        } else if seq < current {
            self.late_commands += 1;
        }
    }

    /// Misses whose command never arrived (or was overtaken before it was read).
    pub fn lost_commands(&self) -> u64 {
        self.misses.saturating_sub(self.late_commands)
    }
}

/// Sum and count of wake-up lateness over one window.
#[derive(Debug, Clone, Copy, Default)]
pub struct Window {
    sum_ns: u64,
    n: u64,
}

impl Window {
    /// Mean lateness, ns (0 for an empty window).
    pub fn mean(&self) -> u64 {
        self.sum_ns.checked_div(self.n).unwrap_or(0)
    }
}

/// The realtime release grid: where the first and the latest release fell, and the mean
/// wake-up lateness of the first and the latest complete 10 s windows (drift shows as a
/// growing mean).
#[derive(Debug, Clone)]
pub struct Schedule {
    period_ns: u64,
    first_release_ns: Option<u64>,
    last_release_ns: u64,
    /// Wake-ups, and periods skipped after the first of them.
    wakes: u64,
    skipped: u64,
    first: Window,
    current: Window,
    last: Window,
    current_index: u64,
    /// Complete windows.
    windows: u64,
}

impl Schedule {
    fn new(period_ns: u64) -> Self {
        Schedule {
            period_ns,
            first_release_ns: None,
            last_release_ns: 0,
            wakes: 0,
            skipped: 0,
            first: Window::default(),
            current: Window::default(),
            last: Window::default(),
            current_index: 0,
            windows: 0,
        }
    }

    fn wake(&mut self, tick: &Tick) {
        // Periods skipped before the first release are not between releases.
        if self.first_release_ns.is_some() {
            self.skipped += tick.skipped;
        }
        self.wakes += 1;
        let first = *self.first_release_ns.get_or_insert(tick.release_ns);
        self.last_release_ns = tick.release_ns;
        let index = (tick.release_ns - first) / DRIFT_WINDOW_NS;
        if index != self.current_index {
            if self.current_index == 0 {
                self.first = self.current;
            }
            self.last = self.current;
            self.windows += 1;
            self.current = Window::default();
            self.current_index = index;
        }
        self.current.sum_ns += tick.woke_ns - tick.release_ns;
        self.current.n += 1;
    }

    /// Complete windows.
    pub fn windows(&self) -> u64 {
        self.windows
    }

    /// The first window (the running one until it is complete).
    pub fn first_window(&self) -> Window {
        if self.windows == 0 {
            self.current
        } else {
            self.first
        }
    }

    /// The latest complete window (the running one until the first is complete).
    pub fn last_complete(&self) -> Window {
        if self.windows == 0 {
            self.current
        } else {
            self.last
        }
    }

    /// |(last − first release) − (releases − 1)·period| where releases = wake-ups +
    /// periods skipped between them: 0 when every release sat on the t₀ + n·period grid
    /// and every period between the first and the last was either run or counted skipped.
    pub fn error_ns(&self) -> u64 {
        let Some(first) = self.first_release_ns else {
            return 0;
        };
        let releases = self.wakes + self.skipped;
        (self.last_release_ns - first).abs_diff(releases.saturating_sub(1) * self.period_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn schedule_grid_and_windows() {
        let mut c = Counters::new(MS, MS / 2);
        // 25 s at 1 kHz, 2 periods skipped before the first release (not part of the
        // grid), one overrun of 3 periods at 12 s, lateness 10 µs then 30 µs.
        let mut release = 5 * MS;
        while release < 5 * MS + 25_000 * MS {
            let skipped = match release {
                r if r == 5 * MS => 2,
                r if r == 5 * MS + 12_000 * MS => 3,
                _ => 0,
            };
            if skipped == 3 {
                release += 3 * MS;
            }
            let late = if release < 10_005 * MS {
                10_000
            } else {
                30_000
            };
            c.wake(&Tick {
                release_ns: release,
                woke_ns: release + late,
                skipped,
            });
            release += MS;
        }
        assert_eq!(c.skipped_periods, 5);
        assert_eq!(c.schedule.skipped, 3);
        assert_eq!(c.schedule.error_ns(), 0);
        c.schedule.skipped += 1;
        assert_eq!(c.schedule.error_ns(), MS);
        c.schedule.skipped -= 1;
        assert_eq!(c.schedule.windows(), 2);
        assert_eq!(c.schedule.first_window().mean(), 10_000);
        assert_eq!(c.schedule.last_complete().mean(), 30_000);
    }

    #[test]
    fn stale_commands_are_classified() {
        let mut c = Counters::new(MS, MS / 2);
        c.answer(4);
        c.misses = 2; // states 5 and 6
        c.stale(5, 7); // late
        c.stale(4, 7); // duplicated
        c.stale(9, 7); // neither: a stamp mismatch
        assert_eq!(
            (c.stale_commands, c.late_commands, c.duplicated_commands),
            (3, 1, 1)
        );
        assert_eq!(c.lost_commands(), 1);
    }
}
