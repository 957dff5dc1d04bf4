//! The default viewer layout (a rerun blueprint, sent with every recording): the arm
//! and scene in 3-D on the left; the belief plot, planner scalars and the event log
//! stacked on the right. A fleet dashboard has one tab of that per robot.

use crate::entities;
use crate::scope::robot_prefix;
use rerun::RecordingStream;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, Tabs, TextLogView,
    TimeSeriesView, Vertical,
};

/// One robot's views, with every origin under `prefix` (empty: the root).
fn robot_views(prefix: &str, name: Option<&str>) -> ContainerLike {
    let at = |path: &str| {
        if prefix.is_empty() {
            format!("/{path}")
        } else {
            format!("/{prefix}/{path}")
        }
    };
    let right = Vertical::new([
        TimeSeriesView::new("Belief per task")
            .with_origin(at(entities::BELIEF))
            .into(),
        TimeSeriesView::new("Confidence, ε, human share")
            .with_origin(at("planner"))
            .into(),
        TextLogView::new("Events")
            .with_contents([
                format!("{}/**", at(entities::LOG)),
                at(entities::THETA_STAR),
                at(entities::CONVENTION),
            ])
            .into(),
    ])
    .with_row_shares([0.45, 0.3, 0.25]);
    let row = Horizontal::new([
        Spatial3DView::new("Arm, scene and actions")
            .with_origin(at("world"))
            .into(),
        right.into(),
    ])
    .with_column_shares([0.6, 0.4]);
    match name {
        Some(name) => row.with_name(name).into(),
        None => row.into(),
    }
}

/// A node's own recording: one robot at the root.
pub fn send(rec: &RecordingStream) -> Result<(), rerun::RecordingStreamError> {
    Blueprint::new(robot_views("", None)).send(rec, BlueprintActivation::default())
}

/// A fleet dashboard: one tab per robot, in the order given, the first one shown.
pub fn send_fleet(
    rec: &RecordingStream,
    robot_ids: &[&str],
) -> Result<(), rerun::RecordingStreamError> {
    let tabs = robot_ids
        .iter()
        .map(|id| robot_views(&robot_prefix(id), Some(id)));
    Blueprint::new(Tabs::new(tabs)).send(rec, BlueprintActivation::default())
}
