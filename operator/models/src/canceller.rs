//! The canceller: like the one participant in the paper who never adapted, they push
//! against the robot's guidance to cancel it. They expect the robot to go the way they
//! think is right (their own convention, or what a written hint told them); when it
//! demonstrated something else, next time they push the mirror image of that
//! deviation: `expected − (shown − expected)`. When the robot shows what they expected
//! there is nothing to cancel and they hold their expected style, and so when the
//! robot does not assist at all: the paper's participant pushed against the guidance
//! "to cancel out any autonomous guidance and move directly to the goal", so with none
//! to cancel they move directly.

use super::{Feedback, ModelKind, OperatorModel, SimRng, StyleSpace};

/// Pushes straight at the goal and cancels any guidance it did not expect.
pub struct Canceller {
    styles: StyleSpace,
    expected: Vec<usize>,
    last_shown: Vec<Option<usize>>,
    assisted: bool,
}

impl Canceller {
    /// A canceller over `tasks` tasks that reads the robot's motion in `styles`.
    pub fn new(tasks: usize, styles: StyleSpace) -> Self {
        let own = styles.own_style();
        Canceller {
            styles,
            expected: vec![own; tasks],
            last_shown: vec![None; tasks],
            assisted: true,
        }
    }
}

impl OperatorModel for Canceller {
    fn kind(&self) -> ModelKind {
        ModelKind::Canceller
    }

    fn choose(&mut self, task: usize, _rng: &mut SimRng) -> usize {
        let expected = self.expected[task];
        match self.last_shown[task] {
            Some(shown) if shown != expected && self.assisted => {
                let e = self.styles.value(expected);
                self.styles.nearest(e - (self.styles.value(shown) - e))
            }
            _ => expected,
        }
    }

    fn learn(&mut self, task: usize, _style: usize, feedback: &Feedback) {
        if feedback.demonstrated.is_some() {
            self.last_shown[task] = feedback.demonstrated;
        }
    }

    fn read(&mut self, understood: &[usize]) {
        for (task, style) in understood.iter().enumerate().take(self.expected.len()) {
            self.expected[task] = *style;
        }
    }

    fn assisted(&mut self, assisted: bool) {
        self.assisted = assisted;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn pushes_the_mirror_of_the_guidance_unless_it_was_expected() {
        let styles = StyleSpace::rotation_grid(13, 90.0);
        let mut rng = SimRng::seed_from_u64(1);
        let mut c = Canceller::new(1, styles.clone());
        assert_eq!(c.choose(0, &mut rng), 6);
        let shown = styles.nearest(30.0);
        let feedback = Feedback {
            demonstrated: Some(shown),
            reward: 0.5,
            inputs: 0,
        };
        c.learn(0, 6, &feedback);
        assert_eq!(styles.value(c.choose(0, &mut rng)), -30.0);
        // Without assistance there is nothing to cancel: straight at the goal.
        c.assisted(false);
        assert_eq!(c.choose(0, &mut rng), 6);
        c.assisted(true);
        assert_eq!(styles.value(c.choose(0, &mut rng)), -30.0);
        c.read(&[shown]);
        assert_eq!(c.choose(0, &mut rng), shown);
    }
}
