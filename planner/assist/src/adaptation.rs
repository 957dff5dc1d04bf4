//! The paper's two proposed remedies, measured from the operator's inputs and the
//! robot's own actions alone, and carried across the interactions of one operator:
//!
//! - **Adaptive ε** ([`AdaptiveEpsilon`]). How informative the operator's inputs already
//!   are: per input, the evidence about θ* of their input against that of the direct
//!   push and of the robot's revealing action, at the same speed,
//!   `ratio = (g(a_H) − g(direct)) / (g(a_R) − g(direct))`, where
//!   `g(a) = ln(n·P(θ* | a))` under a uniform prior (0 for an input that says nothing).
//!   0 means "pushes direct", 1 "as informative as what the robot shows". Smoothed over
//!   the inputs (exponentially), it sets ε's scale: `most` at 0, falling linearly to
//!   `least` at 1 — an operator who has adopted the convention stops paying for a
//!   demonstration, one who stays direct gets more of it.
//! - **Fighting the guidance** ([`FightingDetector`]). Per input, the operator's push
//!   against the revealing part of the robot's action — the part of a_R across the
//!   straight line to θ*: `c = −a_H·r̂⊥ / |a_H|`. A direct operator scores about 0, one
//!   who follows the demonstration below 0, one who cancels it above 0 (the paper's
//!   non-adapting participant). Inputs count only while the robot is confident in θ*
//!   (`min_confidence`), and only under conventions that read no input history
//!   (under the amplitude wiggle the revealing part swings in the robot's own
//!   phase). Smoothed the same way, it fires once its mean passes
//!   `threshold` after at least `min_inputs` scored inputs; the planner then switches
//!   that operator to Written + Ours unless told not to.

use convey_math::MathError;
use convey_math::error::positive;
use serde::{Deserialize, Serialize};

/// Adaptive ε: the scale of the schedule's ε from the operator's measured
/// informativeness (see the module).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveEpsilon {
    /// ε's scale while the operator's inputs say no more than a direct push.
    #[serde(default = "default_most")]
    pub most: f64,
    /// ε's scale once they say as much as the robot's revealing action.
    #[serde(default = "default_least")]
    pub least: f64,
    /// Weight of each new input in the running ratio.
    #[serde(default = "default_smoothing")]
    pub smoothing: f64,
}

fn default_most() -> f64 {
    2.0
}
fn default_least() -> f64 {
    0.25
}
fn default_smoothing() -> f64 {
    0.05
}

impl Default for AdaptiveEpsilon {
    fn default() -> Self {
        AdaptiveEpsilon {
            most: default_most(),
            least: default_least(),
            smoothing: default_smoothing(),
        }
    }
}

impl AdaptiveEpsilon {
    /// Checks the numbers: scales finite, `0 ≤ least ≤ most ≤ 10`, smoothing in (0, 1].
    pub fn validate(&self) -> Result<(), MathError> {
        positive("epsilon.adaptive.most", self.most)?;
        if !(self.least.is_finite()
            && self.least >= 0.0
            && self.least <= self.most
            && self.most <= 10.0)
        {
            return Err(MathError::invalid(
                "epsilon.adaptive",
                "needs 0 ≤ least ≤ most ≤ 10",
            ));
        }
        smoothing_in_range("epsilon.adaptive.smoothing", self.smoothing)
    }

    /// ε's scale at a smoothed informativeness `ratio`.
    pub fn scale(&self, ratio: f64) -> f64 {
        self.most + (self.least - self.most) * ratio.clamp(0.0, 1.0)
    }
}

/// The fighting detector's settings (see the module).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FightingDetector {
    /// It fires when the smoothed push against the guidance passes this (0…1).
    #[serde(default = "default_threshold")]
    pub threshold: f64,
    /// Weight of each new input in the smoothed score.
    #[serde(default = "default_smoothing")]
    pub smoothing: f64,
    /// Scored inputs before it may fire.
    #[serde(default = "default_min_inputs")]
    pub min_inputs: u32,
    /// Inputs are scored only while b(θ*) is at least this (0: always): while the
    /// robot still helps with another task, pushing toward one's own goal is not
    /// fighting.
    #[serde(default = "default_min_confidence")]
    pub min_confidence: f64,
    /// Whether a detection switches the operator to Written + Ours (otherwise it is
    /// only reported).
    #[serde(default = "default_switch")]
    pub switch_to_written: bool,
}

fn default_threshold() -> f64 {
    0.25
}
fn default_min_inputs() -> u32 {
    20
}
fn default_min_confidence() -> f64 {
    // Off: in the study a 0.75 gate halved the cancellers' detection speed (23 → 107
    // inputs, median) and left the false alarms as they were (10 % → 8 %).
    0.0
}
fn default_switch() -> bool {
    true
}

impl Default for FightingDetector {
    fn default() -> Self {
        FightingDetector {
            threshold: default_threshold(),
            smoothing: default_smoothing(),
            min_inputs: default_min_inputs(),
            min_confidence: default_min_confidence(),
            switch_to_written: default_switch(),
        }
    }
}

impl FightingDetector {
    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), MathError> {
        if !(self.threshold.is_finite() && self.threshold > 0.0 && self.threshold < 1.0) {
            return Err(MathError::invalid(
                "fighting.threshold",
                "must be in (0, 1)",
            ));
        }
        if !(self.min_confidence.is_finite() && (0.0..1.0).contains(&self.min_confidence)) {
            return Err(MathError::invalid(
                "fighting.min_confidence",
                "must be in [0, 1)",
            ));
        }
        if self.min_inputs > 100_000 {
            return Err(MathError::invalid("fighting.min_inputs", "at most 100000"));
        }
        smoothing_in_range("fighting.smoothing", self.smoothing)
    }
}

fn smoothing_in_range(field: &str, value: f64) -> Result<(), MathError> {
    if value.is_finite() && value > 0.0 && value <= 1.0 {
        Ok(())
    } else {
        Err(MathError::invalid(field, "must be in (0, 1]"))
    }
}

/// What the planner has measured of one operator so far (carried across their
/// interactions; a new operator starts from [`OperatorMeasures::default`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OperatorMeasures {
    /// Smoothed informativeness ratio (0 direct, 1 as the robot shows).
    pub informativeness: f64,
    /// Inputs the ratio was measured on.
    pub informativeness_inputs: u64,
    /// Smoothed push against the guidance.
    pub fighting: f64,
    /// Inputs the fighting score was measured on.
    pub fighting_inputs: u64,
    /// Whether the detector has fired (it stays fired).
    pub fighting_detected: bool,
}

impl Default for OperatorMeasures {
    fn default() -> Self {
        OperatorMeasures {
            // Neutral: ε's scale starts between `most` and `least` only once measured.
            informativeness: f64::NAN,
            informativeness_inputs: 0,
            fighting: 0.0,
            fighting_inputs: 0,
            fighting_detected: false,
        }
    }
}

impl OperatorMeasures {
    /// Takes in one input's informativeness ratio.
    pub fn observe_informativeness(&mut self, ratio: f64, smoothing: f64) {
        let ratio = ratio.clamp(-1.0, 2.0);
        self.informativeness = if self.informativeness_inputs == 0 || self.informativeness.is_nan()
        {
            ratio
        } else {
            self.informativeness + smoothing * (ratio - self.informativeness)
        };
        self.informativeness_inputs += 1;
    }

    /// Takes in one input's push against the guidance; returns whether the detector
    /// fired on this input.
    pub fn observe_fighting(&mut self, score: f64, detector: &FightingDetector) -> bool {
        let score = score.clamp(-1.0, 1.0);
        self.fighting = if self.fighting_inputs == 0 {
            score
        } else {
            self.fighting + detector.smoothing * (score - self.fighting)
        };
        self.fighting_inputs += 1;
        let fires = !self.fighting_detected
            && self.fighting_inputs >= u64::from(detector.min_inputs)
            && self.fighting > detector.threshold;
        self.fighting_detected |= fires;
        fires
    }

    /// ε's scale under `adaptive`: 1 until the first measured input.
    pub fn epsilon_scale(&self, adaptive: &AdaptiveEpsilon) -> f64 {
        if self.informativeness_inputs == 0 || self.informativeness.is_nan() {
            1.0
        } else {
            adaptive.scale(self.informativeness)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_falls_as_the_operator_becomes_informative() {
        let adaptive = AdaptiveEpsilon::default();
        adaptive.validate().unwrap();
        let mut m = OperatorMeasures::default();
        assert_eq!(m.epsilon_scale(&adaptive), 1.0);
        for _ in 0..200 {
            m.observe_informativeness(0.0, adaptive.smoothing);
        }
        assert!((m.epsilon_scale(&adaptive) - 2.0).abs() < 1e-9);
        for _ in 0..200 {
            m.observe_informativeness(1.0, adaptive.smoothing);
        }
        assert!((m.epsilon_scale(&adaptive) - 0.25).abs() < 1e-3);
        assert!(
            AdaptiveEpsilon {
                least: 3.0,
                ..adaptive
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn the_detector_fires_on_sustained_cancelling_only() {
        let detector = FightingDetector::default();
        detector.validate().unwrap();
        let mut direct = OperatorMeasures::default();
        for k in 0..500 {
            // A direct operator: noise around 0.
            let noise = 0.2 * ((k as f64) * 1.7).sin();
            assert!(!direct.observe_fighting(noise, &detector));
        }
        let mut canceller = OperatorMeasures::default();
        let fired: Vec<bool> = (0..100)
            .map(|_| canceller.observe_fighting(0.5, &detector))
            .collect();
        let at = fired.iter().position(|f| *f).unwrap();
        assert_eq!(at + 1, detector.min_inputs as usize);
        assert_eq!(fired.iter().filter(|f| **f).count(), 1, "fires once");
        assert!(canceller.fighting_detected);
    }
}
