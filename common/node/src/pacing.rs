//! Fixed-rate loops: sleep to absolute deadlines so the rate does not drift, and skip
//! ahead instead of bursting when the machine stalled.

use std::time::{Duration, Instant};

/// A fixed-rate schedule.
pub struct Pacer {
    period: Duration,
    next: Instant,
}

impl Pacer {
    /// A schedule with one deadline every `period`, from now.
    pub fn new(period: Duration) -> Self {
        Pacer {
            period,
            next: Instant::now(),
        }
    }

    /// Sleeps until the next deadline and returns how late the caller already was
    /// for it (zero when on time). After a stall of more than ten periods the
    /// schedule restarts from now rather than running the missed ticks back to back.
    pub fn wait(&mut self) -> Duration {
        self.next += self.period;
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
            Duration::ZERO
        } else {
            let late = now - self.next;
            if late > 10 * self.period {
                self.next = now;
            }
            late
        }
    }

    /// The time between deadlines.
    pub fn period(&self) -> Duration {
        self.period
    }
}
