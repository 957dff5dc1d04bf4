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
//!   goal the reach ended at*, the task the operator wanted. What the robot showed is
//!   watched on every tick, whether or not the operator pushes (a person sees the
//!   robot's motion most while it carries them): the direction of its action against
//!   the straight line to θ*, weighted by the robot's share of the motion. At the
//!   reach's end the reached goal's weighted mean becomes that goal's
//!   [`Demonstration`] (side and angle) if a person would have seen it — at least
//!   [`SHOWN_AT_LEAST`] off the line and [`SHOWN_FOR_AT_LEAST`] of the robot's share —;
//!   what the robot showed for another task while the operator reached for this one
//!   is no demonstration of that task, and an invisible one does not replace the last
//!   visible one. Each input is scored against every goal demonstrated for in an
//!   *earlier* reach (an operator who has seen nothing yet cannot be fighting it,
//!   whatever they try), measured against the line to that goal at the reach's first
//!   scored input (a stick held in one direction keeps one angle to it while the arm
//!   drifts): its angle on the side opposite the demonstration's, over the
//!   demonstration's angle, `m = −∠(a_H) / ∠(shown)` — 1 for the exact mirror (the
//!   paper's non-adapting participant "applied the opposite input in order to cancel
//!   out any autonomous guidance and move directly to the goal"), 0 for the direct
//!   push, −1 for following it. An input mirrors when `threshold ≤ m ≤ at_most`. When
//!   the reach ends, its inputs scored against the goal it ended at are judged: at
//!   least `min_inputs` of them, of which at least `mirroring_share` mirror, make a
//!   mirroring reach.
//!   Judging against θ* instead cannot see a canceller where the goals are close: the
//!   mirror of the exaggeration shown for one object points at the other, the robot
//!   reads that task, and the push is no mirror of *its* guidance. The detector fires
//!   on the `reaches`-th mirroring reach in a row. A judged reach that does not
//!   mirror starts the count again, and so does one scored but too short to judge; a
//!   reach with no scores for its goal (none demonstrated yet) leaves the count as it
//!   is. A reach ends on arriving at a goal, at
//!   [`crate::assistance::SharedAutonomy::end_reach`], or with a belief reset; one
//!   that ends away from every goal is judged against the task the robot believed in
//!   most. Only conventions that read no input history are scored (under the
//!   amplitude wiggle the revealing part swings in the robot's own phase). When it
//!   fires the planner switches that operator to Written + Ours unless told not to.

use convey_math::error::positive;
use convey_math::{MathError, Task, Vector};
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
    /// An input mirrors when its mirror score is at least this …
    #[serde(default = "default_threshold")]
    pub threshold: f64,
    /// … and at most this.
    #[serde(default = "default_at_most")]
    pub at_most: f64,
    /// Scored inputs before a reach is judged.
    #[serde(default = "default_min_inputs")]
    pub min_inputs: u32,
    /// A judged reach mirrors when at least this share of its scored inputs mirror.
    #[serde(default = "default_mirroring_share")]
    pub mirroring_share: f64,
    /// Mirroring reaches in a row that fire it.
    #[serde(default = "default_reaches")]
    pub reaches: u32,
    /// Whether a detection switches the operator to Written + Ours (otherwise it is
    /// only reported).
    #[serde(default = "default_switch")]
    pub switch_to_written: bool,
}

/// A reach whose robot motion, seen in proportion to its share, kept within this of
/// the line (rad, about 9°) demonstrated nothing a person would see: a few degrees are
/// within the spread of their own pushes (the study's operators' motor noise is drawn
/// at 3–10° per input). No sentence of the paper fixes it.
pub const SHOWN_AT_LEAST: f64 = 0.15;

/// A reach in which the robot's share of the motion added up to less than this
/// (seconds at full share) showed nothing.
pub const SHOWN_FOR_AT_LEAST: f64 = 0.1;

// The band: the mirror within a factor 4/3 of the angle shown, either way; band and
// share chosen on the study's calibration seeds (docs/src/study.md).
fn default_threshold() -> f64 {
    0.75
}
fn default_at_most() -> f64 {
    4.0 / 3.0
}
fn default_mirroring_share() -> f64 {
    0.4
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
            at_most: default_at_most(),
            min_inputs: default_min_inputs(),
            mirroring_share: default_mirroring_share(),
            reaches: default_reaches(),
            switch_to_written: default_switch(),
        }
    }
}

impl FightingDetector {
    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), MathError> {
        if !(self.threshold > 0.0 && self.threshold < self.at_most) {
            return Err(MathError::invalid(
                "fighting.threshold",
                "must be above 0 and below fighting.at_most",
            ));
        }
        if !(self.at_most.is_finite() && self.at_most <= 10.0) {
            return Err(MathError::invalid("fighting.at_most", "must be at most 10"));
        }
        if !(self.mirroring_share > 0.0 && self.mirroring_share <= 1.0) {
            return Err(MathError::invalid(
                "fighting.mirroring_share",
                "must be in (0, 1]",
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
/// interactions and layouts — a demonstration with its task's name, see
/// [`OperatorMeasures::carry_demonstrations`]; a new operator starts from
/// [`OperatorMeasures::default`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OperatorMeasures {
    /// Smoothed informativeness ratio (0 direct, 1 as the robot shows).
    pub informativeness: f64,
    /// Inputs the ratio was measured on.
    pub informativeness_inputs: u64,
    /// The share of the last judged reach's pushes that mirrored what was shown, in
    /// the band (0 before any; from the detector's `mirroring_share` on the reach
    /// mirrors).
    pub fighting: f64,
    /// Inputs the mirror score was measured on, over every reach and task.
    pub fighting_inputs: u64,
    /// Reaches judged so far (each sets [`Self::fighting`] and [`Self::mirrored`]).
    pub judged_reaches: u64,
    /// Whether most pushes of the last judged reach mirrored what was shown.
    pub mirrored: bool,
    /// Mirroring reaches in a row so far.
    pub mirroring_reaches: u32,
    /// Whether the detector has fired (it stays fired).
    pub fighting_detected: bool,
    /// Per task, what was demonstrated in an earlier reach.
    #[serde(skip)]
    demonstrated: [Option<Demonstration>; DETECTOR_TASKS],
    /// Per task, this reach's a_R so far, as unit vectors weighted by the robot's share
    /// and summed: their part across the line, along it, and the weights' sum.
    #[serde(skip)]
    demonstrating: [Option<(Vector, f64, f64)>; DETECTOR_TASKS],
    /// Per task, this reach's mirror scores against that task's earlier
    /// demonstration: how many lay in the band, how many there were.
    #[serde(skip)]
    reach: [(u32, u32); DETECTOR_TASKS],
    /// Per task, the direction toward the goal at this reach's first scored input:
    /// the straight line the reach's pushes are measured against.
    #[serde(skip)]
    reference: [Option<Vector>; DETECTOR_TASKS],
}

impl Default for OperatorMeasures {
    fn default() -> Self {
        OperatorMeasures {
            // Neutral: ε's scale starts between `most` and `least` only once measured.
            informativeness: f64::NAN,
            informativeness_inputs: 0,
            fighting: 0.0,
            fighting_inputs: 0,
            judged_reaches: 0,
            mirrored: false,
            mirroring_reaches: 0,
            fighting_detected: false,
            demonstrated: [None; DETECTOR_TASKS],
            demonstrating: [None; DETECTOR_TASKS],
            reach: [(0, 0); DETECTOR_TASKS],
            reference: [None; DETECTOR_TASKS],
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

    /// The robot's action for θ* = `task` on one tick, as a unit vector split into its
    /// part `across` the straight line to the goal and `along` it, seen for `weight`
    /// (its share of the motion times the tick's length). At the reach's end the
    /// weighted sums give the demonstration: the mean direction's side and angle
    /// (ticks with nothing across count too, as a person sees them).
    pub fn demonstrating(&mut self, task: usize, across: Vector, along: f64, weight: f64) {
        let Some(slot) = self.demonstrating.get_mut(task) else {
            return;
        };
        if !(weight.is_finite() && weight > 0.0) {
            return;
        }
        let (across, along) = (across * weight, along * weight);
        *slot = Some(match *slot {
            Some((acrosses, alongs, weights)) => {
                (acrosses + across, alongs + along, weights + weight)
            }
            None => (across, along, weight),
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

    /// The direction toward `task`'s goal that this reach's pushes are measured
    /// against: the one at its first scored input, `now` if this is it.
    pub fn reference(&mut self, task: usize, now: Vector) -> Vector {
        match self.reference.get_mut(task) {
            Some(slot) => *slot.get_or_insert(now),
            None => now,
        }
    }

    /// A new task set: each new task keeps what was demonstrated for the old task of
    /// the same name (the same object, moved or listed in another order), the others
    /// start with none — what the robot showed for one object demonstrates nothing
    /// for another that took its place in the list. The reach under way is over
    /// without a judgement. What belongs to the operator stays: informativeness, the
    /// row of mirroring reaches, whether the detector fired.
    pub fn carry_demonstrations(&mut self, old: &[Task], new: &[Task]) {
        let mut carried = [None; DETECTOR_TASKS];
        for (slot, task) in carried.iter_mut().zip(new) {
            *slot = old
                .iter()
                .position(|o| o.name == task.name)
                .and_then(|i| self.demonstration(i));
        }
        self.demonstrated = carried;
        self.demonstrating = [None; DETECTOR_TASKS];
        self.reach = [(0, 0); DETECTOR_TASKS];
        self.reference = [None; DETECTOR_TASKS];
    }

    /// Forgets every demonstration (the robot now shows another convention), as
    /// [`Self::carry_demonstrations`] does for a task that is gone.
    pub fn forget_demonstrations(&mut self) {
        self.carry_demonstrations(&[], &[]);
    }

    /// Takes in one input's mirror score against `task`'s earlier demonstration (see
    /// the module); judged when the reach ends.
    pub fn observe_mirror(&mut self, detector: &FightingDetector, task: usize, score: f64) {
        let Some(slot) = self.reach.get_mut(task) else {
            return;
        };
        if score.is_nan() {
            return;
        }
        let in_band = (detector.threshold..=detector.at_most).contains(&score);
        *slot = (slot.0 + u32::from(in_band), slot.1 + 1);
        self.fighting_inputs += 1;
    }

    /// Ends a reach at the goal of `reached` (`None`: at none): judges it against
    /// that goal's demonstration and keeps this reach's demonstration of it for the
    /// next ones. Returns whether the detector fired.
    pub fn end_reach(
        &mut self,
        detector: Option<&FightingDetector>,
        reached: Option<usize>,
    ) -> bool {
        // The goal's scores (only the first DETECTOR_TASKS goals have any).
        let scored = reached.and_then(|g| self.reach.get(g).copied());
        let mut fires = false;
        if let (Some(detector), Some((in_band, n))) = (detector, scored)
            && n > 0
        {
            let judged = n >= detector.min_inputs;
            // Enough of the reach's pushes mirror what was shown.
            let mirrored = judged && f64::from(in_band) >= detector.mirroring_share * f64::from(n);
            if judged {
                self.fighting = f64::from(in_band) / f64::from(n);
                self.judged_reaches += 1;
                self.mirrored = mirrored;
            }
            if mirrored {
                self.mirroring_reaches += 1;
                fires = !self.fighting_detected && self.mirroring_reaches >= detector.reaches;
                self.fighting_detected |= fires;
            } else {
                // Judged and not mirroring, or scored but too short to judge.
                self.mirroring_reaches = 0;
            }
        }
        // Only the reached goal's demonstration is kept: what the robot showed while it
        // believed in another task is, to the operator reaching for this one, no
        // demonstration for that other task.
        let kept_tasks = self.demonstrated.iter_mut().zip(&mut self.demonstrating);
        for (task, (kept, now)) in kept_tasks.enumerate() {
            if let Some((across, along, seen)) = now.take()
                && reached == Some(task)
                && seen >= SHOWN_FOR_AT_LEAST
                && let Some(side) = across.normalized()
            {
                let angle = across.norm().atan2(along);
                // A robot heading (nearly) straight for the goal showed nothing.
                if angle >= SHOWN_AT_LEAST {
                    *kept = Some(Demonstration { side, angle });
                }
            }
        }
        self.reach = [(0, 0); DETECTOR_TASKS];
        self.reference = [None; DETECTOR_TASKS];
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
                m.observe_mirror(&detector, task, *s);
            }
            usize::from(m.end_reach(Some(&detector), Some(task)))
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
        // One mirroring reach between others; pushes far wider or narrower than the
        // mirror (exploring the other side); reaches mirroring in under 40 % of their
        // pushes, however high their mean: never.
        let mut explorer = OperatorMeasures::default();
        let mostly_wide: Vec<f64> = (0..30).map(|i| if i < 11 { 1.0 } else { 3.0 }).collect();
        for _ in 0..20 {
            assert_eq!(reach(&mut explorer, &[1.0; 30]), 0);
            assert_eq!(reach(&mut explorer, &[0.0; 30]), 0);
            assert_eq!(reach(&mut explorer, &[2.0; 30]), 0);
            assert_eq!(reach(&mut explorer, &[0.5; 30]), 0);
            assert_eq!(reach(&mut explorer, &mostly_wide), 0);
        }
        assert!(
            (explorer.fighting - 11.0 / 30.0).abs() < 1e-12,
            "share in the band"
        );
        assert!(!explorer.mirrored);
        // A reach too short to judge breaks a row; one with nothing scored (no
        // demonstration for its goal yet) does not, nor one that ends at no goal.
        let mut explorer = OperatorMeasures::default();
        for _ in 0..20 {
            assert_eq!(reach(&mut explorer, &[1.0; 30]), 0);
            assert_eq!(reach(&mut explorer, &[1.0; 3]), 0);
        }
        let mut canceller = OperatorMeasures::default();
        assert_eq!(reach(&mut canceller, &[1.0; 30]), 0);
        assert_eq!(on(&mut canceller, 1, &[]), 0);
        for s in [1.0; 30] {
            canceller.observe_mirror(&detector, 1, s);
        }
        assert!(!canceller.end_reach(Some(&detector), None), "no goal");
        assert_eq!(canceller.mirroring_reaches, 1);
        // Two mirroring reaches in a row fire it, once, whatever their goals: most of
        // the pushes within a third of the exact mirror.
        let half_mirrors: Vec<f64> = (0..30)
            .map(|i| if i % 2 == 0 { 1.2 } else { -2.0 })
            .collect();
        assert_eq!(on(&mut canceller, 1, &half_mirrors), 1);
        assert!(canceller.fighting_detected);
        assert!(canceller.mirrored);
        assert_eq!(on(&mut canceller, 0, &[1.0; 10]), 0, "fires once");
        let mut one_goal = OperatorMeasures::default();
        assert_eq!(on(&mut one_goal, 1, &[0.8; 10]), 0);
        assert_eq!(on(&mut one_goal, 1, &[1.3; 10]), 1);
        // Pushes are measured against the line at the reach's first scored input.
        let mut m = OperatorMeasures::default();
        let first = Vector::new2(1.0, 0.0);
        assert_eq!(m.reference(0, first), first);
        assert_eq!(m.reference(0, Vector::new2(0.0, 1.0)), first);
        m.end_reach(Some(&detector), Some(0));
        assert_eq!(
            m.reference(0, Vector::new2(0.0, 1.0)),
            Vector::new2(0.0, 1.0)
        );
        // Settings that make no band are refused.
        for bad in [(0.0, 1.4), (1.5, 1.4), (0.7, f64::NAN), (f64::NAN, 1.4)] {
            let d = FightingDetector {
                threshold: bad.0,
                at_most: bad.1,
                ..detector
            };
            assert!(d.validate().is_err(), "{bad:?}");
        }
        // Demonstrations are kept for later reaches, not the one they were shown in.
        let mut shown = OperatorMeasures::default();
        assert!(!shown.was_demonstrated(0));
        let side = Vector::new2(0.0, 1.0);
        // Straight, then 60° off the line: the mean direction is 30° off.
        let (sin60, cos60) = 60f64.to_radians().sin_cos();
        shown.demonstrating(1, side * 0.0, 1.0, 0.1);
        shown.demonstrating(1, side * sin60, cos60, 0.1);
        assert!(!shown.was_demonstrated(1));
        shown.end_reach(None, Some(1));
        assert!(shown.was_demonstrated(1), "shown in an earlier reach");
        let d = shown.demonstration(1).unwrap();
        assert!((d.angle - 30f64.to_radians()).abs() < 1e-9, "{d:?}");
        assert_eq!(d.side, side);
        // Weighted by how long and how much of the motion the robot had: 60° seen
        // three times as long as the straight line is a mean direction of 45°.
        shown.demonstrating(1, side * 0.0, 1.0, 0.1);
        shown.demonstrating(1, side * sin60, cos60, 0.3);
        shown.end_reach(None, Some(1));
        let d = shown.demonstration(1).unwrap();
        let expected = (0.3 * sin60).atan2(0.1 + 0.3 * cos60);
        assert!((d.angle - expected).abs() < 1e-9, "{d:?}");
        // What a person would not see does not replace it: a few degrees off the
        // line, a glimpse, or what was shown for a goal the reach did not end at.
        let few = 3f64.to_radians();
        shown.demonstrating(1, side * few.sin(), few.cos(), 1.0);
        shown.end_reach(None, Some(1));
        shown.demonstrating(1, side * sin60, cos60, 0.05);
        shown.end_reach(None, Some(1));
        shown.demonstrating(0, side * sin60, cos60, 1.0);
        shown.demonstrating(1, side * (-sin60), cos60, 1.0);
        shown.end_reach(None, Some(1));
        assert!(
            !shown.was_demonstrated(0),
            "shown while reaching for another goal"
        );
        let d = shown.demonstration(1).unwrap();
        assert_eq!(d.side, side * -1.0, "replaced by the reached goal's");
        shown.demonstrating(1, side * sin60, cos60, 1.0);
        shown.end_reach(None, None);
        assert_eq!(
            shown.demonstration(1).unwrap().side,
            side * -1.0,
            "no goal reached"
        );
        // A new task set forgets what was shown and the reach under way, not the
        // operator's row.
        let mut row = OperatorMeasures::default();
        on(&mut row, 0, &[1.0; 10]);
        row.demonstrating(0, side * sin60, cos60, 1.0);
        row.end_reach(None, Some(0));
        row.observe_mirror(&detector, 0, 1.0);
        let at = |name: &str, y: f64| Task::reach(name, Vector::new2(0.9, y));
        let (can, notepad, cup) = (at("can", 0.2), at("notepad", -0.2), at("cup", 0.1));
        // The same objects, moved and listed the other way round: the can's follows it.
        row.carry_demonstrations(&[can.clone(), notepad.clone()], &[notepad, can.clone()]);
        assert!(!row.was_demonstrated(0));
        assert_eq!(row.demonstration(1).unwrap().side, side);
        assert_eq!(row.mirroring_reaches, 1);
        assert!(!row.end_reach(Some(&detector), Some(0)), "nothing scored");
        assert_eq!(row.judged_reaches, 1);
        // Another object in the can's place starts with nothing, as after a convention
        // swap every task does.
        row.carry_demonstrations(&[at("notepad", -0.2), can.clone()], &[can.clone(), cup]);
        assert!(row.was_demonstrated(0) && !row.was_demonstrated(1));
        row.forget_demonstrations();
        assert!(!row.was_demonstrated(0));
        assert_eq!(row.mirroring_reaches, 1);
    }
}
