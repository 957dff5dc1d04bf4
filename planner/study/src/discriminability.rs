//! Whether a layout can tell the methods apart, worked out before any comparison:
//! the inputs a noise-free operator at full speed needs, under teleoperation, until the
//! robot's belief in their task reaches [`CONFIDENT`], holding each style. Reported for
//! the direct push, the style Ours shows at the start, the convention's most
//! informative input (eq. (opt) with ε unbounded) and the best style there is.
//!
//! The same counts define REG(k)'s correct inputs: a style is *informative* for a task
//! when it gets at least half of the saving the best style has over the direct push,
//! `inputs ≤ best + (direct − best) / 2`. Inputs spent, not one direction, because on a
//! layout where the goals lie far apart many directions are equally good (on the far
//! layout every offset from +15° to +60° needs the same count) and there is no single
//! correct one.

use super::config::StudyConfig;
use super::interaction::toward;
use anyhow::{Context, Result};
use convey_assist::assistance::{AssistanceConfig, Condition, SharedAutonomy};
use convey_assist::reveal::OptimizerSettings;
use convey_math::{ConventionSpec, EpsilonSchedule, Task, Vector};
use convey_operator_models::StyleSpace;
use serde::Serialize;

/// The belief in the operator's task that counts as "the robot knows".
pub const CONFIDENT: f64 = 0.9;

/// A layout discriminates when the direct push needs at least this many times the
/// best style's inputs (the first author's 2-D prototype: 2×) ...
pub const DISCRIMINATING_RATIO: f64 = 1.5;
/// ... and at least this many inputs more.
pub const DISCRIMINATING_GAP: f64 = 2.0;

/// One task of a layout: inputs to [`CONFIDENT`] per style (`None`: never before the
/// task was done or the time ran out).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskCosts {
    /// The task's name.
    pub task: String,
    /// Per style.
    pub inputs: Vec<Option<u32>>,
    /// The direct push's style.
    pub direct_style: usize,
    /// The style Ours shows at the start (eq. (opt) with the part's ε).
    pub shown_style: usize,
    /// The convention's most informative input at the start (ε unbounded).
    pub most_informative_style: usize,
    /// The style with the fewest inputs (the first of equals nearest the direct push).
    pub best_style: usize,
    /// Per style: whether it counts as informative (see the module).
    pub informative: Vec<bool>,
}

/// Costs far beyond any reach, for styles that never get there.
fn cost(inputs: Option<u32>, never: u32) -> f64 {
    f64::from(inputs.unwrap_or(never))
}

impl TaskCosts {
    fn of(
        task: String,
        inputs: Vec<Option<u32>>,
        styles: &StyleSpace,
        shown_style: usize,
        most_informative_style: usize,
        never: u32,
    ) -> TaskCosts {
        let direct_style = styles.own_style();
        let mut best_style = direct_style;
        for (k, c) in inputs.iter().enumerate() {
            let (c, b) = (cost(*c, never), cost(inputs[best_style], never));
            let nearer = styles.value(k).abs() < styles.value(best_style).abs();
            if c < b || (c == b && nearer) {
                best_style = k;
            }
        }
        let best = cost(inputs[best_style], never);
        let direct = cost(inputs[direct_style], never);
        let bar = best + (direct - best) / 2.0;
        let informative = inputs
            .iter()
            .map(|c| c.is_some() && cost(*c, never) <= bar)
            .collect();
        TaskCosts {
            task,
            inputs,
            direct_style,
            shown_style,
            most_informative_style,
            best_style,
            informative,
        }
    }

    /// Inputs of one style, `never` standing for "not before the end".
    pub fn inputs_of(&self, style: usize, never: u32) -> f64 {
        cost(self.inputs[style], never)
    }
}

/// One layout's table row.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LayoutCosts {
    /// The layout.
    pub layout: String,
    /// Per task.
    pub tasks: Vec<TaskCosts>,
    /// The count that stands for "never" (the reach's tick limit).
    pub never: u32,
}

impl LayoutCosts {
    /// Mean over the tasks of the inputs of the style `pick` chooses.
    pub fn mean(&self, pick: impl Fn(&TaskCosts) -> usize) -> f64 {
        let n = self.tasks.len().max(1) as f64;
        self.tasks
            .iter()
            .map(|t| t.inputs_of(pick(t), self.never))
            .sum::<f64>()
            / n
    }

    /// Whether the layout can tell a method that makes operators exaggerate from one
    /// that does not (see [`DISCRIMINATING_RATIO`] and [`DISCRIMINATING_GAP`]).
    pub fn discriminates(&self) -> bool {
        let direct = self.mean(|t| t.direct_style);
        let best = self.mean(|t| t.best_style);
        direct >= DISCRIMINATING_RATIO * best && direct - best >= DISCRIMINATING_GAP
    }
}

/// Works out one layout's row: every style of `styles` for every task.
pub fn layout_costs(
    config: &StudyConfig,
    name: &str,
    tasks: &[Task],
    convention: &ConventionSpec,
    styles: &StyleSpace,
    shown: &[usize],
    most_informative: &[usize],
) -> Result<LayoutCosts> {
    let never = config.max_ticks();
    let tasks_costs = (0..tasks.len())
        .map(|task| {
            let inputs = (0..styles.len())
                .map(|style| inputs_to_confidence(config, tasks, convention, styles, task, style))
                .collect::<Result<Vec<_>>>()?;
            Ok(TaskCosts::of(
                tasks[task].name.clone(),
                inputs,
                styles,
                shown[task],
                most_informative[task],
                never,
            ))
        })
        .collect::<Result<Vec<_>>>()
        .with_context(|| format!("discriminability of layout {name:?}"))?;
    Ok(LayoutCosts {
        layout: name.to_string(),
        tasks: tasks_costs,
        never,
    })
}

/// Inputs until the belief in `task` reaches [`CONFIDENT`] for an operator who holds
/// `style` at full speed with no noise, the robot only following (teleoperation).
pub fn inputs_to_confidence(
    config: &StudyConfig,
    tasks: &[Task],
    convention: &ConventionSpec,
    styles: &StyleSpace,
    task: usize,
    style: usize,
) -> Result<Option<u32>> {
    let assistance = AssistanceConfig {
        condition: Condition::Teleop,
        convention: convention.clone(),
        epsilon: EpsilonSchedule {
            start: 0.0,
            decay_distance: 0.0,
        },
        blend: config.blend,
        actions: config.actions.clone(),
        v_max: config.v_max,
        // The paper's loop alone: the interaction ends at the goal, no hold there.
        arrival: convey_assist::assistance::Arrival {
            hold: false,
            ..Default::default()
        },
        ..AssistanceConfig::paper_defaults()
    };
    let mut planner =
        SharedAutonomy::new(tasks.to_vec(), assistance, OptimizerSettings::REAL_TIME)?;
    let goal = &tasks[task];
    let lateral = Vector::new2(0.0, 1.0);
    let mut s = config.start;
    let mut held = convey_operator_models::HeldStyle::new(style);
    for k in 0..config.max_ticks() {
        if planner.belief().probability(task) >= CONFIDENT {
            return Ok(Some(k));
        }
        if goal.cost_to_go(&s) <= config.goal_tolerance {
            return Ok(None);
        }
        let Some(direction) = toward(goal, &s) else {
            return Ok(None);
        };
        let human = held.next(styles, direction, lateral) * config.v_max;
        let out = planner.tick(s, human, config.dt)?;
        s += out.blended * config.dt;
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn informative_styles_get_half_the_best_saving() {
        let styles = StyleSpace::rotation_grid(5, 60.0); // −60, −30, 0, 30, 60
        let costs = TaskCosts::of(
            "t".into(),
            vec![None, Some(30), Some(20), Some(12), Some(9)],
            &styles,
            3,
            4,
            100,
        );
        assert_eq!(costs.direct_style, 2);
        assert_eq!(costs.best_style, 4);
        // Bar: 9 + (20 − 9) / 2 = 14.5.
        assert_eq!(costs.informative, vec![false, false, false, true, true]);
        // No saving possible: the direct push is informative.
        let flat = TaskCosts::of("t".into(), vec![Some(5); 5], &styles, 2, 2, 100);
        assert_eq!(flat.best_style, 2);
        assert!(flat.informative.iter().all(|i| *i));
    }

    #[test]
    fn every_location_of_part_one_and_part_two_discriminates_most_where_the_goals_are_close() {
        let config = StudyConfig::default();
        let styles = &config.part1.styles;
        let row = |layout: &crate::config::StudyLayout| {
            let own = vec![styles.own_style(); layout.tasks.len()];
            layout_costs(
                &config,
                &layout.name,
                &layout.tasks,
                &config.part1.convention,
                styles,
                &own,
                &own,
            )
            .unwrap()
        };
        let rows: Vec<LayoutCosts> = config.part1.layouts.iter().map(row).collect();
        let names: Vec<&str> = rows.iter().map(|r| r.layout.as_str()).collect();
        assert_eq!(names, ["far", "middle", "near"]);
        for r in rows.iter().chain([&row(&config.part2.layout)]) {
            assert!(r.discriminates(), "{r:?}");
        }
        // The goals move closer, and exaggerating saves ever more: the direct push's
        // share of the best style's inputs grows far → near.
        let ratio = |r: &LayoutCosts| r.mean(|t| t.direct_style) / r.mean(|t| t.best_style);
        for pair in rows.windows(2) {
            assert!(ratio(&pair[1]) > ratio(&pair[0]), "{pair:?}");
        }
    }
}
