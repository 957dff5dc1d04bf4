//! The reader (the Written condition): understands the plain-language hint the
//! planner generates — "To ask for the soup can, push forward and to the left." or
//! "…, wiggle the stick left and right widely (about 48% of full tilt)." — and holds
//! what they read, without learning from the robot. [`read_hint`] is how every
//! simulated operator reads a hint; the reading noise is added by the caller, who
//! knows the geometry.

use super::{Feedback, ModelKind, OperatorModel, ParticipantDraw, SimRng, StyleSpace};
use crate::styles::rotate;
use convey_math::Vector;
use rand::Rng;
use rand_distr::StandardNormal;

/// What a hint sentence asks for, in the operator's own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReadHint {
    /// A direction: components along the operator's forward, left and up (not unit).
    #[allow(missing_docs)] // the components named above
    Direction { forward: f64, left: f64, up: f64 },
    /// A left-right wiggle of this fraction of full tilt.
    #[allow(missing_docs)] // the fraction named above
    Wiggle { amplitude: f64 },
}

/// The style an operator understands from `hint` for `task_name`, whose goal lies along
/// the planar unit `toward` (their left being `lateral`), with reading noise drawn from
/// `rng` (σ = the participant's `reading_noise_deg`; a wiggle's amplitude is off by a
/// factor exp(N(0, σ/60°)), taken as a fraction of full tilt: nobody knows their own
/// stick deflection well enough to rescale it). Their own convention when the hint
/// says nothing readable about the task. (The study's reading conditions read lay
/// descriptions instead: [`crate::description`].)
pub fn understood_style(
    styles: &StyleSpace,
    hint: &str,
    task_name: &str,
    toward: Option<Vector>,
    lateral: &Vector,
    draw: &ParticipantDraw,
    rng: &mut SimRng,
) -> usize {
    let own = styles.own_style();
    let sigma = draw.reading_noise_deg.max(0.0);
    match read_hint(hint, task_name) {
        Some(ReadHint::Direction { forward, left, .. }) => {
            let (Some(read), Some(toward)) = (Vector::new2(forward, left).normalized(), toward)
            else {
                return own;
            };
            let z: f64 = rng.sample(StandardNormal);
            let read = rotate(read, (z * sigma).to_radians());
            styles
                .measure(&read, &toward, lateral, 1.0)
                .map_or(own, |v| styles.nearest(v))
        }
        Some(ReadHint::Wiggle { amplitude }) => {
            let z: f64 = rng.sample(StandardNormal);
            let factor = (z * sigma / 60.0).exp();
            styles.nearest(amplitude * factor)
        }
        None => own,
    }
}

/// Reads the sentence about `task_name` (as written in the scene: `soup_can`) out of
/// a hint. `None` when the hint says nothing this reader understands about the task.
pub fn read_hint(hint: &str, task_name: &str) -> Option<ReadHint> {
    let spoken = task_name.replace(['_', '-'], " ");
    let opening = format!("to ask for the {spoken},");
    let lower = hint.to_lowercase();
    let start = lower.find(&opening)? + opening.len();
    let rest = &lower[start..];
    let sentence = match rest.find('.') {
        // "about 48% of full tilt)." — the percentage belongs to the sentence.
        Some(end) if !rest[..end].contains('(') || rest[..end].contains(')') => &rest[..end],
        _ => rest.split(")").next().unwrap_or(rest),
    };
    if sentence.contains("wiggle") {
        let percent = sentence.split("about ").nth(1)?.split('%').next()?;
        let amplitude = percent.trim().parse::<f64>().ok()? / 100.0;
        return (amplitude.is_finite() && (0.0..=1.0).contains(&amplitude))
            .then_some(ReadHint::Wiggle { amplitude });
    }
    let (mut forward, mut left, mut up) = (0.0, 0.0, 0.0);
    let mut any = false;
    for (word, f, l, u) in [
        ("forward", 1.0, 0.0, 0.0),
        ("back", -1.0, 0.0, 0.0),
        ("left", 0.0, 1.0, 0.0),
        ("right", 0.0, -1.0, 0.0),
        ("up", 0.0, 0.0, 1.0),
        ("down", 0.0, 0.0, -1.0),
    ] {
        if sentence
            .split(|c: char| !c.is_alphabetic())
            .any(|w| w == word)
        {
            forward += f;
            left += l;
            up += u;
            any = true;
        }
    }
    any.then_some(ReadHint::Direction { forward, left, up })
}

/// Holds the style they read; before any hint, their own convention.
pub struct Reader {
    styles: Vec<usize>,
}

impl Reader {
    pub fn new(tasks: usize, own: usize) -> Self {
        Reader {
            styles: vec![own; tasks],
        }
    }
}

impl OperatorModel for Reader {
    fn kind(&self) -> ModelKind {
        ModelKind::Reader
    }

    fn choose(&mut self, task: usize, _rng: &mut SimRng) -> usize {
        self.styles[task]
    }

    fn learn(&mut self, _task: usize, _style: usize, _feedback: &Feedback) {}

    fn read(&mut self, understood: &[usize]) {
        for (task, style) in understood.iter().enumerate().take(self.styles.len()) {
            self.styles[task] = *style;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_planners_hints() {
        let hint = "To ask for the soup can, push forward and to the left. To ask for the notepad, push to the right.";
        assert_eq!(
            read_hint(hint, "soup_can"),
            Some(ReadHint::Direction {
                forward: 1.0,
                left: 1.0,
                up: 0.0
            })
        );
        assert_eq!(
            read_hint(hint, "notepad"),
            Some(ReadHint::Direction {
                forward: 0.0,
                left: -1.0,
                up: 0.0
            })
        );
        assert_eq!(read_hint(hint, "drawer"), None);
        let wiggle = "To ask for the drawer, wiggle the stick left and right a little (about 16% of full tilt). To ask for the soup can, wiggle the stick left and right widely (about 48% of full tilt).";
        assert_eq!(
            read_hint(wiggle, "drawer"),
            Some(ReadHint::Wiggle { amplitude: 0.16 })
        );
        assert_eq!(
            read_hint(wiggle, "soup_can"),
            Some(ReadHint::Wiggle { amplitude: 0.48 })
        );
        assert_eq!(read_hint("", "soup_can"), None);
        assert_eq!(
            read_hint("To ask for the soup can, wiggle (about x%", "soup_can"),
            None
        );
    }
}
