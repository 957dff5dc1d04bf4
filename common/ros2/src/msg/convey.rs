//! `convey_msgs`: the two records no standard message carries — the operator's command
//! with its deadman (the wire's [`OperatorCommand`] itself, its CDR derived from its
//! one field list), and what one planner tick consumed (so a bag can be replayed
//! through the tick exactly). Their hashes are what ROS 2 computes for these
//! definitions (checked with `rosbags`); a ROS 2 machine needs a `convey_msgs`
//! package with these two files to `ros2 bag play` them (the standard topics of a
//! bag need nothing).

use crate::fields::message_from_fields;
use convey_protocol::fields::{FieldReader, FieldWriter, Fields};

/// `convey_msgs/msg/OperatorCommand`: what the station sends, as it sends it.
pub use convey_protocol::wire::OperatorCommand;

message_from_fields!(
    OperatorCommand,
    "convey_msgs/msg/OperatorCommand",
    "RIHS01_d868dc8fc6cacbf17a4632643bcb183e7655830482262ed0497886fb04e8d758"
);

/// `convey_msgs/msg/TickInput`: one planner tick's inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickInput {
    /// When the tick ran (ns since the Unix epoch).
    pub stamp_ns: u64,
    /// The step it integrated over (s).
    pub dt: f64,
    /// The end-effector position it started from (m).
    pub position: [f64; 3],
    /// The operator's input as the tick took it (zero with the deadman released).
    pub human_action: [f64; 3],
    /// The operator's speed scale: what the tick decided was sent scaled by it.
    pub speed_scale: f64,
    /// Whether the deadman was held.
    pub deadman: bool,
    /// What the gripper reported ([`TickInput::GRIPPER_UNKNOWN`], `_OPEN`, `_CLOSED`):
    /// the grasp phases read it.
    pub gripper: u8,
}

impl TickInput {
    /// No gripper, or no report.
    pub const GRIPPER_UNKNOWN: u8 = 0;
    /// Open, or not yet closed.
    pub const GRIPPER_OPEN: u8 = 1;
    /// Closed.
    pub const GRIPPER_CLOSED: u8 = 2;
}

impl Fields for TickInput {
    fn write_fields<W: FieldWriter>(&self, w: &mut W) {
        w.stamp("stamp", self.stamp_ns);
        w.f64("dt", self.dt);
        w.f64_array("position", &self.position);
        w.f64_array("human_action", &self.human_action);
        w.f64("speed_scale", self.speed_scale);
        w.bool("deadman", self.deadman);
        w.u8("gripper", self.gripper);
    }

    /// Numbers as recorded (a replay reproduces what the tick saw, NaN included).
    fn read_fields<R: FieldReader>(r: &mut R) -> Result<Self, R::Error> {
        let array = |r: &mut R, name: &'static str| -> Result<[f64; 3], R::Error> {
            Ok([r.raw_f64(name)?, r.raw_f64(name)?, r.raw_f64(name)?])
        };
        Ok(TickInput {
            stamp_ns: r.stamp("stamp")?,
            dt: r.raw_f64("dt")?,
            position: array(r, "position")?,
            human_action: array(r, "human_action")?,
            speed_scale: r.raw_f64("speed_scale")?,
            deadman: r.bool("deadman")?,
            // Bags of releases before the gripper was read have no such field.
            gripper: if r.at_end() {
                TickInput::GRIPPER_UNKNOWN
            } else {
                r.u8("gripper")?
            },
        })
    }
}

message_from_fields!(
    TickInput,
    "convey_msgs/msg/TickInput",
    "RIHS01_fdf2d3d698f83418e52fdb31294c63a767e28089719aa9a95135f0b5dcc2c00c"
);
