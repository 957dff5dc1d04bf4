//! The arm behind one small trait, so the executor drives a kinematic simulation, a
//! real UR controller or a controller simulator the same way.

use convey_common::Vector;

/// What a backend reports each control tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// End-effector position in the robot base frame (m).
    pub position: Vector,
    /// End-effector translation velocity (m/s).
    pub velocity: Vector,
    /// Joint positions (rad); zeros where the backend has no joints.
    pub joints: [f64; 6],
    /// The controller refuses motion (protective stop, e-stop, fault).
    pub motion_refused: bool,
}

pub trait ArmBackend: Send {
    fn name(&self) -> &'static str;
    /// Applies the (already limited) end-effector velocity for `dt` seconds and
    /// returns the new state.
    fn step(&mut self, velocity: Vector, dt: f64) -> ArmState;
    fn state(&self) -> ArmState;
    /// Returns to the start pose, if the backend can do that by itself.
    fn home(&mut self) -> Result<(), String>;
}
