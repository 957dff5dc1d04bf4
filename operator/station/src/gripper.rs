//! The gripper button: a press (and, in hold mode, a release) becomes a numbered
//! request that every command then carries. In toggle mode a press asks for the
//! opposite of what the robot reports (so a refused request does not leave the button
//! out of step with the gripper); in hold mode the gripper is asked to close while the
//! button is held and to open when it is let go.

use crate::config::GripperMode;
use convey_protocol::wire::{GripperRequest, GripperState};

/// What the operator did with the gripper's button or key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GripperInput {
    /// The gripper button went down.
    Pressed,
    /// The gripper button came up.
    Released,
    /// Toggle whatever the mode (the keyboard's key: a terminal may not report
    /// releases).
    Toggle,
    /// Close (true) or open, as a script or a simulated operator says.
    Set { close: bool },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperButton {
    mode: GripperMode,
    request: GripperRequest,
}

impl GripperButton {
    pub fn new(mode: GripperMode) -> GripperButton {
        GripperButton {
            mode,
            request: GripperRequest::default(),
        }
    }

    /// The request every command carries now.
    pub fn request(&self) -> GripperRequest {
        self.request
    }

    /// Takes one input, given the gripper's state as the robot last reported it
    /// (`None`: no fresh report). Returns whether a new request was made.
    pub fn on(&mut self, input: GripperInput, reported: Option<GripperState>) -> bool {
        let close = match (input, self.mode) {
            (GripperInput::Set { close }, _) => close,
            (GripperInput::Pressed, GripperMode::Hold) => true,
            (GripperInput::Released, GripperMode::Hold) => false,
            (GripperInput::Released, GripperMode::Toggle) => return false,
            (GripperInput::Pressed, GripperMode::Toggle) | (GripperInput::Toggle, _) => {
                match reported {
                    Some(state) if state != GripperState::Absent => !state.closing_or_closed(),
                    // Without a report, the opposite of what was last asked.
                    _ => !(self.request.made() && self.request.close),
                }
            }
        };
        self.request = self.request.next(close);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toggle_asks_for_the_opposite_of_the_reported_state() {
        let mut b = GripperButton::new(GripperMode::Toggle);
        assert!(!b.request().made());
        assert!(b.on(GripperInput::Pressed, Some(GripperState::Open)));
        assert_eq!(b.request(), GripperRequest { id: 1, close: true });
        assert!(!b.on(GripperInput::Released, Some(GripperState::Closing)));
        // The close was refused (the arm was moving): the robot still says open, so
        // the next press asks to close again, as a new request.
        b.on(GripperInput::Pressed, Some(GripperState::Open));
        assert_eq!(b.request(), GripperRequest { id: 2, close: true });
        b.on(GripperInput::Pressed, Some(GripperState::Closed));
        assert_eq!(
            b.request(),
            GripperRequest {
                id: 3,
                close: false
            }
        );
        // No report: the opposite of the last request.
        b.on(GripperInput::Toggle, None);
        assert_eq!(b.request(), GripperRequest { id: 4, close: true });
    }

    #[test]
    fn hold_closes_while_held_and_set_says_what_it_wants() {
        let mut b = GripperButton::new(GripperMode::Hold);
        b.on(GripperInput::Pressed, Some(GripperState::Open));
        assert!(b.request().close);
        b.on(GripperInput::Released, Some(GripperState::Closed));
        assert_eq!(
            b.request(),
            GripperRequest {
                id: 2,
                close: false
            }
        );
        b.on(GripperInput::Set { close: true }, None);
        assert_eq!(b.request(), GripperRequest { id: 3, close: true });
    }
}
