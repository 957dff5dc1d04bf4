//! `--record PATH.mcap`: the planner's run as an MCAP bag — everything `replay` needs
//! to run the tick again exactly, and what a ROS user plots:
//!
//! | topic | type | when |
//! |---|---|---|
//! | `/convey/config` | `std_msgs/String` (JSON) | at start and after each change: the whole configuration |
//! | `/convey/config_change` | `std_msgs/String` (JSON) | each applied change request, as sent |
//! | `/convey/reset` | `std_msgs/String` | `interaction` (belief reset) or `operator` (a new station: the operator measures reset) |
//! | `/convey/tick_input` | `convey_msgs/TickInput` | before each tick: position, a_H, deadman, dt |
//! | `/convey/command` | `geometry_msgs/TwistStamped` | after each tick: what the executor was sent |
//! | `/convey/belief` | `sensor_msgs/JointState` | after each tick: name = tasks, position = b(θ) |
//! | `/convey/planner_status` | `std_msgs/String` (JSON) | at the status rate |
//!
//! Records are written in the order the planner's state changed (under its lock), so
//! the bag's order is the tick's order.

use crate::ros2_out::Decided;
use anyhow::{Context, Result};
use convey_bag::{BagRecorder, Channel};
use convey_ros2::msg::{JointState, StringMessage, TickInput, TwistStamped};
use std::path::Path;

/// The topics, shared with `replay`.
pub const CONFIG: &str = "/convey/config";
pub const CONFIG_CHANGE: &str = "/convey/config_change";
pub const RESET: &str = "/convey/reset";
pub const TICK_INPUT: &str = "/convey/tick_input";
pub const COMMAND: &str = "/convey/command";
pub const BELIEF: &str = "/convey/belief";
pub const STATUS: &str = "/convey/planner_status";

/// A reset of the belief (a new interaction).
pub const RESET_INTERACTION: &str = "interaction";
/// A reset of the operator measures (a new station session).
pub const RESET_OPERATOR: &str = "operator";

pub struct PlannerBag {
    pub recorder: BagRecorder,
    config: Channel<StringMessage>,
    change: Channel<StringMessage>,
    reset: Channel<StringMessage>,
    tick: Channel<TickInput>,
    command: Channel<TwistStamped>,
    belief: Channel<JointState>,
    status: Channel<StringMessage>,
}

impl PlannerBag {
    pub fn create(path: &Path) -> Result<PlannerBag> {
        let recorder = BagRecorder::create(path).context("starting the MCAP bag")?;
        tracing::info!("recording the planner's run to {}", path.display());
        Ok(PlannerBag {
            config: recorder.channel(CONFIG),
            change: recorder.channel(CONFIG_CHANGE),
            reset: recorder.channel(RESET),
            tick: recorder.channel(TICK_INPUT),
            command: recorder.channel(COMMAND),
            belief: recorder.channel(BELIEF),
            status: recorder.channel(STATUS),
            recorder,
        })
    }

    fn text(channel: &Channel<StringMessage>, data: &str, now_ns: u64) {
        channel.write(
            &StringMessage {
                data: data.to_string(),
            },
            now_ns,
            now_ns,
        );
    }

    pub fn config(&self, json: &str, now_ns: u64) {
        Self::text(&self.config, json, now_ns);
    }

    pub fn change(&self, request: &str, now_ns: u64) {
        Self::text(&self.change, request, now_ns);
    }

    pub fn reset(&self, what: &str, now_ns: u64) {
        Self::text(&self.reset, what, now_ns);
    }

    pub fn status(&self, json: &str, now_ns: u64) {
        Self::text(&self.status, json, now_ns);
    }

    pub fn tick_input(&self, input: &TickInput, now_ns: u64) {
        self.tick.write(input, now_ns, now_ns);
    }

    pub fn decided(&self, decided: &Decided, now_ns: u64) {
        self.command.write(&decided.command, now_ns, now_ns);
        self.belief.write(&decided.belief, now_ns, now_ns);
    }
}

/// The tick input's gripper byte for what the grasp phases read.
pub fn gripper_code(gripper: convey_assist::assistance::Gripper) -> u8 {
    use convey_assist::assistance::Gripper;
    match gripper {
        Gripper::Unknown => TickInput::GRIPPER_UNKNOWN,
        Gripper::Open => TickInput::GRIPPER_OPEN,
        Gripper::Closed => TickInput::GRIPPER_CLOSED,
    }
}

/// What the grasp phases read of a tick input's gripper byte (an unknown byte reads as
/// no report).
pub fn gripper_of_code(code: u8) -> convey_assist::assistance::Gripper {
    use convey_assist::assistance::Gripper;
    match code {
        TickInput::GRIPPER_OPEN => Gripper::Open,
        TickInput::GRIPPER_CLOSED => Gripper::Closed,
        _ => Gripper::Unknown,
    }
}
