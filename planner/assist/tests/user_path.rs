//! The planner's tick on the path a person takes (issue 29): pushing on past the goal,
//! rotating alone after a reset, the gripper at the handle. The arm is integrated
//! kinematically from the blended command, as the executor would follow it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::assistance::{
    AssistanceConfig, Condition, GraspPhase, Gripper, HOLD_DEADBAND, SharedAutonomy,
};
use convey_assist::reveal::OptimizerSettings;
use convey_math::{Blend, ConventionSpec, Task, TaskKind, Vector};

const DT: f64 = 0.01;
const START: [f64; 3] = [0.5, 0.0, 0.4];
const CAN: [f64; 3] = [0.75, 0.35, 0.10];
const NOTEPAD: [f64; 3] = [0.75, -0.35, 0.10];

fn reaching() -> Vec<Task> {
    vec![
        Task::reach("soup_can", Vector::from(CAN)),
        Task::reach("notepad", Vector::from(NOTEPAD)),
    ]
}

/// A person's input at the arm's position and a time.
type Person = fn(Vector, f64) -> Vector;

/// Every convention the service offers, for the can and the notepad, with the input
/// a person following it gives for the can at time `t`: toward the can, the can's
/// direction, or toward the can wiggling at the can's amplitude.
fn conventions() -> Vec<(ConventionSpec, Person)> {
    fn toward_can(s: Vector, _t: f64) -> Vector {
        (Vector::from(CAN) - s).normalized().unwrap() * 0.2
    }
    fn wiggling(s: Vector, t: f64) -> Vector {
        toward_can(s, t) * 0.5
            + Vector::new3(0.0, 1.0, 0.0) * (0.10 * (std::f64::consts::TAU * t / 0.5).sin())
    }
    vec![
        (ConventionSpec::Boltzmann { beta: 100.0 }, toward_can),
        (ConventionSpec::Cosine { beta: 8.0 }, toward_can),
        (
            ConventionSpec::Directional {
                beta: 4.0,
                directions: vec![Vector::new3(0.0, 1.0, 0.0), Vector::new3(0.0, -1.0, 0.0)],
            },
            toward_can,
        ),
        (
            ConventionSpec::Amplitude {
                beta: 125.0,
                axis: Vector::new3(0.0, 1.0, 0.0),
                amplitudes: vec![0.10, 0.03],
                window: 8,
                period_s: 0.5,
            },
            wiggling,
        ),
    ]
}

fn planner(tasks: Vec<Task>, convention: ConventionSpec) -> SharedAutonomy {
    let config = AssistanceConfig {
        convention,
        ..AssistanceConfig::paper_defaults()
    };
    SharedAutonomy::new(tasks, config, OptimizerSettings::REAL_TIME).unwrap()
}

/// Under every convention, an operator who drives to the can and pushes on 2 s past
/// it: the arm comes to rest at the can and holds within 5 mm of it, its speed toward
/// the can never reverses, θ* stays the can and the pushing does not lower the belief
/// in it. (The flange swung 4–5 cm and θ* flipped every 0.3 s under cosine; the belief
/// ended 0.999 on the notepad.)
#[test]
fn pushing_on_past_the_goal_the_arm_holds_there_under_every_convention() {
    for (convention, person) in conventions() {
        let name = convention.name().to_string();
        let mut p = planner(reaching(), convention);
        let mut s = Vector::from(START);
        let goal = Vector::from(CAN);
        let (mut arrived_at, mut t) = (None, 0.0);
        let mut belief_at_arrival = 0.0;
        let mut after: Vec<(Vector, Vector)> = Vec::new();
        while t < 12.0 {
            let out = p.tick(s, person(s, t), DT).unwrap();
            if out.arrived && arrived_at.is_none() {
                arrived_at = Some(t);
                belief_at_arrival = p.belief().probability(0);
            }
            if let Some(at) = arrived_at {
                assert_eq!(
                    out.theta_star,
                    0,
                    "{name}: θ* left the can {:.2} s after arrival",
                    t - at
                );
                after.push((s, out.blended));
                if t > at + 2.0 {
                    break;
                }
            }
            s += out.blended * DT;
            t += DT;
        }
        let at = arrived_at.unwrap_or_else(|| panic!("{name}: never arrived; ended at {s:?}"));
        // Settled from 0.5 s after arrival on: within 5 mm of the can, a range of 5 mm.
        let settled: Vec<Vector> = after.iter().skip(50).map(|(s, _)| *s).collect();
        let worst = settled
            .iter()
            .map(|s| s.distance(&goal))
            .fold(0.0, f64::max);
        assert!(
            worst < 0.005,
            "{name}: {worst} m from the can after arrival at {at:.2} s"
        );
        for (s, v) in &after {
            let toward = (goal - *s).normalized().map_or(0.0, |u| v.dot(&u));
            assert!(
                toward > -1e-3 || s.distance(&goal) < HOLD_DEADBAND,
                "{name}: the arm reversed at the goal ({toward} m/s toward it)"
            );
        }
        assert!(
            p.belief().probability(0) >= belief_at_arrival - 1e-6,
            "{name}: belief {:?}, {belief_at_arrival} on arrival",
            p.belief().probabilities().collect::<Vec<_>>()
        );
    }
}

/// Under the amplitude convention an operator who wiggles to the can and, arrived,
/// pushes on steadily about the way they came is pushing into the goal — no evidence,
/// θ* stays, the arm holds. The same steady push elsewhere is no evidence either: not
/// wiggling is not the small wiggle (it once read as the notepad's, at 0.9 and more).
#[test]
fn a_steady_push_on_into_a_reached_goal_is_no_evidence() {
    let (convention, wiggle) = conventions().pop().unwrap();
    let mut p = planner(reaching(), convention.clone());
    let (mut s, mut t) = (Vector::from(START), 0.0);
    // Forward and down as they came, without its sideways part: within 60° of the
    // way they came, and no wiggle at all.
    let to_can = Vector::from(CAN) - s;
    let way = Vector::new3(to_can.get(0), 0.0, to_can.get(2))
        .normalized()
        .unwrap()
        * 0.1;
    assert!(way.normalized().unwrap().dot(&to_can.normalized().unwrap()) > 0.6);
    while !p.tick(s, wiggle(s, t), DT).unwrap().arrived {
        let out = p.tick(s, wiggle(s, t), DT).unwrap();
        s += out.blended * DT;
        t += 2.0 * DT;
        assert!(t < 12.0, "never arrived: {s:?}");
    }
    let at_the_can = s;
    for _ in 0..200 {
        let out = p.tick(s, way, DT).unwrap();
        assert_eq!(out.theta_star, 0);
        s += out.blended * DT;
    }
    assert!(
        s.distance(&at_the_can) < 0.02,
        "the arm left the can: {s:?}"
    );
    // The same steady push, away from any goal, leaves the belief where it was.
    let mut elsewhere = planner(reaching(), convention);
    let s = Vector::from(START);
    for _ in 0..200 {
        elsewhere.tick(s, way, DT).unwrap();
    }
    assert!(
        (elsewhere.belief().probability(1) - 0.5).abs() < 1e-6,
        "{:?}",
        elsewhere.belief().probabilities().collect::<Vec<_>>()
    );
}

/// Right after a reset the belief is a tie: an operator who only turns the tool (no
/// translation) gets no translation at all, with two tasks or five, whichever blend
/// (it moved 10 cm toward the first task at 3.4 cm/s); and a push is passed on whole.
#[test]
fn at_a_tie_the_robot_adds_no_motion_of_its_own() {
    for n in 2..=5 {
        let tasks: Vec<Task> = (0..n)
            .map(|i| {
                let y = -0.4 + 0.8 * i as f64 / (n - 1) as f64;
                Task::reach(format!("task{i}"), Vector::new3(0.75, y, 0.10))
            })
            .collect();
        for blend in [
            AssistanceConfig::paper_defaults().blend,
            Blend::constant(0.5),
        ] {
            for condition in [Condition::Ours, Condition::NoAssist, Condition::Written] {
                let config = AssistanceConfig {
                    blend,
                    condition,
                    ..AssistanceConfig::paper_defaults()
                };
                let mut p =
                    SharedAutonomy::new(tasks.clone(), config, OptimizerSettings::REAL_TIME)
                        .unwrap();
                p.reset();
                let s = Vector::from(START);
                for _ in 0..200 {
                    let out = p.tick(s, Vector::zeros(3), DT).unwrap();
                    assert_eq!(
                        out.blended,
                        Vector::zeros(3),
                        "{n} tasks, {blend:?}, {condition:?}"
                    );
                    assert_eq!(out.certainty, 0.0);
                }
                let push = Vector::new3(0.0, 0.0, 0.1);
                let out = p.tick(s, push, DT).unwrap();
                assert!(
                    out.certainty < 0.2 && (out.blended - push).norm() < 1e-12,
                    "{n} tasks, {blend:?}: {:?} for a push {push:?} (certainty {})",
                    out.blended,
                    out.certainty
                );
            }
        }
    }
}

/// The grasp layout's can (lift 10 cm) and drawer (pull 15 cm). Driven to the can and
/// left there with the stick centred, the arm holds at the handle while the gripper
/// is open (it lifted from z 0.096 to 0.20); the gripper closes: the arm lifts it; a
/// push toward the drawer during the carry is no evidence (the belief went to the
/// drawer and pulled the arm away); the gripper opens: the interaction ends.
#[test]
fn a_grasp_holds_at_the_handle_until_the_gripper_closes_and_the_carry_is_no_evidence() {
    let tasks = vec![
        Task {
            name: "soup_can".into(),
            kind: TaskKind::Axis {
                handle: Vector::from(CAN),
                axis: Vector::new3(0.0, 0.0, 1.0),
                stroke: 0.10,
                capture_radius: 0.02,
            },
            grasp: true,
            tolerance: 0.02,
        },
        Task {
            name: "drawer".into(),
            kind: TaskKind::Axis {
                handle: Vector::new3(0.80, -0.35, 0.15),
                axis: Vector::new3(-1.0, 0.0, 0.0),
                stroke: 0.15,
                capture_radius: 0.02,
            },
            grasp: true,
            tolerance: 0.02,
        },
    ];
    let mut p = planner(tasks, ConventionSpec::Boltzmann { beta: 100.0 });
    let handle = Vector::from(CAN);
    let mut s = Vector::from(START);
    let step = |p: &mut SharedAutonomy, s: &mut Vector, human: Vector, gripper| {
        let out = p.tick_with_gripper(*s, human, DT, gripper).unwrap();
        *s += out.blended * DT;
        out
    };
    // To the handle, then 2 s with the stick centred and the gripper open.
    for _ in 0..600 {
        let human = (handle - s)
            .normalized()
            .map_or(Vector::zeros(3), |u| u * 0.2);
        if step(&mut p, &mut s, human, Gripper::Open).arrived {
            break;
        }
    }
    let arrival_z = s.get(2);
    let mut highest = arrival_z;
    for _ in 0..200 {
        let out = step(&mut p, &mut s, Vector::zeros(3), Gripper::Open);
        highest = highest.max(s.get(2));
        assert_eq!(out.phase, GraspPhase::Reaching);
    }
    assert!(s.distance(&handle) < 0.005, "not held at the handle: {s:?}");
    assert!(
        highest <= arrival_z + 1e-3,
        "lifted to {highest} (from {arrival_z}) before the grasp"
    );
    let held = step(&mut p, &mut s, Vector::zeros(3), Gripper::Open);
    assert_eq!(
        held.blended,
        Vector::zeros(3),
        "a held arm is still (the gripper may close)"
    );
    // The gripper closes: the robot lifts the can, while the operator pushes toward the
    // drawer; the belief does not move.
    let belief = p.belief().probability(0);
    let drawer = Vector::new3(0.80, -0.35, 0.15);
    for _ in 0..300 {
        let human = (drawer - s).normalized().unwrap() * 0.2;
        let out = step(&mut p, &mut s, human, Gripper::Closed);
        assert_eq!(out.phase, GraspPhase::Carrying(0));
        assert_eq!(out.theta_star, 0);
    }
    assert_eq!(
        p.belief().probability(0),
        belief,
        "the carry was taken as evidence"
    );
    assert!(s.get(2) > handle.get(2) + 0.05, "not lifted: {s:?}");
    // The gripper opens: the interaction ends, the belief starts again.
    let out = step(&mut p, &mut s, Vector::zeros(3), Gripper::Open);
    assert!(out.interaction_ended);
    assert_eq!(out.phase, GraspPhase::Reaching);
    assert_eq!(out.certainty, 0.0);
}

/// A change of mind at a goal: under every convention, an operator drives to the can,
/// pushes on 1 s past it, lets go, then asks for the notepad as that convention reads
/// it — pushing straight at it or 20° to either side, re-aimed as the arm moves, or
/// (amplitude) wiggling at the notepad's amplitude. θ* leaves the can within 1.5 s
/// and the arm is at the notepad within 8 s. (Held at the can, the arm stayed there
/// for good: from 1.9 mm past the can, a push straight at the notepad read as the
/// can's best input; one 20° off read as pushing on into the can.)
#[test]
fn at_a_goal_asking_for_another_one_leaves_for_it_under_every_convention() {
    for (convention, person) in conventions() {
        let name = convention.name().to_string();
        let wiggles = matches!(convention, ConventionSpec::Amplitude { .. });
        let offsets: &[f64] = if wiggles { &[0.0] } else { &[-20.0, 0.0, 20.0] };
        for &offset_deg in offsets {
            let mut p = planner(reaching(), convention.clone());
            let (mut s, mut t) = (Vector::from(START), 0.0);
            let mut arrived_at = None;
            while arrived_at.is_none_or(|at| t < at + 1.0) {
                let out = p.tick(s, person(s, t), DT).unwrap();
                if out.arrived && arrived_at.is_none() {
                    arrived_at = Some(t);
                }
                s += out.blended * DT;
                t += DT;
                assert!(t < 12.0, "{name}: never arrived at the can: {s:?}");
            }
            // At rest within the hold's deadband, on the side away from the notepad
            // (where the stack's arm stopped: 1.9 mm past the can).
            s = Vector::from(CAN) + Vector::new3(0.0, 0.0019, 0.0);
            for _ in 0..50 {
                let out = p.tick(s, Vector::zeros(3), DT).unwrap();
                assert!(out.arrived && out.theta_star == 0, "{name}: not held");
                assert_eq!(out.blended, Vector::zeros(3), "{name}: the hold moves");
            }
            let (cos, sin) = (offset_deg.to_radians().cos(), offset_deg.to_radians().sin());
            let for_the_notepad = |s: Vector, t: f64| {
                if wiggles {
                    return Vector::new3(0.0, 1.0, 0.0)
                        * (0.03 * (std::f64::consts::TAU * t / 0.5).sin());
                }
                let u = (Vector::from(NOTEPAD) - s).normalized().unwrap();
                Vector::new3(
                    cos * u.get(0) - sin * u.get(1),
                    sin * u.get(0) + cos * u.get(1),
                    u.get(2),
                ) * 0.2
            };
            let (mut left_after, mut there_after) = (None, None);
            let mut since = 0.0;
            while since < 8.0 && there_after.is_none() {
                let out = p.tick(s, for_the_notepad(s, t), DT).unwrap();
                if out.theta_star == 1 && left_after.is_none() {
                    left_after = Some(since);
                }
                s += out.blended * DT;
                t += DT;
                since += DT;
                if s.distance(&Vector::from(NOTEPAD)) <= 0.02 {
                    there_after = Some(since);
                }
            }
            let case = format!("{name}, {offset_deg:+}°");
            let left = left_after.unwrap_or_else(|| {
                panic!(
                    "{case}: θ* never left the can (belief {:?}, arm at {s:?})",
                    p.belief().probabilities().collect::<Vec<_>>()
                )
            });
            assert!(left < 1.5, "{case}: θ* left the can only after {left:.2} s");
            let there = there_after
                .unwrap_or_else(|| panic!("{case}: not at the notepad after 8 s: {s:?}"));
            eprintln!("{case}: θ* the notepad after {left:.2} s, at it after {there:.2} s");
        }
    }
}
