//! The operator station's configuration (TOML; `--show-default-config`).

use serde::{Deserialize, Serialize};

/// The default configuration with each key's meaning and unit (`--show-default-config`).
pub const ANNOTATED_DEFAULT: &str = include_str!("../../../deploy/config/operator.toml");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorConfig {
    /// Command publish rate (Hz, 1–500).
    pub rate_hz: f64,
    pub mapping: Mapping,
    pub gamepad: GamepadConfig,
    pub ros2: Ros2InputConfig,
    pub simulated: SimulatedConfig,
}

/// `--input ros2:joy[:TOPIC]` and `ros2:twist[:TOPIC]`: a ROS 2 teleop topic.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2InputConfig {
    /// Silence this long, or a message whose stamp is this old (or this far ahead of
    /// the station's clock), means zero command (s). Twist has no stamp: its arrival
    /// counts.
    pub stale_after: f64,
    /// For the three device axes the mapping reads (left stick x, left stick y, right
    /// stick y, stick right and up positive): which `Joy.axes` entry, and whether to
    /// invert it (joy_node reports stick left as positive).
    pub joy_axes: [AxisMap; 3],
    /// The `Joy.buttons` entry that must be held for the robot to move.
    pub joy_deadman_button: usize,
}

impl Default for Ros2InputConfig {
    fn default() -> Self {
        // joy_node's layout for an Xbox-style pad: axes 0/1 left stick, 3/4 right
        // stick; button 4 the left shoulder (LB).
        Ros2InputConfig {
            stale_after: 0.25,
            joy_axes: [
                AxisMap {
                    axis: 0,
                    invert: true,
                },
                AxisMap {
                    axis: 1,
                    invert: false,
                },
                AxisMap {
                    axis: 4,
                    invert: false,
                },
            ],
            joy_deadman_button: 4,
        }
    }
}

/// Device axes → end-effector velocity in the robot base frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mapping {
    /// Inputs below this magnitude (per axis, 0–1) count as zero.
    pub deadband: f64,
    /// Full deflection commands this speed (m/s).
    pub max_speed: f64,
    /// For base x, y, z: which device axis drives it (0, 1, 2) and whether inverted.
    pub x: AxisMap,
    pub y: AxisMap,
    pub z: AxisMap,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisMap {
    pub axis: usize,
    #[serde(default)]
    pub invert: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GamepadConfig {
    /// Button that must be held for the robot to move (gilrs name, e.g. "RightTrigger",
    /// "LeftTrigger", "South").
    pub deadman_button: String,
}

/// The simulated operator: points at its goal with noise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulatedConfig {
    /// Speed of its inputs (m/s).
    pub speed: f64,
    /// Standard deviation of the direction noise (radians).
    pub noise: f64,
    /// It stops pushing within this distance of its goal (m).
    pub tolerance: f64,
    pub seed: u64,
}

impl Default for OperatorConfig {
    fn default() -> Self {
        OperatorConfig {
            rate_hz: 100.0,
            mapping: Mapping::default(),
            gamepad: GamepadConfig::default(),
            ros2: Ros2InputConfig::default(),
            simulated: SimulatedConfig::default(),
        }
    }
}

impl Default for Mapping {
    fn default() -> Self {
        // Left stick: up = forward (+x), left = +y; right stick vertical = up (+z).
        // Device axes are (left stick x, left stick y, right stick y), with stick
        // right and up positive.
        Mapping {
            deadband: 0.08,
            max_speed: 0.25,
            x: AxisMap {
                axis: 1,
                invert: false,
            },
            y: AxisMap {
                axis: 0,
                invert: true,
            },
            z: AxisMap {
                axis: 2,
                invert: false,
            },
        }
    }
}

impl Default for GamepadConfig {
    fn default() -> Self {
        GamepadConfig {
            deadman_button: "RightTrigger".into(),
        }
    }
}

impl Default for SimulatedConfig {
    fn default() -> Self {
        SimulatedConfig {
            speed: 0.2,
            noise: 0.15,
            tolerance: 0.02,
            seed: 1,
        }
    }
}

impl OperatorConfig {
    pub fn validate(&self) -> anyhow::Result<()> {
        if !(1.0..=500.0).contains(&self.rate_hz) {
            anyhow::bail!("rate_hz must be between 1 and 500, got {}", self.rate_hz);
        }
        let m = &self.mapping;
        if !(0.0..1.0).contains(&m.deadband) {
            anyhow::bail!("mapping.deadband must be in [0, 1), got {}", m.deadband);
        }
        if !(m.max_speed.is_finite() && m.max_speed > 0.0) {
            anyhow::bail!("mapping.max_speed must be > 0, got {}", m.max_speed);
        }
        for (name, a) in [("x", m.x), ("y", m.y), ("z", m.z)] {
            if a.axis > 2 {
                anyhow::bail!("mapping.{name}.axis must be 0, 1 or 2, got {}", a.axis);
            }
        }
        let r = &self.ros2;
        if !(r.stale_after.is_finite() && r.stale_after > 0.0 && r.stale_after <= 5.0) {
            anyhow::bail!(
                "ros2.stale_after must be in (0, 5] s, got {}",
                r.stale_after
            );
        }
        let s = &self.simulated;
        if !(s.speed.is_finite()
            && s.speed > 0.0
            && s.noise.is_finite()
            && s.noise >= 0.0
            && s.tolerance > 0.0)
        {
            anyhow::bail!("simulated: speed and tolerance must be > 0 and noise >= 0");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_annotated_default_is_the_default() {
        convey_node::check_annotated_default::<OperatorConfig>(ANNOTATED_DEFAULT).unwrap();
    }

    #[test]
    fn default_round_trips_through_toml_and_unknown_keys_are_rejected() {
        let text = toml::to_string_pretty(&OperatorConfig::default()).unwrap();
        let back: OperatorConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, OperatorConfig::default());
        assert!(toml::from_str::<OperatorConfig>("[mapping]\ndeadzone = 0.1").is_err());
        let bad = OperatorConfig {
            rate_hz: 1000.0,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        let mut bad = OperatorConfig::default();
        bad.mapping.x.axis = 3;
        assert!(bad.validate().is_err());
    }
}
