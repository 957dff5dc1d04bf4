//! One participant's protocol as a list of reaches, drawn once from the study config
//! and the participant's seed and kept in session.json before the first reach, so that
//! a resumed session walks the same reaches. The order is the simulated study's: part
//! 2 before (no assistance), part 1 layout by layout, part 2 after, part 3; each
//! reach's object drawn at random from its layout, as the simulated participants'.
//! The study's layouts lie on a plane; on the arm they lie at the height of its home,
//! the study's start.

use crate::StudyConfig;
use crate::config::StudyLayout;
use anyhow::{Result, ensure};
use convey_math::{ConventionSpec, Task, TaskKind, Vector};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use strum::IntoStaticStr;

/// The paper's parts, as a session runs them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, IntoStaticStr)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum Part {
    /// The new layout, without assistance, before part 1.
    Part2Before,
    /// Soup can and notepad under the angle convention, layouts moving closer.
    Part1,
    /// The new layout again, after part 1.
    Part2After,
    /// Drawer and soup can under the amplitude convention.
    Part3,
}

impl Part {
    /// How the panel names it.
    pub fn label(&self) -> &'static str {
        match self {
            Part::Part2Before => "part 2 (before)",
            Part::Part1 => "part 1",
            Part::Part2After => "part 2 (after)",
            Part::Part3 => "part 3",
        }
    }

    /// The paper's number for it (1, 2 or 3).
    pub fn number(&self) -> u8 {
        match self {
            Part::Part1 => 1,
            Part::Part2Before | Part::Part2After => 2,
            Part::Part3 => 3,
        }
    }

    /// Whether the robot assists (part 2 is teleoperation).
    pub fn assisted(&self) -> bool {
        matches!(self, Part::Part1 | Part::Part3)
    }
}

/// One reach of the protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannedReach {
    /// The part it belongs to.
    pub part: Part,
    /// The layout's name in the study config.
    pub layout: String,
    /// The object to reach.
    pub task: String,
}

/// The reaches of one participant: every block of the study config, at most
/// `reaches` per block if given (a shortened session).
pub fn plan(config: &StudyConfig, seed: u64, reaches: Option<usize>) -> Vec<PlannedReach> {
    let mut rng = convey_operator_models::SimRng::seed_from_u64(seed);
    let cap = |n: usize| reaches.map_or(n, |r| n.min(r));
    let mut out = Vec::new();
    let mut block = |part: Part, layout: &StudyLayout, count: usize, out: &mut Vec<_>| {
        for _ in 0..cap(count) {
            let task = &layout.tasks[rng.random_range(0..layout.tasks.len())];
            out.push(PlannedReach {
                part,
                layout: layout.name.clone(),
                task: task.name.clone(),
            });
        }
    };
    block(
        Part::Part2Before,
        &config.part2.layout,
        config.part2.interactions,
        &mut out,
    );
    for layout in &config.part1.layouts {
        block(
            Part::Part1,
            layout,
            config.part1.interactions_per_layout,
            &mut out,
        );
    }
    block(
        Part::Part2After,
        &config.part2.layout,
        config.part2.interactions,
        &mut out,
    );
    block(
        Part::Part3,
        &config.part3.layout,
        config.part3.interactions,
        &mut out,
    );
    out
}

/// The layout a planned reach is in.
pub fn layout_of<'c>(config: &'c StudyConfig, reach: &PlannedReach) -> Option<&'c StudyLayout> {
    let candidates: Vec<&StudyLayout> = match reach.part {
        Part::Part1 => config.part1.layouts.iter().collect(),
        Part::Part2Before | Part::Part2After => vec![&config.part2.layout],
        Part::Part3 => vec![&config.part3.layout],
    };
    candidates.into_iter().find(|l| l.name == reach.layout)
}

/// The study's plane on the arm: its point `[x, y]` at `[x, y, height]`.
pub fn lift_point(v: &Vector, height: f64) -> Vector {
    Vector::new3(v.get(0), v.get(1), height)
}

/// A direction in the study's plane as a direction on the arm.
fn lift_direction(v: &Vector) -> Vector {
    Vector::new3(v.get(0), v.get(1), 0.0)
}

/// A study task on the arm.
pub fn lift_task(task: &Task, height: f64) -> Result<Task> {
    ensure!(
        task.final_point().dim() == 2,
        "task {:?} is not on the study's plane",
        task.name
    );
    let kind = match task.kind {
        TaskKind::Reach { goal } => TaskKind::Reach {
            goal: lift_point(&goal, height),
        },
        TaskKind::Axis {
            handle,
            axis,
            stroke,
            capture_radius,
        } => TaskKind::Axis {
            handle: lift_point(&handle, height),
            axis: lift_direction(&axis),
            stroke,
            capture_radius,
        },
    };
    Ok(Task {
        kind,
        ..task.clone()
    })
}

/// A study convention on the arm (its directions lifted off the plane).
pub fn lift_convention(spec: &ConventionSpec) -> ConventionSpec {
    match spec {
        ConventionSpec::Directional { beta, directions } => ConventionSpec::Directional {
            beta: *beta,
            directions: directions.iter().map(lift_direction).collect(),
        },
        ConventionSpec::Amplitude {
            beta,
            axis,
            amplitudes,
            window,
            period_s,
        } => ConventionSpec::Amplitude {
            beta: *beta,
            axis: lift_direction(axis),
            amplitudes: amplitudes.clone(),
            window: *window,
            period_s: *period_s,
        },
        other => other.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plan_walks_the_papers_parts_in_order_and_is_the_same_from_the_same_seed() {
        let config = StudyConfig::default();
        let full = plan(&config, 7, None);
        let per_layout = config.part1.interactions_per_layout;
        assert_eq!(
            full.len(),
            2 * config.part2.interactions
                + per_layout * config.part1.layouts.len()
                + config.part3.interactions
        );
        let parts: Vec<Part> = full.iter().map(|r| r.part).collect();
        let mut order = parts.clone();
        order.dedup();
        assert_eq!(
            order,
            [
                Part::Part2Before,
                Part::Part1,
                Part::Part2After,
                Part::Part3
            ]
        );
        for reach in &full {
            let layout = layout_of(&config, reach).expect("the reach's layout");
            assert!(layout.tasks.iter().any(|t| t.name == reach.task));
        }
        assert_eq!(plan(&config, 7, None), full);
        let short = plan(&config, 7, Some(1));
        assert_eq!(short.len(), 2 + config.part1.layouts.len() + 1);
    }

    #[test]
    fn tasks_and_conventions_are_lifted_to_the_arms_height() {
        let config = StudyConfig::default();
        let drawer = lift_task(&config.part3.layout.tasks[0], 0.4).unwrap();
        let TaskKind::Axis { handle, axis, .. } = drawer.kind else {
            panic!("the drawer is an axis task");
        };
        assert_eq!(handle.as_slice(), &[0.9, 0.04, 0.4]);
        assert_eq!(axis.as_slice(), &[-1.0, 0.0, 0.0]);
        assert!(lift_task(&drawer, 0.4).is_err(), "lifted twice");
        let ConventionSpec::Amplitude { axis, .. } = lift_convention(&config.part3.convention)
        else {
            panic!("part 3 is the amplitude convention");
        };
        assert_eq!(axis.as_slice(), &[0.0, 1.0, 0.0]);
    }
}
