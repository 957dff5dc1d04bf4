//! The robot's belief b(θ) over tasks, eq. (belief)/(bayes): a log-space Bayes update
//! `log b' = log b + log π(a_H | s, θ) − log Σ`, always normalised and never NaN.
//! An update with a NaN/+∞ likelihood, or one that rules out every task, is refused and
//! leaves the belief as it was.

use crate::error::MathError;
use crate::quadrature::log_sum_exp;

/// The belief over tasks, kept in log space.
#[derive(Clone, Debug, PartialEq)]
pub struct Belief {
    log_p: Vec<f64>,
    /// Lower bound on any task's probability after an update (0 = exact Bayes).
    floor: f64,
}

impl Belief {
    /// Every one of `tasks` tasks equally likely (at least one task).
    pub fn uniform(tasks: usize) -> Self {
        let n = tasks.max(1);
        Belief {
            log_p: vec![-(n as f64).ln(); n],
            floor: 0.0,
        }
    }

    /// A belief from a prior: non-negative finite weights with a positive sum
    /// (normalised here).
    pub fn from_prior(prior: &[f64]) -> Result<Self, MathError> {
        if prior.is_empty() {
            return Err(MathError::invalid("prior", "must have one weight per task"));
        }
        for (i, p) in prior.iter().enumerate() {
            if !p.is_finite() || *p < 0.0 {
                return Err(MathError::invalid(
                    format!("prior[{i}]"),
                    format!("must be a finite number >= 0, got {p}"),
                ));
            }
        }
        let sum: f64 = prior.iter().sum();
        if sum <= 0.0 || !sum.is_finite() {
            return Err(MathError::invalid(
                "prior",
                "weights must have a positive finite sum",
            ));
        }
        Ok(Belief {
            log_p: prior.iter().map(|p| (p / sum).ln()).collect(),
            floor: 0.0,
        })
    }

    /// Keeps every task's probability at least `floor` after each update, so that a
    /// task ruled out by a burst of misleading inputs can still be recovered.
    pub fn with_floor(mut self, floor: f64) -> Self {
        self.floor = floor.clamp(0.0, 0.5 / self.log_p.len() as f64);
        self
    }

    /// The number of tasks.
    pub fn len(&self) -> usize {
        self.log_p.len()
    }

    /// Never true: a belief has at least one task.
    pub fn is_empty(&self) -> bool {
        self.log_p.is_empty()
    }

    /// `log b(θ)` per task.
    pub fn log_probabilities(&self) -> &[f64] {
        &self.log_p
    }

    /// `b(θ)` of one task (0 for an index past the end).
    pub fn probability(&self, task: usize) -> f64 {
        self.log_p[task].exp()
    }

    /// `b(θ)` per task, in task order.
    pub fn probabilities(&self) -> impl Iterator<Item = f64> + '_ {
        self.log_p.iter().map(|l| l.exp())
    }

    /// θ* = argmax b(θ); ties go to the first task.
    pub fn most_likely(&self) -> usize {
        let mut best = 0;
        for (i, l) in self.log_p.iter().enumerate() {
            if *l > self.log_p[best] {
                best = i;
            }
        }
        best
    }

    /// Bayes update with one log-likelihood per task. No allocation.
    pub fn update(&mut self, log_likelihoods: &[f64]) -> Result<(), MathError> {
        if log_likelihoods.len() != self.log_p.len() {
            return Err(MathError::invalid(
                "likelihoods",
                format!(
                    "expected {} values, got {}",
                    self.log_p.len(),
                    log_likelihoods.len()
                ),
            ));
        }
        if log_likelihoods
            .iter()
            .any(|l| l.is_nan() || *l == f64::INFINITY)
        {
            return Err(MathError::invalid("likelihoods", "NaN or +inf likelihood"));
        }
        let mut max = f64::NEG_INFINITY;
        for (p, l) in self.log_p.iter().zip(log_likelihoods) {
            max = max.max(p + l);
        }
        if max == f64::NEG_INFINITY {
            return Err(MathError::invalid(
                "likelihoods",
                "the input rules out every task",
            ));
        }
        let mut sum = 0.0;
        for (p, l) in self.log_p.iter().zip(log_likelihoods) {
            sum += (p + l - max).exp();
        }
        // Subtract the max first: at extreme magnitudes `max + ln(sum)` would round
        // the ln(sum) away.
        let log_sum = sum.ln();
        for (p, l) in self.log_p.iter_mut().zip(log_likelihoods) {
            *p = (*p + l - max) - log_sum;
        }
        if self.floor > 0.0 {
            let floor = self.floor.ln();
            for p in &mut self.log_p {
                *p = p.max(floor);
            }
            let norm = log_sum_exp(&self.log_p);
            for p in &mut self.log_p {
                *p -= norm;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn ties_go_to_the_first_task() {
        assert_eq!(Belief::uniform(3).most_likely(), 0);
    }

    #[test]
    fn refused_updates_leave_the_belief_unchanged() {
        let mut b = Belief::from_prior(&[1.0, 3.0]).unwrap();
        let before = b.clone();
        assert!(b.update(&[f64::NAN, 0.0]).is_err());
        assert!(b.update(&[f64::NEG_INFINITY, f64::NEG_INFINITY]).is_err());
        assert!(b.update(&[0.0]).is_err());
        assert_eq!(b, before);
        assert!(Belief::from_prior(&[0.0, 0.0]).is_err());
        assert!(Belief::from_prior(&[-1.0, 2.0]).is_err());
    }

    #[test]
    fn floor_keeps_tasks_recoverable() {
        let mut b = Belief::uniform(2).with_floor(1e-3);
        for _ in 0..100 {
            b.update(&[0.0, -50.0]).unwrap();
        }
        assert!(b.probability(1) >= 0.9e-3);
        b.update(&[-100.0, 0.0]).unwrap();
        assert_eq!(b.most_likely(), 1);
    }

    fn adversarial() -> impl Strategy<Value = f64> {
        prop_oneof![
            -1e308f64..1e308,
            Just(f64::NEG_INFINITY),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(-1e-320),
            -800.0f64..800.0,
        ]
    }

    proptest! {
        #[test]
        fn belief_stays_normalised_and_finite(
            updates in prop::collection::vec(prop::collection::vec(adversarial(), 4), 1..40),
            floor in prop_oneof![Just(0.0), 1e-9f64..1e-2],
        ) {
            let mut b = Belief::uniform(4).with_floor(floor);
            for u in &updates {
                let _ = b.update(u);
                let sum: f64 = b.probabilities().sum();
                prop_assert!((sum - 1.0).abs() < 1e-9, "sum {}", sum);
                prop_assert!(b.log_probabilities().iter().all(|l| !l.is_nan() && *l <= 1e-12));
                prop_assert!(b.most_likely() < 4);
            }
        }
    }
}
