//! Cosine-similarity convention: `π(a | s, θ) ∝ exp(β·cos∠(a, a*_θ(s)))`, the human
//! points the joystick along the task's optimal direction (for a reach, `g − s`).

use super::{Convention, ConventionSpec, Situation, cosine, cosine_gradient};
use crate::quadrature::log_sphere_integral_exp_cos;
use crate::vector::Vector;

/// The cosine convention (see the module).
#[derive(Clone, Debug)]
pub struct Cosine {
    /// Rationality β (dimensionless).
    pub beta: f64,
}

impl Convention for Cosine {
    fn spec(&self) -> ConventionSpec {
        ConventionSpec::Cosine { beta: self.beta }
    }

    fn log_weight(&self, situation: &Situation, task: usize, action: &Vector) -> f64 {
        let w = situation.tasks[task].optimal_direction(&situation.state);
        self.beta * cosine(action, &w)
    }

    fn log_weight_gradient(&self, situation: &Situation, task: usize, action: &Vector) -> Vector {
        let w = situation.tasks[task].optimal_direction(&situation.state);
        cosine_gradient(action, &w) * self.beta
    }

    fn log_normalizer_ball(&self, situation: &Situation, task: usize, v_max: f64) -> f64 {
        let dim = situation.state.dim();
        if situation.tasks[task]
            .optimal_direction(&situation.state)
            .normalized()
            .is_none()
        {
            // At the goal every direction has cosine 0: the density is uniform.
            return crate::quadrature::ball_volume(dim, v_max).ln();
        }
        ball_log_normalizer_of_cosine(dim, self.beta, v_max)
    }
}

/// `log ∫_{‖a‖ ≤ v} exp(β·cos∠(a, w)) da = log(v^d / d) + log ∫_{S^{d−1}} exp(β cos)`.
pub(crate) fn ball_log_normalizer_of_cosine(dim: usize, beta: f64, v_max: f64) -> f64 {
    dim as f64 * v_max.ln() - (dim as f64).ln() + log_sphere_integral_exp_cos(dim, beta)
}
