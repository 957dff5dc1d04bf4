//! The explorer: a bandit learner over the styles, rewarded by how much the robot
//! carried them toward their goal. It learns from outcomes only — it does not look at
//! how the robot moved. Three classic strategies:
//! - ε-greedy: the best mean reward so far, or with probability ε a uniform style;
//! - UCB1: the style maximising `mean + c·sqrt(ln n / n_k)`, each style tried once first;
//! - Thompson sampling: a Beta(1 + successes, 1 + failures) draw per style, the reward in
//!   [0, 1] counted as a Bernoulli trial with that probability.
//!
//! Ties go to the preferred style (the own convention, or the style of a written hint),
//! which is also the first style pulled.

use super::{Feedback, ModelKind, OperatorModel, SimRng};
use rand::Rng;
use rand_distr::{Beta, Distribution};

/// How an explorer picks the style to try next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExplorerStrategy {
    #[allow(missing_docs)] // epsilon: the chance of a random style
    /// The best style so far, a random one with probability `epsilon`.
    EpsilonGreedy { epsilon: f64 },
    #[allow(missing_docs)] // c: the exploration weight
    /// UCB1 with exploration weight `c`.
    Ucb { c: f64 },
    /// Thompson sampling from Beta posteriors of the reward.
    Thompson,
}

#[derive(Clone, Debug)]
struct StyleStats {
    pulls: f64,
    mean: f64,
    successes: f64,
    failures: f64,
}

/// A bandit learner over styles, rewarded by how far the robot carried it.
pub struct Explorer {
    strategy: ExplorerStrategy,
    /// Per task, per style.
    stats: Vec<Vec<StyleStats>>,
    preferred: Vec<usize>,
}

impl Explorer {
    /// An explorer over `styles` styles per task, starting from its own style `own`.
    pub fn new(strategy: ExplorerStrategy, tasks: usize, styles: usize, own: usize) -> Self {
        let fresh = StyleStats {
            pulls: 0.0,
            mean: 0.0,
            successes: 0.0,
            failures: 0.0,
        };
        Explorer {
            strategy,
            stats: vec![vec![fresh; styles]; tasks],
            preferred: vec![own; tasks],
        }
    }

    /// The style with the highest score, the preferred style winning ties.
    fn best(&self, task: usize, score: impl Fn(usize, &StyleStats) -> f64) -> usize {
        let stats = &self.stats[task];
        let preferred = self.preferred[task];
        let mut best = preferred;
        let mut best_score = score(preferred, &stats[preferred]);
        for (k, s) in stats.iter().enumerate() {
            let v = score(k, s);
            if v > best_score {
                best = k;
                best_score = v;
            }
        }
        best
    }
}

impl OperatorModel for Explorer {
    fn kind(&self) -> ModelKind {
        match self.strategy {
            ExplorerStrategy::EpsilonGreedy { .. } => ModelKind::ExplorerEpsilonGreedy,
            ExplorerStrategy::Ucb { .. } => ModelKind::ExplorerUcb,
            ExplorerStrategy::Thompson => ModelKind::ExplorerThompson,
        }
    }

    fn choose(&mut self, task: usize, rng: &mut SimRng) -> usize {
        let styles = self.stats[task].len();
        let preferred = self.preferred[task];
        if self.stats[task][preferred].pulls == 0.0 {
            return preferred;
        }
        match self.strategy {
            ExplorerStrategy::EpsilonGreedy { epsilon } => {
                if rng.random::<f64>() < epsilon {
                    rng.random_range(0..styles)
                } else {
                    self.best(task, |_, s| s.mean)
                }
            }
            ExplorerStrategy::Ucb { c } => {
                if let Some(untried) = self.stats[task].iter().position(|s| s.pulls == 0.0) {
                    return untried;
                }
                let total: f64 = self.stats[task].iter().map(|s| s.pulls).sum();
                self.best(task, |_, s| s.mean + c * (total.ln() / s.pulls).sqrt())
            }
            ExplorerStrategy::Thompson => {
                let draws: Vec<f64> = self.stats[task]
                    .iter()
                    .map(|s| {
                        Beta::new(1.0 + s.successes, 1.0 + s.failures)
                            .map(|b| b.sample(rng))
                            .unwrap_or(0.5)
                    })
                    .collect();
                self.best(task, |k, _| draws[k])
            }
        }
    }

    fn learn(&mut self, task: usize, style: usize, feedback: &Feedback) {
        let reward = feedback.reward.clamp(0.0, 1.0);
        let s = &mut self.stats[task][style];
        s.pulls += 1.0;
        s.mean += (reward - s.mean) / s.pulls;
        s.successes += reward;
        s.failures += 1.0 - reward;
    }

    fn read(&mut self, understood: &[usize]) {
        for (task, style) in understood.iter().enumerate().take(self.preferred.len()) {
            self.preferred[task] = *style;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A 5-style bandit where style 3 pays 0.9 and the others 0.3.
    fn regret_of(strategy: ExplorerStrategy, pulls: usize) -> usize {
        let mut rng = SimRng::seed_from_u64(7);
        let mut explorer = Explorer::new(strategy, 1, 5, 0);
        let mut wrong = 0;
        for _ in 0..pulls {
            let style = explorer.choose(0, &mut rng);
            let reward = if style == 3 { 0.9 } else { 0.3 };
            wrong += usize::from(style != 3);
            explorer.learn(
                0,
                style,
                &Feedback {
                    demonstrated: None,
                    reward,
                    inputs: 0,
                },
            );
        }
        wrong
    }

    #[test]
    fn every_strategy_finds_the_paying_style() {
        for strategy in [
            ExplorerStrategy::EpsilonGreedy { epsilon: 0.1 },
            ExplorerStrategy::Ucb { c: 0.5 },
            ExplorerStrategy::Thompson,
        ] {
            let early = regret_of(strategy, 100);
            let late = regret_of(strategy, 400) - early;
            // Most of the 300 later pulls are on the right style.
            assert!(
                late < 90,
                "{strategy:?}: {early} wrong of the first 100, {late} of the next 300"
            );
        }
    }
}
