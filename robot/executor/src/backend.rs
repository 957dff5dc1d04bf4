//! The arm behind one small trait, so the executor drives the kinematic UR10, a real
//! UR controller over RTDE, or the controller simulator the same way: read the
//! measured joints, command joint velocities.

use convey_arm::Joints;
use thiserror::Error;

/// Why the controller will not move the arm now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// A protective stop (a collision or a limit tripped).
    ProtectiveStop,
    /// An emergency stop.
    EmergencyStop,
    /// A safeguard stop (a safety input).
    SafeguardStop,
    /// Safety violation or fault.
    SafetyFault,
    /// The robot is not powered on / running.
    NotRunning,
    /// Our control program is not running on the controller.
    ProgramStopped,
    /// No connection to the controller.
    Disconnected,
    /// The controller has not taken our commands for a while (its socket is full);
    /// its program's timeout stops the arm.
    CommandsStalled,
}

impl Refusal {
    const ALL: [Refusal; 8] = [
        Refusal::ProtectiveStop,
        Refusal::EmergencyStop,
        Refusal::SafeguardStop,
        Refusal::SafetyFault,
        Refusal::NotRunning,
        Refusal::ProgramStopped,
        Refusal::Disconnected,
        Refusal::CommandsStalled,
    ];

    /// A one-byte code for an atomic: 0 for none, 1 + the position in `ALL`.
    pub fn code(refusal: Option<Refusal>) -> u8 {
        refusal.map_or(0, |r| {
            Self::ALL
                .iter()
                .position(|x| *x == r)
                .map_or(0, |i| i as u8 + 1)
        })
    }

    /// The refusal of a [`Refusal::code`].
    pub fn from_code(code: u8) -> Option<Refusal> {
        code.checked_sub(1)
            .and_then(|i| Self::ALL.get(usize::from(i)).copied())
    }

    /// How `robot/status.motion_refused` names it.
    pub fn as_str(self) -> &'static str {
        match self {
            Refusal::ProtectiveStop => "protective stop",
            Refusal::EmergencyStop => "emergency stop",
            Refusal::SafeguardStop => "safeguard stop",
            Refusal::SafetyFault => "safety fault",
            Refusal::NotRunning => "robot not running",
            Refusal::ProgramStopped => "control program not running",
            Refusal::Disconnected => "controller disconnected",
            Refusal::CommandsStalled => "controller not taking commands",
        }
    }
}

/// What the controller reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Joint positions (rad).
    pub q: Joints,
    /// Joint velocities (rad/s).
    pub qd: Joints,
    /// `Some` while the controller refuses motion.
    pub refused: Option<Refusal>,
    /// Whether the controller has reported a state at all: until it has, `q` is not
    /// the arm's and the executor publishes no robot state.
    pub known: bool,
}

/// Why a command did not reach the controller. Built every tick while the
/// controller is gone, so it allocates nothing.
#[derive(Debug, Error)]
pub enum BackendError {
    /// Writing to the controller failed.
    #[error("controller connection: {0}")]
    Io(#[from] std::io::Error),
    /// No connection to the controller now.
    #[error("not connected to the controller")]
    NotConnected,
    /// The controller has not taken the last input package yet (its socket is full).
    #[error("the controller is not taking commands")]
    Stalled,
}

/// An arm the executor drives.
pub trait ArmBackend: Send {
    /// `sim` or `rtde`.
    fn name(&self) -> &'static str;
    /// The latest measured joint state.
    fn read(&mut self) -> Measured;
    /// Commands joint velocities (already limited) until the next tick, `dt` from now.
    fn command(&mut self, qd: &Joints, dt: f64) -> Result<(), BackendError>;
    /// Called once the arm is at rest on shutdown.
    fn finish(&mut self) {}
    /// The controller's speed slider (0–1) as of the last `read`, for a controller
    /// that has one (a UR scales the arm's motion by it); `None` otherwise.
    fn speed_slider(&self) -> Option<f64> {
        None
    }
    /// Drives the gripper's output to close (true) or open, from the next command on;
    /// a backend without a gripper output ignores it.
    fn set_gripper(&mut self, _close: bool) {}
    /// The gripper output as the controller reports it as of the last `read`
    /// (`Some(true)`: at the closing level); `None` without one, or while not known.
    fn gripper_output(&self) -> Option<bool> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusal_codes_round_trip() {
        assert_eq!(Refusal::from_code(Refusal::code(None)), None);
        for r in Refusal::ALL {
            assert_eq!(Refusal::from_code(Refusal::code(Some(r))), Some(r));
        }
        assert_eq!(Refusal::from_code(200), None);
    }
}
