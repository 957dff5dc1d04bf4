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
    /// When it first pushed (the station's clock), and once done its distance from
    /// the goal, when, and whether it got there.
    first_push: Option<f64>,
    ended: Option<(f64, f64, bool)>,
}

impl Simulated {
    pub fn new(goal_name: &str, goal: Vector, config: SimulatedConfig) -> Self {
        Simulated {
            goal_name: goal_name.to_string(),
            goal,
            noise: Noise::new(config.seed),
            config,
            first_push: None,
            ended: None,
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
            self.ended = Some((to_goal.norm(), view.elapsed, true));
            return Reading::Done;
        };
        let first_push = *self.first_push.get_or_insert(view.elapsed);
        if view.elapsed - first_push > self.config.give_up_after_s {
            self.ended = Some((to_goal.norm(), view.elapsed, false));
            return Reading::Done;
        }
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

    fn summary(&self) -> Option<Result<String, String>> {
        let (distance, at, reached) = self.ended?;
        let took = at - self.first_push.unwrap_or(at);
        Some(if reached {
            Ok(format!(
                "reached {}: {:.2} cm from it (within {:.1} cm), {took:.1} s after the first push",
                self.goal_name,
                distance * 100.0,
                self.config.tolerance * 100.0
            ))
        } else {
            Err(format!(
                "did not reach {} within {took:.0} s (simulated.give_up_after_s): the arm \
                 stopped {:.1} cm from it; `convey-robot status` says why it does not follow",
                self.goal_name,
                distance * 100.0
            ))
        })
    }
}
