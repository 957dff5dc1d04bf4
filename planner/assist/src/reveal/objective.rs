//! The objective of eq. (opt) in log form. With `ℓ_θ(a) = log π(a | s, θ)` (normalised)
//! and log-weights `w_θ` (0 for the paper's objective, `log b(θ)` for the
//! posterior-weighted one), the optimiser minimises
//!
//! `J(a) = log Σ_θ exp(w_θ + ℓ_θ(a)) − (w_θ* + ℓ_θ*(a))`,
//!
//! i.e. maximises `exp(−J) = e^{w*}π(a|θ*) / Σ_θ e^{w_θ}π(a|θ)`.

use convey_math::quadrature::LogSumExp;
use convey_math::{Convention, Situation, Vector};

pub struct Objective<'a> {
    pub convention: &'a dyn Convention,
    pub situation: &'a Situation<'a>,
    /// Log-normalisers of π per task over the action set.
    pub log_normalizers: &'a [f64],
    /// Log-weights per task (all 0 for the paper's objective).
    pub log_weights: &'a [f64],
    pub target: usize,
}

impl Objective<'_> {
    fn log_term(&self, task: usize, a: &Vector) -> f64 {
        self.log_weights[task] + self.convention.log_weight(self.situation, task, a)
            - self.log_normalizers[task]
    }

    /// `J(a)`; `+∞` where θ* has zero likelihood.
    pub fn cost(&self, a: &Vector) -> f64 {
        let mut acc = LogSumExp::default();
        let mut own = f64::NEG_INFINITY;
        for task in 0..self.log_normalizers.len() {
            let t = self.log_term(task, a);
            if task == self.target {
                own = t;
            }
            acc.add(t, 1.0);
        }
        let total = acc.value();
        if own == f64::NEG_INFINITY || total.is_nan() {
            f64::INFINITY
        } else {
            (total - own).max(0.0)
        }
    }

    /// `J(a)` and `∇J(a) = Σ_θ softmax_θ·∇ℓ_θ − ∇ℓ_θ*`. `scratch` holds one value per
    /// task (no allocation).
    pub fn cost_and_gradient(&self, a: &Vector, scratch: &mut [f64]) -> (f64, Vector) {
        let tasks = self.log_normalizers.len();
        let mut acc = LogSumExp::default();
        for (task, s) in scratch.iter_mut().enumerate().take(tasks) {
            *s = self.log_term(task, a);
            acc.add(*s, 1.0);
        }
        let total = acc.value();
        let own = scratch[self.target];
        if own == f64::NEG_INFINITY || !total.is_finite() {
            return (f64::INFINITY, Vector::zeros(a.dim()));
        }
        let mut gradient = Vector::zeros(a.dim());
        for (task, s) in scratch.iter().enumerate().take(tasks) {
            let share = (s - total).exp();
            let mut coefficient = share;
            if task == self.target {
                coefficient -= 1.0;
            }
            if coefficient != 0.0 {
                gradient +=
                    self.convention.log_weight_gradient(self.situation, task, a) * coefficient;
            }
        }
        ((total - own).max(0.0), gradient)
    }
}
