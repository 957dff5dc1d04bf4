//! The paper's two proposed remedies in the service's own tick: adaptive ε falls for an
//! operator who adopts the robot's demonstration and rises for one who stays direct;
//! the fighting detector fires on an operator who cancels the guidance, once they have
//! mirrored the demonstration for three reaches of one task, and not on a direct one,
//! a follower or one who tries the other side far wider than the mirror.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::adaptation::{AdaptiveEpsilon, FightingDetector};
use convey_assist::assistance::{AssistanceConfig, SharedAutonomy};
use convey_assist::reveal::OptimizerSettings;
use convey_math::{Task, Vector};

const DT: f64 = 0.01;
const START: Vector = Vector::new2(0.5, 0.0);

fn planner() -> SharedAutonomy {
    let tasks = vec![
        Task::reach("soup_can", Vector::new2(0.89, 0.10)),
        Task::reach("notepad", Vector::new2(0.89, -0.10)),
    ];
    let config = AssistanceConfig {
        adaptive_epsilon: Some(AdaptiveEpsilon::default()),
        fighting: Some(FightingDetector::default()),
        ..AssistanceConfig::paper_defaults()
    };
    SharedAutonomy::new(tasks, config, OptimizerSettings::REAL_TIME).unwrap()
}

/// How an operator answers the robot's last revealing action, reaching for the soup
/// can at 0.2 m/s: `direct`, copying the robot's side, pushing its mirror image about
/// the line to the goal, or pushing 80° to the other side.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Operator {
    Direct,
    Adopter,
    Canceller,
    WideOtherSide,
}

/// Runs `reaches` reaches; returns ε's last scale and the (reach, input) on which the
/// detector fired, if it did.
fn drive(operator: Operator, reaches: usize) -> (f64, Option<(usize, u32)>) {
    let mut p = planner();
    let goal = Vector::new2(0.89, 0.10);
    let mut inputs = 0u32;
    let mut fired = None;
    let mut scale = 1.0;
    for reach in 0..reaches {
        p.reset();
        let mut s = START;
        let mut shown: Option<Vector> = None;
        for _ in 0..400 {
            if s.distance(&goal) < 0.02 {
                break;
            }
            let toward = (goal - s).normalized().unwrap();
            let side = shown
                .map(|a| a - toward * a.dot(&toward))
                .and_then(|across| across.normalized())
                .unwrap_or(Vector::zeros(2));
            let along = shown.map_or(1.0, |a| a.dot(&toward));
            let across = shown.map_or(0.0, |a| (a - toward * along).norm());
            let human = match operator {
                Operator::Direct => toward,
                Operator::Adopter => (toward + side).normalized().unwrap(),
                Operator::Canceller => (toward * along - side * across)
                    .normalized()
                    .unwrap_or(toward),
                Operator::WideOtherSide if side.norm() > 0.0 => (toward * 80f64.to_radians().cos()
                    - side * 80f64.to_radians().sin())
                .normalized()
                .unwrap(),
                Operator::WideOtherSide => toward,
            } * 0.2;
            let out = p.tick(s, human, DT).unwrap();
            inputs += 1;
            if out.fighting_detected_now {
                fired.get_or_insert((reach, inputs));
            }
            scale = out.epsilon_scale;
            shown = Some(out.robot_action);
            s += out.blended * DT;
        }
    }
    (scale, fired)
}

#[test]
fn adaptive_epsilon_falls_for_an_adopter_and_rises_for_a_direct_operator() {
    let (adopter, _) = drive(Operator::Adopter, 3);
    let (direct, _) = drive(Operator::Direct, 3);
    assert!(adopter < 0.8, "adopter's ε scale {adopter}");
    assert!(direct > 1.5, "direct operator's ε scale {direct}");
}

/// The first reach shows the demonstration (nothing is scored: nothing was seen
/// before it); the next ones mirror it. With one task only, a row of two could be an
/// explorer of that task's other side, so it fires on the third, in the fourth reach.
#[test]
fn the_detector_fires_on_a_canceller_in_the_third_reach_after_a_demonstration_only() {
    let (_, canceller) = drive(Operator::Canceller, 5);
    let (reach, _) = canceller.expect("the detector fires on a canceller");
    assert_eq!(reach, 3, "fired in reach {reach} (0-based)");
    for operator in [Operator::Direct, Operator::Adopter, Operator::WideOtherSide] {
        let (_, fired) = drive(operator, 6);
        assert_eq!(fired, None, "{operator:?}");
    }
}
