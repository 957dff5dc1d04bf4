//! `RobotState` → rerun: the end-effector trajectory as a growing line strip, the
//! arm's link poses, the gripper at the flange (coloured and labelled by its state),
//! the objects on the table — an object to grasp carried with the flange while the
//! gripper holds it, and set down on the table where it is let go — and watchdog /
//! refused-motion / gripper changes in the text log. Robot
//! states arrive at up to 500 Hz; the strip is re-logged at 10 Hz and the arm at
//! 50 Hz, which is what a viewer can show.

use crate::arm_log::ArmViz;
use crate::entities;
use crate::scene_log;
use crate::scope::Scope;
use convey_arm::collision::{self, Obstacle};
use convey_protocol::wire::{GripperState, RobotState, StateFlags};
use nalgebra::{Point3, Vector3};

const STRIP_PERIOD_NS: u64 = 100_000_000;
const ARM_PERIOD_NS: u64 = 20_000_000;
/// The gripper takes an object to grasp whose surface is this close to the flange (m)
/// when it closes.
const GRASP_REACH: f64 = 0.05;
/// A new trajectory point once the end effector moved this far (m).
const POINT_SPACING: f32 = 0.002;
const MAX_POINTS: usize = 100_000;

pub struct RobotLog {
    arm: ArmViz,
    trajectory: Vec<[f32; 3]>,
    strip_logged_ns: u64,
    arm_logged_ns: u64,
    dirty: bool,
    flags: StateFlags,
    gripper: GripperState,
    /// The objects on the table, as last drawn.
    objects: Vec<Obstacle>,
    /// The object the gripper holds: its index and its ends relative to the flange.
    held: Option<(usize, Vector3<f64>, Vector3<f64>)>,
}

impl RobotLog {
    pub fn new(arm: ArmViz) -> Self {
        RobotLog {
            arm,
            trajectory: Vec::new(),
            strip_logged_ns: 0,
            arm_logged_ns: 0,
            dirty: false,
            flags: StateFlags::empty(),
            gripper: GripperState::Absent,
            objects: Vec::new(),
            held: None,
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
        if gripper_changed {
            self.grasp_or_release(scope, s)?;
        }
        if now.saturating_sub(self.arm_logged_ns) >= ARM_PERIOD_NS || gripper_changed {
            self.arm.log_pose(scope, &s.joints)?;
            self.log_gripper(scope, s)?;
            self.carry(scope, s)?;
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
                StateFlags::WATCHDOG,
                "executor watchdog: no fresh command, arm coming to rest",
                "executor following commands again",
            ),
            (
                StateFlags::MOTION_REFUSED,
                "the controller refuses motion",
                "the controller accepts motion again",
            ),
        ] {
            if (s.flags & flag) != (self.flags & flag) {
                let (text, level) = if s.flags.contains(flag) {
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

    /// The objects on the table (a new layout): drawn, none held.
    pub fn set_objects(
        &mut self,
        scope: &Scope<'_>,
        objects: Vec<Obstacle>,
    ) -> Result<(), rerun::RecordingStreamError> {
        self.objects = objects;
        self.held = None;
        scene_log::log_objects(scope, &self.objects)
    }

    /// On a gripper change: closing takes the nearest object to grasp within
    /// [`GRASP_REACH`] of the flange; opening sets the held one down on the table
    /// below where it is (the scene does not simulate its fall).
    fn grasp_or_release(
        &mut self,
        scope: &Scope<'_>,
        s: &RobotState,
    ) -> Result<(), rerun::RecordingStreamError> {
        let flange = Point3::from(s.position);
        match s.gripper {
            GripperState::Closing | GripperState::Closed if self.held.is_none() => {
                let nearest = self
                    .objects
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| o.graspable)
                    .map(|(i, o)| {
                        let (from, to) = (Point3::from(o.from), Point3::from(o.to));
                        let (_, nearest) = collision::closest_points(&flange, &flange, &from, &to);
                        (i, (nearest - flange).norm() - o.radius)
                    })
                    .filter(|(_, d)| *d <= GRASP_REACH)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some((i, _)) = nearest {
                    let o = &self.objects[i];
                    self.held = Some((
                        i,
                        Point3::from(o.from) - flange,
                        Point3::from(o.to) - flange,
                    ));
                    scope.log(
                        entities::LOG,
                        &rerun::TextLog::new(format!("gripper holds {}", o.name)),
                    )?;
                }
            }
            GripperState::Opening | GripperState::Open | GripperState::Absent => {
                if let Some((i, _, _)) = self.held.take() {
                    let o = &mut self.objects[i];
                    let drop = o.from[2].min(o.to[2]) - o.radius;
                    o.from[2] -= drop;
                    o.to[2] -= drop;
                    scene_log::log_objects(scope, std::slice::from_ref(o))?;
                    scope.log(
                        entities::LOG,
                        &rerun::TextLog::new(format!("{} set down", o.name)),
                    )?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// The held object moved with the flange (translation only).
    fn carry(
        &mut self,
        scope: &Scope<'_>,
        s: &RobotState,
    ) -> Result<(), rerun::RecordingStreamError> {
        let Some((i, from, to)) = self.held else {
            return Ok(());
        };
        let Some(o) = self.objects.get_mut(i) else {
            return Ok(());
        };
        let flange = Point3::from(s.position);
        o.from = (flange + from).into();
        o.to = (flange + to).into();
        scene_log::log_objects(scope, std::slice::from_ref(o))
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
