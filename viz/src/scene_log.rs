//! The scene: the table top (static) and the goals of the current task set.

use crate::entities;
use crate::event::GoalMarker;
use crate::scope::Scope;

pub fn log_table(scope: &Scope<'_>) -> Result<(), rerun::RecordingStreamError> {
    scope.log_static(
        entities::TABLE,
        &rerun::Boxes3D::from_centers_and_half_sizes([(0.6, 0.0, -0.01)], [(0.7, 0.9, 0.01)])
            .with_colors([rerun::Color::from_rgb(150, 120, 90)])
            .with_fill_mode(rerun::FillMode::Solid),
    )
}

pub fn log_goals(
    scope: &Scope<'_>,
    goals: &[GoalMarker],
) -> Result<(), rerun::RecordingStreamError> {
    let positions: Vec<[f32; 3]> = goals.iter().map(|g| g.position.map(|c| c as f32)).collect();
    let colors: Vec<rerun::Color> = (0..goals.len())
        .map(crate::status_log::task_color)
        .collect();
    scope.log(
        entities::GOALS,
        &rerun::Points3D::new(positions)
            .with_labels(goals.iter().map(|g| g.name.clone()))
            .with_colors(colors)
            .with_radii([0.025]),
    )
}
