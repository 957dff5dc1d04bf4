//! How long one operator command governs the arm: the tick's `dt`. The gap since the
//! previous command — but not across a pause in the commands (homing, a station
//! waiting, a network hiccup): the input was not applied during it, and counting the
//! pause would weigh the first push after it as several.

use std::time::Instant;

/// A gap longer than this is a pause, not a period (s).
const PAUSE_S: f64 = 0.1;

/// A station's usual period before any has been seen (s): 100 Hz.
const FIRST_PERIOD_S: f64 = 0.01;

/// A gap counts at most this many usual periods.
const MAX_PERIODS: f64 = 2.0;

/// Weight of the newest gap in the usual period's running mean.
const SMOOTHING: f64 = 0.2;

/// The shortest dt a tick gets (s): two commands at once are still two inputs.
const MIN_DT_S: f64 = 0.001;

/// The operator commands' arrival times, reduced to a dt per command.
#[derive(Clone, Copy, Debug)]
pub struct CommandPeriod {
    last: Option<Instant>,
    /// Running mean of the gaps that were not pauses (s).
    usual: f64,
}

impl Default for CommandPeriod {
    fn default() -> Self {
        CommandPeriod {
            last: None,
            usual: FIRST_PERIOD_S,
        }
    }
}

impl CommandPeriod {
    /// The dt of a command arriving at `now`: the gap since the previous one, at most
    /// twice the usual period; after a pause (or for the first command), the usual
    /// period.
    pub fn next(&mut self, now: Instant) -> f64 {
        let gap = self
            .last
            .map(|t| now.saturating_duration_since(t).as_secs_f64());
        self.last = Some(now);
        match gap {
            Some(gap) if gap <= PAUSE_S => {
                let dt = gap.min(MAX_PERIODS * self.usual).max(MIN_DT_S);
                self.usual += (gap - self.usual) * SMOOTHING;
                dt
            }
            _ => self.usual,
        }
    }

    /// Forgets the previous command (a new commander, a failover): the next one is a
    /// first. The usual period is kept.
    pub fn restart(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn at(start: Instant, s: f64) -> Instant {
        start + Duration::from_secs_f64(s)
    }

    #[test]
    fn a_steady_station_gets_its_own_period() {
        let t0 = Instant::now();
        let mut p = CommandPeriod::default();
        assert_eq!(p.next(t0), FIRST_PERIOD_S);
        for k in 1..50 {
            let dt = p.next(at(t0, k as f64 * 0.01));
            assert!((dt - 0.01).abs() < 1e-9, "{dt}");
        }
    }

    /// The station stopped sending for half a second (the arm homing): the first
    /// command after it counts one period, not the clamp of 0.1 s it used to (ten
    /// pushes' worth of evidence for one 10 ms push).
    #[test]
    fn the_first_command_after_a_pause_counts_one_period() {
        let t0 = Instant::now();
        let mut p = CommandPeriod::default();
        for k in 0..20 {
            p.next(at(t0, k as f64 * 0.01));
        }
        let after_pause = p.next(at(t0, 0.19 + 0.5));
        assert!((after_pause - 0.01).abs() < 1e-6, "{after_pause}");
        // A few lost commands count at most two periods.
        let after_gap = p.next(at(t0, 0.69 + 0.06));
        assert!((after_gap - 0.02).abs() < 1e-6, "{after_gap}");
    }

    #[test]
    fn a_slower_station_is_learnt_within_a_few_commands() {
        let t0 = Instant::now();
        let mut p = CommandPeriod::default();
        let dts: Vec<f64> = (0..12).map(|k| p.next(at(t0, k as f64 * 0.04))).collect();
        assert!((dts[11] - 0.04).abs() < 1e-3, "{dts:?}");
        // Never more than the gap itself.
        assert!(dts.iter().all(|dt| *dt <= 0.04 + 1e-9), "{dts:?}");
    }

    #[test]
    fn a_restart_makes_the_next_command_a_first() {
        let t0 = Instant::now();
        let mut p = CommandPeriod::default();
        for k in 0..20 {
            p.next(at(t0, k as f64 * 0.02));
        }
        p.restart();
        let first = p.next(at(t0, 0.4 + 0.03));
        assert!((first - p.usual).abs() < 1e-12 && first < 0.025, "{first}");
    }
}
