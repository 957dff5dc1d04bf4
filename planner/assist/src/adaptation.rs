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
//! - **Fighting the guidance** ([`FightingDetector`]), judged per reach *against the
//!   goal the reach ended at*, the task the operator wanted. While the robot
//!   demonstrates for θ* (a_R has a part across the straight line to θ*), it keeps
//!   that part's side and angle for θ* ([`Demonstration`]) for later reaches. Each
//!   input is scored against every task the robot demonstrated for in an *earlier*
//!   reach (an operator who has seen nothing yet cannot be fighting it, whatever they
//!   try): its angle from the line to that task, on the side opposite the
//!   demonstration's, over the demonstration's angle, `m = −∠(a_H) / ∠(shown)` — 1
//!   for the exact mirror (the paper's non-adapting participant "applied the opposite
//!   input in order to cancel out any autonomous guidance and move directly to the
//!   goal"), 0 for the direct push, −1 for following it. When the reach ends at a
//!   goal, its scores against that goal are judged: it mirrors when at least
//!   `min_inputs` were scored and their mean lies between `threshold` and
//!   [`MIRROR_AT_MOST`]. Judging against θ* instead cannot see a canceller where the
//!   goals are close: the mirror of the exaggeration shown for one object points at
//!   the other, the robot reads that task, and the push is no mirror of *its*
//!   guidance. The detector fires on the `reaches`-th mirroring reach in a row that
//!   takes in two goals (where there are two: a canceller fights the guidance
//!   whatever the task, an explorer trying the other side for one task does not do so
//!   for the other in step), or on one more in a row whatever the goals. A judged
//!   reach that does not mirror starts the count again, and so does one scored but
//!   too short to judge; a reach that ends at no goal (a reset on the way) is not
//!   judged. A reach ends on arriving at a goal, at [`crate::assistance::SharedAutonomy::end_reach`],
//!   or with a belief reset. Only conventions that read no input history are scored
//!   (under the amplitude wiggle the revealing part swings in the robot's own phase).
//!   When it fires the planner switches that operator to Written + Ours unless told
//!   not to.

use convey_math::error::positive;
use convey_math::{MathError, Vector};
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
    /// Whether a detection switches the operator to Written + Ours (otherwise it is
    /// only reported).
    #[serde(default = "default_switch")]
    pub switch_to_written: bool,
}

/// A reach's mean a_R within this of the line (rad, about 3°) demonstrated nothing.
pub const SHOWN_AT_LEAST: f64 = 0.05;

/// A reach whose mean mirror score is above this pushes far wider than the mirror of
/// what it was shown: exploring the other side, not cancelling.
pub const MIRROR_AT_MOST: f64 = 2.0;

fn default_threshold() -> f64 {
    0.5
}
fn default_min_inputs() -> u32 {
    // A reach scored on fewer inputs was carried to its goal almost at once.
    5
}
fn default_reaches() -> u32 {
    2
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

/// Most tasks the fighting detector follows (a layout's first ones; later ones are not
/// scored).
pub const DETECTOR_TASKS: usize = 16;

/// What the robot last demonstrated for one task: the side it pushed toward, across
/// the line to the goal, and how far (rad from the line, mean over the reach).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Demonstration {
    /// Unit vector across the line, on the robot's side.
    pub side: Vector,
    /// Mean angle of a_R from the line (rad, > 0).
    pub angle: f64,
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
    /// The last judged reach's mean mirror score (0 before any).
    pub fighting: f64,
    /// Inputs the mirror score was measured on, over every reach and task.
    pub fighting_inputs: u64,
    /// Mirroring reaches in a row so far.
    pub mirroring_reaches: u32,
    /// The goals (bit k for task k) of those reaches.
    #[serde(skip)]
    mirroring_tasks: u64,
    /// Whether the detector has fired (it stays fired).
    pub fighting_detected: bool,
    /// Per task, what was demonstrated in an earlier reach.
    #[serde(skip)]
    demonstrated: [Option<Demonstration>; DETECTOR_TASKS],
    /// Per task, this reach's a_R so far, as unit vectors summed: their part across the
    /// line and along it.
    #[serde(skip)]
    demonstrating: [Option<(Vector, f64)>; DETECTOR_TASKS],
    /// Per task, this reach's mirror scores against that task's earlier
    /// demonstration: their sum and count.
    #[serde(skip)]
    reach: [(f64, u32); DETECTOR_TASKS],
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
            demonstrated: [None; DETECTOR_TASKS],
            demonstrating: [None; DETECTOR_TASKS],
            reach: [(0.0, 0); DETECTOR_TASKS],
        }
    }
}

impl OperatorMeasures {
    /// Takes in one input's informativeness ratio (see [`AdaptiveEpsilon`]).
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

    /// The robot's action for θ* = `task` on this input, as a unit vector split into
    /// its part `across` the straight line to the goal and `along` it. At the reach's
    /// end their sums give the demonstration: the mean direction's side and angle
    /// (inputs with nothing across count too, as a person sees them).
    pub fn demonstrating(&mut self, task: usize, across: Vector, along: f64) {
        let Some(slot) = self.demonstrating.get_mut(task) else {
            return;
        };
        *slot = Some(match *slot {
            Some((acrosses, alongs)) => (acrosses + across, alongs + along),
            None => (across, along),
        });
    }

    /// What the robot demonstrated for `task` in an earlier reach.
    pub fn demonstration(&self, task: usize) -> Option<Demonstration> {
        self.demonstrated.get(task).copied().flatten()
    }

    /// Whether the robot demonstrated for `task` in an earlier reach.
    pub fn was_demonstrated(&self, task: usize) -> bool {
        self.demonstration(task).is_some()
    }

    /// Takes in one input's mirror score against `task`'s earlier demonstration (see
    /// the module); judged when the reach ends.
    pub fn observe_mirror(&mut self, task: usize, score: f64) {
        let Some(slot) = self.reach.get_mut(task) else {
            return;
        };
        let score = score.clamp(-2.0 * MIRROR_AT_MOST, 2.0 * MIRROR_AT_MOST);
        *slot = (slot.0 + score, slot.1 + 1);
        self.fighting_inputs += 1;
    }

    /// Ends a reach at the goal of `reached` (`None`: at none), of `tasks` tasks:
    /// judges it against that goal's demonstration and keeps this reach's
    /// demonstrations for the next ones. Returns whether the detector fired.
    pub fn end_reach(
        &mut self,
        detector: Option<&FightingDetector>,
        reached: Option<usize>,
        tasks: usize,
    ) -> bool {
        // The goal's scores (only the first DETECTOR_TASKS goals have any).
        let scored = reached.and_then(|g| self.reach.get(g).map(|&(sum, n)| (g, sum, n)));
        let mut fires = false;
        if let (Some(detector), Some((goal, sum, n))) = (detector, scored)
            && n > 0
        {
            let mean = sum / f64::from(n);
            let judged = n >= detector.min_inputs;
            if judged {
                self.fighting = mean;
            }
            if judged && (detector.threshold..=MIRROR_AT_MOST).contains(&mean) {
                self.mirroring_reaches += 1;
                self.mirroring_tasks |= 1 << goal;
                let both = self.mirroring_tasks.count_ones() >= tasks.clamp(1, 2) as u32;
                let row = self.mirroring_reaches;
                fires = !self.fighting_detected
                    && ((row >= detector.reaches && both) || row > detector.reaches);
                self.fighting_detected |= fires;
            } else {
                // Judged and not mirroring, or scored but too short to judge.
                self.mirroring_reaches = 0;
                self.mirroring_tasks = 0;
            }
        }
        for (kept, now) in self.demonstrated.iter_mut().zip(&mut self.demonstrating) {
            if let Some((across, along)) = now.take()
                && let Some(side) = across.normalized()
            {
                let angle = across.norm().atan2(along);
                // A robot heading (nearly) straight for the goal showed nothing.
                if angle >= SHOWN_AT_LEAST {
                    *kept = Some(Demonstration { side, angle });
                }
            }
        }
        self.reach = [(0.0, 0); DETECTOR_TASKS];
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
    fn the_detector_fires_on_reaches_that_mirror_in_a_row_only() {
        let detector = FightingDetector::default();
        detector.validate().unwrap();
        // A reach ending at goal `task`, its inputs scored `scores` against it.
        let on = |m: &mut OperatorMeasures, task: usize, scores: &[f64]| {
            for s in scores {
                m.observe_mirror(task, *s);
            }
            usize::from(m.end_reach(Some(&detector), Some(task), 2))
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
        // demonstration for its goal yet) does not, nor one that ends at no goal.
        let mut explorer = OperatorMeasures::default();
        for _ in 0..20 {
            assert_eq!(reach(&mut explorer, &[1.0; 30]), 0);
            assert_eq!(reach(&mut explorer, &[0.0; 3]), 0);
        }
        let mut canceller = OperatorMeasures::default();
        assert_eq!(reach(&mut canceller, &[1.0; 30]), 0);
        assert_eq!(on(&mut canceller, 1, &[]), 0);
        for s in [1.0; 30] {
            canceller.observe_mirror(1, s);
        }
        assert!(!canceller.end_reach(Some(&detector), None, 2), "no goal");
        assert_eq!(canceller.mirroring_reaches, 1);
        // Judged against the goal reached: scores against the other task do not count.
        for s in [1.0; 30] {
            canceller.observe_mirror(0, s);
        }
        assert_eq!(on(&mut canceller, 1, &[0.0; 30]), 0);
        assert_eq!(canceller.mirroring_reaches, 0);
        // Mirroring one goal twice, between reaches that do not: an explorer of that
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
        // Two goals mirrored in a row fire it, once.
        let mut two = OperatorMeasures::default();
        assert_eq!(on(&mut two, 0, &[0.8; 10]), 0);
        assert_eq!(on(&mut two, 1, &[1.2; 10]), 1);
        assert!(two.fighting_detected);
        assert!((two.fighting - 1.2).abs() < 1e-12, "the last judged reach");
        assert_eq!(on(&mut two, 0, &[1.0; 10]), 0, "fires once");
        // Demonstrations are kept for later reaches, not the one they were shown in.
        let mut shown = OperatorMeasures::default();
        assert!(!shown.was_demonstrated(0));
        let side = Vector::new2(0.0, 1.0);
        // Straight, then 60° off the line: the mean direction is 30° off.
        shown.demonstrating(1, side * 0.0, 1.0);
        shown.demonstrating(1, side * 60f64.to_radians().sin(), 60f64.to_radians().cos());
        shown.demonstrating(0, side * 0.01, 1.0);
        assert!(!shown.was_demonstrated(1));
        shown.end_reach(None, None, 2);
        assert!(shown.was_demonstrated(1), "shown in an earlier reach");
        assert!(
            !shown.was_demonstrated(0),
            "0.6° off the line shows nothing"
        );
        let d = shown.demonstration(1).unwrap();
        assert!((d.angle - 30f64.to_radians()).abs() < 1e-9, "{d:?}");
        assert_eq!(d.side, side);
    }
}
