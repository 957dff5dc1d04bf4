//! A script of timed inputs, one per line: `t a0 a1 a2 a3 a4 a5 deadman [gripper
//! [speed]]` — time in seconds, the six device axes in [−1, 1] (mapped like a
//! gamepad's: three for translation, three for rotation), deadman 0 or 1, optionally
//! the gripper 0 (open) or 1 (closed): a change from the line before is a request, and
//! then optionally a press of the speed buttons at this line: 1 one step faster, -1
//! one step slower, 0 none. `t a0 a1 a2 deadman`, without the rotation axes, is read
//! as no rotation. `#` starts a comment. Each line holds until the next; the script
//! ends after its last line.

use super::{InputSource, Reading, Request, View};
use crate::config::DEVICE_AXES;
use crate::gripper::GripperInput;
use anyhow::{Context, Result, bail};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub time: f64,
    pub axes: [f64; DEVICE_AXES],
    pub deadman: bool,
    /// The gripper closed (true) or open, if the line says.
    pub gripper: Option<bool>,
    /// A press of the speed buttons at this line: +1 faster, -1 slower, 0 none.
    pub speed: i8,
}

pub struct Script {
    steps: Vec<Step>,
    next: usize,
    /// The gripper as the lines so far asked for it, the line whose speed press was
    /// made, and the requests not taken yet.
    gripper: Option<bool>,
    pressed: Option<usize>,
    requests: std::collections::VecDeque<Request>,
}

impl Script {
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading script {}", path.display()))?;
        Script::parse(&text).with_context(|| format!("invalid script {}", path.display()))
    }

    pub fn parse(text: &str) -> Result<Self> {
        let mut steps: Vec<Step> = Vec::new();
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split_whitespace().collect();
            let axis_count = match fields.len() {
                5 => 3,
                8..=10 => DEVICE_AXES,
                got => bail!(
                    "line {}: expected `t a0 a1 a2 a3 a4 a5 deadman [gripper [speed]]` (or \
                     `t a0 a1 a2 deadman`), got {got} fields{}",
                    n + 1,
                    if line.contains(',') {
                        " (the columns are separated by spaces, not commas)"
                    } else {
                        ""
                    }
                ),
            };
            let num = |i: usize, what: &str| -> Result<f64> {
                let v: f64 = fields[i].parse().with_context(|| {
                    format!(
                        "line {}: {what} is not a number: {:?}{}",
                        n + 1,
                        fields[i],
                        if fields[i].contains(',') {
                            " (the columns are separated by spaces, not commas)"
                        } else {
                            ""
                        }
                    )
                })?;
                if !v.is_finite() {
                    bail!("line {}: {what} must be finite", n + 1);
                }
                Ok(v)
            };
            let time = num(0, "t")?;
            let mut axes = [0.0; DEVICE_AXES];
            for (i, axis) in axes.iter_mut().enumerate().take(axis_count) {
                *axis = num(1 + i, &format!("a{i}"))?;
            }
            if axes.iter().any(|a| a.abs() > 1.0) {
                bail!("line {}: axes must be in [-1, 1]", n + 1);
            }
            let flag = |i: usize, what: &str| match fields[i] {
                "0" => Ok(false),
                "1" => Ok(true),
                other => bail!("line {}: {what} must be 0 or 1, got {other:?}", n + 1),
            };
            let deadman = flag(1 + axis_count, "deadman")?;
            let gripper = match fields.len() {
                9 | 10 => Some(flag(8, "gripper")?),
                _ => None,
            };
            let speed = match fields.get(9).copied() {
                None | Some("0") => 0,
                Some("1") => 1,
                Some("-1") => -1,
                Some(other) => bail!(
                    "line {}: speed must be 1 (a step faster), -1 (slower) or 0, got {other:?}",
                    n + 1
                ),
            };
            if steps.last().is_some_and(|s| s.time >= time) || time < 0.0 {
                bail!("line {}: times must increase from 0", n + 1);
            }
            steps.push(Step {
                time,
                axes,
                deadman,
                gripper,
                speed,
            });
        }
        if steps.is_empty() {
            bail!("the script has no inputs");
        }
        Ok(Script {
            steps,
            next: 0,
            gripper: None,
            pressed: None,
            requests: std::collections::VecDeque::new(),
        })
    }
}

impl InputSource for Script {
    fn name(&self) -> &'static str {
        "script"
    }

    fn read(&mut self, view: &View) -> Reading {
        while self.next + 1 < self.steps.len() && self.steps[self.next + 1].time <= view.elapsed {
            self.next += 1;
        }
        let step = self.steps[self.next];
        if view.elapsed < step.time {
            return Reading::Axes {
                axes: [0.0; DEVICE_AXES],
                deadman: false,
            };
        }
        if self.next + 1 == self.steps.len() && view.elapsed > step.time + 0.05 {
            return Reading::Done;
        }
        // The first line saying closed (or a change after it) asks for it; a first
        // line saying open asks for nothing (the gripper starts open).
        if let Some(close) = step.gripper
            && self.gripper.unwrap_or(false) != close
        {
            self.requests
                .push_back(Request::Gripper(GripperInput::Set { close }));
        }
        if step.speed != 0 && self.pressed != Some(self.next) {
            self.pressed = Some(self.next);
            self.requests.push_back(if step.speed > 0 {
                Request::Faster
            } else {
                Request::Slower
            });
        }
        if step.gripper.is_some() {
            self.gripper = step.gripper;
        }
        Reading::Axes {
            axes: step.axes,
            deadman: step.deadman,
        }
    }

    fn take_request(&mut self) -> Option<Request> {
        self.requests.pop_front()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_rejects() {
        let s = Script::parse("# t a0 a1 a2 deadman\n0 0 1 0 1\n0.5 0 0 0 0\n").unwrap();
        assert_eq!(s.steps.len(), 2);
        assert_eq!(s.steps[0].axes, [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        let s = Script::parse("0 0 0 0 1 0 -0.5 1\n").unwrap();
        assert_eq!(s.steps[0].axes, [0.0, 0.0, 0.0, 1.0, 0.0, -0.5]);
        assert!(s.steps[0].deadman);
        assert!(Script::parse("0 0 0 0 0 0 1").is_err());
        assert!(Script::parse("0 0 0 0 2 0 0 1").is_err());
        assert!(Script::parse("0 0 2 0 1").is_err());
        assert!(Script::parse("0 0 NaN 0 1").is_err());
        assert!(Script::parse("1 0 0 0 1\n0.5 0 0 0 1").is_err());
        assert!(Script::parse("0 0 0 0 yes").is_err());
        assert!(Script::parse("").is_err());
        assert!(Script::parse("0 0 0 0 0 0 0 1 2").is_err());
        assert!(Script::parse("0 0 0 0 0 0 0 1 0 2").is_err());
        assert!(Script::parse("0 0 0 0 0 0 0 1 0 1 0").is_err());
    }

    /// A comma-separated script (as a spreadsheet writes it) is told what to change.
    #[test]
    fn a_field_with_a_comma_names_it_and_gives_the_hint() {
        let Err(e) = Script::parse("0 0 0 0 1\n0.5,0.2 0 0 0 1\n") else {
            panic!("a comma in a field was read");
        };
        let e = format!("{e:#}");
        assert!(e.contains("\"0.5,0.2\""), "{e}");
        assert!(e.contains("separated by spaces, not commas"), "{e}");
    }

    #[test]
    fn commas_get_a_hint() {
        let Err(e) = Script::parse("0,0.5,0,0,1\n") else {
            panic!("a comma-separated line was read");
        };
        assert!(
            e.to_string().contains("separated by spaces, not commas"),
            "{e}"
        );
        let Err(e) = Script::parse("0 0.5 0 1\n") else {
            panic!("a short line was read");
        };
        assert!(!e.to_string().contains("commas"), "{e}");
    }

    /// Every request the script makes over `ticks` reads 10 ms apart.
    fn requests_over(s: &mut Script, ticks: u32) -> Vec<Request> {
        let mut requests = Vec::new();
        for t in 0..ticks {
            let view = View {
                elapsed: f64::from(t) * 0.01,
                robot_position: None,
            };
            s.read(&view);
            while let Some(r) = s.take_request() {
                requests.push(r);
            }
        }
        requests
    }

    /// The speed column: one press per line that says so, with a gripper change on
    /// the same line kept too.
    #[test]
    fn the_speed_column_presses_the_speed_buttons_once_per_line() {
        let mut s = Script::parse(
            "0 0 0 0 0 0 0 1 0 -1\n0.1 0 0 0 0 0 0 1 1 -1\n0.2 0 0 0 0 0 0 1 1 0\n0.3 0 0 0 0 0 0 1 1 1\n",
        )
        .unwrap();
        assert_eq!(
            requests_over(&mut s, 35),
            [
                Request::Slower,
                Request::Gripper(GripperInput::Set { close: true }),
                Request::Slower,
                Request::Faster
            ]
        );
    }

    /// The gripper column: a change is one request, a repeat nothing.
    #[test]
    fn the_gripper_column_makes_a_request_per_change() {
        let mut s = Script::parse(
            "0 0 0 0 0 0 0 1 0\n0.1 0 0 0 0 0 0 1 1\n0.2 0 0 0 0 0 0 1 1\n0.3 0 0 0 0 0 0 1 0\n",
        )
        .unwrap();
        assert_eq!(
            requests_over(&mut s, 35),
            [
                Request::Gripper(GripperInput::Set { close: true }),
                Request::Gripper(GripperInput::Set { close: false })
            ]
        );
    }
}
