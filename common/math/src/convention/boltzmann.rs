//! Boltzmann-rational convention: `π(a | s, θ) ∝ exp(−β·c_θ(s + dt·a))`, the human
//! noisily moves toward the task (for a reach, `c = ‖x − g‖`).

use super::{Convention, ConventionSpec, Situation};
use crate::quadrature::log_ball_integral_exp_neg_distance;
use crate::task::CostShape;
use crate::vector::Vector;

/// The Boltzmann convention (see the module).
#[derive(Clone, Debug)]
pub struct Boltzmann {
    /// Rationality β (1/m).
    pub beta: f64,
}

impl Convention for Boltzmann {
    fn spec(&self) -> ConventionSpec {
        ConventionSpec::Boltzmann { beta: self.beta }
    }

    fn log_weight(&self, situation: &Situation, task: usize, action: &Vector) -> f64 {
        let s = situation.state;
        let shape = situation.tasks[task].cost_shape(&s);
        // Offsets of the cost-to-go cancel in the normalised likelihood; leave them out.
        let offset = match shape {
            CostShape::Euclidean { offset, .. } => offset,
            CostShape::Rail { .. } => 0.0,
        };
        -self.beta * (shape.cost(&(s + *action * situation.dt)) - offset)
    }

    fn log_weight_gradient(&self, situation: &Situation, task: usize, action: &Vector) -> Vector {
        let s = situation.state;
        let shape = situation.tasks[task].cost_shape(&s);
        shape.gradient(&(s + *action * situation.dt)) * (-self.beta * situation.dt)
    }

    fn log_normalizer_ball(&self, situation: &Situation, task: usize, v_max: f64) -> f64 {
        let s = situation.state;
        let dt = situation.dt;
        match situation.tasks[task].cost_shape(&s) {
            // Substituting x = s + dt·a: ∫ exp(−β‖x − g‖) over the ball of radius dt·v_max
            // around s, divided by dt^d.
            CostShape::Euclidean { target, .. } => {
                log_ball_integral_exp_neg_distance(&s, dt * v_max, &target, self.beta)
                    - s.dim() as f64 * dt.ln()
            }
            CostShape::Rail { .. } => crate::quadrature::log_ball_integral(s.dim(), v_max, |a| {
                self.log_weight(situation, task, a)
            }),
        }
    }
}
