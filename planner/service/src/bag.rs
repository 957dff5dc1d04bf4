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
use std::sync::atomic::{AtomicU64, Ordering};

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
    /// The last log time given to a record the replay reads (ns): those records get
    /// strictly increasing log times in the order they were made, so that a bag read in
    /// log-time order replays them in the order the planner acted on them. (A tick's
    /// own time is when its command arrived; under load a reset made after that
    /// arrival, but acted on before the tick, was stamped later and replayed after it.)
    last_log_ns: AtomicU64,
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
            last_log_ns: AtomicU64::new(0),
        })
    }

    /// `now_ns`, or just after the last ordered record if that was later.
    fn in_order(&self, now_ns: u64) -> u64 {
        let mut given = now_ns;
        let _ = self
            .last_log_ns
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |last| {
                given = now_ns.max(last + 1);
                Some(given)
            });
        given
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
        Self::text(&self.config, json, self.in_order(now_ns));
    }

    pub fn change(&self, request: &str, now_ns: u64) {
        Self::text(&self.change, request, self.in_order(now_ns));
    }

    pub fn reset(&self, what: &str, now_ns: u64) {
        Self::text(&self.reset, what, self.in_order(now_ns));
    }

    pub fn status(&self, json: &str, now_ns: u64) {
        Self::text(&self.status, json, now_ns);
    }

    pub fn tick_input(&self, input: &TickInput, now_ns: u64) {
        let at = self.in_order(now_ns);
        self.tick.write(input, at, at);
    }

    pub fn decided(&self, decided: &Decided, now_ns: u64) {
        let at = self.in_order(now_ns);
        self.command.write(&decided.command, at, at);
        self.belief.write(&decided.belief, at, at);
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests fail loudly
    use super::*;

    #[test]
    fn records_the_replay_reads_keep_the_order_they_were_made_in() {
        let path = std::env::temp_dir().join(format!("convey-order-{}.mcap", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let bag = PlannerBag::create(&path).unwrap();
        // A tick stamped when its command arrived (100), a reset acted on before the
        // next tick but stamped later (300), and that next tick, whose command had
        // arrived at 200 — before the reset was made.
        bag.tick_input(&TickInput::default(), 100);
        bag.reset(RESET_INTERACTION, 300);
        bag.tick_input(&TickInput::default(), 200);
        bag.recorder.finish().unwrap();
        let contents = convey_bag::read(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        let topics: Vec<&str> = contents.messages.iter().map(|m| m.topic.as_str()).collect();
        assert_eq!(topics, [TICK_INPUT, RESET, TICK_INPUT]);
        let times: Vec<u64> = contents.messages.iter().map(|m| m.log_time).collect();
        assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
    }
}
