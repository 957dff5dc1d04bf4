//! Each status as one line a person reads at a terminal (`convey-planner status`,
//! `convey-robot status`): the robot, what the node is doing, what is wrong. The JSON
//! (`--json`) has everything; the line has what one looks for first.

use crate::status::{PlannerStatus, RobotStatus};
use std::fmt::Write as _;

/// `[x, y, z]` in m/s with two decimals.
fn vector(v: &[f64; 3]) -> String {
    format!("[{:+.2}, {:+.2}, {:+.2}]", v[0], v[1], v[2])
}

impl PlannerStatus {
    /// One line: the belief, θ* and how sure, the convention and ε, what was sent, the
    /// station followed, and any conflict or refusal.
    pub fn line(&self) -> String {
        let mut out = format!("{} planner {}", self.robot_id, self.stream_id);
        let mut belief: Vec<(&String, &f64)> = self.belief.iter().collect();
        belief.sort_by(|a, b| b.1.total_cmp(a.1));
        let belief: Vec<String> = belief
            .iter()
            .map(|(task, p)| format!("{task} {p:.2}"))
            .collect();
        let _ = write!(
            out,
            " | {} | θ* {} (certainty {:.2}{}) | belief {}",
            self.condition,
            if self.theta_star.is_empty() {
                "-"
            } else {
                &self.theta_star
            },
            self.certainty,
            if self.arrived { ", arrived" } else { "" },
            if belief.is_empty() {
                "-".to_string()
            } else {
                belief.join(", ")
            },
        );
        if let Some(convention) = &self.convention {
            let _ = write!(out, " | {}", convention.name());
        }
        let _ = write!(
            out,
            " ε {:.3} share {:.2} | sent {} m/s",
            self.epsilon,
            self.human_share,
            vector(&self.blended)
        );
        match (&self.following_operator, self.speed_scale) {
            (Some(station), Some(scale)) => {
                let _ = write!(out, " at speed {:.0} % | station {station}", scale * 100.0);
            }
            (Some(station), None) => {
                let _ = write!(out, " | station {station}");
            }
            (None, _) => out.push_str(" | no station commanding"),
        }
        if let Some(task) = &self.carrying {
            let _ = write!(out, " | carrying {task}");
        }
        let _ = write!(out, " | {} ticks", self.counters.ticks);
        if self.counters.failed_ticks > 0 {
            let _ = write!(out, " ({} failed)", self.counters.failed_ticks);
        }
        if self.robot_motion_refused {
            out.push_str(" | the arm refuses motion");
        }
        if !self.peers.robot {
            out.push_str(" | no executor");
        }
        if let Some(conflict) = &self.conflict {
            let _ = write!(out, " | CONFLICT: {conflict}");
        }
        out
    }
}

impl RobotStatus {
    /// One line: the backend, whether and why the arm does not move, the gripper, the
    /// planner followed, the loop's health, and any refused command.
    pub fn line(&self) -> String {
        let mut out = format!("{} robot ({})", self.robot_id, self.backend);
        match (&self.held, &self.motion_refused, &self.not_following) {
            (Some(why), _, _) => {
                let _ = write!(out, " | held at rest: {why}");
            }
            (None, Some(why), _) => {
                let _ = write!(out, " | refuses motion: {why}");
            }
            (None, None, Some(why)) => {
                let _ = write!(out, " | not following: {why}");
            }
            (None, None, None) => out.push_str(" | ready"),
        }
        match &self.following_planner {
            Some(planner) => {
                let _ = write!(out, " | follows planner {planner}");
            }
            None => out.push_str(" | no planner commanding"),
        }
        let _ = write!(out, " | gripper {}", self.gripper.state);
        if let Some(why) = &self.gripper.last_refusal {
            let _ = write!(out, " (last refused: {why})");
        }
        if let Some(slider) = self.speed_slider {
            let _ = write!(out, " | speed slider {:.0} %", slider * 100.0);
        }
        let _ = write!(
            out,
            " | {} ticks, {} late",
            self.control_ticks, self.deadline_misses
        );
        let c = &self.counters;
        let _ = write!(out, " | commands {} taken", c.accepted);
        let dropped = c.bad_payloads + c.wrong_version + c.dropped_stale + c.dropped_out_of_order;
        if dropped > 0 {
            let _ = write!(out, ", {dropped} dropped");
        }
        if c.refused_foreign > 0 {
            let _ = write!(out, ", {} from another planner refused", c.refused_foreign);
        }
        if self.backend_errors > 0 {
            let _ = write!(
                out,
                " | {} commands did not reach the controller",
                self.backend_errors
            );
        }
        if let Some(conflict) = self.peers.conflict(&self.robot_id) {
            let _ = write!(out, " | CONFLICT: {conflict}");
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_say_what_is_going_on() {
        let planner = PlannerStatus {
            robot_id: "ur10".into(),
            stream_id: "0000abcd".into(),
            condition: "ours".into(),
            belief: [
                ("soup_can".to_string(), 0.75),
                ("notepad".to_string(), 0.25),
            ]
            .into(),
            theta_star: "soup_can".into(),
            certainty: 0.5,
            speed_scale: Some(0.5),
            following_operator: Some("5eed0001".into()),
            conflict: Some("two planners".into()),
            ..Default::default()
        };
        let line = planner.line();
        for part in [
            "ur10 planner 0000abcd",
            "θ* soup_can (certainty 0.50)",
            "belief soup_can 0.75, notepad 0.25",
            "at speed 50 % | station 5eed0001",
            "no executor",
            "CONFLICT: two planners",
        ] {
            assert!(line.contains(part), "{part:?} not in {line:?}");
        }
        let gone = PlannerStatus {
            following_operator: None,
            ..planner
        };
        assert!(
            gone.line().contains("no station commanding"),
            "{}",
            gone.line()
        );
        let robot = RobotStatus {
            robot_id: "ur10".into(),
            backend: "rtde".into(),
            motion_refused: Some("protective stop".into()),
            ..Default::default()
        };
        let line = robot.line();
        for part in [
            "ur10 robot (rtde)",
            "refuses motion: protective stop",
            "no planner commanding",
        ] {
            assert!(line.contains(part), "{part:?} not in {line:?}");
        }
        let held = RobotStatus {
            held: Some("study session P07 stopped".into()),
            ..robot
        };
        assert!(
            held.line()
                .contains("held at rest: study session P07 stopped"),
            "{}",
            held.line()
        );
    }
}
