//! What an operator perceives of the robot during one interaction, tick by tick,
//! shared by the study (in lockstep with the planner) and the station (from the
//! planner's status): whether the robot carries them toward their goal — then they
//! let go of the stick —, how much of the way it did (the reward), and the style the
//! robot's own motion showed (the demonstration), weighted by the robot's share.
//!
//! One rule: the model sees only what a person would. A robot that heads straight
//! for the operator's goal shows nothing about how to push: it is what any helper
//! does, and the paper's No Assist robot "never attempted to show its convention to
//! the human: participants using No Assist had to learn the convention through trial
//! and error". So a demonstration is read only when the robot's motion departs
//! visibly from the straight line — its mean reading is nearer another style than
//! the operator's own ("the robot intervenes and exaggerates the arm's motion to
//! demonstrate more efficient inputs"). A wiggle is read as a person sees one, from
//! the left-right motion's swing about its own recent mean (one wiggle period): a
//! steady sideways drift toward an object off the straight-ahead line is no wiggle.

use crate::{Feedback, StyleSpace};
use convey_math::Vector;

/// Below this robot share the robot's motion is not read as showing anything.
const VISIBLE_SHARE: f64 = 0.05;

/// The robot's part of one tick, as the operator sees it.
#[derive(Clone, Copy, Debug)]
pub struct RobotView<'a> {
    /// The robot's share of the blended command (1 − the human's share).
    pub robot_share: f64,
    /// The planner is helping with the operator's own task (θ* is it).
    pub helping_me: bool,
    /// The robot's own (revealing) action, planar.
    pub robot_action: &'a Vector,
}

/// What one operator perceived of the robot so far in one interaction.
#[derive(Clone, Debug)]
pub struct Perception {
    /// The robot share that counts as carrying the operator all the way.
    max_robot_share: f64,
    /// From this robot share on, the operator lets go of the stick.
    release_share: f64,
    ticks: u64,
    /// Ticks on which the operator pushed the stick (not carried).
    pushes: u32,
    /// Whether the robot carried them at the last tick (they let go).
    carrying: bool,
    carried_sum: f64,
    shown_sum: f64,
    shown_weight: f64,
    /// A wiggle's recent signed left-right readings (one period), oldest overwritten.
    swing: Vec<f64>,
    swing_next: usize,
}

impl Perception {
    /// `max_robot_share`: [`convey_math::Blend::max_robot_share`] of the running
    /// blend; `release_share`: the participant's.
    pub fn new(max_robot_share: f64, release_share: f64) -> Self {
        Perception {
            swing: Vec::new(),
            swing_next: 0,
            max_robot_share: max_robot_share.max(1e-6),
            release_share,
            ticks: 0,
            pushes: 0,
            carrying: false,
            carried_sum: 0.0,
            shown_sum: 0.0,
            shown_weight: 0.0,
        }
    }

    /// One tick in which the operator pushes along `toward` with `lateral` as their
    /// left at `stick` speed; `robot` is what the robot did, if the operator saw it.
    /// Returns whether the robot carries them (they let go of the stick).
    pub fn observe(
        &mut self,
        styles: &StyleSpace,
        robot: Option<RobotView<'_>>,
        toward: &Vector,
        lateral: &Vector,
        stick: f64,
    ) -> bool {
        self.ticks += 1;
        if !self.carrying {
            self.pushes += 1;
        }
        self.carrying = match robot.filter(|r| r.helping_me) {
            None => false,
            Some(robot) => {
                let share = robot.robot_share.clamp(0.0, 1.0);
                self.carried_sum += share / self.max_robot_share;
                if share > VISIBLE_SHARE
                    && let Some(value) =
                        self.read(styles, robot.robot_action, toward, lateral, stick)
                {
                    self.shown_sum += share * value;
                    self.shown_weight += share;
                }
                share >= self.release_share
            }
        };
        self.carrying
    }

    /// One reading of the robot's action in the style space's terms: its angle for a
    /// rotation; for a wiggle, the size of its left-right swing about the mean of the
    /// last period's left-right motion, as a fraction of `stick`.
    fn read(
        &mut self,
        styles: &StyleSpace,
        action: &Vector,
        toward: &Vector,
        lateral: &Vector,
        stick: f64,
    ) -> Option<f64> {
        let StyleSpace::Wiggle { period, .. } = styles else {
            return styles.measure(action, toward, lateral, stick);
        };
        if !action.is_finite() || stick <= 0.0 {
            return None;
        }
        let side = action.dot(lateral) / stick;
        let period = (*period as usize).max(1);
        if self.swing.len() < period {
            self.swing.push(side);
        } else {
            self.swing[self.swing_next] = side;
            self.swing_next = (self.swing_next + 1) % period;
        }
        let mean = self.swing.iter().sum::<f64>() / self.swing.len() as f64;
        Some((side - mean).abs().min(1.0))
    }

    /// What the interaction taught: the style the robot showed — none when its motion
    /// read as the operator's own style, the straight line (see the module) —, the
    /// reward and the inputs it cost.
    pub fn feedback(&self, styles: &StyleSpace) -> Feedback {
        let own = styles.own_style();
        Feedback {
            inputs: self.pushes,
            demonstrated: (self.shown_weight > 0.0)
                .then(|| {
                    styles.nearest(styles.from_mean_reading(self.shown_sum / self.shown_weight))
                })
                .filter(|shown| *shown != own),
            reward: if self.ticks > 0 {
                (self.carried_sum / self.ticks as f64).clamp(0.0, 1.0)
            } else {
                0.0
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn carried_operators_let_go_and_see_the_robots_style() {
        let styles = StyleSpace::rotation_grid(13, 90.0);
        let mut p = Perception::new(0.7, 0.6);
        let toward = Vector::new2(1.0, 0.0);
        let left = Vector::new2(0.0, 1.0);
        // The robot pushes 30° to the left of the straight line, at full share.
        let shown = Vector::new2(30f64.to_radians().cos(), 30f64.to_radians().sin()) * 0.2;
        let robot = |share, helping_me| RobotView {
            robot_share: share,
            helping_me,
            robot_action: &shown,
        };
        assert!(!p.observe(&styles, None, &toward, &left, 0.2));
        assert!(!p.observe(&styles, Some(robot(0.7, false)), &toward, &left, 0.2));
        assert!(!p.observe(&styles, Some(robot(0.3, true)), &toward, &left, 0.2));
        assert!(p.observe(&styles, Some(robot(0.7, true)), &toward, &left, 0.2));
        // Carried: this tick is not an input.
        assert!(p.observe(&styles, Some(robot(0.7, true)), &toward, &left, 0.2));
        let f = p.feedback(&styles);
        assert_eq!(f.inputs, 4);
        assert!(
            (f.reward - (0.3 / 0.7 + 2.0) / 5.0).abs() < 1e-12,
            "{}",
            f.reward
        );
        let demonstrated = f.demonstrated.unwrap();
        assert!((styles.value(demonstrated) - 30.0).abs() < 1e-9);
    }

    /// A robot heading straight for the goal demonstrates nothing, however much it
    /// carries the operator.
    #[test]
    fn straight_assistance_is_no_demonstration() {
        let styles = StyleSpace::rotation_grid(13, 90.0);
        let mut p = Perception::new(0.7, 0.6);
        let toward = Vector::new2(1.0, 0.0);
        let left = Vector::new2(0.0, 1.0);
        let straight = Vector::new2(0.2, 0.004);
        for _ in 0..50 {
            p.observe(
                &styles,
                Some(RobotView {
                    robot_share: 0.7,
                    helping_me: true,
                    robot_action: &straight,
                }),
                &toward,
                &left,
                0.2,
            );
        }
        let f = p.feedback(&styles);
        assert_eq!(f.demonstrated, None);
        assert!(f.reward > 0.9);
    }

    /// A wiggle is read from its swing: a sinusoid of 0.4 of the stick's speed reads
    /// as 0.4 with or without a steady sideways drift under it; the drift alone, as
    /// no wiggle.
    #[test]
    fn a_wiggle_is_read_from_its_swing_not_from_a_steady_drift() {
        let styles = StyleSpace::wiggle_grid(7, 0.6, 25);
        let toward = Vector::new2(1.0, 0.0);
        let left = Vector::new2(0.0, 1.0);
        let stick = 0.2;
        let shown = |amplitude: f64, drift: f64| {
            let mut p = Perception::new(0.7, 0.99);
            for k in 0..100 {
                let side = amplitude * (std::f64::consts::TAU * k as f64 / 25.0).sin() + drift;
                let action = Vector::new2(0.15, side * stick);
                p.observe(
                    &styles,
                    Some(RobotView {
                        robot_share: 0.7,
                        helping_me: true,
                        robot_action: &action,
                    }),
                    &toward,
                    &left,
                    stick,
                );
            }
            p.feedback(&styles).demonstrated.map(|s| styles.value(s))
        };
        for drift in [0.0, 0.3] {
            let read = shown(0.4, drift).unwrap();
            assert!((read - 0.4).abs() < 1e-9, "drift {drift}: {read}");
        }
        assert_eq!(shown(0.0, 0.3), None);
    }
}
