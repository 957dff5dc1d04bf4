//! Amplitude convention (the paper's part 3): the task is told by how large the
//! operator's left-right oscillation is — small for the drawer, large for the soup can.
//!
//! Over the newest `window` inputs including the current one, the oscillation
//! amplitude is the RMS of the lateral component `a·u` (m/s). Task θ expects amplitude
//! `A_θ`: `π(a | history, θ) ∝ exp(−β·|rms − A_θ|)`, with β in 1/(m/s).

use super::{Convention, ConventionSpec, Situation};
use crate::quadrature::{LogSumExp, add_interval};
use crate::vector::Vector;
use std::f64::consts::PI;

/// The amplitude convention (see the module).
#[derive(Clone, Debug)]
pub struct Amplitude {
    /// Rationality β (1/(m/s)).
    pub beta: f64,
    /// Unit lateral axis (the operator's left-right).
    pub axis: Vector,
    /// Expected RMS lateral input per task, in task order (m/s).
    pub amplitudes: Vec<f64>,
    /// Number of inputs, including the current one, the amplitude is taken over.
    pub window: usize,
}

impl Amplitude {
    /// Sum of squared lateral components of the previous `window − 1` inputs, and the
    /// number of inputs the RMS divides by (those plus the current one).
    fn history_terms(&self, situation: &Situation) -> (f64, f64) {
        let mut sum = 0.0;
        let mut count = 1.0;
        for h in situation.history.recent(self.window.saturating_sub(1)) {
            let lateral = h.dot(&self.axis);
            sum += lateral * lateral;
            count += 1.0;
        }
        (sum, count)
    }

    fn rms(sum: f64, count: f64, lateral: f64) -> f64 {
        ((sum + lateral * lateral) / count).sqrt()
    }
}

impl Convention for Amplitude {
    fn spec(&self) -> ConventionSpec {
        ConventionSpec::Amplitude {
            beta: self.beta,
            axis: self.axis,
            amplitudes: self.amplitudes.clone(),
            window: self.window,
        }
    }

    fn log_weight(&self, situation: &Situation, task: usize, action: &Vector) -> f64 {
        let (sum, count) = self.history_terms(situation);
        let rms = Self::rms(sum, count, action.dot(&self.axis));
        -self.beta * (rms - self.amplitudes[task]).abs()
    }

    fn log_weight_gradient(&self, situation: &Situation, task: usize, action: &Vector) -> Vector {
        let (sum, count) = self.history_terms(situation);
        let lateral = action.dot(&self.axis);
        let rms = Self::rms(sum, count, lateral);
        if rms <= 0.0 {
            return Vector::zeros(action.dim());
        }
        let diff = rms - self.amplitudes[task];
        let sign = if diff > 0.0 {
            1.0
        } else if diff < 0.0 {
            -1.0
        } else {
            0.0
        };
        self.axis * (-self.beta * sign * lateral / (count * rms))
    }

    fn log_normalizer_ball(&self, situation: &Situation, task: usize, v_max: f64) -> f64 {
        // The weight depends on a only through ℓ = a·u: integrate over ℓ, weighting by
        // the volume of the ball's cross-section at ℓ.
        let dim = situation.state.dim();
        let (sum, count) = self.history_terms(situation);
        let target = self.amplitudes[task];
        let weight = |lateral: f64| -> f64 {
            let rest = (v_max * v_max - lateral * lateral).max(0.0);
            let log_cross = match dim {
                1 => 0.0,
                2 => (2.0 * rest.sqrt()).ln(),
                _ => (PI * rest).ln(),
            };
            -self.beta * (Self::rms(sum, count, lateral) - target).abs() + log_cross
        };
        // |rms − A| has kinks at ℓ = ±sqrt(A²·n − Σh²): integrate piecewise.
        let kink = (target * target * count - sum).max(0.0).sqrt().min(v_max);
        let mut acc = LogSumExp::default();
        add_interval(&mut acc, -v_max, -kink, weight);
        add_interval(&mut acc, -kink, kink, weight);
        add_interval(&mut acc, kink, v_max, weight);
        acc.value()
    }

    fn uses_history(&self) -> bool {
        true
    }
}
