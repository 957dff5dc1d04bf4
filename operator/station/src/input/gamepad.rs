//! A gamepad through gilrs, hot-plug aware: with no gamepad connected the station
//! says so and commands nothing until one appears. gilrs' events become the station's
//! own [`PadEvent`]s; what they mean (deadman, sticks, which pad) is [`PadState`]'s.
//! Axes: both sticks and the D-pad; the deadman, the speed and the gripper buttons are
//! configurable.

use super::pad::{PadAxis, PadButton, PadButtons, PadChange, PadEvent, PadState};
use super::{InputSource, Reading, Request, View};
use anyhow::Result;
use gilrs::{Axis, Button, EventType, Gilrs};
use std::time::{Duration, Instant};

pub struct Gamepad {
    gilrs: Gilrs,
    state: PadState,
    buttons: PadButtons,
    /// Requests not taken yet, oldest first (a press and a release may come in one read).
    requests: std::collections::VecDeque<Request>,
    last_notice: Option<Instant>,
}

impl Gamepad {
    pub fn open(buttons: PadButtons) -> Result<Self> {
        let gilrs =
            Gilrs::new().map_err(|e| anyhow::anyhow!("gamepad support unavailable: {e}"))?;
        let mut state = PadState::default();
        for (id, pad) in gilrs.gamepads() {
            tracing::info!("gamepad connected: {}", pad.name());
            state.apply(PadEvent::Connected { pad: id.into() });
        }
        let state_has_pad = state.has_pad();
        if !state_has_pad {
            tracing::warn!(
                "no gamepad connected; plug one in (hot-plug works) — commanding nothing until then"
            );
        }
        Ok(Gamepad {
            gilrs,
            state,
            buttons,
            requests: std::collections::VecDeque::new(),
            // The start already said so: the reminder comes 10 s later.
            last_notice: (!state_has_pad).then(Instant::now),
        })
    }
}

/// gilrs' event as the station's, if it is one the station reads.
fn pad_event(id: gilrs::GamepadId, event: &EventType) -> Option<PadEvent> {
    let pad = id.into();
    Some(match *event {
        EventType::Connected => PadEvent::Connected { pad },
        EventType::Disconnected => PadEvent::Disconnected { pad },
        EventType::ButtonPressed(button, _) => PadEvent::Button {
            pad,
            button: pad_button(button)?,
            pressed: true,
        },
        EventType::ButtonReleased(button, _) => PadEvent::Button {
            pad,
            button: pad_button(button)?,
            pressed: false,
        },
        EventType::AxisChanged(axis, value, _) => PadEvent::Axis {
            pad,
            axis: pad_axis(axis)?,
            value: f64::from(value),
        },
        _ => return None,
    })
}

fn pad_button(button: Button) -> Option<PadButton> {
    Some(match button {
        Button::South => PadButton::South,
        Button::East => PadButton::East,
        Button::North => PadButton::North,
        Button::West => PadButton::West,
        Button::LeftTrigger => PadButton::LeftTrigger,
        Button::LeftTrigger2 => PadButton::LeftTrigger2,
        Button::RightTrigger => PadButton::RightTrigger,
        Button::RightTrigger2 => PadButton::RightTrigger2,
        Button::Select => PadButton::Select,
        Button::Start => PadButton::Start,
        Button::Mode => PadButton::Mode,
        Button::LeftThumb => PadButton::LeftThumb,
        Button::RightThumb => PadButton::RightThumb,
        Button::DPadUp => PadButton::DPadUp,
        Button::DPadDown => PadButton::DPadDown,
        Button::DPadLeft => PadButton::DPadLeft,
        Button::DPadRight => PadButton::DPadRight,
        _ => return None,
    })
}

fn pad_axis(axis: Axis) -> Option<PadAxis> {
    Some(match axis {
        Axis::LeftStickX => PadAxis::LeftStickX,
        Axis::LeftStickY => PadAxis::LeftStickY,
        Axis::RightStickX => PadAxis::RightStickX,
        Axis::RightStickY => PadAxis::RightStickY,
        _ => return None,
    })
}

impl InputSource for Gamepad {
    fn name(&self) -> &'static str {
        "gamepad"
    }

    fn read(&mut self, _: &View) -> Reading {
        while let Some(event) = self.gilrs.next_event() {
            let Some(pad_event) = pad_event(event.id, &event.event) else {
                continue;
            };
            if let Some(request) = self.state.request(&pad_event, &self.buttons) {
                self.requests.push_back(request);
            }
            match self.state.apply(pad_event) {
                Some(PadChange::Following(_)) => tracing::info!(
                    "gamepad followed: {} (hold the deadman to move)",
                    self.gilrs.gamepad(event.id).name()
                ),
                Some(PadChange::NoPad) => {
                    tracing::warn!("gamepad disconnected: stopping until one is connected")
                }
                None => {}
            }
        }
        if !self.state.has_pad() {
            let due = self
                .last_notice
                .is_none_or(|t| t.elapsed() > Duration::from_secs(10));
            if due {
                tracing::warn!("still no gamepad connected");
                self.last_notice = Some(Instant::now());
            }
        }
        self.state.reading(self.buttons.deadman)
    }

    fn take_request(&mut self) -> Option<Request> {
        self.requests.pop_front()
    }
}
