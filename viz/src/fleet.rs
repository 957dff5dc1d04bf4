//! A dashboard of one robot or a fleet: each robot's events go through the same
//! conversions as a node's own recording, under `robots/<robot id>/`, with one tab
//! per robot; a robot that appears later gets its scene, its arm and a tab of its
//! own. Events that are not a robot's (bad payloads seen by the dashboard, nodes
//! coming and going) go to `dashboard/log`, and the count of dropped events to
//! `dashboard/dropped`.

use crate::arm_log::ArmViz;
use crate::event::Event;
use crate::robot_log::RobotLog;
use crate::scope::Scope;
use crate::status_log::StatusLog;
use crate::{VizError, entities, layout, scene_log};
use convey_arm::ArmModel;
use rerun::RecordingStream;
use std::collections::BTreeMap;

/// The dashboard's own text log.
pub const DASHBOARD_LOG: &str = "dashboard/log";
/// Events the dashboard dropped or could not read, as a scalar.
pub const DASHBOARD_DROPPED: &str = "dashboard/dropped";

struct RobotViews {
    status: StatusLog,
    robot: RobotLog,
}

/// The fleet's recording and each robot's conversion state.
pub struct FleetLog {
    rec: RecordingStream,
    arm: ArmModel,
    robots: BTreeMap<String, RobotViews>,
    origin_ns: Option<u64>,
}

impl FleetLog {
    /// A dashboard on `rec`, drawing every arm as `arm`.
    pub fn new(rec: RecordingStream, arm: ArmModel) -> Self {
        FleetLog {
            rec,
            arm,
            robots: BTreeMap::new(),
            origin_ns: None,
        }
    }

    /// The robots seen so far.
    pub fn robots(&self) -> impl Iterator<Item = &str> {
        self.robots.keys().map(String::as_str)
    }

    /// The recording stream.
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    fn views(&mut self, robot_id: &str) -> Result<&mut RobotViews, VizError> {
        if !self.robots.contains_key(robot_id) {
            let arm = ArmViz::new(self.arm).map_err(VizError::Arm)?;
            let scope = Scope::robot(&self.rec, robot_id);
            scene_log::log_table(&scope)?;
            arm.log_geometry(&scope)?;
            self.robots.insert(
                robot_id.to_string(),
                RobotViews {
                    status: StatusLog::default(),
                    robot: RobotLog::new(arm),
                },
            );
            let ids: Vec<&str> = self.robots.keys().map(String::as_str).collect();
            layout::send_fleet(&self.rec, &ids)?;
            self.note(false, &format!("robot {robot_id} appeared"))?;
        }
        self.robots
            .get_mut(robot_id)
            .ok_or_else(|| VizError::Arm("robot views".into()))
    }

    fn clock(&mut self, stamp_ns: u64) {
        let origin = *self.origin_ns.get_or_insert(stamp_ns);
        self.rec.set_duration_secs(
            entities::TIME_TIMELINE,
            stamp_ns.saturating_sub(origin) as f64 * 1e-9,
        );
    }

    /// Logs one robot's event.
    pub fn log(&mut self, robot_id: &str, event: Event) -> Result<(), VizError> {
        let rec = self.rec.clone();
        match event {
            Event::Status(s) => {
                self.clock(s.stamp_ns);
                let views = self.views(robot_id)?;
                views.status.log(&Scope::robot(&rec, robot_id), &s)?;
            }
            Event::Robot(state) => {
                self.clock(state.header.stamp_ns);
                let views = self.views(robot_id)?;
                views.robot.log(&Scope::robot(&rec, robot_id), &state)?;
            }
            Event::Goals(goals) => {
                self.views(robot_id)?;
                scene_log::log_goals(&Scope::robot(&rec, robot_id), &goals)?;
            }
            Event::Objects(objects) => {
                let views = self.views(robot_id)?;
                views
                    .robot
                    .set_objects(&Scope::robot(&rec, robot_id), objects)?;
            }
            Event::Message { warning, text } => {
                self.views(robot_id)?;
                let level = if warning {
                    rerun::TextLogLevel::WARN
                } else {
                    rerun::TextLogLevel::INFO
                };
                Scope::robot(&rec, robot_id)
                    .log(entities::LOG, &rerun::TextLog::new(text).with_level(level))?;
            }
        }
        Ok(())
    }

    /// A line in the dashboard's own log.
    pub fn note(&self, warning: bool, text: &str) -> Result<(), VizError> {
        let level = if warning {
            rerun::TextLogLevel::WARN
        } else {
            rerun::TextLogLevel::INFO
        };
        self.rec
            .log(DASHBOARD_LOG, &rerun::TextLog::new(text).with_level(level))?;
        Ok(())
    }

    /// The count of events dropped or unreadable so far.
    pub fn dropped(&self, count: u64) -> Result<(), VizError> {
        self.rec
            .log(DASHBOARD_DROPPED, &rerun::Scalars::single(count as f64))?;
        Ok(())
    }

    /// Writes out the trajectories not yet logged.
    pub fn finish(&mut self) -> Result<(), VizError> {
        for (id, views) in &mut self.robots {
            views.robot.finish(&Scope::robot(&self.rec, id))?;
        }
        Ok(())
    }
}
