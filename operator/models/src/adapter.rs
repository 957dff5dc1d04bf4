//! The adapter: the operator of the paper's Proposition 1 and of its discussion, with
//! both of the proposition's traits at once, and a stated trial-and-error rule.
//! - (a) "the initial probability of each joystick input is nonzero": they start on
//!   their own convention, the direct push, and explore by **decaying ε-greedy** (Auer,
//!   Cesa-Bianchi & Fischer 2002, "ε_n-greedy"): at their t-th reach for a task they try
//!   a uniformly drawn style with probability `ε_t = min(spread, c·K/t)` (K styles),
//!   and otherwise
//!   hold the style whose reaches cost the fewest inputs on average so far (their own
//!   convention until another has done better). Its regret grows like log t — the
//!   paper's "at least logarithmic in time" without revealing actions is what this
//!   learner does when nothing is shown. The rate and its decay are not from the
//!   paper (it reports none); fixed before any comparison.
//! - (b) "the human update their inputs to match the robot's motion": when the robot
//!   demonstrates a style they follow it on a reach with a probability that each
//!   demonstration moves by their adoption rate λ, `g ← (1 − λ)·g + λ·onehot(shown)` —
//!   "8 out of the 9 users adapted to the robot's convention immediately — these
//!   participants only needed one or two interactions".
//!
//! A written description moves the same guidance toward the style they understood, by
//! their trust. Whatever made them hold a style, its reach's cost is learned.

use super::{Feedback, ModelKind, OperatorModel, SimRng, mix_toward, sample_index};
use rand::Rng;

/// Explores by decaying ε-greedy on the inputs a reach cost and follows what the robot
/// demonstrates.
pub struct Adapter {
    /// Per task: the guidance, a weight per style summing to at most 1 (the chance of
    /// following it on a reach).
    guidance: Vec<Vec<f64>>,
    /// Per task, per style: (mean inputs, reaches).
    costs: Vec<Vec<(f64, u32)>>,
    /// Per task: reaches so far.
    reaches: Vec<u32>,
    own: usize,
    parameters: AdapterParameters,
}

/// The parameters of one adapter.
#[derive(Clone, Copy, Debug)]
pub struct AdapterParameters {
    /// The largest exploration rate, that of their first reaches: the probability
    /// off the own style at the start.
    pub spread: f64,
    /// c of the decaying rate `min(spread, c·K/t)`, K the number of styles.
    pub exploration_scale: f64,
    /// λ: how far one demonstration moves them.
    pub adoption_rate: f64,
    /// How far a written description moves them.
    pub trust: f64,
}

impl Adapter {
    /// An adapter over `tasks` tasks and `styles` styles, `own` being the direct push.
    pub fn new(tasks: usize, styles: usize, own: usize, parameters: AdapterParameters) -> Self {
        Adapter {
            guidance: vec![vec![0.0; styles]; tasks],
            costs: vec![vec![(0.0, 0); styles]; tasks],
            reaches: vec![0; tasks],
            own,
            parameters: AdapterParameters {
                spread: parameters.spread.clamp(0.0, 1.0),
                exploration_scale: parameters.exploration_scale.max(0.0),
                adoption_rate: parameters.adoption_rate.clamp(0.0, 1.0),
                trust: parameters.trust.clamp(0.0, 1.0),
            },
        }
    }

    /// The exploration rate of the task's next reach.
    pub fn exploration_rate(&self, task: usize) -> f64 {
        let t = f64::from(self.reaches[task] + 1);
        let styles = self.costs[task].len() as f64;
        self.parameters
            .spread
            .min(self.parameters.exploration_scale * styles / t)
    }

    /// The style whose reaches cost least on average; the own style until another has
    /// done better (and before any reach).
    pub fn greedy(&self, task: usize) -> usize {
        let costs = &self.costs[task];
        let mut best = self.own;
        for (k, (mean, n)) in costs.iter().enumerate() {
            let (best_mean, best_n) = costs[best];
            if *n > 0 && (best_n == 0 || *mean < best_mean) {
                best = k;
            }
        }
        best
    }

    /// The chance of following guidance (a demonstration or a description) on the
    /// task's next reach.
    pub fn guided(&self, task: usize) -> f64 {
        self.guidance[task].iter().sum::<f64>().min(1.0)
    }
}

impl OperatorModel for Adapter {
    fn kind(&self) -> ModelKind {
        ModelKind::Adapter
    }

    fn choose(&mut self, task: usize, rng: &mut SimRng) -> usize {
        let guided = self.guided(task);
        if guided > 0.0 && rng.random::<f64>() < guided {
            return sample_index(&self.guidance[task], rng);
        }
        if rng.random::<f64>() < self.exploration_rate(task) {
            return rng.random_range(0..self.costs[task].len());
        }
        self.greedy(task)
    }

    fn learn(&mut self, task: usize, style: usize, feedback: &Feedback) {
        let (mean, n) = &mut self.costs[task][style];
        *n += 1;
        *mean += (f64::from(feedback.inputs) - *mean) / f64::from(*n);
        self.reaches[task] += 1;
        if let Some(shown) = feedback.demonstrated {
            mix_toward(
                &mut self.guidance[task],
                shown,
                self.parameters.adoption_rate,
            );
        }
    }

    fn read(&mut self, understood: &[usize]) {
        for (task, style) in understood.iter().enumerate().take(self.guidance.len()) {
            mix_toward(&mut self.guidance[task], *style, self.parameters.trust);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    const PARAMETERS: AdapterParameters = AdapterParameters {
        spread: 0.1,
        exploration_scale: 0.2,
        adoption_rate: 0.6,
        trust: 0.5,
    };

    fn feedback(demonstrated: Option<usize>, inputs: u32) -> Feedback {
        Feedback {
            demonstrated,
            reward: 0.0,
            inputs,
        }
    }

    #[test]
    fn starts_on_the_direct_push_and_explores_less_and_less() {
        let mut a = Adapter::new(2, 5, 2, PARAMETERS);
        assert_eq!(a.greedy(0), 2);
        assert_eq!(a.guided(0), 0.0);
        assert!((a.exploration_rate(0) - 0.1).abs() < 1e-12);
        // c·K/t = 0.2·5/t: the cap holds for ten reaches, then it decays.
        for _ in 0..19 {
            a.learn(0, 2, &feedback(None, 10));
        }
        assert!((a.exploration_rate(0) - 0.05).abs() < 1e-12);
        // The other task is untouched.
        assert!((a.exploration_rate(1) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_cheaper_style_is_held_once_found_without_any_demonstration() {
        let mut a = Adapter::new(1, 5, 2, PARAMETERS);
        a.learn(0, 2, &feedback(None, 10));
        a.learn(0, 4, &feedback(None, 5));
        assert_eq!(a.greedy(0), 4);
        // A dearer one is not.
        a.learn(0, 0, &feedback(None, 20));
        assert_eq!(a.greedy(0), 4);
    }

    /// Without demonstrations, on a bandit where one style of five costs half the
    /// inputs, the reaches on other styles grow ever more slowly: the second 200
    /// reaches have fewer than half as many as the first 200 (ε₀ 0.3, c 0.5).
    #[test]
    fn its_regret_grows_ever_more_slowly_when_nothing_is_shown() {
        let mut wrong_first = 0;
        let mut wrong_second = 0;
        for seed in 0..40 {
            let mut rng = SimRng::seed_from_u64(seed);
            let mut a = Adapter::new(
                1,
                5,
                2,
                AdapterParameters {
                    spread: 0.3,
                    exploration_scale: 0.5,
                    ..PARAMETERS
                },
            );
            for reach in 0..400 {
                let style = a.choose(0, &mut rng);
                let inputs = if style == 4 { 10 } else { 20 };
                if style != 4 {
                    if reach < 200 {
                        wrong_first += 1;
                    } else {
                        wrong_second += 1;
                    }
                }
                a.learn(0, style, &feedback(None, inputs));
            }
        }
        assert!(
            wrong_second * 2 < wrong_first,
            "{wrong_first} wrong in the first 200 reaches, {wrong_second} in the next"
        );
    }

    #[test]
    fn follows_a_demonstration_within_two_reaches() {
        let mut a = Adapter::new(2, 5, 2, PARAMETERS);
        for _ in 0..2 {
            a.learn(0, 2, &feedback(Some(4), 8));
        }
        assert!(a.guidance[0][4] > 0.8, "{:?}", a.guidance[0]);
        assert!(a.guided(0) > 0.8);
        assert_eq!(a.guided(1), 0.0);
    }
}
