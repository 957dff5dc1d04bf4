//! Every entity path of the dashboards, in one place. Task names are escaped so a
//! `/` in a name cannot split a path.
//!
//! - `belief/<task>`: belief per task (one series each, one colour per task)
//! - `planner/{confidence,epsilon,human_share}`: scalars; `planner/theta_star`,
//!   `planner/convention`: text on change; `log`: swaps and warnings
//! - `world/table`, `world/goals`: the scene; `world/trajectory`: the end effector
//! - `world/arrows/{human,robot,blended}`: a_H, a_R and the blended command at the
//!   end effector
//! - `world/arm/<link>`: each link's pose; `world/arm/<link>/visual_<i>`: its geometry

pub const BELIEF: &str = "belief";
pub const CONFIDENCE: &str = "planner/confidence";
pub const EPSILON: &str = "planner/epsilon";
pub const HUMAN_SHARE: &str = "planner/human_share";
pub const THETA_STAR: &str = "planner/theta_star";
pub const CONVENTION: &str = "planner/convention";
pub const LOG: &str = "log";
pub const TABLE: &str = "world/table";
pub const GOALS: &str = "world/goals";
pub const TRAJECTORY: &str = "world/trajectory";
pub const ARROW_HUMAN: &str = "world/arrows/human";
pub const ARROW_ROBOT: &str = "world/arrows/robot";
pub const ARROW_BLENDED: &str = "world/arrows/blended";
pub const ARM: &str = "world/arm";

/// Timelines: the planner's tick count and the time since the recording started.
pub const TICK_TIMELINE: &str = "tick";
pub const TIME_TIMELINE: &str = "robot_time";

pub fn belief(task: &str) -> String {
    format!("{BELIEF}/{}", escape(task))
}

pub fn arm_link(link: &str) -> String {
    format!("{ARM}/{}", escape(link))
}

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
