//! Kinematic simulation of the end effector: integrates the commanded velocity.
//! Limits are applied by the executor before it gets here.

use crate::backend::{ArmBackend, ArmState};
use convey_common::Vector;

pub struct SimArm {
    start: Vector,
    state: ArmState,
}

impl SimArm {
    pub fn new(start: Vector) -> Self {
        SimArm {
            start,
            state: ArmState {
                position: start,
                velocity: Vector::zeros(3),
                joints: [0.0; 6],
                motion_refused: false,
            },
        }
    }
}

impl ArmBackend for SimArm {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn step(&mut self, velocity: Vector, dt: f64) -> ArmState {
        self.state.velocity = velocity;
        self.state.position += velocity * dt;
        self.state
    }

    fn state(&self) -> ArmState {
        self.state
    }

    fn home(&mut self) -> Result<(), String> {
        self.state.position = self.start;
        self.state.velocity = Vector::zeros(3);
        Ok(())
    }
}
