//! How late a realtime run's ticks started: what `summary.json` reports as
//! `late_ticks` and `max_lag_ms`. Pure bookkeeping over durations; the
//! simulator's realtime loop measures them.

use serde::{Deserialize, Serialize};
use std::time::Duration;

/// The schedule a realtime simulator keeps and how far behind it fell.
///
/// Tick k of an incarnation is due at `start + k / tick_hz`, `start` being
/// when its team had joined and made its first decisions (a bounded wait,
/// [`crate::team_wait`]; a resumed incarnation starts at once). The schedule
/// does not slip: a tick that starts late does not move the next one, so a
/// loop that cannot keep up falls further behind every tick and each of its
/// ticks counts. A tick is late when it starts more than
/// [`Lateness::tolerance`] after it was due: a tenth of a period, at most
/// 1 ms. The cap keeps a 20 Hz tick (50 ms) that starts 1 ms late, an
/// unnoticeable 2 % of its period, from hiding a real stall; the floor of a
/// tenth of a period leaves room for the timer's wake-up and the scheduler's
/// jitter at the rates agents run at (200 Hz: 0.5 ms of room; 3 agents at
/// 200 Hz on the shared 2-core machine: 5 of 1000 ticks beyond it), while at
/// a rate the loop cannot hold at all (thousands of hertz) almost every tick
/// is still late.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Lateness {
    /// Ticks that started more than the tolerance after they were due.
    pub late_ticks: u64,
    /// The most any tick started after it was due, milliseconds (whether
    /// or not it was beyond the tolerance).
    pub max_lag_ms: f64,
}

impl Lateness {
    /// How late a tick of `period` may start and still be on time.
    pub fn tolerance(period: Duration) -> Duration {
        (period / 10).min(Duration::from_millis(1))
    }

    /// Counts one tick of `period` that started `lag` after it was due;
    /// returns whether it was late.
    pub fn tick_started(&mut self, period: Duration, lag: Duration) -> bool {
        let late = lag > Self::tolerance(period);
        self.late_ticks += u64::from(late);
        self.max_lag_ms = self.max_lag_ms.max(lag.as_secs_f64() * 1e3);
        late
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HZ20: Duration = Duration::from_millis(50);

    #[test]
    fn the_tolerance_is_a_tenth_of_a_period_at_most_one_millisecond() {
        assert_eq!(Lateness::tolerance(HZ20), Duration::from_millis(1));
        assert_eq!(
            Lateness::tolerance(Duration::from_millis(5)),
            Duration::from_micros(500)
        );
        assert_eq!(
            Lateness::tolerance(Duration::from_micros(200)),
            Duration::from_micros(20)
        );
    }

    #[test]
    fn a_tick_within_the_tolerance_is_on_time_and_still_sets_the_lag() {
        let mut l = Lateness::default();
        assert!(!l.tick_started(HZ20, Duration::ZERO));
        assert!(!l.tick_started(HZ20, Duration::from_micros(1000)));
        assert_eq!(l.late_ticks, 0);
        assert!((l.max_lag_ms - 1.0).abs() < 1e-9, "{}", l.max_lag_ms);
    }

    #[test]
    fn ticks_beyond_the_tolerance_are_counted_and_the_worst_lag_kept() {
        let mut l = Lateness::default();
        let late: Vec<bool> = [1001, 30_000, 0, 7_000]
            .map(|us| l.tick_started(HZ20, Duration::from_micros(us)))
            .into();
        assert_eq!(late, [true, true, false, true]);
        assert_eq!(l.late_ticks, 3);
        assert!((l.max_lag_ms - 30.0).abs() < 1e-9, "{}", l.max_lag_ms);
    }
}
