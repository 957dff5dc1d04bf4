//! The simulated operator: points at its goal with Gaussian direction noise at a
//! fixed speed, the human's own convention ("straight at what I want"), and stops
//! pushing once within tolerance of the goal.

use super::{InputSource, Reading, View};
use crate::config::SimulatedConfig;
use convey_math::Vector;

/// A small deterministic generator (xorshift64*), enough for input noise.
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Self {
        Noise(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

pub struct Simulated {
    goal_name: String,
    goal: Vector,
    config: SimulatedConfig,
    noise: Noise,
    /// When it first pushed (the station's clock) and where it ended, once done.
    first_push: Option<f64>,
    reached: Option<(f64, f64)>,
}

impl Simulated {
    pub fn new(goal_name: &str, goal: Vector, config: SimulatedConfig) -> Self {
        Simulated {
            goal_name: goal_name.to_string(),
            goal,
            noise: Noise::new(config.seed),
            config,
            first_push: None,
            reached: None,
        }
    }
}

impl InputSource for Simulated {
    fn name(&self) -> &'static str {
        "simulated"
    }

    fn read(&mut self, view: &View) -> Reading {
        let Some(position) = view.robot_position else {
            // No robot state yet: hold the deadman, command nothing.
            return Reading::Velocity {
                velocity: Vector::zeros(3),
                deadman: true,
            };
        };
        let to_goal = self.goal - position;
        let Some(direction) = to_goal
            .normalized()
            .filter(|_| to_goal.norm() > self.config.tolerance)
        else {
            self.reached = Some((to_goal.norm(), view.elapsed));
            return Reading::Done;
        };
        self.first_push.get_or_insert(view.elapsed);
        let jitter = Vector::new3(
            self.noise.gaussian(),
            self.noise.gaussian(),
            self.noise.gaussian(),
        ) * self.config.noise;
        let noisy = (direction + jitter).normalized().unwrap_or(direction);
        let speed = self.config.speed.min(to_goal.norm() * 5.0).max(0.02);
        Reading::Velocity {
            velocity: noisy * speed,
            deadman: true,
        }
    }

    fn summary(&self) -> Option<String> {
        let (distance, at) = self.reached?;
        let took = at - self.first_push.unwrap_or(at);
        Some(format!(
            "reached {}: {:.2} cm from it (within {:.1} cm), {took:.1} s after the first push",
            self.goal_name,
            distance * 100.0,
            self.config.tolerance * 100.0
        ))
    }
}
