//! `convey_msgs`: the two records no standard message carries — the operator's command
//! with its deadman, and what one planner tick consumed (so a bag can be replayed
//! through the tick exactly). Their hashes are what ROS 2 computes for these
//! definitions (checked with `rosbags`); a ROS 2 machine needs a `convey_msgs`
//! package with these two files to `ros2 bag play` them (the standard topics of a
//! bag need nothing).

use super::Message;
use super::time::Time;
use crate::Ros2Error;
use crate::cdr::{Reader, Writer};

/// `convey_msgs/msg/OperatorCommand`: what the station sends.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OperatorCommand {
    /// When it was sent.
    pub stamp: Time,
    /// The station's session.
    pub session: u32,
    /// Its sequence number.
    pub seq: u64,
    /// End-effector linear velocity (m/s), in the tool frame if `linear_in_tool`,
    /// else in the base frame.
    pub linear: [f64; 3],
    /// End-effector angular velocity (rad/s), in the tool frame if
    /// `angular_in_tool`, else in the base frame.
    pub angular: [f64; 3],
    /// The linear velocity is in the tool frame.
    pub linear_in_tool: bool,
    /// The angular velocity is in the tool frame.
    pub angular_in_tool: bool,
    /// The operator's speed scale (0.1–1).
    pub speed_scale: f64,
    /// Whether the deadman is held.
    pub deadman: bool,
    /// The latest gripper request's number (0: none yet) …
    pub gripper_request: u16,
    /// … and whether it asks to close (else open).
    pub gripper_close: bool,
}

impl Message for OperatorCommand {
    const NAME: &'static str = "convey_msgs/msg/OperatorCommand";
    const HASH: &'static str =
        "RIHS01_8d8527293a133586f208e123f24ffd98cbb8c8d51e78569eb3d1849e6fd8b4a6";
    const DEFINITION: &'static str = concat!(
        "builtin_interfaces/Time stamp\nuint32 session\nuint64 seq\nfloat64[3] linear\nfloat64[3] angular\nbool linear_in_tool\nbool angular_in_tool\nfloat64 speed_scale\nbool deadman\nuint16 gripper_request\nbool gripper_close\n",
        super::dependency!("builtin_interfaces/Time", crate::time_fields!())
    );

    fn write(&self, w: &mut Writer<'_>) {
        self.stamp.write(w);
        w.u32(self.session);
        w.u64(self.seq);
        for v in self.linear.iter().chain(&self.angular) {
            w.f64(*v);
        }
        w.bool(self.linear_in_tool);
        w.bool(self.angular_in_tool);
        w.f64(self.speed_scale);
        w.bool(self.deadman);
        w.u16(self.gripper_request);
        w.bool(self.gripper_close);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(OperatorCommand {
            stamp: Time::read(r)?,
            session: r.u32("session")?,
            seq: r.u64("seq")?,
            linear: r.f64_array("linear")?,
            angular: r.f64_array("angular")?,
            linear_in_tool: r.bool("linear_in_tool")?,
            angular_in_tool: r.bool("angular_in_tool")?,
            speed_scale: r.f64("speed_scale")?,
            deadman: r.bool("deadman")?,
            gripper_request: r.u16("gripper_request")?,
            gripper_close: r.bool("gripper_close")?,
        })
    }
}

/// `convey_msgs/msg/TickInput`: one planner tick's inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickInput {
    /// When the tick ran.
    pub stamp: Time,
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

impl Message for TickInput {
    const NAME: &'static str = "convey_msgs/msg/TickInput";
    const HASH: &'static str =
        "RIHS01_fdf2d3d698f83418e52fdb31294c63a767e28089719aa9a95135f0b5dcc2c00c";
    const DEFINITION: &'static str = concat!(
        "builtin_interfaces/Time stamp\nfloat64 dt\nfloat64[3] position\nfloat64[3] human_action\nfloat64 speed_scale\nbool deadman\nuint8 gripper\n",
        super::dependency!("builtin_interfaces/Time", crate::time_fields!())
    );

    fn write(&self, w: &mut Writer<'_>) {
        self.stamp.write(w);
        w.f64(self.dt);
        for v in self.position.iter().chain(&self.human_action) {
            w.f64(*v);
        }
        w.f64(self.speed_scale);
        w.bool(self.deadman);
        w.u8(self.gripper);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(TickInput {
            stamp: Time::read(r)?,
            dt: r.f64("dt")?,
            position: r.f64_array("position")?,
            human_action: r.f64_array("human_action")?,
            speed_scale: r.f64("speed_scale")?,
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
