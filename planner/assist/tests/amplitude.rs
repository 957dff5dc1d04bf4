//! The sinusoidal amplitude convention in the service's own tick: a steady wiggle at a
//! task's amplitude is read as that task with the default window, at the control
//! rates the service runs at, and the robot's revealing action under it oscillates.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::assistance::{AssistanceConfig, Condition, SharedAutonomy, TickOutput};
use convey_assist::reveal::{OptimizerSettings, RevealRequest, RevealingOptimizer, Weighting};
use convey_math::{ActionSet, ConventionSpec, InputHistory, Situation, Task, TaskKind, Vector};

const AMPLITUDES: [f64; 2] = [0.04, 0.12];
const PERIOD_S: f64 = 0.5;
/// A steady wiggle reaches belief 0.9 in its task within a third of one wiggle,
/// whatever its phase: 16 inputs at 100 Hz, 83 at 500 Hz (measured: at most 15 and 43).
fn within_inputs(dt: f64) -> u32 {
    (PERIOD_S / dt / 3.0) as u32
}

fn tasks() -> Vec<Task> {
    vec![
        Task {
            name: "drawer".into(),
            kind: TaskKind::Axis {
                handle: Vector::new2(0.90, 0.04),
                axis: Vector::new2(-1.0, 0.0),
                stroke: 0.10,
                capture_radius: 0.03,
            },
            grasp: false,
            tolerance: convey_math::task::DEFAULT_TOLERANCE,
        },
        Task::reach("soup_can", Vector::new2(0.90, -0.04)),
    ]
}

fn planner(condition: Condition) -> SharedAutonomy {
    let config = AssistanceConfig {
        condition,
        convention: ConventionSpec::Amplitude {
            beta: 125.0,
            axis: Vector::new2(0.0, 1.0),
            amplitudes: AMPLITUDES.to_vec(),
            // The service's default window.
            window: 8,
            period_s: PERIOD_S,
        },
        ..AssistanceConfig::paper_defaults()
    };
    SharedAutonomy::new(tasks(), config, OptimizerSettings::REAL_TIME).unwrap()
}

/// Inputs until the belief in `task` reaches 0.9 for a steady wiggle at its amplitude
/// (forward at 0.2 m/s), the robot only following; `None` if not within 2 s.
fn inputs_to_confidence(task: usize, dt: f64, phase: f64) -> Option<u32> {
    let mut planner = planner(Condition::Teleop);
    let mut s = Vector::new2(0.5, 0.0);
    let omega = std::f64::consts::TAU / PERIOD_S;
    for k in 0..(2.0 / dt) as u32 {
        if planner.belief().probability(task) >= 0.9 {
            return Some(k);
        }
        let lateral = AMPLITUDES[task] * (phase + omega * dt * f64::from(k)).sin();
        let human = Vector::new2(0.2, lateral);
        let out: TickOutput = planner.tick(s, human, dt).unwrap();
        s += out.blended * dt;
    }
    None
}

#[test]
fn a_steady_wiggle_at_each_amplitude_is_read_as_its_task_at_100_and_500_hz() {
    for dt in [0.01, 0.002] {
        for task in 0..2 {
            for phase in [0.0, 1.0, 2.5, 4.0] {
                let inputs = inputs_to_confidence(task, dt, phase);
                assert!(
                    inputs.is_some_and(|n| n <= within_inputs(dt)),
                    "task {task} at {} Hz, phase {phase}: {inputs:?} inputs",
                    1.0 / dt
                );
            }
        }
    }
}

/// Eq. (opt) for the soup can along a straight push that carries no wiggle: the
/// revealing action's lateral side follows the convention's sinusoid.
#[test]
fn the_revealing_action_oscillates_even_when_the_operator_does_not() {
    let tasks = tasks();
    let AssistanceConfig { convention, .. } = planner(Condition::Ours).config().clone();
    let convention = convention.build(&tasks).unwrap();
    for dt in [0.01, 0.002] {
        let mut optimizer = RevealingOptimizer::new(OptimizerSettings::REAL_TIME);
        let mut history = InputHistory::with_capacity(8);
        let mut s = Vector::new2(0.5, 0.0);
        let mut warm = None;
        let mut sides = Vec::new();
        let steps = (2.0 * PERIOD_S / dt) as u32;
        for k in 0..steps {
            let toward = (Vector::new2(0.90, -0.04) - s).normalized().unwrap() * 0.25;
            let revealed = optimizer.solve(&RevealRequest {
                convention: convention.as_ref(),
                situation: Situation {
                    state: s,
                    dt,
                    elapsed: f64::from(k) * dt,
                    tasks: &tasks,
                    history: &history,
                },
                actions: &ActionSet::Ball { v_max: 0.25 },
                target: 1,
                // Unbounded: the convention's own most informative input.
                epsilon: 1e6,
                weighting: Weighting::Uniform,
                belief: None,
                warm_start: warm,
                log_normalizers: None,
            });
            warm = Some(revealed.action);
            let lateral = revealed.action.get(1);
            if lateral.abs() > 1e-3 {
                sides.push(lateral.signum());
            }
            history.push(Vector::new2(0.2, 0.0));
            s += toward * dt;
        }
        let flips = sides.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(
            (3..=6).contains(&flips),
            "at {} Hz the soup can's revealing action changed side {flips} times in two wiggles",
            1.0 / dt
        );
    }
}
