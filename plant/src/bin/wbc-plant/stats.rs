//! What the plant measures beyond the driver's counters (allocation-free in the loop), its
//! summary lines and its `--stats-out` dump.

use controller::rt::stats::{write_dump, Dump, Hist};
use std::path::Path;
use wbc_driver::clock::Tick;
use wbc_driver::Counters;

/// The plant's own counts and the histograms of a run.
pub struct Stats {
    /// Normal commands with at least one torque beyond its joint's effort limit (applied
    /// saturated to it).
    pub saturated_commands: u64,
    /// Cycles whose physics step failed with the commanded torque (the plant unchanged)
    /// and that were stepped with safe damping instead.
    pub failed_steps: u64,
    period_ns: u64,
    last_woke_ns: Option<u64>,
    pub wake_lateness: Hist,
    /// Wake-up to wake-up.
    pub cycle_period: Hist,
    /// |cycle_period − period|.
    pub period_jitter: Hist,
    pub round_trip: Hist,
    /// Round trip minus the controller's compute (its `stamp_ns − state_received_ns`).
    pub round_trip_excl_compute: Hist,
    pub physics_step: Hist,
}

impl Stats {
    pub fn new(period_ns: u64) -> Self {
        Stats {
            saturated_commands: 0,
            failed_steps: 0,
            period_ns,
            last_woke_ns: None,
            wake_lateness: Hist::new("wake_lateness"),
            cycle_period: Hist::new("cycle_period"),
            period_jitter: Hist::new("period_jitter"),
            round_trip: Hist::new("round_trip"),
            round_trip_excl_compute: Hist::new("round_trip_excl_compute"),
            physics_step: Hist::new("physics_step"),
        }
    }

    /// A realtime wake-up.
    pub fn wake(&mut self, tick: &Tick) {
        self.wake_lateness.record(tick.woke_ns - tick.release_ns);
        if let Some(previous) = self.last_woke_ns {
            let interval = tick.woke_ns - previous;
            self.cycle_period.record(interval);
            self.period_jitter.record(interval.abs_diff(self.period_ns));
        }
        self.last_woke_ns = Some(tick.woke_ns);
    }

    /// A command that answered its state in time, `rtt_ns` after the state's stamp, of
    /// which the controller computed `compute_ns`.
    pub fn answer(&mut self, rtt_ns: u64, compute_ns: u64) {
        self.round_trip.record(rtt_ns);
        self.round_trip_excl_compute
            .record(rtt_ns.saturating_sub(compute_ns));
    }

    /// The summary line (tests read its `key=value`s) and one line per histogram.
    pub fn report(
        &self,
        n: &Counters,
        hard_limit_events: u64,
        wake_deadline_misses: u64,
    ) -> Vec<String> {
        let mut lines = vec![format!(
            "summary cycles={} states={} answered={} misses={} late_commands={} lost_commands={} skipped_periods={} invalid_commands={} saturated_commands={} failed_steps={} stale_commands={} duplicated_commands={} foreign_commands={} resends={} controllers={} hard_limit_events={hard_limit_events} wake_deadline_misses={wake_deadline_misses} schedule_error_ns={}",
            n.cycles,
            n.states,
            n.answered,
            n.misses,
            n.late_commands,
            n.lost_commands(),
            n.skipped_periods,
            n.invalid_commands,
            self.saturated_commands,
            self.failed_steps,
            n.stale_commands,
            n.duplicated_commands,
            n.foreign_commands,
            n.resends,
            n.controllers,
            n.schedule.error_ns(),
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
        n: &Counters,
        path: &Path,
        rt_setup: &[String],
        hard_limit_events: u64,
        wake_deadline_misses: u64,
    ) -> std::io::Result<()> {
        let s = &n.schedule;
        let counters = [
            ("cycles", n.cycles),
            ("budget_ns", n.budget_ns),
            ("states", n.states),
            ("answered", n.answered),
            ("deadline_misses", n.misses),
            ("no_controller", n.no_controller),
            ("unanswered_at_stop", n.unanswered_at_stop),
            ("late_commands", n.late_commands),
            ("lost_commands", n.lost_commands()),
            ("duplicated_commands", n.duplicated_commands),
            ("overtaken_commands", n.overtaken_commands),
            ("stale_commands", n.stale_commands),
            ("invalid_commands", n.invalid_commands),
            ("saturated_commands", self.saturated_commands),
            ("failed_steps", self.failed_steps),
            ("foreign_commands", n.foreign_commands),
            ("skipped_periods", n.skipped_periods),
            ("resends", n.resends),
            ("controllers", n.controllers),
            ("hard_limit_events", hard_limit_events),
            ("wake_deadline_misses", wake_deadline_misses),
            ("schedule_error_ns", s.error_ns()),
            ("lateness_windows", s.windows()),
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

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn wake_ups_and_answers_are_recorded() {
        let mut s = Stats::new(MS);
        let mut release = 5 * MS;
        for k in 0..10 {
            // One overrun of 3 periods before the 6th wake-up.
            if k == 5 {
                release += 3 * MS;
            }
            s.wake(&Tick {
                release_ns: release,
                woke_ns: release + 10_000,
                skipped: 0,
            });
            release += MS;
        }
        assert_eq!(s.wake_lateness.len(), 10);
        assert_eq!(s.cycle_period.len(), 9);
        // The overrun shows as one 4-period interval: 3 periods of jitter.
        assert!(s.period_jitter.quantile(1.0).abs_diff(3 * MS) < 10_000);
        s.answer(50_000, 20_000);
        assert_eq!(s.round_trip_excl_compute.quantile(0.5) / 1000, 30);
    }
}
