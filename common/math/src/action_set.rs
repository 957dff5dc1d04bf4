//! The robot's action set 𝒜: the speed ball ‖a‖ ≤ v_max, or a listed discrete set.

use crate::error::{MathError, positive};
use crate::task::Task;
use crate::vector::Vector;

/// The velocities the robot may command (and a convention normalises over).
#[derive(Clone, Debug, PartialEq)]
pub enum ActionSet {
    /// Every velocity with `‖a‖ ≤ v_max` (m/s).
    Ball {
        /// The largest speed (m/s).
        v_max: f64,
    },
    /// A listed set of velocities (m/s). Repeated entries count as often as listed.
    Discrete(Vec<Vector>),
}

/// `V_θ(s)` and an action attaining it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskValue {
    /// Best one-step progress toward the task (metres).
    pub value: f64,
    /// The purely assistive action: the first action in the set attaining `value`.
    pub assistive_action: Vector,
}

impl ActionSet {
    /// Checks the set against the tasks' dimension.
    pub fn validate(&self, dim: usize) -> Result<(), MathError> {
        match self {
            ActionSet::Ball { v_max } => positive("v_max", *v_max).map(|_| ()),
            ActionSet::Discrete(actions) => {
                if actions.is_empty() {
                    return Err(MathError::invalid(
                        "actions",
                        "must list at least one action",
                    ));
                }
                for (i, a) in actions.iter().enumerate() {
                    a.expect_dim(&format!("actions[{i}]"), dim)?;
                    a.expect_finite(&format!("actions[{i}]"))?;
                }
                Ok(())
            }
        }
    }

    /// `V_θ(s) = max_a Q_θ(s, a)` over the set, with the action attaining it.
    ///
    /// On the ball the value is computed as `Q` of the closed-form optimal action, so
    /// that action's slack `ε − (V − Q)` is exactly `ε`.
    pub fn task_value(&self, task: &Task, s: &Vector, dt: f64) -> TaskValue {
        match self {
            ActionSet::Ball { v_max } => {
                let step = task.cost_shape(s).best_step(s, dt * v_max);
                let action = (step * (1.0 / dt)).clamp_norm(*v_max);
                TaskValue {
                    value: task.q_value(s, &action, dt),
                    assistive_action: action,
                }
            }
            ActionSet::Discrete(actions) => {
                let mut best = TaskValue {
                    value: f64::NEG_INFINITY,
                    assistive_action: actions[0],
                };
                for a in actions {
                    let q = task.q_value(s, a, dt);
                    if q > best.value {
                        best = TaskValue {
                            value: q,
                            assistive_action: *a,
                        };
                    }
                }
                best
            }
        }
    }
}
