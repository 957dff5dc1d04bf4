//! The operator's speed scale: stepped on the fly by buttons or keys, between 10 and
//! 100 %, and carried by every command (the planner scales what it sends by it, the
//! executor its speed limits).

use crate::config::SpeedConfig;
use convey_protocol::wire::SPEED_SCALE_MIN;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedScale {
    value: f64,
    step: f64,
}

impl SpeedScale {
    pub fn new(config: &SpeedConfig) -> SpeedScale {
        SpeedScale {
            value: config.start.clamp(SPEED_SCALE_MIN, 1.0),
            step: config.step,
        }
    }

    /// The scale now, in [0.1, 1].
    pub fn value(&self) -> f64 {
        self.value
    }

    /// One step up (`faster`) or down, kept in range and on the 1 % grid (so that ten
    /// steps of 0.1 come back exactly); whether it changed.
    pub fn step(&mut self, faster: bool) -> bool {
        let delta = if faster { self.step } else { -self.step };
        let next = ((self.value + delta) * 100.0).round() / 100.0;
        let next = next.clamp(SPEED_SCALE_MIN, 1.0);
        let changed = next != self.value;
        self.value = next;
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_stay_in_range_and_on_the_grid() {
        let mut s = SpeedScale::new(&SpeedConfig::default());
        assert_eq!(s.value(), 1.0);
        assert!(!s.step(true));
        for _ in 0..20 {
            s.step(false);
        }
        assert_eq!(s.value(), 0.1);
        assert!(!s.step(false));
        for _ in 0..5 {
            assert!(s.step(true));
        }
        assert_eq!(s.value(), 0.6);
        let odd = SpeedConfig {
            start: 0.95,
            step: 0.25,
        };
        let mut s = SpeedScale::new(&odd);
        s.step(true);
        assert_eq!(s.value(), 1.0);
        s.step(false);
        assert_eq!(s.value(), 0.75);
    }
}
