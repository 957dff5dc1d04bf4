//! The mimic: the paper's assumption for revealing to work. (a) Every style starts with
//! a non-zero probability: the own convention gets `1 − spread`, the rest share
//! `spread` evenly. (b) After each interaction the operator moves their inputs toward
//! the motion the robot demonstrated: `p ← (1 − α)·p + α·onehot(demonstrated)`, with
//! learning rate α. A written hint moves `p` toward the understood style by `trust`.

use super::{Feedback, ModelKind, OperatorModel, SimRng, mix_toward, sample_index};

/// Copies the style the robot demonstrated, at its learning rate.
pub struct Mimic {
    /// Per task, a probability per style.
    probabilities: Vec<Vec<f64>>,
    learning_rate: f64,
    trust: f64,
}

impl Mimic {
    /// A mimic over `tasks` tasks and `styles` styles.
    pub fn new(
        tasks: usize,
        styles: usize,
        own: usize,
        learning_rate: f64,
        spread: f64,
        trust: f64,
    ) -> Self {
        let spread = spread.clamp(1e-6, 1.0);
        let mut initial = vec![spread / styles as f64; styles];
        initial[own] += 1.0 - spread;
        Mimic {
            probabilities: vec![initial; tasks],
            learning_rate: learning_rate.clamp(0.0, 1.0),
            trust: trust.clamp(0.0, 1.0),
        }
    }

    fn move_toward(&mut self, task: usize, style: usize, rate: f64) {
        mix_toward(&mut self.probabilities[task], style, rate);
    }

    /// The probability of each style for `task`.
    pub fn probabilities(&self, task: usize) -> &[f64] {
        &self.probabilities[task]
    }
}

impl OperatorModel for Mimic {
    fn kind(&self) -> ModelKind {
        ModelKind::Mimic
    }

    fn choose(&mut self, task: usize, rng: &mut SimRng) -> usize {
        sample_index(&self.probabilities[task], rng)
    }

    fn learn(&mut self, task: usize, _style: usize, feedback: &Feedback) {
        if let Some(shown) = feedback.demonstrated {
            self.move_toward(task, shown, self.learning_rate);
        }
    }

    fn read(&mut self, understood: &[usize]) {
        for (task, style) in understood.iter().enumerate().take(self.probabilities.len()) {
            self.move_toward(task, *style, self.trust);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_everywhere_and_converges_to_the_demonstration() {
        let mut m = Mimic::new(2, 5, 2, 0.5, 0.1, 0.5);
        assert!(m.probabilities(0).iter().all(|p| *p > 0.0));
        assert!((m.probabilities(0).iter().sum::<f64>() - 1.0).abs() < 1e-12);
        for _ in 0..10 {
            m.learn(
                0,
                2,
                &Feedback {
                    demonstrated: Some(4),
                    reward: 0.0,
                    inputs: 0,
                },
            );
        }
        assert!(m.probabilities(0)[4] > 0.99);
        // The other task is untouched.
        assert!(m.probabilities(1)[2] > 0.9);
        assert!((m.probabilities(0).iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
