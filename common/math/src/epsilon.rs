//! The ε schedule. In the service ε is a *rate*: metres per second of progress toward
//! θ* the robot may give up to reveal its convention. The optimiser's per-step bound
//! `V − Q ≤ ε·dt` (metres) therefore means the same at 100 Hz and at 500 Hz.
//!
//! As in the paper's study, ε starts at `start` and decays linearly to 0 over the last
//! `decay_distance` metres to θ*'s goal, so the robot stops exaggerating as it arrives.

use crate::error::{MathError, non_negative};
use serde::{Deserialize, Serialize};

/// ε over a reach: constant, then decaying to 0 near θ*'s goal. A key left out takes
/// the default's value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpsilonSchedule {
    /// ε far from the goal (m/s of forgone progress).
    pub start: f64,
    /// Distance to the goal below which ε decays linearly to 0 (m); 0 = constant ε.
    pub decay_distance: f64,
}

impl Default for EpsilonSchedule {
    /// The service's set-up: 0.04 m/s, decaying over the last 0.15 m.
    fn default() -> Self {
        EpsilonSchedule {
            start: 0.04,
            decay_distance: 0.15,
        }
    }
}

impl EpsilonSchedule {
    /// ε fixed at `rate` (m/s).
    pub fn constant(rate: f64) -> Self {
        EpsilonSchedule {
            start: rate,
            decay_distance: 0.0,
        }
    }

    /// Checks that both numbers are finite and not negative.
    pub fn validate(&self) -> Result<(), MathError> {
        non_negative("epsilon.start", self.start)?;
        non_negative("epsilon.decay_distance", self.decay_distance)?;
        Ok(())
    }

    /// ε (m/s) at `distance_to_goal` metres from θ*'s goal.
    pub fn rate(&self, distance_to_goal: f64) -> f64 {
        if self.decay_distance <= 0.0 {
            return self.start;
        }
        self.start * (distance_to_goal / self.decay_distance).clamp(0.0, 1.0)
    }

    /// The per-step bound on `V − Q` (metres) for a step of `dt` seconds.
    pub fn per_step(&self, distance_to_goal: f64, dt: f64) -> f64 {
        self.rate(distance_to_goal) * dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decays_to_zero_at_the_goal() {
        let e = EpsilonSchedule {
            start: 0.04,
            decay_distance: 0.2,
        };
        assert_eq!(e.rate(1.0), 0.04);
        assert!((e.rate(0.1) - 0.02).abs() < 1e-15);
        assert_eq!(e.rate(0.0), 0.0);
        assert_eq!(EpsilonSchedule::constant(0.01).rate(0.0), 0.01);
        assert!((e.per_step(1.0, 0.01) - 4e-4).abs() < 1e-15);
    }
}
