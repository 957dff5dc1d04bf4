//! The executor's configuration (TOML; `convey-robot run --show-default-config`).

use crate::arm_control::{ArmController, Clearances};
use crate::cartesian_limits::CartesianLimits;
use anyhow::Context;
use convey_arm::{ArmModel, Chain, JointLimits, Joints, VelocityIk};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The default configuration with each key's meaning and unit (`--show-default-config`).
pub const ANNOTATED_DEFAULT: &str = include_str!("../../../deploy/config/robot.toml");

/// The executor's configuration (`--config`, `--show-default-config`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Which arm: "ur10" (CB3) or "ur10e".
    pub arm: ArmModel,
    /// A URDF to read the chain from instead of the built-in one for `arm`; its tip
    /// link must be `tool0`.
    pub urdf: Option<PathBuf>,
    /// Control loop rate (Hz).
    pub rate_hz: f64,
    /// SCHED_FIFO priority (1–99) for the control thread; needs CAP_SYS_NICE or an
    /// rtprio limit (systemd `LimitRTPRIO=`). Unset: normal scheduling.
    pub control_thread_priority: Option<i32>,
    /// Robot state publish rate (Hz, 100–500).
    pub state_rate_hz: f64,
    /// A command older than this, or no command for this long, stops the arm (ms).
    pub watchdog_timeout_ms: f64,
    /// Cartesian speed limit of the end effector (m/s).
    pub max_speed: f64,
    /// Acceleration limit while following commands (m/s²).
    pub max_acceleration: f64,
    /// Deceleration used to bring the arm to rest when the watchdog trips or on
    /// shutdown (m/s²).
    pub stop_deceleration: f64,
    /// Angular speed limit of the tool (rad/s).
    pub max_angular_speed: f64,
    /// Angular acceleration limit while following commands (rad/s²).
    pub max_angular_acceleration: f64,
    /// Angular deceleration when coming to rest (rad/s²).
    pub angular_stop_deceleration: f64,
    /// Jerk limit of the end effector while following commands (m/s³): the
    /// acceleration eases in and out over max_acceleration / max_jerk.
    pub max_jerk: f64,
    /// Angular jerk limit of the tool while following commands (rad/s³).
    pub max_angular_jerk: f64,
    /// The end effector is kept inside this box (robot base frame, m): its lower
    /// corner …
    pub workspace_min: [f64; 3],
    /// … and its upper corner.
    pub workspace_max: [f64; 3],
    /// Home position of the flange (m, base frame), tool pointing down. The home
    /// joints are solved from it by IK, starting from `home_seed`.
    pub start: [f64; 3],
    /// Joint configuration that selects the IK branch of the home pose (rad).
    pub home_seed: Joints,
    /// Where the simulated arm (`--backend sim`) starts, if not at home (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sim_start_joints: Option<Joints>,
    /// The links (capsules along the arm) are kept above this plane (m).
    pub table_z: f64,
    /// Two links of the arm are kept this far apart (m): motion that closes the gap
    /// slows, then stops at it; motion that opens it is free.
    pub link_clearance: f64,
    /// The links are kept this far from the workspace's objects (m).
    pub object_clearance: f64,
    /// Fixed objects in the workspace, as capsules (`[[obstacles]]`: name, from, to,
    /// radius, graspable).
    pub obstacles: Vec<convey_arm::collision::Obstacle>,
    /// A tool on the flange (a gripper), as a capsule along the flange's axis
    /// (`[tool] length, radius`); none by default.
    pub tool: Option<convey_arm::collision::Tool>,
    /// Joint position limits are pulled in by this margin (rad).
    pub joint_limit_margin: f64,
    /// Joint acceleration limit while following commands (rad/s²).
    pub joint_max_acceleration: f64,
    /// Joint deceleration when stopping (rad/s²).
    pub joint_stop_deceleration: f64,
    /// Joint jerk limit, always, stops included (rad/s³).
    pub joint_max_jerk: f64,
    /// Joint speed cap while homing (rad/s).
    pub homing_speed: f64,
    /// Below this manipulability |det J| (m³) the arm slows down.
    pub singularity_slow_below: f64,
    /// At this manipulability motion toward the singularity stops.
    pub singularity_stop_below: f64,
    /// The real or simulated UR controller (`--backend rtde`).
    pub rtde: RtdeConfig,
    /// The gripper, if the arm has one.
    pub gripper: GripperConfig,
}

/// How the gripper is driven.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperDriver {
    /// No gripper: requests are refused and counted.
    #[default]
    None,
    /// A gripper wired to one of the UR tool flange's digital outputs.
    ToolDigitalOutput,
}

/// The gripper (`[gripper]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// How it is driven.
    pub driver: GripperDriver,
    /// The tool digital output (0 or 1).
    pub pin: u8,
    /// The output level that closes the gripper (true: high closes).
    pub close_level: bool,
    /// The output gives no feedback: the gripper counts as closed (or open) this long
    /// after its output changed (s).
    pub actuation_s: f64,
    /// A request is carried out only while the flange is slower than this (m/s) …
    pub still_speed: f64,
    /// … and turns slower than this (rad/s), and the command asks for no motion.
    pub still_angular_speed: f64,
}

impl Default for GripperConfig {
    fn default() -> Self {
        GripperConfig {
            driver: GripperDriver::None,
            pin: 0,
            close_level: true,
            actuation_s: 0.5,
            still_speed: 0.005,
            still_angular_speed: 0.02,
        }
    }
}

/// The tool output a gripper is wired to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ToolOutput {
    /// The tool digital output (0 or 1): bit 16 + pin of `actual_digital_output_bits`.
    pub pin: u8,
    /// The level that closes the gripper.
    pub close_level: bool,
}

impl GripperConfig {
    /// The tool output it drives, if any.
    pub fn tool_output(&self) -> Option<ToolOutput> {
        match self.driver {
            GripperDriver::None => None,
            GripperDriver::ToolDigitalOutput => Some(ToolOutput {
                pin: self.pin,
                close_level: self.close_level,
            }),
        }
    }

    /// How the status names the driver.
    pub fn describe(&self) -> String {
        match self.driver {
            GripperDriver::None => "none".into(),
            GripperDriver::ToolDigitalOutput => format!("tool digital output {}", self.pin),
        }
    }
}

/// How to reach the UR controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtdeConfig {
    /// Controller address.
    pub host: String,
    /// RTDE port.
    pub rtde_port: u16,
    /// Where the control program is sent (secondary interface).
    pub script_port: u16,
    /// Dashboard server port.
    pub dashboard_port: u16,
    /// The control program stops the arm (stopj) and halts when no fresh command
    /// arrives for this long (ms).
    pub program_timeout_ms: f64,
    /// Acceleration the program passes to speedj (rad/s²).
    pub speedj_acceleration: f64,
    /// How long to wait for the controller when connecting (ms).
    pub connect_timeout_ms: f64,
}

impl Default for RtdeConfig {
    fn default() -> Self {
        RtdeConfig {
            host: "127.0.0.1".into(),
            rtde_port: 30004,
            script_port: 30002,
            dashboard_port: 29999,
            program_timeout_ms: 100.0,
            speedj_acceleration: 15.0,
            connect_timeout_ms: 3000.0,
        }
    }
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            arm: ArmModel::Ur10,
            urdf: None,
            rate_hz: 500.0,
            control_thread_priority: None,
            state_rate_hz: 250.0,
            watchdog_timeout_ms: 100.0,
            max_speed: 0.5,
            max_acceleration: 2.0,
            stop_deceleration: 25.0,
            max_angular_speed: 0.8,
            max_angular_acceleration: 3.0,
            angular_stop_deceleration: 20.0,
            max_jerk: 20.0,
            max_angular_jerk: 30.0,
            workspace_min: [-1.2, -1.2, -0.05],
            workspace_max: [1.2, 1.2, 1.2],
            start: convey_arm::DEFAULT_HOME_POSITION,
            home_seed: convey_arm::DEFAULT_HOME_SEED,
            sim_start_joints: None,
            table_z: 0.02,
            link_clearance: 0.02,
            object_clearance: 0.02,
            obstacles: Vec::new(),
            tool: None,
            joint_limit_margin: 0.05,
            joint_max_acceleration: 8.0,
            joint_stop_deceleration: 20.0,
            joint_max_jerk: 1000.0,
            homing_speed: 1.0,
            singularity_slow_below: 0.02,
            singularity_stop_below: 0.004,
            rtde: RtdeConfig::default(),
            gripper: GripperConfig::default(),
        }
    }
}

impl RobotConfig {
    /// Checks every number and that the start is inside the workspace.
    pub fn validate(&self) -> anyhow::Result<()> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(anyhow::anyhow!(
                    "{name} must be a finite number > 0, got {v}"
                ))
            }
        };
        positive("rate_hz", self.rate_hz)?;
        positive("watchdog_timeout_ms", self.watchdog_timeout_ms)?;
        positive("max_speed", self.max_speed)?;
        positive("max_acceleration", self.max_acceleration)?;
        positive("stop_deceleration", self.stop_deceleration)?;
        positive("max_angular_speed", self.max_angular_speed)?;
        positive("max_angular_acceleration", self.max_angular_acceleration)?;
        positive("angular_stop_deceleration", self.angular_stop_deceleration)?;
        positive("joint_max_acceleration", self.joint_max_acceleration)?;
        positive("joint_stop_deceleration", self.joint_stop_deceleration)?;
        positive("max_jerk", self.max_jerk)?;
        positive("max_angular_jerk", self.max_angular_jerk)?;
        positive("joint_max_jerk", self.joint_max_jerk)?;
        positive("link_clearance", self.link_clearance)?;
        positive("object_clearance", self.object_clearance)?;
        for obstacle in &self.obstacles {
            obstacle
                .check()
                .map_err(|e| anyhow::anyhow!("obstacles: {e}"))?;
        }
        if let Some(tool) = &self.tool {
            if !(tool.length.is_finite() && (0.0..=0.5).contains(&tool.length)) {
                anyhow::bail!("tool.length must be in [0, 0.5] m, got {}", tool.length);
            }
            positive("tool.radius", tool.radius)?;
        }
        positive("homing_speed", self.homing_speed)?;
        positive("singularity_stop_below", self.singularity_stop_below)?;
        positive("rtde.program_timeout_ms", self.rtde.program_timeout_ms)?;
        positive("rtde.speedj_acceleration", self.rtde.speedj_acceleration)?;
        positive("rtde.connect_timeout_ms", self.rtde.connect_timeout_ms)?;
        positive("gripper.actuation_s", self.gripper.actuation_s)?;
        positive("gripper.still_speed", self.gripper.still_speed)?;
        positive(
            "gripper.still_angular_speed",
            self.gripper.still_angular_speed,
        )?;
        if self.gripper.pin > 1 {
            anyhow::bail!(
                "gripper.pin must be 0 or 1 (a UR tool flange has two digital outputs), got {}",
                self.gripper.pin
            );
        }
        if self
            .singularity_slow_below
            .partial_cmp(&self.singularity_stop_below)
            != Some(std::cmp::Ordering::Greater)
        {
            anyhow::bail!("singularity_slow_below must be above singularity_stop_below");
        }
        if !(self.joint_limit_margin.is_finite() && (0.0..0.5).contains(&self.joint_limit_margin)) {
            anyhow::bail!(
                "joint_limit_margin must be in [0, 0.5) rad, got {}",
                self.joint_limit_margin
            );
        }
        if !self
            .home_seed
            .iter()
            .chain(&[self.table_z])
            .all(|v| v.is_finite())
        {
            anyhow::bail!("home_seed and table_z must be finite");
        }
        if let Some(q) = &self.sim_start_joints {
            let chain = self.chain()?;
            for (i, (v, joint)) in q.iter().zip(&chain.joints).enumerate() {
                if !(v.is_finite() && (joint.lower..=joint.upper).contains(v)) {
                    anyhow::bail!(
                        "sim_start_joints[{i}] = {v} is outside the joint's limits [{}, {}]",
                        joint.lower,
                        joint.upper
                    );
                }
            }
        }
        if !(100.0..=500.0).contains(&self.state_rate_hz) {
            anyhow::bail!(
                "state_rate_hz must be between 100 and 500, got {}",
                self.state_rate_hz
            );
        }
        if let Some(p) = self.control_thread_priority
            && !(1..=99).contains(&p)
        {
            anyhow::bail!("control_thread_priority must be between 1 and 99, got {p}");
        }
        if self.rate_hz > 2000.0 {
            anyhow::bail!("rate_hz must be at most 2000, got {}", self.rate_hz);
        }
        for i in 0..3 {
            let (lo, hi) = (self.workspace_min[i], self.workspace_max[i]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                anyhow::bail!("workspace_min[{i}] must be below workspace_max[{i}]");
            }
            if !(self.workspace_min[i]..=self.workspace_max[i]).contains(&self.start[i]) {
                anyhow::bail!("start[{i}] = {} is outside the workspace", self.start[i]);
            }
        }
        Ok(())
    }
}

impl RobotConfig {
    /// The kinematic chain: the configured URDF file, or the built-in one for `arm`.
    pub fn chain(&self) -> anyhow::Result<Chain> {
        match &self.urdf {
            None => Ok(self.arm.chain()?),
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading the URDF {}", path.display()))?;
                Chain::from_urdf(&text, "tool0").with_context(|| format!("in {}", path.display()))
            }
        }
    }

    /// The home joints: the IK solution of `start` with the tool pointing down.
    pub fn home_joints(&self, chain: &Chain) -> anyhow::Result<Joints> {
        convey_arm::home_joints(chain, &self.home_seed, self.start)
            .context("the configured start pose cannot be reached")
    }

    /// The control tick this configuration describes.
    pub fn controller(&self, chain: Chain, home: Joints) -> ArmController {
        let joint_limits = JointLimits::from_chain(
            &chain,
            self.joint_limit_margin,
            self.joint_max_acceleration,
            self.joint_stop_deceleration,
            self.joint_max_jerk,
        );
        let ik = VelocityIk {
            orientation_gain: 4.0,
            max_correction_speed: 0.5,
            max_angular_speed: self.max_angular_speed,
            damping: 0.05,
            slow_below: self.singularity_slow_below,
            stop_below: self.singularity_stop_below,
        };
        let cartesian = CartesianLimits {
            max_speed: self.max_speed,
            max_acceleration: self.max_acceleration,
            stop_deceleration: self.stop_deceleration,
            workspace_min: self.workspace_min,
            workspace_max: self.workspace_max,
            max_angular_speed: self.max_angular_speed,
            max_angular_acceleration: self.max_angular_acceleration,
            angular_stop_deceleration: self.angular_stop_deceleration,
            max_jerk: self.max_jerk,
            max_angular_jerk: self.max_angular_jerk,
        };
        ArmController::new(
            chain,
            ik,
            joint_limits,
            cartesian,
            Clearances {
                table_z: self.table_z,
                between_links: self.link_clearance,
                to_objects: self.object_clearance,
            },
            home,
            self.homing_speed,
        )
        .with_obstacles(self.obstacles.clone())
        .with_tool(self.tool)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_annotated_default_is_the_default() {
        convey_node::check_annotated_default::<RobotConfig>(ANNOTATED_DEFAULT).unwrap();
    }

    #[test]
    fn the_shipped_ur10e_config_is_valid() {
        let config: RobotConfig =
            toml::from_str(include_str!("../../../deploy/robot/ur10e-rtde.toml")).unwrap();
        config.validate().unwrap();
        assert_eq!(config.arm, ArmModel::Ur10e);
        let chain = config.chain().unwrap();
        config.home_joints(&chain).unwrap();
    }

    #[test]
    fn default_round_trips_through_toml_and_unknown_keys_are_rejected() {
        let text = toml::to_string_pretty(&RobotConfig::default()).unwrap();
        let back: RobotConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, RobotConfig::default());
        assert!(toml::from_str::<RobotConfig>("rate_hz = 500.0\nspeed_limit = 3.0").is_err());
        let bad = RobotConfig {
            state_rate_hz: 1000.0,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        let bad = RobotConfig {
            start: [5.0, 0.0, 0.0],
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        let obstacle =
            "[[obstacles]]\nname = \"can\"\nfrom = [0.7, 0.3, 0.0]\nto = [0.7, 0.3, 0.1]\n";
        let can: RobotConfig = toml::from_str(&format!("{obstacle}radius = 0.04")).unwrap();
        can.validate().unwrap();
        assert_eq!(can.obstacles[0].name, "can");
        let bad: RobotConfig = toml::from_str(&format!("{obstacle}radius = -1")).unwrap();
        assert!(bad.validate().unwrap_err().to_string().contains("can"));
        assert!(
            toml::from_str::<RobotConfig>(&format!("{obstacle}radius = 0.04\nheight = 1")).is_err()
        );
        let tool: RobotConfig = toml::from_str("[tool]\nlength = 0.15\nradius = 0.045").unwrap();
        tool.validate().unwrap();
        let bad: RobotConfig = toml::from_str("[tool]\nlength = 2.0\nradius = 0.045").unwrap();
        assert!(bad.validate().is_err());
        assert!(toml::from_str::<RobotConfig>("[tool]\nlength = 0.1").is_err());
        let mut bad = RobotConfig::default();
        bad.gripper.pin = 2;
        assert!(bad.validate().is_err());
        assert!(toml::from_str::<RobotConfig>("[gripper]\ndriver = \"robotiq\"").is_err());
        let wired: RobotConfig =
            toml::from_str("[gripper]\ndriver = \"tool_digital_output\"\npin = 1").unwrap();
        assert_eq!(
            wired.gripper.tool_output(),
            Some(ToolOutput {
                pin: 1,
                close_level: true
            })
        );
    }
}
