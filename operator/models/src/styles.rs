//! The inputs a simulated operator chooses between: the styles of the paper's bandit
//! ("Driving Adaptation to Robot Conventions"). A style is a way of pushing the stick
//! that the operator holds for one interaction ([`HeldStyle`]), chosen relative to the
//! straight line to their goal as they see it at the start, so that it means the same
//! thing in every layout.
//!
//! A rotation style is a *stick direction*, fixed when the reach starts: the operator
//! keeps pushing that way while it still brings them closer to their goal, and from
//! the first input on which it no longer does they push straight at the goal (no
//! sentence of the paper; a person holding "left of the can" does not circle it). An
//! earlier version turned the style with the goal's direction at every input, so that
//! a 90° style circled the goal for ever under teleoperation.

use convey_math::error::MathError;
use convey_math::vector::Vector;
use serde::{Deserialize, Serialize};

/// The input styles an operator chooses among (the bandit's arms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum StyleSpace {
    /// Push at a fixed angle from the straight line to the goal. Style k turns the
    /// input `offsets_deg[k]` degrees counter-clockwise (negative: clockwise).
    #[allow(missing_docs)] // offsets_deg is described above
    Rotation { offsets_deg: Vec<f64> },
    /// Push toward the goal while wiggling the stick left and right sinusoidally (the
    /// paper's part 3): style k's lateral input is `amplitudes[k]·sin(2π·i / period)`
    /// of full tilt at the operator's i-th input.
    Wiggle {
        /// Peak lateral amplitude per style, as a fraction of full tilt.
        amplitudes: Vec<f64>,
        /// Inputs per full wiggle.
        period: u32,
    },
}

/// Most styles an style space may have.
pub const MAX_ARMS: usize = 64;

impl StyleSpace {
    /// `count` rotations evenly spaced over `[-span_deg, span_deg]`.
    pub fn rotation_grid(count: usize, span_deg: f64) -> StyleSpace {
        let step = if count > 1 {
            2.0 * span_deg / (count - 1) as f64
        } else {
            0.0
        };
        StyleSpace::Rotation {
            offsets_deg: (0..count).map(|k| -span_deg + step * k as f64).collect(),
        }
    }

    /// `count` wiggle amplitudes evenly spaced over `[0, max]`, `period` inputs per wiggle.
    pub fn wiggle_grid(count: usize, max: f64, period: u32) -> StyleSpace {
        let step = if count > 1 {
            max / (count - 1) as f64
        } else {
            0.0
        };
        StyleSpace::Wiggle {
            amplitudes: (0..count).map(|k| step * k as f64).collect(),
            period,
        }
    }

    fn values(&self) -> &[f64] {
        match self {
            StyleSpace::Rotation { offsets_deg } => offsets_deg,
            StyleSpace::Wiggle { amplitudes, .. } => amplitudes,
        }
    }

    /// The number of styles.
    pub fn len(&self) -> usize {
        self.values().len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.values().is_empty()
    }

    /// Checks that there are styles and that their values are finite and in range.
    pub fn validate(&self) -> Result<(), MathError> {
        let values = self.values();
        if values.is_empty() || values.len() > MAX_ARMS {
            return Err(MathError::invalid(
                "styles",
                format!("must list between 1 and {MAX_ARMS} styles"),
            ));
        }
        let range = match self {
            StyleSpace::Rotation { .. } => -180.0..=180.0,
            StyleSpace::Wiggle { period, .. } => {
                if *period < 2 {
                    return Err(MathError::invalid(
                        "styles.period",
                        "must be at least 2 inputs",
                    ));
                }
                0.0..=1.0
            }
        };
        if let Some(bad) = values.iter().find(|v| !range.contains(*v)) {
            return Err(MathError::invalid(
                "styles",
                format!("{bad} is outside {range:?}"),
            ));
        }
        Ok(())
    }

    /// The style's offset (degrees) or amplitude (fraction of full tilt).
    pub fn value(&self, style: usize) -> f64 {
        self.values()[style]
    }

    /// The style whose value is nearest to `value` (the first of equals).
    pub fn nearest(&self, value: f64) -> usize {
        let mut best = 0;
        for (k, v) in self.values().iter().enumerate() {
            if (v - value).abs() < (self.values()[best] - value).abs() {
                best = k;
            }
        }
        best
    }

    /// The operator's own convention: straight at the goal, no wiggle.
    pub fn own_style(&self) -> usize {
        self.nearest(0.0)
    }

    /// The stick deflection (norm ≤ 1) for `style` at the operator's `step`-th input of
    /// the interaction. `toward` is the unit direction of the goal, `lateral` the unit
    /// left-right axis of the stick; both planar.
    pub fn input(&self, style: usize, toward: Vector, lateral: Vector, step: u64) -> Vector {
        match self {
            StyleSpace::Rotation { offsets_deg } => rotate(toward, offsets_deg[style].to_radians()),
            StyleSpace::Wiggle { amplitudes, period } => {
                let phase =
                    std::f64::consts::TAU * (step % u64::from(*period)) as f64 / f64::from(*period);
                let side = amplitudes[style] * phase.sin();
                let along = (1.0 - side * side).max(0.0).sqrt();
                toward * along + lateral * side
            }
        }
    }

    /// Reads a velocity in this space's terms: its angle from `toward` (degrees) for a
    /// rotation, the size of its lateral component as a fraction of `full_speed` for a
    /// wiggle (one sample of it: see [`StyleSpace::from_mean_reading`]). `None` for a
    /// zero velocity.
    pub fn measure(
        &self,
        velocity: &Vector,
        toward: &Vector,
        lateral: &Vector,
        full_speed: f64,
    ) -> Option<f64> {
        if velocity.norm() <= 0.0 || !velocity.is_finite() {
            return None;
        }
        match self {
            StyleSpace::Rotation { .. } => Some(signed_angle(toward, velocity).to_degrees()),
            StyleSpace::Wiggle { .. } => Some((velocity.dot(lateral).abs() / full_speed).min(1.0)),
        }
    }
}

impl StyleSpace {
    /// The style value of a motion whose [`StyleSpace::measure`] readings averaged
    /// `mean`: the angle itself for a rotation; for a wiggle the peak amplitude, since
    /// a sinusoid's mean size is 2/π of its peak.
    pub fn from_mean_reading(&self, mean: f64) -> f64 {
        match self {
            StyleSpace::Rotation { .. } => mean,
            StyleSpace::Wiggle { .. } => (mean * std::f64::consts::FRAC_PI_2).min(1.0),
        }
    }
}

/// One reach's style as the operator holds it, input by input (see the module).
#[derive(Clone, Copy, Debug)]
pub struct HeldStyle {
    /// The style held.
    pub style: usize,
    /// A rotation style's stick direction, fixed at the reach's first input.
    held: Option<Vector>,
    /// The held direction stopped bringing them closer: straight at the goal since.
    turned: bool,
    /// Inputs given so far.
    inputs: u64,
}

impl HeldStyle {
    /// `style`, before the reach's first input.
    pub fn new(style: usize) -> Self {
        HeldStyle {
            style,
            held: None,
            turned: false,
            inputs: 0,
        }
    }

    /// Whether a rotation style has given way to pushing straight at the goal.
    pub fn turned_to_goal(&self) -> bool {
        self.turned
    }

    /// The next stick deflection (norm ≤ 1): `toward` is the unit direction of the
    /// goal now, `lateral` the stick's unit left-right axis; both planar.
    pub fn next(&mut self, styles: &StyleSpace, toward: Vector, lateral: Vector) -> Vector {
        let step = self.inputs;
        self.inputs += 1;
        match styles {
            StyleSpace::Rotation { .. } => {
                let held = *self
                    .held
                    .get_or_insert_with(|| styles.input(self.style, toward, lateral, 0));
                if !self.turned && held.dot(&toward) <= 1e-9 {
                    self.turned = true;
                }
                if self.turned { toward } else { held }
            }
            StyleSpace::Wiggle { .. } => styles.input(self.style, toward, lateral, step),
        }
    }
}

/// Rotates a planar vector counter-clockwise by `angle` radians.
pub fn rotate(v: Vector, angle: f64) -> Vector {
    let (s, c) = angle.sin_cos();
    Vector::new2(c * v.get(0) - s * v.get(1), s * v.get(0) + c * v.get(1))
}

/// The counter-clockwise angle from `from` to `to` in (−π, π] (planar).
pub fn signed_angle(from: &Vector, to: &Vector) -> f64 {
    let cross = from.get(0) * to.get(1) - from.get(1) * to.get(0);
    cross.atan2(from.dot(to))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_styles_turn_the_goal_direction_and_measure_back() {
        let styles = StyleSpace::rotation_grid(13, 90.0);
        styles.validate().unwrap();
        assert_eq!(styles.own_style(), 6);
        let toward = Vector::new2(1.0, 1.0).normalized().unwrap();
        let lateral = Vector::new2(0.0, 1.0);
        for style in 0..styles.len() {
            let input = styles.input(style, toward, lateral, 0);
            assert!((input.norm() - 1.0).abs() < 1e-12);
            let read = styles.measure(&input, &toward, &lateral, 1.0).unwrap();
            assert!((read - styles.value(style)).abs() < 1e-9);
            assert_eq!(styles.nearest(read), style);
        }
        assert_eq!(styles.nearest(34.0), styles.nearest(30.0));
    }

    /// A rotation style is held as a stick direction while it brings the operator
    /// closer, then gives way to the goal: a 60° style reaches a goal 0.3 m ahead; a
    /// 90° one pushes straight at once.
    #[test]
    fn a_held_rotation_keeps_its_stick_direction_until_it_stops_helping() {
        let styles = StyleSpace::rotation_grid(7, 90.0); // −90, −60, … 90
        let lateral = Vector::new2(0.0, 1.0);
        let goal = Vector::new2(0.3, 0.0);
        for (style, first) in [(5, 60f64), (6, 0.0)] {
            let mut hold = HeldStyle::new(style);
            let mut s = Vector::new2(0.0, 0.0);
            let mut inputs = 0;
            let mut directions = Vec::new();
            while s.distance(&goal) > 0.005 && inputs < 10_000 {
                let toward = (goal - s).normalized().unwrap();
                let input = hold.next(&styles, toward, lateral);
                directions.push(input.get(1).atan2(input.get(0)).to_degrees());
                s += input * 0.002;
                inputs += 1;
            }
            assert!(inputs < 10_000, "style {style} never got there");
            assert!(
                (directions[0] - first).abs() < 1e-9,
                "{:?}",
                &directions[..3]
            );
            if style == 5 {
                // Held at 60° for a while, then straight at the goal.
                assert!(directions.iter().take(20).all(|d| (d - 60.0).abs() < 1e-9));
                assert!(hold.turned_to_goal());
            }
        }
    }

    #[test]
    fn wiggle_styles_are_sinusoids_with_the_amplitude_as_peak() {
        let styles = StyleSpace::wiggle_grid(6, 0.5, 4);
        styles.validate().unwrap();
        assert_eq!(styles.own_style(), 0);
        let toward = Vector::new2(1.0, 0.0);
        let lateral = Vector::new2(0.0, 1.0);
        let laterals: Vec<f64> = (0..8)
            .map(|k| styles.input(5, toward, lateral, k).get(1))
            .collect();
        for (got, want) in laterals
            .iter()
            .zip([0.0, 0.5, 0.0, -0.5, 0.0, 0.5, 0.0, -0.5])
        {
            assert!((got - want).abs() < 1e-12, "{laterals:?}");
        }
        let mean_size = (0..400)
            .map(|k| styles.input(5, toward, lateral, k).get(1).abs())
            .sum::<f64>()
            / 400.0;
        let fine = StyleSpace::wiggle_grid(6, 0.5, 400);
        let fine_mean = (0..400)
            .map(|k| fine.input(5, toward, lateral, k).get(1).abs())
            .sum::<f64>()
            / 400.0;
        assert!(mean_size > 0.0);
        assert!((fine.from_mean_reading(fine_mean) - 0.5).abs() < 1e-3);
        let read = styles
            .measure(&Vector::new2(0.2, -0.06), &toward, &lateral, 0.25)
            .unwrap();
        assert_eq!(styles.nearest(read), 2);
    }

    #[test]
    fn bad_style_spaces_are_refused() {
        assert!(
            StyleSpace::Rotation {
                offsets_deg: vec![]
            }
            .validate()
            .is_err()
        );
        assert!(
            StyleSpace::Rotation {
                offsets_deg: vec![0.0, 200.0]
            }
            .validate()
            .is_err()
        );
        assert!(StyleSpace::wiggle_grid(3, 1.5, 2).validate().is_err());
        assert!(StyleSpace::wiggle_grid(3, 0.5, 1).validate().is_err());
    }
}
