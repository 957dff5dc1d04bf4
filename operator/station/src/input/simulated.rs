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
    goal: Vector,
    config: SimulatedConfig,
    noise: Noise,
}

impl Simulated {
    pub fn new(goal: Vector, config: SimulatedConfig) -> Self {
        Simulated {
            goal,
            noise: Noise::new(config.seed),
            config,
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
        if to_goal.norm() <= self.config.tolerance {
            return Reading::Done;
        }
        let Some(direction) = to_goal.normalized() else {
            return Reading::Done;
        };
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
}
