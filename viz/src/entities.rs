//! Every entity path of the dashboards, in one place. Task names are escaped so a
//! `/` in a name cannot split a path.
//!
//! - `belief/<task>`: belief per task (one series each, one colour per task)
//! - `planner/{confidence,epsilon,human_share}`: scalars; `planner/theta_star`,
//!   `planner/convention`: text on change; `log`: swaps and warnings
//! - `world/table`, `world/goals`, `world/objects/<name>`: the scene;
//!   `world/trajectory`: the end effector
//! - `world/arrows/{human,robot,blended}`: a_H, a_R and the blended command at the
//!   end effector
//! - `world/arm/<link>`: each link's pose; `world/arm/<link>/visual_<i>`: its geometry
//! - `world/gripper`: the gripper at the flange, labelled and coloured by its state

/// Parent of the belief series.
pub const BELIEF: &str = "belief";
/// b(θ*).
pub const CONFIDENCE: &str = "planner/confidence";
/// ε in force.
pub const EPSILON: &str = "planner/epsilon";
/// Adaptive ε's scale of the schedule (1 when off).
pub const EPSILON_SCALE: &str = "planner/adaptation/epsilon_scale";
/// The operator's smoothed informativeness (0 direct, 1 as the robot shows).
pub const INFORMATIVENESS: &str = "planner/adaptation/informativeness";
/// The operator's smoothed push against the guidance.
pub const FIGHTING: &str = "planner/adaptation/fighting";
/// The human's share of the blend.
pub const HUMAN_SHARE: &str = "planner/human_share";
/// θ*, on change.
pub const THETA_STAR: &str = "planner/theta_star";
/// The convention, on change.
pub const CONVENTION: &str = "planner/convention";
/// Swaps, changes, refusals, hints, warnings.
pub const LOG: &str = "log";
/// The table top.
pub const TABLE: &str = "world/table";
/// The goals as labelled points.
pub const GOALS: &str = "world/goals";
/// Parent of the objects on the table (capsules).
pub const OBJECTS: &str = "world/objects";
/// The end effector's path.
pub const TRAJECTORY: &str = "world/trajectory";
/// a_H at the end effector.
pub const ARROW_HUMAN: &str = "world/arrows/human";
/// a_R at the end effector.
pub const ARROW_ROBOT: &str = "world/arrows/robot";
/// The blended command at the end effector.
pub const ARROW_BLENDED: &str = "world/arrows/blended";
/// Parent of the arm links.
pub const ARM: &str = "world/arm";
/// The gripper at the flange (absent without one).
pub const GRIPPER: &str = "world/gripper";

/// Timeline: the planner's tick count.
pub const TICK_TIMELINE: &str = "tick";
/// Timeline: time since the recording started (from the senders' stamps).
pub const TIME_TIMELINE: &str = "robot_time";

/// One task's belief series.
pub fn belief(task: &str) -> String {
    format!("{BELIEF}/{}", escape(task))
}

/// One arm link's pose.
pub fn arm_link(link: &str) -> String {
    format!("{ARM}/{}", escape(link))
}

/// One of a link's URDF visual shapes.
pub fn arm_visual(link: &str, index: usize) -> String {
    format!("{}/visual_{index}", arm_link(link))
}

/// Keeps names to `[A-Za-z0-9_-.]`, replacing anything else with `_`.
pub fn escape(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn names_cannot_split_paths() {
        assert_eq!(super::belief("soup can/2"), "belief/soup_can_2");
        assert_eq!(
            super::arm_visual("wrist_1_link", 0),
            "world/arm/wrist_1_link/visual_0"
        );
    }
}
