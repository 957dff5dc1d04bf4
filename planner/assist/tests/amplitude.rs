//! The sinusoidal amplitude convention in the service's own tick: a steady wiggle at a
//! task's amplitude is read as that task with the default window, at the control
//! rates the service runs at, a straight push is no evidence, and the robot shows each
//! task's own wiggle — on its own clock, also while the operator is carried.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::assistance::{AssistanceConfig, Condition, SharedAutonomy, TickOutput};
use convey_assist::reveal::OptimizerSettings;
use convey_math::{ConventionSpec, Task, TaskKind, Vector};

const AMPLITUDES: [f64; 2] = [0.04, 0.12];
const PERIOD_S: f64 = 0.5;
/// A steady wiggle reaches belief 0.9 in its task within a third of a wiggle once half
/// a wiggle has been seen (no fit is trusted on less: a steady sideways push would
/// pass for one), whatever its phase: 41 inputs at 100 Hz, 208 at 500 Hz (measured:
/// 28–39 and 129–152).
fn within_inputs(dt: f64) -> u32 {
    (PERIOD_S / dt * (0.5 + 1.0 / 3.0)) as u32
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

/// `c + p·cos ωt + q·sin ωt` fitted to `(t, y)` by least squares: `(c, √(p² + q²))`.
#[allow(clippy::needless_range_loop)] // Gaussian elimination reads by index
fn fitted_sinusoid(samples: &[(f64, f64)], omega: f64) -> (f64, f64) {
    let mut m = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for &(t, y) in samples {
        let basis = [1.0, (omega * t).cos(), (omega * t).sin()];
        for i in 0..3 {
            r[i] += basis[i] * y;
            for j in 0..3 {
                m[i][j] += basis[i] * basis[j];
            }
        }
    }
    // Gaussian elimination on the 3×3 normal equations.
    for col in 0..3 {
        let pivot = m[col][col];
        for row in col + 1..3 {
            let f = m[row][col] / pivot;
            for k in col..3 {
                m[row][k] -= f * m[col][k];
            }
            r[row] -= f * r[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..3).rev() {
        let known: f64 = (row + 1..3).map(|k| m[row][k] * x[k]).sum();
        x[row] = (r[row] - known) / m[row][row];
    }
    (x[0], x[1].hypot(x[2]))
}

/// The operator wiggles at `task`'s amplitude until θ* is that task, then lets go of
/// the stick (the deadman held: the robot carries them); the robot's revealing
/// action meanwhile, as `(time, lateral)`, over two wiggles.
fn carried_demonstration(task: usize, dt: f64) -> Vec<(f64, f64)> {
    let mut planner = planner(Condition::Ours);
    let mut s = Vector::new2(0.2, 0.0);
    let omega = std::f64::consts::TAU / PERIOD_S;
    let mut t = 0.0;
    while planner.belief().probability(task) < 0.9 {
        assert!(t < 2.0, "task {task}: the wiggle was not read within 2 s");
        let human = Vector::new2(0.2, AMPLITUDES[task] * (omega * t).sin());
        s += planner.tick(s, human, dt).unwrap().blended * dt;
        t += dt;
    }
    let mut shown = Vec::new();
    for _ in 0..(2.0 * PERIOD_S / dt) as u32 {
        let out = planner.tick(s, Vector::zeros(2), dt).unwrap();
        assert_eq!(out.theta_star, task);
        assert!(out.epsilon > 0.0, "ε decayed: the arm is too near the goal");
        shown.push((t, out.robot_action.get(1)));
        s += out.blended * dt;
        t += dt;
    }
    shown
}

/// The robot shows each task's own wiggle: its revealing action's lateral part is a
/// sinusoid of that task's amplitude and of the convention's period, on its own clock,
/// and it keeps showing it while the operator, carried, gives no input at all.
#[test]
fn the_robot_shows_each_tasks_own_wiggle_and_keeps_it_while_the_operator_is_carried() {
    let omega = std::f64::consts::TAU / PERIOD_S;
    for dt in [0.01, 0.002] {
        for (task, &expected) in AMPLITUDES.iter().enumerate() {
            let shown = carried_demonstration(task, dt);
            let (_, amplitude) = fitted_sinusoid(&shown, omega);
            let ratio = amplitude / expected;
            assert!(
                (0.8..=1.2).contains(&ratio),
                "task {task} at {} Hz: the robot's wiggle is {amplitude:.4} m/s, the \
                 task's {expected} (ratio {ratio:.2})",
                1.0 / dt,
            );
            // A sinusoid, not a constant push to one side: it changes side every
            // half period, four times in two wiggles.
            let sides: Vec<f64> = shown
                .iter()
                .filter(|(_, y)| y.abs() > 0.2 * expected)
                .map(|(_, y)| y.signum())
                .collect();
            let flips = sides.windows(2).filter(|w| w[0] != w[1]).count();
            assert!(
                (3..=5).contains(&flips),
                "task {task}: {flips} changes of side"
            );
        }
    }
}

/// A push with no wiggle carries no evidence, whether straight ahead or with a steady
/// sideways part the size of either task's wiggle (a diagonal approach): the belief
/// stays where it started, at every rate, while the arm moves.
#[test]
fn a_push_without_a_wiggle_is_no_evidence_straight_or_diagonal() {
    for dt in [0.01, 0.002] {
        for sideways in [0.0, 0.03, 0.087, -0.12] {
            let mut planner = planner(Condition::Ours);
            let mut s = Vector::new2(0.2, 0.0);
            for _ in 0..(1.0 / dt) as u32 {
                let push = Vector::new2(0.2, sideways);
                s += planner.tick(s, push, dt).unwrap().blended * dt;
            }
            let drawer = planner.belief().probability(0);
            assert!(
                (drawer - 0.5).abs() < 1e-6,
                "at {} Hz a push {sideways} m/s sideways moved the drawer's belief to {drawer}",
                1.0 / dt
            );
            assert!(s.get(0) > 0.3, "the arm did not move: {s:?}");
        }
    }
}

/// A hand's noise: the stick's direction off by a normal angle of `sd_deg`, drawn
/// afresh each input (the study models' motor noise), from a fixed seed.
struct Hand(u64, f64);

impl Hand {
    fn normal(&mut self) -> f64 {
        // Box–Muller on a 64-bit LCG: portable, and enough for a test's noise.
        let mut uniform = || {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (u, v) = (uniform(), uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    fn push(&mut self, intended: Vector) -> Vector {
        let angle = self.normal() * self.1.to_radians();
        let (s, c) = angle.sin_cos();
        Vector::new2(
            c * intended.get(0) - s * intended.get(1),
            s * intended.get(0) + c * intended.get(1),
        )
    }
}

/// Nor is a straight push with a hand's noise in it (10° sd, twice the study models'
/// mean): over 2 s the drawer's belief stays within 0.5 ± 0.1, at 100 and 500 Hz —
/// while the drawer's own small wiggle, with the models' mean noise (5°), is still
/// read as the drawer within one wiggle. (Before the noise test, the
/// noise's share at the convention's period passed for a small wiggle: the drawer,
/// and a straight push for the soup can never got there, found by `convey-study
/// compare` in the live sessions' part 3.)
#[test]
fn a_hands_noise_is_no_wiggle_and_a_noisy_small_wiggle_still_is() {
    for dt in [0.01, 0.002] {
        for seed in 1..=8u64 {
            let mut hand = Hand(seed, 10.0);
            let mut sa = planner(Condition::Teleop);
            let mut s = Vector::new2(0.2, 0.0);
            let mut widest: f64 = 0.0;
            for _ in 0..(2.0 / dt) as u32 {
                let push = hand.push(Vector::new2(0.2, 0.0));
                s += sa.tick(s, push, dt).unwrap().blended * dt;
                widest = widest.max((sa.belief().probability(0) - 0.5).abs());
            }
            assert!(
                widest < 0.1,
                "at {} Hz, seed {seed}: a noisy straight push moved the drawer's belief by {widest:.3}",
                1.0 / dt
            );
            let mut hand = Hand(seed, 5.0);
            let mut sa = planner(Condition::Teleop);
            let mut s = Vector::new2(0.5, 0.0);
            let omega = std::f64::consts::TAU / PERIOD_S;
            let within = (PERIOD_S / dt) as u32;
            let read_at = (0..2 * within).find(|k| {
                let lateral = AMPLITUDES[0] * (omega * dt * f64::from(*k)).sin();
                let push = hand.push(Vector::new2(0.2, lateral));
                s += sa.tick(s, push, dt).unwrap().blended * dt;
                sa.belief().probability(0) >= 0.9
            });
            assert!(
                read_at.is_some_and(|n| n <= within),
                "at {} Hz, seed {seed}: the drawer's noisy wiggle read after {read_at:?} inputs",
                1.0 / dt
            );
        }
    }
}

/// A planner started under another convention and switched to this one live, with a
/// new task set as `planner/config/change` sends it (the study session's part 3),
/// reads a wiggle as one started under it does: the switch gives it the history the
/// convention needs (it kept the old convention's one input, and so never saw half a
/// wiggle — no evidence, ever, found by `convey-study compare`).
#[test]
fn a_live_switch_to_it_with_a_new_task_set_reads_the_wiggle() {
    let mut switched = SharedAutonomy::new(
        vec![
            Task::reach("soup_can", Vector::new2(0.7, 0.3)),
            Task::reach("notepad", Vector::new2(0.7, -0.3)),
        ],
        AssistanceConfig {
            condition: Condition::Teleop,
            ..AssistanceConfig::paper_defaults()
        },
        OptimizerSettings::REAL_TIME,
    )
    .unwrap();
    let config = planner(Condition::Teleop).config().clone();
    let request: convey_assist::live_config::ConfigRequest = serde_json::from_value(
        serde_json::json!({ "tasks": tasks(), "convention": config.convention }),
    )
    .unwrap();
    request.apply(&mut switched).unwrap();
    for (name, planner) in [
        ("switched", &mut switched),
        ("built", &mut planner(Condition::Teleop)),
    ] {
        let dt = 0.01;
        let omega = std::f64::consts::TAU / PERIOD_S;
        let mut s = Vector::new2(0.5, 0.0);
        let mut read_at = None;
        for k in 0..200u32 {
            if planner.belief().probability(1) >= 0.9 {
                read_at = Some(k);
                break;
            }
            let human = Vector::new2(0.2, AMPLITUDES[1] * (omega * dt * f64::from(k)).sin());
            s += planner.tick(s, human, dt).unwrap().blended * dt;
        }
        assert!(
            read_at.is_some_and(|n| n <= within_inputs(dt)),
            "{name}: the soup can's wiggle read after {read_at:?} inputs"
        );
    }
}
