//! The operator station's configuration (TOML; `--show-default-config`).

use convey_protocol::wire::SPEED_SCALE_MIN;
use serde::{Deserialize, Serialize};

/// The default configuration with each key's meaning and unit (`--show-default-config`).
pub const ANNOTATED_DEFAULT: &str = include_str!("../../../deploy/config/operator.toml");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorConfig {
    /// Command publish rate (Hz, 1–500).
    pub rate_hz: f64,
    pub mapping: Mapping,
    pub speed: SpeedConfig,
    pub gripper: GripperConfig,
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
    /// For the six device axes the mapping reads (left stick x, left stick y, right
    /// stick y, right stick x, D-pad up/down, D-pad right/left; right and up
    /// positive): which `Joy.axes` entry, and whether to invert it (joy_node reports
    /// stick left as positive).
    pub joy_axes: [AxisMap; DEVICE_AXES],
    /// The `Joy.buttons` entry that must be held for the robot to move.
    pub joy_deadman_button: usize,
    /// The `Joy.buttons` entry that works the gripper (as the gamepad's button).
    pub joy_gripper_button: usize,
    /// The `Joy.buttons` entry that says "ready" to a study session's step that waits
    /// for it (as the gamepad's button).
    pub joy_ready_button: usize,
}

impl Default for Ros2InputConfig {
    fn default() -> Self {
        // joy_node's layout for an Xbox-style pad: axes 0/1 left stick, 3/4 right
        // stick, 6/7 the D-pad (left and up positive); button 4 the left shoulder (LB),
        // 0 A, 7 Start.
        let axis = |axis, invert| AxisMap { axis, invert };
        Ros2InputConfig {
            stale_after: 0.25,
            joy_axes: [
                axis(0, true),
                axis(1, false),
                axis(4, false),
                axis(3, true),
                axis(7, false),
                axis(6, true),
            ],
            joy_deadman_button: 4,
            joy_gripper_button: 0,
            joy_ready_button: 7,
        }
    }
}

/// How many device axes a source reports: three for translation (on a pad: left
/// stick x, left stick y, right stick y) and three for rotation (right stick x,
/// D-pad up/down, D-pad right/left), each in [−1, 1], right and up positive.
pub const DEVICE_AXES: usize = 6;

/// The frame a group of axes commands in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CommandFrame {
    /// The robot's base frame.
    Base,
    /// The tool frame: it turns with the tool.
    Tool,
}

impl From<CommandFrame> for convey_protocol::wire::Frame {
    fn from(frame: CommandFrame) -> Self {
        match frame {
            CommandFrame::Base => convey_protocol::wire::Frame::Base,
            CommandFrame::Tool => convey_protocol::wire::Frame::Tool,
        }
    }
}

/// Device axes → the end effector's twist.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mapping {
    /// Inputs below this magnitude (per axis, 0–1) count as zero.
    pub deadband: f64,
    /// Full deflection commands this speed (m/s).
    pub max_speed: f64,
    /// Full deflection commands this angular speed (rad/s).
    pub max_angular_speed: f64,
    /// The frame of the linear velocity: "base" or "tool".
    pub linear_frame: CommandFrame,
    /// The frame of the angular velocity: "base" or "tool".
    pub angular_frame: CommandFrame,
    /// For x, y, z: which device axis drives it (0–5) and whether inverted.
    pub x: AxisMap,
    pub y: AxisMap,
    pub z: AxisMap,
    /// For the rotations about x, y and z: which device axis drives each (0–5) and
    /// whether inverted.
    pub roll: AxisMap,
    pub pitch: AxisMap,
    pub yaw: AxisMap,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisMap {
    pub axis: usize,
    #[serde(default)]
    pub invert: bool,
}

/// How the gripper button works.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GripperMode {
    /// Each press asks for the opposite of the gripper's reported state.
    Toggle,
    /// Closed while the button is held, opened when it is let go.
    Hold,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// "toggle" or "hold" (the keyboard's key always toggles).
    pub mode: GripperMode,
}

impl Default for GripperConfig {
    fn default() -> Self {
        GripperConfig {
            mode: GripperMode::Toggle,
        }
    }
}

/// The speed scale the operator steps on the fly: everything the robot is sent, and
/// the executor's speed limits, are scaled by it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpeedConfig {
    /// The scale at start (0.1–1).
    pub start: f64,
    /// One press of the faster / slower button or key changes it by this (0.05–0.5).
    pub step: f64,
}

impl Default for SpeedConfig {
    fn default() -> Self {
        SpeedConfig {
            start: 1.0,
            step: 0.1,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GamepadConfig {
    /// Button that must be held for the robot to move (gilrs name, e.g. "RightTrigger",
    /// "LeftTrigger", "South").
    pub deadman_button: String,
    /// Buttons that step the speed scale up and down.
    pub faster_button: String,
    pub slower_button: String,
    /// The button that opens and closes the gripper.
    pub gripper_button: String,
    /// The button that says "ready" to a study session's step that waits for it.
    pub ready_button: String,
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
    /// It gives up, and the station exits with an error, when it has not reached its
    /// goal this long after its first push (s).
    pub give_up_after_s: f64,
    pub seed: u64,
}

impl Default for OperatorConfig {
    fn default() -> Self {
        OperatorConfig {
            rate_hz: 100.0,
            mapping: Mapping::default(),
            speed: SpeedConfig::default(),
            gripper: GripperConfig::default(),
            gamepad: GamepadConfig::default(),
            ros2: Ros2InputConfig::default(),
            simulated: SimulatedConfig::default(),
        }
    }
}

impl Default for Mapping {
    fn default() -> Self {
        // Left stick: up = forward (+x), left = +y; right stick vertical = up (+z).
        // Rotation in the tool frame (the tool points down): right stick right turns
        // the tool clockwise seen from above (+z of the tool), D-pad up tips it forward
        // (+y of the tool), D-pad right tips it right (−x of the tool).
        let axis = |axis, invert| AxisMap { axis, invert };
        Mapping {
            deadband: 0.08,
            max_speed: 0.25,
            max_angular_speed: 0.5,
            linear_frame: CommandFrame::Base,
            angular_frame: CommandFrame::Tool,
            x: axis(1, false),
            y: axis(0, true),
            z: axis(2, false),
            roll: axis(5, true),
            pitch: axis(4, false),
            yaw: axis(3, false),
        }
    }
}

impl Default for GamepadConfig {
    fn default() -> Self {
        GamepadConfig {
            deadman_button: "RightTrigger".into(),
            faster_button: "North".into(),
            slower_button: "West".into(),
            gripper_button: "South".into(),
            ready_button: "Start".into(),
        }
    }
}

impl Default for SimulatedConfig {
    fn default() -> Self {
        SimulatedConfig {
            speed: 0.2,
            noise: 0.15,
            tolerance: 0.02,
            give_up_after_s: 60.0,
            seed: 1,
        }
    }
}

impl Mapping {
    /// Each commanded component by its key, linear x, y, z then the rotations.
    pub fn axes(&self) -> [(&'static str, AxisMap); 6] {
        [
            ("x", self.x),
            ("y", self.y),
            ("z", self.z),
            ("roll", self.roll),
            ("pitch", self.pitch),
            ("yaw", self.yaw),
        ]
    }

    /// The frames the mapped twist is in.
    pub fn frames(&self) -> convey_protocol::wire::TwistFrames {
        convey_protocol::wire::TwistFrames {
            linear: self.linear_frame.into(),
            angular: self.angular_frame.into(),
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
        if !(m.max_angular_speed.is_finite() && m.max_angular_speed > 0.0) {
            anyhow::bail!(
                "mapping.max_angular_speed must be > 0, got {}",
                m.max_angular_speed
            );
        }
        for (name, a) in m.axes() {
            if a.axis >= DEVICE_AXES {
                anyhow::bail!(
                    "mapping.{name}.axis must be a device axis 0–{}, got {}",
                    DEVICE_AXES - 1,
                    a.axis
                );
            }
        }
        let speed = &self.speed;
        if !(SPEED_SCALE_MIN..=1.0).contains(&speed.start) {
            anyhow::bail!("speed.start must be in [0.1, 1], got {}", speed.start);
        }
        if !(0.05..=0.5).contains(&speed.step) {
            anyhow::bail!("speed.step must be in [0.05, 0.5], got {}", speed.step);
        }
        let g = &self.gamepad;
        let buttons = [
            &g.deadman_button,
            &g.faster_button,
            &g.slower_button,
            &g.gripper_button,
            &g.ready_button,
        ];
        for (i, name) in buttons.iter().enumerate() {
            crate::input::pad::PadButton::parse(name)?;
            if buttons[..i].contains(name) {
                anyhow::bail!(
                    "gamepad: {name:?} is given two jobs (deadman, faster, slower, gripper, ready)"
                );
            }
        }
        let r = &self.ros2;
        let joy = [
            ("deadman", r.joy_deadman_button),
            ("gripper", r.joy_gripper_button),
            ("ready", r.joy_ready_button),
        ];
        for (i, (job, button)) in joy.iter().enumerate() {
            if let Some((other, _)) = joy[..i].iter().find(|(_, b)| b == button) {
                anyhow::bail!("ros2: joy button {button} is both the {other} and the {job}");
            }
        }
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
            && s.tolerance > 0.0
            && s.give_up_after_s > 0.0)
        {
            anyhow::bail!(
                "simulated: speed, tolerance and give_up_after_s must be > 0 and noise >= 0"
            );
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
        bad.mapping.x.axis = 6;
        assert!(bad.validate().is_err());
        let mut bad = OperatorConfig::default();
        bad.mapping.max_angular_speed = f64::NAN;
        assert!(bad.validate().is_err());
        let mut bad = OperatorConfig::default();
        bad.speed.start = 0.05;
        assert!(bad.validate().is_err());
        let mut bad = OperatorConfig::default();
        bad.gamepad.faster_button = "RightTrigger".into();
        assert!(bad.validate().is_err());
        let mut bad = OperatorConfig::default();
        bad.gamepad.slower_button = "Triangle".into();
        assert!(bad.validate().is_err());
        let mut bad = OperatorConfig::default();
        bad.gamepad.gripper_button = "RightTrigger".into();
        assert!(bad.validate().is_err());
        let mut bad = OperatorConfig::default();
        bad.gamepad.ready_button = "South".into();
        assert!(bad.validate().is_err());
        let mut bad = OperatorConfig::default();
        bad.ros2.joy_ready_button = bad.ros2.joy_deadman_button;
        let error = bad.validate().unwrap_err().to_string();
        assert!(error.contains("both the deadman and the ready"), "{error}");
        assert!(toml::from_str::<OperatorConfig>("[gripper]\nmode = \"pulse\"").is_err());
        assert!(toml::from_str::<OperatorConfig>("[mapping]\nangular_frame = \"flange\"").is_err());
    }
}
