//! Conventions π_H(a | s, history, θ): the robot's model of how a human conveys each
//! task through joystick inputs. Each convention gives an unnormalised log-density
//! (and its gradient in `a`, used by the revealing optimiser) and its normaliser over
//! the action set: a sum over a listed set, an integral over the speed ball.

mod amplitude;
mod boltzmann;
mod cosine;
mod directional;
mod spec;

pub use amplitude::Amplitude;
pub use boltzmann::Boltzmann;
pub use cosine::Cosine;
pub use directional::Directional;
pub use spec::ConventionSpec;

use crate::action_set::ActionSet;
use crate::quadrature::{LogSumExp, log_ball_integral};
use crate::ring::InputHistory;
use crate::task::Task;
use crate::vector::Vector;

/// Everything a convention may read besides the action: the state, the step, the
/// task set and the recent human inputs (newest last pushed).
#[derive(Clone, Copy, Debug)]
pub struct Situation<'a> {
    /// The state s: the end-effector position (m).
    pub state: Vector,
    /// The step an action is applied for (s).
    pub dt: f64,
    /// Time since the interaction started (s): the clock of conventions that read a
    /// rhythm.
    pub elapsed: f64,
    /// The task set Θ.
    pub tasks: &'a [Task],
    /// The recent human inputs.
    pub history: &'a InputHistory,
}

/// A convention π_H(a | s, θ): the robot's model of how a person asks for a task.
pub trait Convention: Send + Sync + std::fmt::Debug {
    /// The name and parameters, as they are configured.
    fn spec(&self) -> ConventionSpec;

    /// Unnormalised `log π̃(a | s, history, θ_task)`.
    fn log_weight(&self, situation: &Situation, task: usize, action: &Vector) -> f64;

    /// Gradient of [`Convention::log_weight`] in `a` (zero where undefined).
    fn log_weight_gradient(&self, situation: &Situation, task: usize, action: &Vector) -> Vector;

    /// `log ∫_{‖a‖ ≤ v_max} π̃(a) da`. The default integrates numerically.
    fn log_normalizer_ball(&self, situation: &Situation, task: usize, v_max: f64) -> f64 {
        log_ball_integral(situation.state.dim(), v_max, |a| {
            self.log_weight(situation, task, a)
        })
    }

    /// `log` of the normaliser over `actions`.
    fn log_normalizer(&self, situation: &Situation, task: usize, actions: &ActionSet) -> f64 {
        match actions {
            ActionSet::Ball { v_max } => self.log_normalizer_ball(situation, task, *v_max),
            ActionSet::Discrete(list) => {
                let mut acc = LogSumExp::default();
                for a in list {
                    acc.add(self.log_weight(situation, task, a), 1.0);
                }
                acc.value()
            }
        }
    }

    /// Whether the likelihood reads the input history (re-scoring on a live swap
    /// then needs the stored window).
    fn uses_history(&self) -> bool {
        false
    }

    /// What the robot adds to its assistive action to show `task`'s own input, for a
    /// convention whose evidence is a rhythm; `None` (the default) for the others,
    /// which reveal by eq. (opt)'s ratio. The ratio cannot show a rhythm: its
    /// likelihoods' ratio grows without bound with the width of the motion, so every
    /// task's most legible input would be as wide as ε allows (the small wiggle's most
    /// legible input is a wide one in anti-phase), where the operator needs to see
    /// each task's own wiggle. The robot shows it on its own clock
    /// (`situation.elapsed`), whatever the operator does.
    fn demonstration(&self, _situation: &Situation, _task: usize) -> Option<Vector> {
        None
    }
}

/// Normalised log-likelihoods of one action under every task, reusing normalisers.
///
/// `log_normalizers` must come from [`Convention::log_normalizer`] for the same
/// situation and action set; the result is written into `out` (no allocation).
pub fn log_likelihoods_into(
    convention: &dyn Convention,
    situation: &Situation,
    action: &Vector,
    log_normalizers: &[f64],
    out: &mut [f64],
) {
    for (i, (o, z)) in out.iter_mut().zip(log_normalizers).enumerate() {
        *o = convention.log_weight(situation, i, action) - z;
    }
}

/// Fills `out[i]` with the log-normaliser of task `i`.
pub fn log_normalizers_into(
    convention: &dyn Convention,
    situation: &Situation,
    actions: &ActionSet,
    out: &mut [f64],
) {
    for (i, o) in out.iter_mut().enumerate() {
        *o = convention.log_normalizer(situation, i, actions);
    }
}

/// `cos∠(a, w)`, with the cosine of a zero vector taken as 0.
pub(crate) fn cosine(a: &Vector, w: &Vector) -> f64 {
    match (a.normalized(), w.normalized()) {
        (Some(u), Some(v)) => u.dot(&v).clamp(-1.0, 1.0),
        _ => 0.0,
    }
}

/// Gradient of `cos∠(a, w)` in `a` (zero at `a = 0` or `w = 0`).
pub(crate) fn cosine_gradient(a: &Vector, w: &Vector) -> Vector {
    let n = a.norm();
    match (a.normalized(), w.normalized()) {
        (Some(u), Some(v)) => (v - u * u.dot(&v)) * (1.0 / n),
        _ => Vector::zeros(a.dim()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::log_ball_integral;
    use crate::task::TaskKind;

    fn tasks2() -> Vec<Task> {
        vec![
            Task::reach("soup", Vector::new2(0.7, 0.3)),
            Task::reach("notepad", Vector::new2(0.7, -0.3)),
            Task {
                name: "drawer".into(),
                kind: TaskKind::Axis {
                    handle: Vector::new2(-0.75, 0.02),
                    axis: Vector::new2(-1.0, 0.0),
                    stroke: 0.2,
                    capture_radius: 0.05,
                },
                grasp: false,
                tolerance: crate::task::DEFAULT_TOLERANCE,
            },
        ]
    }

    fn specs() -> Vec<ConventionSpec> {
        vec![
            ConventionSpec::Boltzmann { beta: 20.0 },
            ConventionSpec::Cosine { beta: 8.0 },
            ConventionSpec::Directional {
                beta: 5.0,
                directions: vec![
                    Vector::new2(0.0, 1.0),
                    Vector::new2(0.0, -1.0),
                    Vector::new2(-1.0, 0.0),
                ],
            },
            ConventionSpec::Amplitude {
                beta: 40.0,
                axis: Vector::new2(0.0, 1.0),
                amplitudes: vec![0.01, 0.04, 0.02],
                window: 8,
                period_s: 0.5,
            },
        ]
    }

    /// Every convention's normaliser over the ball must match a direct cubature of its
    /// weight, so that exp(log-likelihood) integrates to one.
    #[test]
    fn every_convention_normalises_over_the_ball_and_discrete_sets() {
        let tasks = tasks2();
        let mut history = InputHistory::with_capacity(16);
        for k in 0..6 {
            history.push(Vector::new2(
                0.0,
                0.02 * if k % 2 == 0 { 1.0 } else { -1.0 },
            ));
        }
        let situation = Situation {
            state: Vector::new2(-0.8, 0.0),
            dt: 1.0,
            elapsed: 0.0,
            tasks: &tasks,
            history: &history,
        };
        let v_max = 0.05;
        for spec in specs() {
            let conv = spec.build(&tasks).unwrap();
            for t in 0..tasks.len() {
                let z = conv.log_normalizer(&situation, t, &ActionSet::Ball { v_max });
                let total = log_ball_integral(2, v_max, |a| conv.log_weight(&situation, t, a) - z);
                assert!(total.abs() < 5e-3, "{spec:?} task {t}: log ∫π = {total}");
                let list =
                    ActionSet::Discrete(vec![Vector::new2(0.05, 0.0), Vector::new2(0.0, 0.05)]);
                let z = conv.log_normalizer(&situation, t, &list);
                let ActionSet::Discrete(actions) = &list else {
                    unreachable!()
                };
                let sum: f64 = actions
                    .iter()
                    .map(|a| (conv.log_weight(&situation, t, a) - z).exp())
                    .sum();
                assert!((sum - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn gradients_match_finite_differences() {
        let tasks = tasks2();
        let mut history = InputHistory::with_capacity(16);
        history.push(Vector::new2(0.01, 0.015));
        history.push(Vector::new2(0.0, -0.02));
        let situation = Situation {
            state: Vector::new2(-0.8, 0.0),
            dt: 1.0,
            elapsed: 0.0,
            tasks: &tasks,
            history: &history,
        };
        let a = Vector::new2(0.031, 0.017);
        let h = 1e-7;
        for spec in specs() {
            let conv = spec.build(&tasks).unwrap();
            for t in 0..tasks.len() {
                let g = conv.log_weight_gradient(&situation, t, &a);
                for i in 0..2 {
                    let e = Vector::unit(2, i) * h;
                    let fd = (conv.log_weight(&situation, t, &(a + e))
                        - conv.log_weight(&situation, t, &(a - e)))
                        / (2.0 * h);
                    assert!(
                        (fd - g.get(i)).abs() < 1e-4 * (1.0 + fd.abs()),
                        "{spec:?} task {t} axis {i}: {fd} vs {}",
                        g.get(i)
                    );
                }
            }
        }
    }
}
