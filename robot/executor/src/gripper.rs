//! The gripper on the control path: carries out the operator's requests only while
//! the controller accepts motion, the arm is still and the command asks for no motion
//! (the deadman need not be held: releasing it is how an operator stops the arm, and
//! the assistance may move a held-still arm); refuses and counts every other request;
//! and tells the
//! gripper's state from the controller's read-back of its output and the time since
//! that changed (a tool output gives no feedback of its own). No allocation, no I/O:
//! the executor drives the backend with what [`GripperControl::decide`] returns.

use crate::config::GripperConfig;
use convey_protocol::wire::{GripperRequest, GripperState};

/// Why a request was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GripperRefusal {
    /// The arm moves, or the command asks it to.
    Moving,
    /// The controller refuses motion (a stop, a fault).
    Stopped,
    /// No gripper is configured.
    Absent,
}

impl GripperRefusal {
    /// In words, for the status and the log.
    pub fn as_str(self) -> &'static str {
        match self {
            GripperRefusal::Moving => {
                "the arm was moving or asked to move (stop first, then use the gripper)"
            }
            GripperRefusal::Stopped => "the controller refuses motion",
            GripperRefusal::Absent => {
                "no gripper is configured ([gripper] driver in the robot config)"
            }
        }
    }
}

/// The arm at the tick a request arrives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmSituation {
    /// The controller refuses motion.
    pub motion_refused: bool,
    /// The flange's speed this tick (m/s) …
    pub speed: f64,
    /// … and its turn rate (rad/s).
    pub angular_speed: f64,
    /// The command asks for motion (a non-zero twist, or homing).
    pub motion_wanted: bool,
}

/// What the executor does with a tick's request.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GripperDecision {
    /// No new request.
    Nothing,
    /// Set the output to close (true) or open.
    #[allow(missing_docs)] // named above
    Carry { close: bool },
    /// Refused, and why.
    Refuse(GripperRefusal),
}

/// The gripper's request bookkeeping and state.
#[derive(Clone, Debug)]
pub struct GripperControl {
    present: bool,
    actuation_s: f64,
    still_speed: f64,
    still_angular_speed: f64,
    /// The sender stream and id of the request last decided on.
    last: Option<(u32, u16)>,
    /// The level the output is driven to: close (true) or open.
    close: bool,
    /// The read-back level and the time (s) it was first seen at.
    seen: Option<(bool, f64)>,
}

impl GripperControl {
    /// The gripper `config` describes, open.
    pub fn new(config: &GripperConfig) -> GripperControl {
        GripperControl {
            present: config.tool_output().is_some(),
            actuation_s: config.actuation_s,
            still_speed: config.still_speed,
            still_angular_speed: config.still_angular_speed,
            last: None,
            close: false,
            seen: None,
        }
    }

    /// Decides on the request of the command followed now (from sender `stream`),
    /// given the arm's `situation`. A request is decided on once: its repeats, and a
    /// new sender's "no request yet", are nothing.
    pub fn decide(
        &mut self,
        request: Option<(u32, GripperRequest)>,
        situation: &ArmSituation,
    ) -> GripperDecision {
        let Some((stream, request)) = request else {
            return GripperDecision::Nothing;
        };
        if !request.made() || self.last == Some((stream, request.id)) {
            return GripperDecision::Nothing;
        }
        self.last = Some((stream, request.id));
        let refusal = if !self.present {
            Some(GripperRefusal::Absent)
        } else if situation.motion_refused {
            Some(GripperRefusal::Stopped)
        } else if situation.motion_wanted
            || situation.speed >= self.still_speed
            || situation.angular_speed >= self.still_angular_speed
            || !(situation.speed.is_finite() && situation.angular_speed.is_finite())
        {
            Some(GripperRefusal::Moving)
        } else {
            None
        };
        match refusal {
            Some(r) => GripperDecision::Refuse(r),
            None => {
                self.close = request.close;
                GripperDecision::Carry {
                    close: request.close,
                }
            }
        }
    }

    /// The level the output is driven to (close: true).
    pub fn commanded_close(&self) -> bool {
        self.close
    }

    /// The state at time `now_s` (s, monotonic), from the controller's read-back of the
    /// output (`Some(true)`: at the closing level; `None`: not known, e.g. not
    /// connected, in which case the commanded level counts from when it was set).
    pub fn state(&mut self, read_back: Option<bool>, now_s: f64) -> GripperState {
        if !self.present {
            return GripperState::Absent;
        }
        let level = read_back.unwrap_or(self.close);
        let since = match self.seen {
            Some((seen, since)) if seen == level => since,
            _ => {
                self.seen = Some((level, now_s));
                now_s
            }
        };
        let settled = now_s - since >= self.actuation_s;
        match (level, settled) {
            (true, true) => GripperState::Closed,
            (true, false) => GripperState::Closing,
            (false, true) => GripperState::Open,
            (false, false) => GripperState::Opening,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GripperDriver;

    fn wired() -> GripperControl {
        let mut state = GripperControl::new(&GripperConfig {
            driver: GripperDriver::ToolDigitalOutput,
            ..Default::default()
        });
        // Open and settled from the start.
        state.state(Some(false), -10.0);
        state
    }

    fn still() -> ArmSituation {
        ArmSituation {
            motion_refused: false,
            speed: 0.0,
            angular_speed: 0.0,
            motion_wanted: false,
        }
    }

    fn request(id: u16, close: bool) -> Option<(u32, GripperRequest)> {
        Some((1, GripperRequest { id, close }))
    }

    #[test]
    fn a_request_is_carried_out_once_while_the_arm_is_still() {
        let mut g = wired();
        assert_eq!(
            g.decide(request(0, false), &still()),
            GripperDecision::Nothing
        );
        assert_eq!(
            g.decide(request(1, true), &still()),
            GripperDecision::Carry { close: true }
        );
        assert!(g.commanded_close());
        // Its repeats in later commands are nothing.
        for _ in 0..3 {
            assert_eq!(
                g.decide(request(1, true), &still()),
                GripperDecision::Nothing
            );
        }
        // The same id from another sender (a restarted planner) is a new request.
        assert_eq!(
            g.decide(
                Some((
                    2,
                    GripperRequest {
                        id: 1,
                        close: false
                    }
                )),
                &still()
            ),
            GripperDecision::Carry { close: false }
        );
    }

    /// Moving, asked to move, the controller stopped, no gripper:
    /// refused, the output unchanged, and the same request is not taken up later when
    /// the arm has stopped (the operator asks again).
    #[test]
    fn requests_are_refused_unless_the_arm_is_still() {
        let cases = [
            (
                ArmSituation {
                    speed: 0.05,
                    ..still()
                },
                GripperRefusal::Moving,
            ),
            (
                ArmSituation {
                    angular_speed: 0.1,
                    ..still()
                },
                GripperRefusal::Moving,
            ),
            (
                ArmSituation {
                    speed: f64::NAN,
                    ..still()
                },
                GripperRefusal::Moving,
            ),
            (
                ArmSituation {
                    motion_wanted: true,
                    ..still()
                },
                GripperRefusal::Moving,
            ),
            (
                ArmSituation {
                    motion_refused: true,
                    ..still()
                },
                GripperRefusal::Stopped,
            ),
        ];
        for (situation, why) in cases {
            let mut g = wired();
            assert_eq!(
                g.decide(request(1, true), &situation),
                GripperDecision::Refuse(why),
                "{situation:?}"
            );
            assert!(!g.commanded_close());
            assert_eq!(
                g.decide(request(1, true), &still()),
                GripperDecision::Nothing
            );
            assert!(!g.commanded_close());
            assert_eq!(
                g.decide(request(2, true), &still()),
                GripperDecision::Carry { close: true }
            );
        }
        let mut absent = GripperControl::new(&GripperConfig::default());
        assert_eq!(
            absent.decide(request(1, true), &still()),
            GripperDecision::Refuse(GripperRefusal::Absent)
        );
        assert_eq!(absent.state(Some(true), 0.0), GripperState::Absent);
    }

    /// Closing until the read-back has been at the closing level for the actuation
    /// time, then closed; the same way back.
    #[test]
    fn the_state_follows_the_read_back_and_the_actuation_time() {
        let mut g = wired();
        assert_eq!(g.state(Some(false), 0.0), GripperState::Open);
        assert_eq!(g.state(Some(true), 1.0), GripperState::Closing);
        assert_eq!(g.state(Some(true), 1.49), GripperState::Closing);
        assert_eq!(g.state(Some(true), 1.5), GripperState::Closed);
        assert_eq!(g.state(Some(false), 2.0), GripperState::Opening);
        assert_eq!(g.state(Some(false), 2.6), GripperState::Open);
        // Without a read-back, the commanded level counts.
        g.decide(request(1, true), &still());
        assert_eq!(g.state(None, 3.0), GripperState::Closing);
        assert_eq!(g.state(None, 3.5), GripperState::Closed);
    }
}
