//! What the plant counts and measures during a run (allocation-free in the loop), its
//! summary lines and its `--stats-out` dump.

use controller::rt::stats::{write_dump, Dump, Hist};
use std::path::Path;

/// Wake-up lateness is averaged over windows of this length (ns) to show drift.
const DRIFT_WINDOW_NS: u64 = 10_000_000_000;

/// Everything counted during a run.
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
    /// Normal commands with at least one torque beyond its joint's effort limit (applied
    /// saturated to it).
    pub saturated_commands: u64,
    /// Cycles whose physics step failed with the commanded torque (the plant unchanged)
    /// and that were stepped with safe damping instead.
    pub failed_steps: u64,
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
    pub controllers: u64,
    /// Seq of the last state answered in time.
    pub last_answered: Option<u64>,
    pub wake_lateness: Hist,
    /// Wake-up to wake-up.
    pub cycle_period: Hist,
    /// |cycle_period − period|.
    pub period_jitter: Hist,
    pub round_trip: Hist,
    /// Round trip minus the controller's compute (its `stamp_ns − state_received_ns`).
    pub round_trip_excl_compute: Hist,
    pub physics_step: Hist,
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
            saturated_commands: 0,
            failed_steps: 0,
            stale_commands: 0,
            late_commands: 0,
            duplicated_commands: 0,
            overtaken_commands: 0,
            foreign_commands: 0,
            resends: 0,
            controllers: 0,
            last_answered: None,
            wake_lateness: Hist::new("wake_lateness"),
            cycle_period: Hist::new("cycle_period"),
            period_jitter: Hist::new("period_jitter"),
            round_trip: Hist::new("round_trip"),
            round_trip_excl_compute: Hist::new("round_trip_excl_compute"),
            physics_step: Hist::new("physics_step"),
            schedule: Schedule::new(period_ns),
            budget_ns,
        }
    }

    /// A realtime wake-up for release `release_ns` at `woke_ns` after `skipped` overrun
    /// periods.
    pub fn wake(&mut self, release_ns: u64, woke_ns: u64, skipped: u64) {
        let lateness = woke_ns - release_ns;
        self.wake_lateness.record(lateness);
        self.skipped_periods += skipped;
        if let Some(previous) = self.schedule.last_woke_ns {
            let interval = woke_ns - previous;
            self.cycle_period.record(interval);
            self.period_jitter
                .record(interval.abs_diff(self.schedule.period_ns));
        }
        self.schedule.wake(release_ns, woke_ns, lateness, skipped);
    }

    /// A command that answers state `seq` in time, `rtt_ns` after the state's stamp, of
    /// which the controller computed `compute_ns`.
    pub fn answer(&mut self, seq: u64, rtt_ns: u64, compute_ns: u64) {
        self.answered += 1;
        self.last_answered = Some(seq);
        self.round_trip.record(rtt_ns);
        self.round_trip_excl_compute
            .record(rtt_ns.saturating_sub(compute_ns));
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

    /// The summary line (tests read its `key=value`s) and one line per histogram.
    pub fn report(&self, hard_limit_events: u64, wake_deadline_misses: u64) -> Vec<String> {
        let mut lines = vec![format!(
            "summary cycles={} states={} answered={} misses={} late_commands={} lost_commands={} skipped_periods={} invalid_commands={} saturated_commands={} failed_steps={} stale_commands={} duplicated_commands={} foreign_commands={} resends={} controllers={} hard_limit_events={hard_limit_events} wake_deadline_misses={wake_deadline_misses} schedule_error_ns={}",
            self.cycles,
            self.states,
            self.answered,
            self.misses,
            self.late_commands,
            self.lost_commands(),
            self.skipped_periods,
            self.invalid_commands,
            self.saturated_commands,
            self.failed_steps,
            self.stale_commands,
            self.duplicated_commands,
            self.foreign_commands,
            self.resends,
            self.controllers,
            self.schedule.error_ns(),
        )];
        lines.extend(self.histograms().iter().map(|h| h.summary()));
        lines
    }

    fn histograms(&self) -> [&Hist; 6] {
        [
            &self.wake_lateness,
            &self.cycle_period,
            &self.period_jitter,
            &self.round_trip,
            &self.round_trip_excl_compute,
            &self.physics_step,
        ]
    }

    /// Writes the real-time setup, counters and histograms as `wbc latency` reads them.
    pub fn dump(
        &self,
        path: &Path,
        rt_setup: &[String],
        hard_limit_events: u64,
        wake_deadline_misses: u64,
    ) -> std::io::Result<()> {
        let s = &self.schedule;
        let counters = [
            ("cycles", self.cycles),
            ("budget_ns", self.budget_ns),
            ("states", self.states),
            ("answered", self.answered),
            ("deadline_misses", self.misses),
            ("no_controller", self.no_controller),
            ("unanswered_at_stop", self.unanswered_at_stop),
            ("late_commands", self.late_commands),
            ("lost_commands", self.lost_commands()),
            ("duplicated_commands", self.duplicated_commands),
            ("overtaken_commands", self.overtaken_commands),
            ("stale_commands", self.stale_commands),
            ("invalid_commands", self.invalid_commands),
            ("saturated_commands", self.saturated_commands),
            ("failed_steps", self.failed_steps),
            ("foreign_commands", self.foreign_commands),
            ("skipped_periods", self.skipped_periods),
            ("resends", self.resends),
            ("controllers", self.controllers),
            ("hard_limit_events", hard_limit_events),
            ("wake_deadline_misses", wake_deadline_misses),
            ("schedule_error_ns", s.error_ns()),
            ("lateness_windows", s.windows),
            ("lateness_first_window_mean_ns", s.first_window().mean()),
            ("lateness_last_window_mean_ns", s.last_complete().mean()),
        ];
        let dump = Dump {
            process: "wbc-plant",
            rt_setup,
            counters: &counters,
            hists: &self.histograms(),
        };
        write_dump(path, &dump)
    }
}

/// Sum and count of wake-up lateness over one window.
#[derive(Debug, Clone, Copy, Default)]
pub struct Window {
    sum_ns: u64,
    n: u64,
}

impl Window {
    fn mean(&self) -> u64 {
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
    last_woke_ns: Option<u64>,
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
            last_woke_ns: None,
            first: Window::default(),
            current: Window::default(),
            last: Window::default(),
            current_index: 0,
            windows: 0,
        }
    }

    fn wake(&mut self, release_ns: u64, woke_ns: u64, lateness_ns: u64, skipped: u64) {
        // Periods skipped before the first release are not between releases.
        if self.first_release_ns.is_some() {
            self.skipped += skipped;
        }
        self.wakes += 1;
        let first = *self.first_release_ns.get_or_insert(release_ns);
        self.last_release_ns = release_ns;
        self.last_woke_ns = Some(woke_ns);
        let index = (release_ns - first) / DRIFT_WINDOW_NS;
        if index != self.current_index {
            if self.current_index == 0 {
                self.first = self.current;
            }
            self.last = self.current;
            self.windows += 1;
            self.current = Window::default();
            self.current_index = index;
        }
        self.current.sum_ns += lateness_ns;
        self.current.n += 1;
    }

    /// The first window (the running one until it is complete).
    fn first_window(&self) -> Window {
        if self.windows == 0 {
            self.current
        } else {
            self.first
        }
    }

    /// The latest complete window (the running one until the first is complete).
    fn last_complete(&self) -> Window {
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
        let mut states = 0;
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
            c.wake(release, release + late, skipped);
            states += 1;
            release += MS;
        }
        assert_eq!(c.skipped_periods, 5);
        assert_eq!(c.schedule.skipped, 3);
        assert_eq!(c.schedule.error_ns(), 0);
        c.schedule.skipped += 1;
        assert_eq!(c.schedule.error_ns(), MS);
        c.schedule.skipped -= 1;
        assert_eq!(c.schedule.windows, 2);
        assert_eq!(c.schedule.first_window().mean(), 10_000);
        assert_eq!(c.schedule.last_complete().mean(), 30_000);
        assert_eq!(c.wake_lateness.len(), states);
        assert_eq!(c.cycle_period.len(), states - 1);
        // The overrun shows as one 4-period interval: 3 periods of jitter.
        assert!(c.period_jitter.quantile(1.0).abs_diff(3 * MS) < 10_000);
    }

    #[test]
    fn commands_are_classified() {
        let mut c = Counters::new(MS, MS / 2);
        c.answer(4, 50_000, 20_000);
        assert_eq!(c.round_trip_excl_compute.quantile(0.5) / 1000, 30);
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
