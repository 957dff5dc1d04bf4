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

/// The objects on the table as capsules under `world/objects/<name>`, labelled; a
/// graspable one in the colour of an object to pick, the others grey.
pub fn log_objects(
    scope: &Scope<'_>,
    objects: &[convey_arm::collision::Obstacle],
) -> Result<(), rerun::RecordingStreamError> {
    for object in objects {
        let path = format!("{}/{}", entities::OBJECTS, entities::escape(&object.name));
        let colour = if object.graspable {
            rerun::Color::from_rgb(90, 160, 230)
        } else {
            rerun::Color::from_rgb(150, 150, 150)
        };
        scope.log(
            path.as_str(),
            &rerun::Capsules3D::from_endpoints_and_radii(
                [object.from.map(|c| c as f32)],
                [object.to.map(|c| c as f32)],
                [object.radius as f32],
            )
            .with_colors([colour])
            .with_labels([object.name.clone()]),
        )?;
    }
    Ok(())
}
