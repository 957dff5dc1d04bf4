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
//! - **Fighting the guidance** ([`FightingDetector`]), scored per reach. An input is
//!   scored only once the robot has demonstrated for θ* in an *earlier* reach (an
//!   operator who has seen nothing yet cannot be fighting it, whatever they try), and
//!   only while the robot shows a revealing part now — a_R's part across the straight
//!   line to θ*. Its score is how far it mirrors that demonstration: the input's angle
//!   from the line, on the side opposite the robot's, over the robot's angle,
//!   `m = −∠(a_H) / ∠(a_R)` — 1 for the exact mirror (the paper's non-adapting
//!   participant "applied the opposite input in order to cancel out any autonomous
//!   guidance"), 0 for the direct push, −1 for following the robot. A reach mirrors
//!   when, after `min_inputs` scored inputs, its mean score lies between `threshold`
//!   and [`MIRROR_AT_MOST`]; the detector fires on the `reaches`-th mirroring reach in
//!   a row that takes in two tasks (where there are two: a canceller fights the
//!   guidance whatever the task, an explorer trying the other side for one task does
//!   not do so for the other in step), or on one more in a row whatever the tasks. A
//!   judged reach that does not mirror starts the count again, and so does
//!   one scored but too short to judge: an operator carried to the goal within a few
//!   scored inputs pushed what the robot reads well, which no canceller does (an
//!   explorer trying the other side now and then is caught between two such reaches). A reach ends
//!   with a belief reset or on arriving at a goal. Inputs count only while the robot
//!   is confident in θ* (`min_confidence`), and only under conventions that read no
//!   input history (under the amplitude wiggle the revealing part swings in the
//!   robot's own phase). When it fires the planner switches that operator to Written +
//!   Ours unless told not to.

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
    /// A reach mirrors when its mean mirror score is at least this (and at most
    /// [`MIRROR_AT_MOST`]).
    #[serde(default = "default_threshold")]
    pub threshold: f64,
    /// Scored inputs before a reach is judged.
    #[serde(default = "default_min_inputs")]
    pub min_inputs: u32,
    /// Mirroring reaches in a row that fire it if the row takes in two tasks (where
    /// there are two); one more fires it in any case.
    #[serde(default = "default_reaches")]
    pub reaches: u32,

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

/// A reach whose mean mirror score is above this pushes far wider than the mirror of
/// what it was shown: exploring the other side, not cancelling.
pub const MIRROR_AT_MOST: f64 = 2.0;

fn default_threshold() -> f64 {
    0.5
}
fn default_min_inputs() -> u32 {
    // A canceller's reach, carried much of the way, gives 8–12 scored inputs.
    5
}
fn default_reaches() -> u32 {
    2
}

fn default_min_confidence() -> f64 {
    // While the robot is not yet sure, θ* is often the other task, and an operator's
    // push toward their own goal reads as a push against θ*'s guidance: at 0 an
    // operator pushing 80° to the other side (wider than any mirror) set it off.
    0.6
}
fn default_switch() -> bool {
    true
}

impl Default for FightingDetector {
    fn default() -> Self {
        FightingDetector {
            threshold: default_threshold(),
            min_inputs: default_min_inputs(),
            reaches: default_reaches(),
            min_confidence: default_min_confidence(),
            switch_to_written: default_switch(),
        }
    }
}

impl FightingDetector {
    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), MathError> {
        if !(self.threshold > 0.0 && self.threshold < MIRROR_AT_MOST) {
            return Err(MathError::invalid(
                "fighting.threshold",
                format!("must be in (0, {MIRROR_AT_MOST})"),
            ));
        }
        if !(0.0..=1.0).contains(&self.min_confidence) {
            return Err(MathError::invalid(
                "fighting.min_confidence",
                "must be in [0, 1]",
            ));
        }
        if self.min_inputs == 0 || self.min_inputs > 100_000 {
            return Err(MathError::invalid(
                "fighting.min_inputs",
                "must be between 1 and 100000",
            ));
        }
        if self.reaches == 0 || self.reaches > 100 {
            return Err(MathError::invalid(
                "fighting.reaches",
                "must be between 1 and 100",
            ));
        }
        Ok(())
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
/// interactions, and across planners with the same task order; a new operator starts
/// from [`OperatorMeasures::default`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OperatorMeasures {
    /// Smoothed informativeness ratio (0 direct, 1 as the robot shows).
    pub informativeness: f64,
    /// Inputs the ratio was measured on.
    pub informativeness_inputs: u64,
    /// The current reach's mean mirror score so far (0 before any scored input).
    pub fighting: f64,
    /// Inputs the mirror score was measured on, over every reach.
    pub fighting_inputs: u64,
    /// Mirroring reaches in a row so far.
    pub mirroring_reaches: u32,
    /// The tasks (bit k for task k) of those reaches.
    #[serde(skip)]
    mirroring_tasks: u64,

    /// Whether the detector has fired (it stays fired).
    pub fighting_detected: bool,
    /// This reach's scored inputs and the sum of their scores.
    #[serde(skip)]
    reach: (u32, f64),
    /// This reach was counted as mirroring.
    #[serde(skip)]
    reach_mirrors: bool,
    /// Tasks (bit k for task k) the robot demonstrated for in an earlier reach.
    #[serde(skip)]
    demonstrated: u64,
    /// And in this one.
    #[serde(skip)]
    demonstrating: u64,
}

impl Default for OperatorMeasures {
    fn default() -> Self {
        OperatorMeasures {
            // Neutral: ε's scale starts between `most` and `least` only once measured.
            informativeness: f64::NAN,
            informativeness_inputs: 0,
            fighting: 0.0,
            fighting_inputs: 0,
            mirroring_reaches: 0,
            mirroring_tasks: 0,
            fighting_detected: false,
            reach: (0, 0.0),
            reach_mirrors: false,
            demonstrated: 0,
            demonstrating: 0,
        }
    }
}

/// The bit of task `task` in a mask (tasks past 63 share the last bit).
fn bit(task: usize) -> u64 {
    1 << task.min(63)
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

    /// The robot showed a revealing part for `task` in this reach.
    pub fn demonstrating(&mut self, task: usize) {
        self.demonstrating |= bit(task);
    }

    /// Whether the robot demonstrated for `task` in an earlier reach.
    pub fn was_demonstrated(&self, task: usize) -> bool {
        self.demonstrated & bit(task) != 0
    }

    /// Takes in one input's mirror score (see the module) on a reach toward `task`
    /// of `tasks`; returns whether the detector fired on this input.
    pub fn observe_mirror(
        &mut self,
        score: f64,
        task: usize,
        tasks: usize,
        detector: &FightingDetector,
    ) -> bool {
        let score = score.clamp(-2.0 * MIRROR_AT_MOST, 2.0 * MIRROR_AT_MOST);
        self.reach.0 += 1;
        self.reach.1 += score;
        self.fighting = self.reach.1 / f64::from(self.reach.0);
        self.fighting_inputs += 1;
        if self.reach_mirrors
            || self.reach.0 < detector.min_inputs
            || !(detector.threshold..=MIRROR_AT_MOST).contains(&self.fighting)
        {
            return false;
        }
        self.reach_mirrors = true;
        self.mirroring_reaches += 1;
        self.mirroring_tasks |= bit(task);
        let both = self.mirroring_tasks.count_ones() >= tasks.clamp(1, 2) as u32;
        let row = self.mirroring_reaches;
        let fires = !self.fighting_detected
            && ((row >= detector.reaches && both) || row > detector.reaches);
        self.fighting_detected |= fires;
        fires
    }

    /// A reach ended: a judged reach that did not mirror starts the count again, and
    /// what the robot demonstrated in it counts as seen from the next one on.
    pub fn end_reach(&mut self, detector: Option<&FightingDetector>) {
        // Scored at all, since the robot had demonstrated for the task before.
        let scored = self.reach.0 > 0;
        if detector.is_some() && scored && !self.reach_mirrors {
            self.mirroring_reaches = 0;
            self.mirroring_tasks = 0;
        }
        self.demonstrated |= self.demonstrating;
        self.demonstrating = 0;
        self.reach = (0, 0.0);
        self.reach_mirrors = false;
        self.fighting = 0.0;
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
    fn the_detector_fires_on_reaches_that_mirror_in_a_row_only() {
        let detector = FightingDetector::default();
        detector.validate().unwrap();
        let on = |m: &mut OperatorMeasures, task: usize, scores: &[f64]| {
            let fired = scores
                .iter()
                .filter(|s| m.observe_mirror(**s, task, 2, &detector))
                .count();
            m.end_reach(Some(&detector));
            fired
        };
        let reach = |m: &mut OperatorMeasures, scores: &[f64]| on(m, 0, scores);
        // Direct pushes, then a follower: never.
        let mut direct = OperatorMeasures::default();
        for k in 0..50 {
            let noise: Vec<f64> = (0..30)
                .map(|i| 0.3 * ((k * 30 + i) as f64 * 1.7).sin())
                .collect();
            assert_eq!(reach(&mut direct, &noise), 0);
            assert_eq!(reach(&mut direct, &[-1.0; 30]), 0);
        }
        // One mirroring reach between others, and wide explorations of the other side
        // (scores of 3): never.
        let mut explorer = OperatorMeasures::default();
        for _ in 0..20 {
            assert_eq!(reach(&mut explorer, &[1.0; 30]), 0);
            assert_eq!(reach(&mut explorer, &[0.0; 30]), 0);
            assert_eq!(reach(&mut explorer, &[3.0; 30]), 0);
        }
        // A reach too short to judge breaks a row; one with nothing scored (no
        // demonstration for its task yet) does not.
        let mut explorer = OperatorMeasures::default();
        for _ in 0..20 {
            assert_eq!(reach(&mut explorer, &[1.0; 30]), 0);
            assert_eq!(reach(&mut explorer, &[0.0; 3]), 0);
        }
        // Mirroring one task twice, between reaches that do not: an explorer of that
        // task's other side, not a canceller; three times in a row fires it.
        let mut one_task = OperatorMeasures::default();
        for _ in 0..10 {
            assert_eq!(reach(&mut one_task, &[1.0; 30]), 0);
            assert_eq!(reach(&mut one_task, &[1.0; 30]), 0);
            assert_eq!(on(&mut one_task, 1, &[-1.0; 30]), 0);
        }
        assert_eq!(reach(&mut one_task, &[1.0; 30]), 0);
        assert_eq!(reach(&mut one_task, &[1.0; 30]), 0);
        assert_eq!(reach(&mut one_task, &[1.0; 30]), 1);
        let mut canceller = OperatorMeasures::default();
        assert_eq!(reach(&mut canceller, &[1.0; 30]), 0);
        assert_eq!(on(&mut canceller, 1, &[]), 0);
        assert_eq!(canceller.mirroring_reaches, 1);
        let fired: Vec<bool> = (0..30)
            .map(|_| canceller.observe_mirror(1.0, 1, 2, &detector))
            .collect();
        let at = fired.iter().position(|f| *f).unwrap();
        assert_eq!(at + 1, detector.min_inputs as usize);
        assert_eq!(fired.iter().filter(|f| **f).count(), 1, "fires once");
        assert!(canceller.fighting_detected);
        assert!(!OperatorMeasures::default().was_demonstrated(0));
        let mut shown = OperatorMeasures::default();
        shown.demonstrating(1);
        assert!(!shown.was_demonstrated(1));
        shown.end_reach(None);
        assert!(shown.was_demonstrated(1) && !shown.was_demonstrated(0));
    }
}
