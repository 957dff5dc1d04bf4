//! Input sources behind one trait: a gamepad, the keyboard, a script of timed inputs,
//! a ROS 2 teleop topic, and simulated operators (the plain one, and the study's
//! models).

pub mod gamepad;
pub mod keyboard;
pub mod model;
pub mod pad;
pub mod ros2;
pub mod script;
pub mod simulated;

use crate::config::DEVICE_AXES;
use convey_math::Vector;

/// What a source says this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reading {
    /// Raw device axes in [−1, 1] (translation group, then rotation group), mapped by
    /// the configured [`crate::config::Mapping`].
    Axes {
        axes: [f64; DEVICE_AXES],
        deadman: bool,
    },
    /// A linear velocity already in the robot base frame (m/s), no rotation:
    /// simulated operators.
    Velocity { velocity: Vector, deadman: bool },
    /// A twist in physical units (m/s, rad/s) in the mapping's frames: a ROS 2 Twist.
    Twist {
        linear: [f64; 3],
        angular: [f64; 3],
        deadman: bool,
    },
    /// The source is finished (end of script, simulated goal reached, `q` pressed).
    Done,
}

/// Something the operator asks of the system besides motion (keyboard keys).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request {
    /// Move the arm back to its home pose (`robot/home`).
    Home,
    /// Start a new interaction: the planner's belief back to the prior (`planner/reset`).
    NewInteraction,
    /// One step up the speed scale.
    Faster,
    /// One step down the speed scale.
    Slower,
    /// The gripper button or key.
    Gripper(crate::gripper::GripperInput),
    /// The ready button or key: answers a study session's step that waits for it.
    Ready,
}

/// What the station knows when it asks a source.
pub struct View {
    /// Seconds since the source started.
    pub elapsed: f64,
    pub robot_position: Option<Vector>,
}

pub trait InputSource {
    fn name(&self) -> &'static str;
    fn read(&mut self, view: &View) -> Reading;
    /// The planner's latest status, given before every `read` (simulated operators
    /// watch what the robot does).
    fn observe_planner(&mut self, _status: Option<&convey_protocol::status::PlannerStatus>) {}
    /// The study session's latest prompt, if a session runs, given before every `read`
    /// (a model operator reaches for what it asks).
    fn observe_prompt(&mut self, _prompt: Option<&convey_protocol::prompt::StudyPrompt>) {}
    /// Interactive sources own the terminal (raw mode) and want the panel.
    fn interactive(&self) -> bool {
        false
    }
    /// Key help for the panel.
    fn help(&self) -> Option<&'static str> {
        None
    }
    /// Messages the source dropped so far (bad or stale network input).
    fn dropped(&self) -> u64 {
        0
    }
    /// A request made since the last call.
    fn take_request(&mut self) -> Option<Request> {
        None
    }
    /// What the source did, once it has read [`Reading::Done`] (a simulated operator:
    /// the goal it reached, how close and how long it took); an error when it failed
    /// at it (the station then exits with it).
    fn summary(&self) -> Option<Result<String, String>> {
        None
    }
}
