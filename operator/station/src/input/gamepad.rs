//! A gamepad through gilrs, hot-plug aware: with no gamepad connected the station
//! says so and commands nothing until one appears. Axes: left stick (x, y) and right
//! stick y; the deadman button is configurable.

use super::{InputSource, Reading, View};
use anyhow::{Result, bail};
use gilrs::{Axis, Button, EventType, Gilrs};
use std::time::{Duration, Instant};

pub fn parse_button(name: &str) -> Result<Button> {
    Ok(match name {
        "South" => Button::South,
        "East" => Button::East,
        "North" => Button::North,
        "West" => Button::West,
        "LeftTrigger" => Button::LeftTrigger,
        "LeftTrigger2" => Button::LeftTrigger2,
        "RightTrigger" => Button::RightTrigger,
        "RightTrigger2" => Button::RightTrigger2,
        "Select" => Button::Select,
        "Start" => Button::Start,
        "LeftThumb" => Button::LeftThumb,
        "RightThumb" => Button::RightThumb,
        other => bail!(
            "unknown gamepad button {other:?} (use South, East, North, West, LeftTrigger, LeftTrigger2, RightTrigger, RightTrigger2, Select, Start, LeftThumb, RightThumb)"
        ),
    })
}

pub struct Gamepad {
    gilrs: Gilrs,
    deadman: Button,
    active: Option<gilrs::GamepadId>,
    last_notice: Option<Instant>,
}

impl Gamepad {
    pub fn open(deadman: Button) -> Result<Self> {
        let gilrs =
            Gilrs::new().map_err(|e| anyhow::anyhow!("gamepad support unavailable: {e}"))?;
        let active = gilrs.gamepads().next().map(|(id, g)| {
            tracing::info!("gamepad connected: {}", g.name());
            id
        });
        if active.is_none() {
            tracing::warn!(
                "no gamepad connected; plug one in (hot-plug works) — commanding nothing until then"
            );
        }
        Ok(Gamepad {
            gilrs,
            deadman,
            active,
            last_notice: None,
        })
    }
}

impl InputSource for Gamepad {
    fn name(&self) -> &'static str {
        "gamepad"
    }

    fn read(&mut self, _: &View) -> Reading {
        while let Some(event) = self.gilrs.next_event() {
            match event.event {
                EventType::Connected if self.active.is_none() => {
                    tracing::info!("gamepad connected: {}", self.gilrs.gamepad(event.id).name());
                    self.active = Some(event.id);
                }
                EventType::Disconnected if self.active == Some(event.id) => {
                    tracing::warn!("gamepad disconnected: stopping until one is connected");
                    self.active = self
                        .gilrs
                        .gamepads()
                        .find(|(id, _)| *id != event.id)
                        .map(|(id, _)| id);
                }
                _ => {}
            }
        }
        let Some(id) = self.active else {
            let due = self
                .last_notice
                .is_none_or(|t| t.elapsed() > Duration::from_secs(10));
            if due {
                tracing::warn!("still no gamepad connected");
                self.last_notice = Some(Instant::now());
            }
            return Reading::Axes {
                axes: [0.0; 3],
                deadman: false,
            };
        };
        let pad = self.gilrs.gamepad(id);
        let axes = [
            pad.value(Axis::LeftStickX) as f64,
            pad.value(Axis::LeftStickY) as f64,
            pad.value(Axis::RightStickY) as f64,
        ];
        Reading::Axes {
            axes,
            deadman: pad.is_pressed(self.deadman),
        }
    }
}
