//! The adapter: the operator of the paper's Proposition 1 and of its discussion, with
//! both of the proposition's traits at once.
//! - (a) They start on their own convention, the direct push, with a small non-zero
//!   probability on every other style (`1 − spread` on the own one), and explore from
//!   outcomes: a reach that cost fewer inputs than they are used to makes its style
//!   more likely, one that cost more makes it less likely — a gradient bandit (Sutton
//!   & Barto §2.8) on the relative saving `(baseline − inputs) / baseline`, the
//!   baseline being the mean cost of their reaches so far for that task.
//! - (b) When the robot demonstrates a style, they move toward it at their own
//!   adoption rate λ: `p ← (1 − λ)·p + λ·onehot(demonstrated)`.
//!
//! A written hint moves `p` toward the understood style by their trust.

use super::{Feedback, ModelKind, OperatorModel, SimRng, mix_toward, sample_index};

/// Explores from the inputs a reach cost and adopts what the robot demonstrates.
pub struct Adapter {
    /// Per task, a probability per style.
    probabilities: Vec<Vec<f64>>,
    /// Per task: mean inputs of the reaches so far and how many there were.
    baseline: Vec<(f64, u32)>,
    adoption_rate: f64,
    reward_step: f64,
    trust: f64,
}

/// The parameters of one adapter.
#[derive(Clone, Copy, Debug)]
pub struct AdapterParameters {
    /// Probability mass off the own style at the start.
    pub spread: f64,
    /// λ: how far one demonstration moves them.
    pub adoption_rate: f64,
    /// η: the gradient bandit's step on the relative saving.
    pub reward_step: f64,
    /// How far a written hint moves them.
    pub trust: f64,
}

impl Adapter {
    /// An adapter over `tasks` tasks and `styles` styles, `own` being the direct push.
    pub fn new(tasks: usize, styles: usize, own: usize, parameters: AdapterParameters) -> Self {
        let spread = parameters.spread.clamp(1e-6, 1.0);
        let others = styles.saturating_sub(1).max(1) as f64;
        let mut initial = vec![spread / others; styles];
        initial[own] = if styles > 1 { 1.0 - spread } else { 1.0 };
        Adapter {
            probabilities: vec![initial; tasks],
            baseline: vec![(0.0, 0); tasks],
            adoption_rate: parameters.adoption_rate.clamp(0.0, 1.0),
            reward_step: parameters.reward_step.max(0.0),
            trust: parameters.trust.clamp(0.0, 1.0),
        }
    }

    fn move_toward(&mut self, task: usize, style: usize, rate: f64) {
        mix_toward(&mut self.probabilities[task], style, rate);
    }

    /// The gradient bandit's step: preferences `H = ln p` move by
    /// `η·A·(1{k = held} − p_k)`, with A the relative saving of this reach.
    fn reinforce(&mut self, task: usize, held: usize, inputs: u32) {
        let cost = f64::from(inputs);
        let (mean, count) = self.baseline[task];
        self.baseline[task] = (mean + (cost - mean) / f64::from(count + 1), count + 1);
        if count == 0 {
            return;
        }
        let advantage = ((mean - cost) / mean.max(1.0)).clamp(-1.0, 1.0);
        let p = &mut self.probabilities[task];
        let step = self.reward_step * advantage;
        let shifted: Vec<f64> = p
            .iter()
            .enumerate()
            .map(|(k, pk)| pk.ln() + step * (if k == held { 1.0 } else { 0.0 } - pk))
            .collect();
        let top = shifted.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let total: f64 = shifted.iter().map(|h| (h - top).exp()).sum();
        for (pk, h) in p.iter_mut().zip(shifted) {
            *pk = (h - top).exp() / total;
        }
    }

    /// The probability of each style for `task`.
    pub fn probabilities(&self, task: usize) -> &[f64] {
        &self.probabilities[task]
    }
}

impl OperatorModel for Adapter {
    fn kind(&self) -> ModelKind {
        ModelKind::Adapter
    }

    fn choose(&mut self, task: usize, rng: &mut SimRng) -> usize {
        sample_index(&self.probabilities[task], rng)
    }

    fn learn(&mut self, task: usize, style: usize, feedback: &Feedback) {
        self.reinforce(task, style, feedback.inputs);
        if let Some(shown) = feedback.demonstrated {
            self.move_toward(task, shown, self.adoption_rate);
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

    const PARAMETERS: AdapterParameters = AdapterParameters {
        spread: 0.1,
        adoption_rate: 0.6,
        reward_step: 1.0,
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
    fn starts_on_the_direct_push_with_every_style_possible() {
        let a = Adapter::new(2, 5, 2, PARAMETERS);
        let p = a.probabilities(0);
        assert!((p[2] - 0.9).abs() < 1e-12);
        assert!(p.iter().all(|p| *p > 0.0));
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_cheaper_style_becomes_likelier_without_any_demonstration() {
        let mut a = Adapter::new(1, 5, 2, PARAMETERS);
        a.learn(0, 2, &feedback(None, 10));
        let before = a.probabilities(0)[4];
        // Style 4 cost 5 inputs against a baseline of 10.
        a.learn(0, 4, &feedback(None, 5));
        let after = a.probabilities(0)[4];
        assert!(after > before * 1.3, "{before} → {after}");
        // A dearer reach makes its style less likely.
        let own = a.probabilities(0)[2];
        a.learn(0, 2, &feedback(None, 20));
        assert!(a.probabilities(0)[2] < own);
        assert!((a.probabilities(0).iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn adopts_a_demonstration_within_two_reaches() {
        let mut a = Adapter::new(2, 5, 2, PARAMETERS);
        for _ in 0..2 {
            a.learn(0, 2, &feedback(Some(4), 8));
        }
        assert!(a.probabilities(0)[4] > 0.8, "{:?}", a.probabilities(0));
        // The other task is untouched.
        assert!((a.probabilities(1)[2] - 0.9).abs() < 1e-12);
    }
}
