//! What nodes hand the recorder: their status, the robot's state, the goals of the
//! task set and the objects on the table, and notable events for the text log.

use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::RobotState;

/// A goal of the current task set, drawn as a labelled point.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalMarker {
    /// The task's name.
    pub name: String,
    /// Its goal (or handle) in the base frame (m).
    pub position: [f64; 3],
}

/// Something to record.
#[derive(Clone, Debug)]
pub enum Event {
    /// A planner status.
    Status(Box<PlannerStatus>),
    /// A robot state.
    Robot(RobotState),
    /// The goals of a (new) task set.
    Goals(Vec<GoalMarker>),
    /// The objects on the table, as capsules.
    Objects(Vec<convey_arm::collision::Obstacle>),
    /// A swap, warning or other notable event for the text log.
    Message {
        /// Logged as a warning.
        warning: bool,
        /// What to say.
        text: String,
    },
}
