//! The arm behind one small trait, so the executor drives the kinematic UR10, a real
//! UR controller over RTDE, or the controller simulator the same way: read the
//! measured joints, command joint velocities.

use crate::kinematics::Joints;
use thiserror::Error;

/// Why the controller will not move the arm now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    ProtectiveStop,
    EmergencyStop,
    SafeguardStop,
    /// Safety violation or fault.
    SafetyFault,
    /// The robot is not powered on / running.
    NotRunning,
    /// Our control program is not running on the controller.
    ProgramStopped,
    /// No connection to the controller.
    Disconnected,
}

impl Refusal {
    pub fn as_str(self) -> &'static str {
        match self {
            Refusal::ProtectiveStop => "protective stop",
            Refusal::EmergencyStop => "emergency stop",
            Refusal::SafeguardStop => "safeguard stop",
            Refusal::SafetyFault => "safety fault",
            Refusal::NotRunning => "robot not running",
            Refusal::ProgramStopped => "control program not running",
            Refusal::Disconnected => "controller disconnected",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    pub q: Joints,
    pub qd: Joints,
    /// `Some` while the controller refuses motion.
    pub refused: Option<Refusal>,
}

#[derive(Debug, Error)]
pub enum BackendError {
    #[error("controller connection: {0}")]
    Io(#[from] std::io::Error),
    #[error("controller protocol: {0}")]
    Protocol(String),
}

pub trait ArmBackend: Send {
    fn name(&self) -> &'static str;
    /// The latest measured joint state.
    fn read(&mut self) -> Measured;
    /// Commands joint velocities (already limited) until the next tick, `dt` from now.
    fn command(&mut self, qd: &Joints, dt: f64) -> Result<(), BackendError>;
    /// Called once the arm is at rest on shutdown.
    fn finish(&mut self) {}
}
