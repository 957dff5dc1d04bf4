//! What nodes hand the recorder: their status, the robot's state, the goals of the
//! task set, and notable events for the text log.

use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::RobotState;

/// A goal of the current task set, drawn as a labelled point.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalMarker {
    pub name: String,
    pub position: [f64; 3],
}

#[derive(Clone, Debug)]
pub enum Event {
    Status(Box<PlannerStatus>),
    Robot(RobotState),
    Goals(Vec<GoalMarker>),
    /// A swap, warning or other notable event for the text log.
    Message {
        warning: bool,
        text: String,
    },
}
