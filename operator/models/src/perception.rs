//! What an operator perceives of the robot during one interaction, tick by tick,
//! shared by the study (in lockstep with the planner) and the station (from the
//! planner's status): whether the robot carries them toward their goal — then they
//! let go of the stick —, how much of the way it did (the reward), and the style the
//! robot's own motion showed (the demonstration), weighted by the robot's share.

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
}

impl Perception {
    /// `max_robot_share`: [`convey_math::Blend::max_robot_share`] of the running
    /// blend; `release_share`: the participant's.
    pub fn new(max_robot_share: f64, release_share: f64) -> Self {
        Perception {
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
                    && let Some(value) = styles.measure(robot.robot_action, toward, lateral, stick)
                {
                    self.shown_sum += share * value;
                    self.shown_weight += share;
                }
                share >= self.release_share
            }
        };
        self.carrying
    }

    /// What the interaction taught: the style the robot showed, the reward and the
    /// inputs it cost.
    pub fn feedback(&self, styles: &StyleSpace) -> Feedback {
        Feedback {
            inputs: self.pushes,
            demonstrated: (self.shown_weight > 0.0).then(|| {
                styles.nearest(styles.from_mean_reading(self.shown_sum / self.shown_weight))
            }),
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
}
