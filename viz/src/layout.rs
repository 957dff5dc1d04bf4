//! The default viewer layout (a rerun blueprint, sent with every recording): the arm
//! and scene in 3-D on the left; the belief plot, planner scalars and the event log
//! stacked on the right.

use crate::entities;
use rerun::RecordingStream;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TextLogView, TimeSeriesView,
    Vertical,
};

pub fn send(rec: &RecordingStream) -> Result<(), rerun::RecordingStreamError> {
    let right = Vertical::new([
        TimeSeriesView::new("Belief per task")
            .with_origin(entities::BELIEF)
            .into(),
        TimeSeriesView::new("Confidence, ε, β")
            .with_origin("planner")
            .into(),
        TextLogView::new("Events")
            .with_contents(["/log/**", "/planner/theta_star", "/planner/convention"])
            .into(),
    ])
    .with_row_shares([0.45, 0.3, 0.25]);
    let root = Horizontal::new([
        Spatial3DView::new("Arm, scene and actions")
            .with_origin("world")
            .into(),
        right.into(),
    ])
    .with_column_shares([0.6, 0.4]);
    Blueprint::new(root).send(rec, BlueprintActivation::default())
}
