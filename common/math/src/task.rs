//! Tasks Θ and their value functions.
//!
//! Every task has a cost-to-go `c_θ(x)`: the distance in metres still to travel to
//! complete θ from position `x` when the robot acts optimally. The one-step value of an
//! action is its progress, `Q_θ(s, a) = c_θ(s) − c_θ(s + dt·a)` (metres), and
//! `V_θ(s) = max_a Q_θ(s, a)` over the action set. The cost-to-go is convex in `x` for
//! the phase the task is in at `s`, so `{a : V − Q ≤ ε}` is convex (second-order cone
//! representable), which is what the revealing optimiser relies on.

use crate::error::{MathError, non_negative, positive};
use crate::vector::Vector;
use serde::{Deserialize, Serialize};

/// A named task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TaskSpec", into = "TaskSpec")]
pub struct Task {
    /// Its name in configs, status and the scene.
    pub name: String,
    /// What doing it means.
    pub kind: TaskKind,
    /// The task ends with a grasp: the gripper closes at the goal (a reach: to pick
    /// the object up) or at the handle (an axis skill: held through the pull). The
    /// planner holds the arm at the grasp point until the gripper reports closed, and
    /// only then carries it (the lift, the pull); the operator (or a simulated one)
    /// works the gripper.
    pub grasp: bool,
    /// How near the goal (or the grasp point) the flange counts as there (m).
    pub tolerance: f64,
}

/// How near a goal the flange counts as there when a task gives no `tolerance` (m).
pub const DEFAULT_TOLERANCE: f64 = 0.02;

/// What a task asks of the end effector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TaskKind {
    /// Reach a goal point: `c(x) = ‖x − goal‖`.
    Reach {
        /// The point to reach.
        goal: Vector,
    },
    /// A skill that follows an axis from a handle, e.g. open a drawer: reach the handle,
    /// then pull `stroke` metres along the unit `axis`. Inside the capture tube around
    /// the rail the task is in its pull phase.
    Axis {
        /// Where the handle is.
        handle: Vector,
        /// The unit direction of the pull.
        axis: Vector,
        /// How far to pull (m).
        stroke: f64,
        /// Radius of the tube around the rail in which the pull phase holds (m).
        capture_radius: f64,
    },
}

/// The convex cost-to-go of a task in the phase it is in at some state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CostShape {
    /// `c(x) = ‖x − target‖ + offset`.
    #[allow(missing_docs)] // named in the formula
    Euclidean { target: Vector, offset: f64 },
    /// `c(x) = ‖P(x − end)‖ + |u·(x − end)|` with `P = I − u uᵀ`: lateral error to the
    /// rail plus the distance still to pull along it.
    #[allow(missing_docs)] // named in the formula (u is the axis)
    Rail { end: Vector, axis: Vector },
}

impl CostShape {
    /// The cost-to-go at `x` (m).
    pub fn cost(&self, x: &Vector) -> f64 {
        match *self {
            CostShape::Euclidean { target, offset } => x.distance(&target) + offset,
            CostShape::Rail { end, axis } => {
                let (lateral, along) = rail_split(*x - end, axis);
                lateral.norm() + along.abs()
            }
        }
    }

    /// A (sub)gradient of the cost-to-go at `x`.
    pub fn gradient(&self, x: &Vector) -> Vector {
        match *self {
            CostShape::Euclidean { target, .. } => {
                (*x - target).normalized().unwrap_or(Vector::zeros(x.dim()))
            }
            CostShape::Rail { end, axis } => {
                let (lateral, along) = rail_split(*x - end, axis);
                lateral.normalized().unwrap_or(Vector::zeros(x.dim())) + axis * sign(along)
            }
        }
    }

    /// The step `δ` with `‖δ‖ ≤ reach` that decreases the cost-to-go most, from `s`.
    /// Closed form for both shapes.
    pub fn best_step(&self, s: &Vector, reach: f64) -> Vector {
        match *self {
            CostShape::Euclidean { target, .. } => (target - *s).clamp_norm(reach),
            CostShape::Rail { end, axis } => {
                let (lateral, along) = rail_split(*s - end, axis);
                let p = lateral.norm();
                let q = along.abs();
                let lateral_dir = (-lateral).normalized().unwrap_or(Vector::zeros(s.dim()));
                let along_dir = axis * -sign(along);
                if p * p + q * q <= reach * reach {
                    return end - *s;
                }
                // Split the step between cancelling lateral error and pulling: equal
                // shares are best until one of the two errors is used up.
                let half = reach / std::f64::consts::SQRT_2;
                let (dp, dq) = if p < half {
                    (p, (reach * reach - p * p).sqrt())
                } else if q < half {
                    ((reach * reach - q * q).sqrt(), q)
                } else {
                    (half, half)
                };
                lateral_dir * dp + along_dir * dq
            }
        }
    }
}

fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Splits `d` into its part orthogonal to the unit `axis` and its coordinate along it.
fn rail_split(d: Vector, axis: Vector) -> (Vector, f64) {
    let along = d.dot(&axis);
    (d - axis * along, along)
}

impl Task {
    /// A reach of `goal`.
    pub fn reach(name: impl Into<String>, goal: Vector) -> Self {
        Task {
            name: name.into(),
            kind: TaskKind::Reach { goal },
            grasp: false,
            tolerance: DEFAULT_TOLERANCE,
        }
    }

    /// The task as it stands before its grasp: a skill that ends with a grasp is a
    /// reach of its handle until the gripper has closed on it (no pull yet); every
    /// other task is itself.
    pub fn before_grasp(&self) -> Task {
        Task {
            kind: self.kind_before_grasp(),
            ..self.clone()
        }
    }

    /// What [`Task::before_grasp`] asks of the end effector (no allocation).
    pub fn kind_before_grasp(&self) -> TaskKind {
        match self.kind {
            TaskKind::Axis { handle, .. } if self.grasp => TaskKind::Reach { goal: handle },
            kind => kind,
        }
    }

    /// Where the grasp happens, for a task that ends with one: the goal of a reach,
    /// the handle of a skill.
    pub fn grasp_point(&self) -> Option<Vector> {
        self.grasp.then_some(match self.kind {
            TaskKind::Reach { goal } => goal,
            TaskKind::Axis { handle, .. } => handle,
        })
    }

    /// The dimension of the task's points.
    pub fn dim(&self) -> usize {
        match &self.kind {
            TaskKind::Reach { goal } => goal.dim(),
            TaskKind::Axis { handle, .. } => handle.dim(),
        }
    }

    /// The point where the task ends (the goal; the end of the pull for a skill).
    pub fn final_point(&self) -> Vector {
        match self.kind {
            TaskKind::Reach { goal } => goal,
            TaskKind::Axis {
                handle,
                axis,
                stroke,
                ..
            } => handle + axis * stroke,
        }
    }

    /// The cost-to-go shape of the phase the task is in at `s`.
    pub fn cost_shape(&self, s: &Vector) -> CostShape {
        match self.kind {
            TaskKind::Reach { goal } => CostShape::Euclidean {
                target: goal,
                offset: 0.0,
            },
            TaskKind::Axis {
                handle,
                axis,
                stroke,
                capture_radius,
            } => {
                let (lateral, along) = rail_split(*s - handle, axis);
                let on_rail = lateral.norm() <= capture_radius
                    && along >= -capture_radius
                    && along <= stroke + capture_radius;
                if on_rail {
                    CostShape::Rail {
                        end: handle + axis * stroke,
                        axis,
                    }
                } else {
                    CostShape::Euclidean {
                        target: handle,
                        offset: stroke,
                    }
                }
            }
        }
    }

    /// Remaining distance to complete the task from `s` (metres).
    pub fn cost_to_go(&self, s: &Vector) -> f64 {
        self.cost_shape(s).cost(s)
    }

    /// `Q_θ(s, a)`: metres of progress made by applying `a` for `dt` from `s`.
    pub fn q_value(&self, s: &Vector, a: &Vector, dt: f64) -> f64 {
        let shape = self.cost_shape(s);
        shape.cost(s) - shape.cost(&(*s + *a * dt))
    }

    /// The optimal (assistive) direction of motion at `s`: unit, or zero when done.
    pub fn optimal_direction(&self, s: &Vector) -> Vector {
        let shape = self.cost_shape(s);
        (-shape.gradient(s))
            .normalized()
            .unwrap_or(Vector::zeros(s.dim()))
    }

    /// Checks the task's own numbers and its dimension.
    pub fn validate(&self, dim: usize) -> Result<(), MathError> {
        positive("tolerance", self.tolerance)?;
        match &self.kind {
            TaskKind::Reach { goal } => {
                goal.expect_dim("goal", dim)?;
                goal.expect_finite("goal")
            }
            TaskKind::Axis {
                handle,
                axis,
                stroke,
                capture_radius,
            } => {
                handle.expect_dim("handle", dim)?;
                handle.expect_finite("handle")?;
                axis.expect_dim("axis", dim)?;
                axis.expect_finite("axis")?;
                if (axis.norm() - 1.0).abs() > 1e-9 {
                    return Err(MathError::invalid("axis", "must be a unit vector"));
                }
                non_negative("stroke", *stroke)?;
                positive("capture_radius", *capture_radius)?;
                Ok(())
            }
        }
    }
}

/// The serialised form of a task: `{"name": .., "goal": [..]}` for a reach (the
/// default kind), `{"name": .., "kind": "axis", "handle": [..], "axis": [..],
/// "stroke": m, "capture_radius": m}` for an axis skill.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// The task's name.
    pub name: String,
    /// `reach` (the default) or `axis`.
    #[serde(default, skip_serializing_if = "is_reach")]
    pub kind: TaskSpecKind,
    /// A reach's goal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<Vector>,
    /// An axis skill's handle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub handle: Option<Vector>,
    /// An axis skill's unit axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<Vector>,
    /// An axis skill's stroke (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stroke: Option<f64>,
    /// An axis skill's capture radius (m; default [`DEFAULT_CAPTURE_RADIUS`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_radius: Option<f64>,
    /// Grasp at the goal (a reach) or the handle (a skill); default false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub grasp: bool,
    /// How near the goal the flange counts as there (m; default [`DEFAULT_TOLERANCE`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
}

/// The kinds a task file names.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskSpecKind {
    /// A reach.
    #[default]
    Reach,
    /// An axis skill.
    Axis,
}

fn is_reach(kind: &TaskSpecKind) -> bool {
    *kind == TaskSpecKind::Reach
}

/// Default capture radius of an axis skill when the file gives none (metres).
pub const DEFAULT_CAPTURE_RADIUS: f64 = 0.02;

impl TryFrom<TaskSpec> for Task {
    type Error = String;
    fn try_from(spec: TaskSpec) -> Result<Self, String> {
        if spec.name.trim().is_empty() {
            return Err("name: must not be empty".into());
        }
        let kind = match spec.kind {
            TaskSpecKind::Reach => {
                if spec.handle.is_some() || spec.axis.is_some() || spec.stroke.is_some() {
                    return Err(
                        "a reach task takes only `goal` (set kind = \"axis\" for a skill)".into(),
                    );
                }
                TaskKind::Reach {
                    goal: spec.goal.ok_or("goal: missing")?,
                }
            }
            TaskSpecKind::Axis => {
                if spec.goal.is_some() {
                    return Err("an axis task takes `handle`, `axis`, `stroke`, not `goal`".into());
                }
                let axis = spec.axis.ok_or("axis: missing")?;
                TaskKind::Axis {
                    handle: spec.handle.ok_or("handle: missing")?,
                    axis: axis.normalized().ok_or("axis: must not be zero")?,
                    stroke: spec.stroke.ok_or("stroke: missing")?,
                    capture_radius: spec.capture_radius.unwrap_or(DEFAULT_CAPTURE_RADIUS),
                }
            }
        };
        Ok(Task {
            name: spec.name,
            kind,
            grasp: spec.grasp,
            tolerance: spec.tolerance.unwrap_or(DEFAULT_TOLERANCE),
        })
    }
}

impl From<Task> for TaskSpec {
    fn from(task: Task) -> Self {
        let mut spec = TaskSpec {
            name: task.name,
            kind: TaskSpecKind::Reach,
            goal: None,
            handle: None,
            axis: None,
            stroke: None,
            capture_radius: None,
            grasp: task.grasp,
            tolerance: (task.tolerance != DEFAULT_TOLERANCE).then_some(task.tolerance),
        };
        match task.kind {
            TaskKind::Reach { goal } => spec.goal = Some(goal),
            TaskKind::Axis {
                handle,
                axis,
                stroke,
                capture_radius,
            } => {
                spec.kind = TaskSpecKind::Axis;
                spec.handle = Some(handle);
                spec.axis = Some(axis);
                spec.stroke = Some(stroke);
                spec.capture_radius = Some(capture_radius);
            }
        }
        spec
    }
}

/// Checks a task list: non-empty, unique names, one dimension throughout.
pub fn validate_tasks(tasks: &[Task], dim: usize) -> Result<(), MathError> {
    if tasks.is_empty() {
        return Err(MathError::invalid("tasks", "at least one task is required"));
    }
    for (i, task) in tasks.iter().enumerate() {
        task.validate(dim)
            .map_err(|e| e.within(&format!("tasks[{i}]")))?;
        if tasks[..i].iter().any(|t| t.name == task.name) {
            return Err(MathError::invalid(
                format!("tasks[{i}].name"),
                format!("duplicate task name {:?}", task.name),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drawer() -> Task {
        Task {
            name: "drawer".into(),
            kind: TaskKind::Axis {
                handle: Vector::new2(0.0, 0.0),
                axis: Vector::new2(-1.0, 0.0),
                stroke: 0.3,
                capture_radius: 0.02,
            },
            grasp: false,
            tolerance: DEFAULT_TOLERANCE,
        }
    }

    #[test]
    fn reach_q_is_progress_and_best_step_attains_v() {
        let t = Task::reach("g", Vector::new2(1.0, 0.0));
        let s = Vector::new2(0.0, 0.0);
        assert!((t.q_value(&s, &Vector::new2(0.1, 0.0), 1.0) - 0.1).abs() < 1e-12);
        let step = t.cost_shape(&s).best_step(&s, 0.1);
        assert!((step - Vector::new2(0.1, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn axis_phases_and_closed_form_best_step_is_optimal() {
        let t = drawer();
        let far = Vector::new2(0.5, 0.5);
        assert!(matches!(t.cost_shape(&far), CostShape::Euclidean { .. }));
        let on_rail = Vector::new2(-0.1, 0.01);
        let shape = t.cost_shape(&on_rail);
        assert!(matches!(shape, CostShape::Rail { .. }));
        // The closed-form step must beat every step on a fine circle.
        for &reach in &[0.005, 0.02, 0.5] {
            let best = shape.best_step(&on_rail, reach);
            assert!(best.norm() <= reach + 1e-12);
            let gain = shape.cost(&on_rail) - shape.cost(&(on_rail + best));
            for k in 0..3600 {
                let phi = k as f64 * std::f64::consts::TAU / 3600.0;
                let d = Vector::new2(phi.cos(), phi.sin()) * reach;
                let g = shape.cost(&on_rail) - shape.cost(&(on_rail + d));
                assert!(g <= gain + 1e-9, "reach {reach}: {g} > {gain}");
            }
        }
    }

    #[test]
    fn task_spec_rejects_unknown_and_mixed_fields() {
        let ok: Task = serde_json::from_str(r#"{"name":"a","goal":[1,2]}"#).unwrap();
        assert_eq!(ok.final_point(), Vector::new2(1.0, 2.0));
        assert!(serde_json::from_str::<Task>(r#"{"name":"a","goal":[1,2],"x":1}"#).is_err());
        assert!(serde_json::from_str::<Task>(r#"{"name":"a","goal":[1],"stroke":1}"#).is_err());
        let axis: Task = serde_json::from_str(
            r#"{"name":"d","kind":"axis","handle":[0,0],"axis":[0,2],"stroke":0.3}"#,
        )
        .unwrap();
        assert!(axis.validate(2).is_ok());
        let back = serde_json::to_string(&axis).unwrap();
        assert_eq!(serde_json::from_str::<Task>(&back).unwrap(), axis);
    }

    #[test]
    fn duplicate_names_are_rejected() {
        let tasks = vec![
            Task::reach("a", Vector::new2(0.0, 0.0)),
            Task::reach("a", Vector::new2(1.0, 0.0)),
        ];
        let err = validate_tasks(&tasks, 2).unwrap_err().to_string();
        assert!(err.contains("tasks[1].name"), "{err}");
    }
}
