//! Directional convention: an arbitrary direction per task (e.g. up = notepad, down =
//! marker): `π(a | θ) ∝ exp(β·cos∠(a, d_θ))`, independent of the state.

use super::cosine::ball_log_normalizer_of_cosine;
use super::{Convention, ConventionSpec, Situation, cosine, cosine_gradient};
use crate::vector::Vector;

/// The directional convention (see the module).
#[derive(Clone, Debug)]
pub struct Directional {
    /// Rationality β (dimensionless).
    pub beta: f64,
    /// One unit direction per task, in task order.
    pub directions: Vec<Vector>,
}

impl Convention for Directional {
    fn spec(&self) -> ConventionSpec {
        ConventionSpec::Directional {
            beta: self.beta,
            directions: self.directions.clone(),
        }
    }

    fn log_weight(&self, _: &Situation, task: usize, action: &Vector) -> f64 {
        self.beta * cosine(action, &self.directions[task])
    }

    fn log_weight_gradient(&self, _: &Situation, task: usize, action: &Vector) -> Vector {
        cosine_gradient(action, &self.directions[task]) * self.beta
    }

    fn log_normalizer_ball(&self, situation: &Situation, _: usize, v_max: f64) -> f64 {
        ball_log_normalizer_of_cosine(situation.state.dim(), self.beta, v_max)
    }
}
