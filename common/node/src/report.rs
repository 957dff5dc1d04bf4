//! A warning that is logged at most once per interval, with the count of what it
//! suppressed: bad payloads must be counted and logged, never flood the log.

use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A warning logged at most once per interval, counting what it held back.
pub struct RateLimitedWarning {
    what: &'static str,
    interval: Duration,
    state: Mutex<(Option<Instant>, u64)>,
}

impl RateLimitedWarning {
    /// A warning about `what`, at most once per `interval`.
    pub const fn new(what: &'static str, interval: Duration) -> Self {
        RateLimitedWarning {
            what,
            interval,
            state: Mutex::new((None, 0)),
        }
    }

    /// Logs `what: detail` if the interval has passed, else counts it.
    pub fn warn(&self, detail: &dyn std::fmt::Display) {
        let Ok(mut state) = self.state.lock() else {
            return;
        };
        let now = Instant::now();
        let due = state
            .0
            .is_none_or(|last| now.duration_since(last) >= self.interval);
        if due {
            tracing::warn!("{}", report_line(self.what, detail, state.1));
            *state = (Some(now), 0);
        } else {
            state.1 += 1;
        }
    }
}

/// `what: detail`, and how many were held back since the last report when any were.
fn report_line(what: &str, detail: &dyn std::fmt::Display, suppressed: u64) -> String {
    if suppressed == 0 {
        format!("{what}: {detail}")
    } else {
        format!("{what}: {detail} ({suppressed} more since the last report)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_report_counts_what_it_held_back_only_when_it_held_something_back() {
        assert_eq!(
            report_line("bad payload", &"too short", 0),
            "bad payload: too short"
        );
        assert_eq!(
            report_line("bad payload", &"too short", 3),
            "bad payload: too short (3 more since the last report)"
        );
    }
}
