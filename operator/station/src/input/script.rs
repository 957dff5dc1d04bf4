//! A script of timed inputs, one per line: `t a0 a1 a2 a3 a4 a5 deadman` — time in
//! seconds, the six device axes in [−1, 1] (mapped like a gamepad's: three for
//! translation, three for rotation), deadman 0 or 1; `t a0 a1 a2 deadman`, without
//! the rotation axes, is read as no rotation. `#` starts a comment. Each line holds
//! until the next; the script ends after its last line.

use super::{InputSource, Reading, View};
use crate::config::DEVICE_AXES;
use anyhow::{Context, Result, bail};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub time: f64,
    pub axes: [f64; DEVICE_AXES],
    pub deadman: bool,
}

pub struct Script {
    steps: Vec<Step>,
    next: usize,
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
                8 => DEVICE_AXES,
                got => bail!(
                    "line {}: expected `t a0 a1 a2 a3 a4 a5 deadman` (or `t a0 a1 a2 deadman`), \
                     got {got} fields",
                    n + 1
                ),
            };
            let num = |i: usize, what: &str| -> Result<f64> {
                let v: f64 = fields[i]
                    .parse()
                    .with_context(|| format!("line {}: {what} is not a number", n + 1))?;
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
            let deadman = match fields[1 + axis_count] {
                "0" => false,
                "1" => true,
                other => bail!("line {}: deadman must be 0 or 1, got {other:?}", n + 1),
            };
            if steps.last().is_some_and(|s| s.time >= time) || time < 0.0 {
                bail!("line {}: times must increase from 0", n + 1);
            }
            steps.push(Step {
                time,
                axes,
                deadman,
            });
        }
        if steps.is_empty() {
            bail!("the script has no inputs");
        }
        Ok(Script { steps, next: 0 })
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
        Reading::Axes {
            axes: step.axes,
            deadman: step.deadman,
        }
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
    }
}
