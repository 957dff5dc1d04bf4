//! The station's own gamepad events and the state they build: which pad is followed,
//! its sticks and its buttons. The gilrs source (`gamepad.rs`) translates gilrs'
//! events into these, so everything between a pad and a command — the deadman,
//! hot-plug, the sticks — is tested with synthetic event sequences, without hardware
//! (no virtual gamepad can be made where uinput is missing).
//!
//! Names and layout are gilrs' (SDL's game-controller standard): `South` is the bottom
//! face button (A on an Xbox pad, × on a PlayStation pad), `LeftTrigger` the left
//! shoulder button (LB / L1), `LeftTrigger2` the left trigger (LT / L2).

use super::{Reading, Request};
use crate::config::GamepadConfig;
use crate::gripper::GripperInput;
use strum::{EnumCount, EnumIter, EnumString, IntoEnumIterator, IntoStaticStr};

/// A gamepad button, by its place on a standard pad.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, EnumString, IntoStaticStr, EnumIter, EnumCount,
)]
pub enum PadButton {
    South,
    East,
    North,
    West,
    LeftTrigger,
    LeftTrigger2,
    RightTrigger,
    RightTrigger2,
    Select,
    Start,
    Mode,
    LeftThumb,
    RightThumb,
    DPadUp,
    DPadDown,
    DPadLeft,
    DPadRight,
}

impl PadButton {
    /// The button named `name`, or an error listing the names.
    pub fn parse(name: &str) -> anyhow::Result<PadButton> {
        name.parse().map_err(|_| {
            let names: Vec<&str> = PadButton::iter().map(<&str>::from).collect();
            anyhow::anyhow!(
                "unknown gamepad button {name:?} (use one of {})",
                names.join(", ")
            )
        })
    }

    fn bit(self) -> u32 {
        1 << self as u32
    }
}

/// The buttons with a job: the deadman (held to move), the speed steps (pressed), the
/// gripper (pressed, and released in hold mode) and ready (pressed, for a study
/// session's step that waits for it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PadButtons {
    pub deadman: PadButton,
    pub faster: PadButton,
    pub slower: PadButton,
    pub gripper: PadButton,
    pub ready: PadButton,
}

impl PadButtons {
    /// The configured buttons (`[gamepad]`), each checked by name.
    pub fn from_config(config: &GamepadConfig) -> anyhow::Result<PadButtons> {
        Ok(PadButtons {
            deadman: PadButton::parse(&config.deadman_button)?,
            faster: PadButton::parse(&config.faster_button)?,
            slower: PadButton::parse(&config.slower_button)?,
            gripper: PadButton::parse(&config.gripper_button)?,
            ready: PadButton::parse(&config.ready_button)?,
        })
    }
}

/// A gamepad axis: sticks right and up positive, in [−1, 1].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, EnumIter, EnumCount)]
pub enum PadAxis {
    LeftStickX,
    LeftStickY,
    RightStickX,
    RightStickY,
}

/// What a gamepad did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PadEvent {
    /// Pad `pad` was plugged in (or was there at start).
    Connected { pad: usize },
    /// Pad `pad` was unplugged or lost.
    Disconnected { pad: usize },
    #[allow(missing_docs)]
    Button {
        pad: usize,
        button: PadButton,
        pressed: bool,
    },
    #[allow(missing_docs)]
    Axis {
        pad: usize,
        axis: PadAxis,
        value: f64,
    },
}

/// What changed about the pad followed, for the log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PadChange {
    /// A pad is followed now (the first one connected, or another one after the
    /// followed one went).
    Following(usize),
    /// The followed pad went and no other is connected: nothing is commanded.
    NoPad,
}

/// The pad followed and its sticks and buttons, built from [`PadEvent`]s only.
///
/// One pad is followed at a time: a second pad's events are ignored, so a spare pad
/// on the desk cannot move the arm. When the followed pad goes, its sticks and
/// buttons are forgotten (the deadman is released); the next pad is followed from its
/// next events on, so its deadman must be pressed again.
#[derive(Clone, Debug, Default)]
pub struct PadState {
    connected: Vec<usize>,
    followed: Option<usize>,
    axes: [f64; PadAxis::COUNT],
    buttons: u32,
}

impl PadState {
    /// Takes in one event; says when the pad followed changed.
    pub fn apply(&mut self, event: PadEvent) -> Option<PadChange> {
        match event {
            PadEvent::Connected { pad } => {
                if !self.connected.contains(&pad) {
                    self.connected.push(pad);
                }
                if self.followed.is_none() {
                    self.follow(Some(pad));
                    return Some(PadChange::Following(pad));
                }
            }
            PadEvent::Disconnected { pad } => {
                self.connected.retain(|p| *p != pad);
                if self.followed == Some(pad) {
                    let next = self.connected.first().copied();
                    self.follow(next);
                    return Some(next.map_or(PadChange::NoPad, PadChange::Following));
                }
            }
            PadEvent::Button {
                pad,
                button,
                pressed,
            } if self.followed == Some(pad) => {
                if pressed {
                    self.buttons |= button.bit();
                } else {
                    self.buttons &= !button.bit();
                }
            }
            PadEvent::Axis { pad, axis, value } if self.followed == Some(pad) => {
                // A driver's NaN or an out-of-range value is no deflection / full.
                self.axes[axis as usize] = if value.is_finite() {
                    value.clamp(-1.0, 1.0)
                } else {
                    0.0
                };
            }
            PadEvent::Button { .. } | PadEvent::Axis { .. } => {}
        }
        None
    }

    fn follow(&mut self, pad: Option<usize>) {
        self.followed = pad;
        self.axes = [0.0; PadAxis::COUNT];
        self.buttons = 0;
    }

    /// The request `event` makes, if it presses a speed button or presses or
    /// releases the gripper button on the followed pad (ask before
    /// [`PadState::apply`]ing it: a press is a change from released, a release from
    /// held).
    pub fn request(&self, event: &PadEvent, buttons: &PadButtons) -> Option<Request> {
        match *event {
            PadEvent::Button {
                pad,
                button,
                pressed,
            } if self.followed == Some(pad) && self.held(button) != pressed => {
                match (pressed, button) {
                    (true, b) if b == buttons.faster => Some(Request::Faster),
                    (true, b) if b == buttons.slower => Some(Request::Slower),
                    (true, b) if b == buttons.ready => Some(Request::Ready),
                    (true, b) if b == buttons.gripper => {
                        Some(Request::Gripper(GripperInput::Pressed))
                    }
                    (false, b) if b == buttons.gripper => {
                        Some(Request::Gripper(GripperInput::Released))
                    }
                    _ => None,
                }
            }
            _ => None,
        }
    }

    /// Whether a pad is followed.
    pub fn has_pad(&self) -> bool {
        self.followed.is_some()
    }

    /// Whether `button` is held on the followed pad.
    pub fn held(&self, button: PadButton) -> bool {
        self.buttons & button.bit() != 0
    }

    /// The followed pad's `axis` (0 without a pad).
    pub fn axis(&self, axis: PadAxis) -> f64 {
        self.axes[axis as usize]
    }

    /// The station's reading: the six device axes the mapping reads (left stick x,
    /// left stick y, right stick y; right stick x, D-pad up/down, D-pad right/left)
    /// and the deadman.
    pub fn reading(&self, deadman: PadButton) -> Reading {
        let pair = |plus: PadButton, minus: PadButton| {
            self.held(plus) as u8 as f64 - self.held(minus) as u8 as f64
        };
        Reading::Axes {
            axes: [
                self.axis(PadAxis::LeftStickX),
                self.axis(PadAxis::LeftStickY),
                self.axis(PadAxis::RightStickY),
                self.axis(PadAxis::RightStickX),
                pair(PadButton::DPadUp, PadButton::DPadDown),
                pair(PadButton::DPadRight, PadButton::DPadLeft),
            ],
            deadman: self.held(deadman),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Mapping;
    use crate::mapping::{Twist, map_axes};
    use convey_math::Vector;

    const DEADMAN: PadButton = PadButton::RightTrigger;

    fn press(pad: usize, button: PadButton, pressed: bool) -> PadEvent {
        PadEvent::Button {
            pad,
            button,
            pressed,
        }
    }

    fn stick(pad: usize, axis: PadAxis, value: f64) -> PadEvent {
        PadEvent::Axis { pad, axis, value }
    }

    /// The command the station would send: the mapped twist, or zero without the
    /// deadman (as the station's loop does).
    fn twist(state: &PadState) -> (Twist, bool) {
        match state.reading(DEADMAN) {
            Reading::Axes { axes, deadman } => (
                if deadman {
                    map_axes(&Mapping::default(), axes)
                } else {
                    Twist::zero()
                },
                deadman,
            ),
            other => panic!("{other:?}"),
        }
    }

    /// The linear part of [`twist`].
    fn command(state: &PadState) -> (Vector, bool) {
        let (twist, deadman) = twist(state);
        (twist.linear, deadman)
    }

    fn run(events: &[PadEvent]) -> PadState {
        let mut state = PadState::default();
        for e in events {
            state.apply(*e);
        }
        state
    }

    #[test]
    fn the_arm_moves_only_while_the_deadman_is_held() {
        let mut state = run(&[
            PadEvent::Connected { pad: 0 },
            stick(0, PadAxis::LeftStickY, 1.0),
        ]);
        assert_eq!(command(&state), (Vector::zeros(3), false));
        state.apply(press(0, DEADMAN, true));
        let (v, deadman) = command(&state);
        assert!(deadman && (v.get(0) - 0.25).abs() < 1e-12, "{v:?}");
        // Another button is not the deadman.
        state.apply(press(0, DEADMAN, false));
        state.apply(press(0, PadButton::South, true));
        assert_eq!(command(&state), (Vector::zeros(3), false));
    }

    #[test]
    fn the_deadband_and_a_misbehaving_driver_give_no_motion() {
        let state = run(&[
            PadEvent::Connected { pad: 0 },
            press(0, DEADMAN, true),
            stick(0, PadAxis::LeftStickX, 0.05),
            stick(0, PadAxis::LeftStickY, f64::NAN),
            stick(0, PadAxis::RightStickY, f64::INFINITY),
        ]);
        assert_eq!(state.axis(PadAxis::RightStickY), 0.0);
        assert_eq!(command(&state), (Vector::zeros(3), true));
        // Out of range is full deflection, never faster than full.
        let state = run(&[
            PadEvent::Connected { pad: 0 },
            press(0, DEADMAN, true),
            stick(0, PadAxis::RightStickY, 7.0),
        ]);
        let (v, _) = command(&state);
        assert!((v.get(2) - 0.25).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn unplugging_the_pad_releases_the_deadman_and_the_next_pad_must_press_it_again() {
        let mut state = run(&[
            PadEvent::Connected { pad: 0 },
            PadEvent::Connected { pad: 1 },
            press(0, DEADMAN, true),
            stick(0, PadAxis::LeftStickY, 1.0),
            // The spare pad's deadman, held before it is followed, counts for nothing.
            press(1, DEADMAN, true),
            stick(1, PadAxis::LeftStickX, 1.0),
        ]);
        assert!(command(&state).1);
        assert_eq!(
            state.apply(PadEvent::Disconnected { pad: 0 }),
            Some(PadChange::Following(1))
        );
        assert_eq!(command(&state), (Vector::zeros(3), false));
        state.apply(press(1, DEADMAN, true));
        state.apply(stick(1, PadAxis::LeftStickX, -1.0));
        let (v, deadman) = command(&state);
        assert!(deadman && (v.get(1) - 0.25).abs() < 1e-12, "{v:?}");
        assert_eq!(
            state.apply(PadEvent::Disconnected { pad: 1 }),
            Some(PadChange::NoPad)
        );
        assert!(!state.has_pad());
        assert_eq!(command(&state), (Vector::zeros(3), false));
        // A pad plugged in later is followed.
        assert_eq!(
            state.apply(PadEvent::Connected { pad: 2 }),
            Some(PadChange::Following(2))
        );
    }

    #[test]
    fn a_second_pad_cannot_move_the_arm() {
        let state = run(&[
            PadEvent::Connected { pad: 0 },
            PadEvent::Connected { pad: 1 },
            press(1, DEADMAN, true),
            stick(1, PadAxis::LeftStickY, 1.0),
        ]);
        assert_eq!(command(&state), (Vector::zeros(3), false));
    }

    /// Rotation: the right stick's x turns the tool (yaw), the D-pad tips it (pitch,
    /// roll); only with the deadman; releasing the D-pad stops the turn.
    #[test]
    fn the_right_stick_and_the_d_pad_turn_the_tool() {
        let mut state = run(&[
            PadEvent::Connected { pad: 0 },
            stick(0, PadAxis::RightStickX, 1.0),
        ]);
        assert_eq!(twist(&state), (Twist::zero(), false));
        state.apply(press(0, DEADMAN, true));
        let (t, _) = twist(&state);
        assert_eq!((t.linear, t.angular), (Vector::zeros(3), [0.0, 0.0, 0.5]));
        state.apply(stick(0, PadAxis::RightStickX, 0.0));
        state.apply(press(0, PadButton::DPadUp, true));
        assert_eq!(twist(&state).0.angular, [0.0, 0.5, 0.0]);
        state.apply(press(0, PadButton::DPadUp, false));
        state.apply(press(0, PadButton::DPadRight, true));
        assert_eq!(twist(&state).0.angular, [-0.5, 0.0, 0.0]);
        // Both directions of a pair at once cancel.
        state.apply(press(0, PadButton::DPadLeft, true));
        assert_eq!(twist(&state).0.angular, [0.0; 3]);
        state.apply(press(0, PadButton::DPadRight, false));
        state.apply(press(0, PadButton::DPadLeft, false));
        assert_eq!(twist(&state).0, Twist::zero());
    }

    /// The speed buttons: a press on the followed pad is one request (holding it, or
    /// the driver repeating the press, is not another); a spare pad's are ignored.
    /// The requests `events` make with the default buttons, pads 0 and 1 connected
    /// (0 followed).
    fn requests_of(events: &[PadEvent]) -> Vec<Request> {
        let buttons = PadButtons::from_config(&GamepadConfig::default()).unwrap();
        let mut state = run(&[
            PadEvent::Connected { pad: 0 },
            PadEvent::Connected { pad: 1 },
        ]);
        let mut requests = Vec::new();
        for event in events {
            requests.extend(state.request(event, &buttons));
            state.apply(*event);
        }
        requests
    }

    #[test]
    fn the_speed_buttons_step_once_per_press_on_the_followed_pad_only() {
        let requests = requests_of(&[
            press(0, PadButton::North, true),
            press(0, PadButton::North, true),
            press(0, PadButton::North, false),
            press(0, PadButton::West, true),
            press(1, PadButton::North, true),
            press(0, PadButton::East, true),
            press(0, PadButton::Start, true),
            press(0, PadButton::Start, true),
            press(0, PadButton::Start, false),
            press(1, PadButton::Start, true),
        ]);
        assert_eq!(requests, [Request::Faster, Request::Slower, Request::Ready]);
    }

    /// The gripper button: a press and a release each once, on the followed pad only;
    /// unplugging the pad while it is held is no release (its state is forgotten, and
    /// the next pad starts with nothing held).
    #[test]
    fn the_gripper_button_reports_presses_and_releases_of_the_followed_pad() {
        let requests = requests_of(&[
            press(0, PadButton::South, true),
            press(0, PadButton::South, true),
            press(1, PadButton::South, true),
            press(0, PadButton::South, false),
            press(0, PadButton::South, false),
            press(0, PadButton::South, true),
            PadEvent::Disconnected { pad: 0 },
            press(1, PadButton::South, false),
        ]);
        use GripperInput::{Pressed, Released};
        assert_eq!(
            requests,
            [
                Request::Gripper(Pressed),
                Request::Gripper(Released),
                Request::Gripper(Pressed)
            ]
        );
    }

    #[test]
    fn buttons_are_named_as_gilrs_names_them() {
        assert_eq!(
            PadButton::parse("RightTrigger").unwrap(),
            PadButton::RightTrigger
        );
        let e = PadButton::parse("Triangle").unwrap_err().to_string();
        assert!(e.contains("Triangle") && e.contains("South"), "{e}");
    }
}
