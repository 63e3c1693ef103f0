//! CLOCK_MONOTONIC: the time base of every stamp on the wire, and absolute sleeps on it.

/// Nanoseconds on CLOCK_MONOTONIC (shared by all processes of the machine).
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec to write; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reads `deadline_ns` (clock_nanosleep TIMER_ABSTIME), so
/// lateness never accumulates from cycle to cycle. Returns early only when a signal
/// arrives (the caller re-checks its stop flag).
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// Absolute-time pacing of a periodic loop that skips, and counts, the periods it could not
/// keep (ros2_control's overrun policy): it never runs missed cycles back to back.
#[derive(Debug, Clone)]
pub struct Pacer {
    period_ns: u64,
    next_ns: u64,
    skipped: u64,
}

/// What one [`Pacer::wait`] saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The release time t_k of this cycle.
    pub release_ns: u64,
    /// When the thread actually woke.
    pub woke_ns: u64,
    /// Periods skipped before this one (0 when on time).
    pub skipped: u64,
}

impl Pacer {
    /// The first release is one period from now.
    pub fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            next_ns: now_ns() + period_ns,
            skipped: 0,
        }
    }

    /// Sleeps until the next release; if the thread wakes a period or more late, the
    /// releases it overran are skipped and the next one is the latest release not after
    /// the wake-up.
    pub fn wait(&mut self) -> Tick {
        sleep_until_ns(self.next_ns);
        let mut woke = now_ns();
        while woke < self.next_ns {
            // Interrupted by a signal before the release: sleep the rest.
            sleep_until_ns(self.next_ns);
            woke = now_ns();
        }
        let behind = (woke - self.next_ns) / self.period_ns;
        let release = self.next_ns + behind * self.period_ns;
        self.skipped += behind;
        self.next_ns = release + self.period_ns;
        Tick {
            release_ns: release,
            woke_ns: woke,
            skipped: behind,
        }
    }

    /// Total periods skipped since the start.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_and_absolute_sleep_does_not_return_early() {
        let t0 = now_ns();
        sleep_until_ns(t0 + 2_000_000);
        assert!(now_ns() >= t0 + 2_000_000);
    }

    #[test]
    fn pacer_releases_are_on_the_period_grid() {
        let mut p = Pacer::new(1_000_000);
        let first = p.wait();
        for _ in 0..5 {
            let t = p.wait();
            assert_eq!((t.release_ns - first.release_ns) % 1_000_000, 0);
            assert!(t.woke_ns >= t.release_ns);
        }
    }

    #[test]
    fn pacer_skips_overrun_periods() {
        let mut p = Pacer::new(1_000_000);
        let first = p.wait();
        sleep_until_ns(first.release_ns + 3_500_000);
        let t = p.wait();
        // Woke at least 2.5 periods after the second release: at least 2 skipped.
        assert!(t.skipped >= 2, "{t:?}");
        // The total counts the first wait's skips too (a host freeze can make it late).
        assert_eq!(p.skipped(), first.skipped + t.skipped);
        // The release is the latest grid point not after the wake-up.
        assert!(t.woke_ns - t.release_ns < 1_000_000);
        assert_eq!((t.release_ns - first.release_ns) % 1_000_000, 0);
    }
}
