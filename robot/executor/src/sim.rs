//! The kinematic arm: integrates joint velocities at the control rate and never
//! lets a joint past its URDF limit or speed. With a gripper, its tool output reads
//! back as it was set.

use crate::backend::{ArmBackend, BackendError, Measured};
use crate::config::ToolOutput;
use convey_arm::{Chain, DOF, Joints};

/// A kinematic arm integrating joint velocities.
pub struct SimArm {
    q: Joints,
    qd: Joints,
    lower: Joints,
    upper: Joints,
    max_speed: Joints,
    gripper: Option<ToolOutput>,
    /// The gripper output's level, as closing (true) or opening.
    gripper_close: bool,
}

impl SimArm {
    /// The arm of `chain`, at rest at `start`.
    pub fn new(chain: &Chain, start: Joints) -> Self {
        let mut arm = SimArm {
            q: start,
            qd: [0.0; DOF],
            lower: [0.0; DOF],
            upper: [0.0; DOF],
            max_speed: [0.0; DOF],
            gripper: None,
            gripper_close: false,
        };
        for (i, spec) in chain.joints.iter().enumerate() {
            arm.lower[i] = spec.lower;
            arm.upper[i] = spec.upper;
            arm.max_speed[i] = spec.max_speed;
        }
        arm
    }

    /// This arm with a gripper on `tool` (or none).
    pub fn with_gripper(mut self, tool: Option<ToolOutput>) -> Self {
        self.gripper = tool;
        self
    }
}

impl ArmBackend for SimArm {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn read(&mut self) -> Measured {
        Measured {
            q: self.q,
            qd: self.qd,
            refused: None,
            known: true,
        }
    }

    fn command(&mut self, qd: &Joints, dt: f64) -> Result<(), BackendError> {
        for (i, wanted) in qd.iter().enumerate() {
            let v = if wanted.is_finite() {
                wanted.clamp(-self.max_speed[i], self.max_speed[i])
            } else {
                0.0
            };
            self.q[i] = (self.q[i] + v * dt).clamp(self.lower[i], self.upper[i]);
            self.qd[i] = v;
        }
        Ok(())
    }

    fn set_gripper(&mut self, close: bool) {
        self.gripper_close = close;
    }

    fn gripper_output(&self) -> Option<bool> {
        self.gripper.map(|_| self.gripper_close)
    }
}
