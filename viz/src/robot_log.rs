//! `RobotState` → rerun: the end-effector trajectory as a growing line strip, the
//! arm's link poses, the gripper at the flange (coloured and labelled by its state),
//! and watchdog / refused-motion / gripper changes in the text log. Robot
//! states arrive at up to 500 Hz; the strip is re-logged at 10 Hz and the arm at
//! 50 Hz, which is what a viewer can show.

use crate::arm_log::ArmViz;
use crate::entities;
use crate::scope::Scope;
use convey_protocol::wire::{GripperState, RobotState, flags};

const STRIP_PERIOD_NS: u64 = 100_000_000;
const ARM_PERIOD_NS: u64 = 20_000_000;
/// A new trajectory point once the end effector moved this far (m).
const POINT_SPACING: f32 = 0.002;
const MAX_POINTS: usize = 100_000;

pub struct RobotLog {
    arm: ArmViz,
    trajectory: Vec<[f32; 3]>,
    strip_logged_ns: u64,
    arm_logged_ns: u64,
    dirty: bool,
    flags: u8,
    gripper: GripperState,
}

impl RobotLog {
    pub fn new(arm: ArmViz) -> Self {
        RobotLog {
            arm,
            trajectory: Vec::new(),
            strip_logged_ns: 0,
            arm_logged_ns: 0,
            dirty: false,
            flags: 0,
            gripper: GripperState::Absent,
        }
    }

    pub fn log(
        &mut self,
        scope: &Scope<'_>,
        s: &RobotState,
    ) -> Result<(), rerun::RecordingStreamError> {
        let p = s.position.map(|c| c as f32);
        let moved = self.trajectory.last().is_none_or(|last| {
            let d: f32 = (0..3).map(|i| (p[i] - last[i]).powi(2)).sum();
            d.sqrt() >= POINT_SPACING
        });
        if moved && self.trajectory.len() < MAX_POINTS {
            self.trajectory.push(p);
            self.dirty = true;
        }
        let now = s.header.stamp_ns;
        if self.dirty && now.saturating_sub(self.strip_logged_ns) >= STRIP_PERIOD_NS {
            self.log_strip(scope)?;
            self.strip_logged_ns = now;
        }
        let gripper_changed = s.gripper != self.gripper;
        if now.saturating_sub(self.arm_logged_ns) >= ARM_PERIOD_NS || gripper_changed {
            self.arm.log_pose(scope, &s.joints)?;
            self.log_gripper(scope, s)?;
            self.arm_logged_ns = now;
        }
        if gripper_changed {
            scope.log(
                entities::LOG,
                &rerun::TextLog::new(format!("gripper {}", s.gripper.as_str()))
                    .with_level(rerun::TextLogLevel::INFO),
            )?;
            self.gripper = s.gripper;
        }
        for (flag, on, off) in [
            (
                flags::WATCHDOG,
                "executor watchdog: no fresh command, arm coming to rest",
                "executor following commands again",
            ),
            (
                flags::MOTION_REFUSED,
                "the controller refuses motion",
                "the controller accepts motion again",
            ),
        ] {
            if (s.flags & flag) != (self.flags & flag) {
                let (text, level) = if s.flags & flag != 0 {
                    (on, rerun::TextLogLevel::WARN)
                } else {
                    (off, rerun::TextLogLevel::INFO)
                };
                scope.log(entities::LOG, &rerun::TextLog::new(text).with_level(level))?;
            }
        }
        self.flags = s.flags;
        Ok(())
    }

    /// The gripper as a labelled point at the flange: green open, amber while it
    /// moves, red closed; nothing without one.
    fn log_gripper(
        &self,
        scope: &Scope<'_>,
        s: &RobotState,
    ) -> Result<(), rerun::RecordingStreamError> {
        let colour = match s.gripper {
            GripperState::Absent => return Ok(()),
            GripperState::Open => rerun::Color::from_rgb(60, 200, 90),
            GripperState::Closing | GripperState::Opening => rerun::Color::from_rgb(240, 170, 40),
            GripperState::Closed => rerun::Color::from_rgb(220, 50, 50),
        };
        scope.log(
            entities::GRIPPER,
            &rerun::Points3D::new([s.position.map(|c| c as f32)])
                .with_radii([0.025])
                .with_colors([colour])
                .with_labels([format!("gripper {}", s.gripper.as_str())]),
        )
    }

    fn log_strip(&mut self, scope: &Scope<'_>) -> Result<(), rerun::RecordingStreamError> {
        self.dirty = false;
        scope.log(
            entities::TRAJECTORY,
            &rerun::LineStrips3D::new([self.trajectory.clone()])
                .with_colors([rerun::Color::from_rgb(200, 200, 200)]),
        )
    }

    pub fn finish(&mut self, scope: &Scope<'_>) -> Result<(), rerun::RecordingStreamError> {
        if self.dirty {
            self.log_strip(scope)?;
        }
        Ok(())
    }
}
