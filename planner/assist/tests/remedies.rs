//! The paper's two proposed remedies in the service's own tick: adaptive ε falls for an
//! operator who adopts the robot's demonstration and rises for one who stays direct;
//! the fighting detector fires on an operator who cancels the guidance, once they have
//! mirrored the demonstration for two reaches (each judged against the goal it ended
//! at), and not on a direct one, a follower or one who tries the other side far wider
//! or at half the mirror's angle.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::adaptation::{AdaptiveEpsilon, FightingDetector};
use convey_assist::assistance::{AssistanceConfig, SharedAutonomy};
use convey_assist::reveal::OptimizerSettings;
use convey_math::{Task, Vector};

const DT: f64 = 0.01;
const START: Vector = Vector::new2(0.5, 0.0);
const CAN: Vector = Vector::new2(0.89, 0.35);
const NOTEPAD: Vector = Vector::new2(0.89, -0.35);

fn config() -> AssistanceConfig {
    AssistanceConfig {
        adaptive_epsilon: Some(AdaptiveEpsilon::default()),
        fighting: Some(FightingDetector::default()),
        ..AssistanceConfig::paper_defaults()
    }
}

fn planner() -> SharedAutonomy {
    let tasks = vec![
        Task::reach("soup_can", CAN),
        Task::reach("notepad", NOTEPAD),
    ];
    SharedAutonomy::new(tasks, config(), OptimizerSettings::REAL_TIME).unwrap()
}

/// One reach from the start pushing straight at `goal` at 0.2 m/s, ended where it got
/// to; whether the detector fired.
fn straight_reach(p: &mut SharedAutonomy, goal: Vector) -> bool {
    p.reset();
    let mut s = START;
    for _ in 0..600 {
        if s.distance(&goal) < 0.02 {
            break;
        }
        let out = p
            .tick(s, (goal - s).normalized().unwrap() * 0.2, DT)
            .unwrap();
        s += out.blended * DT;
    }
    assert!(s.distance(&goal) < 0.03, "ended at {s:?}");
    p.end_reach(&s)
}

/// How an operator answers what the robot demonstrated in their last reach, reaching
/// for the soup can at 0.2 m/s at one angle per reach: from the line to the can as it
/// is now (steering), or from the line at the reach's start with the stick held in one
/// direction while that still brings them closer, then straight at the can (as the
/// study's operators and the station's model operators do): `direct`, the robot's angle (adopting it), its mirror image about
/// the line (cancelling it), 80° to the other side, or the other side at half the
/// angle. In the first reach, with nothing shown yet, every one pushes straight.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Operator {
    Direct,
    Adopter,
    Canceller,
    WideOtherSide,
    /// The other side at half the angle shown.
    HalfMirror,
}

/// The signed angle from `line` to `a` in the plane (counter-clockwise positive).
fn signed_angle(line: Vector, a: Vector) -> f64 {
    let cross = line.get(0) * a.get(1) - line.get(1) * a.get(0);
    cross.atan2(line.dot(&a))
}

/// `v` turned by `angle` in the plane.
fn turned(v: Vector, angle: f64) -> Vector {
    let (sin, cos) = angle.sin_cos();
    Vector::new2(
        v.get(0) * cos - v.get(1) * sin,
        v.get(0) * sin + v.get(1) * cos,
    )
}

/// Runs `reaches` reaches, each ended where it got to; returns ε's last scale and the
/// (reach, input) on which the detector fired, if it did.
fn drive(operator: Operator, reaches: usize, hold: bool) -> (f64, Option<(usize, u32)>) {
    let mut p = planner();
    let goal = CAN;
    let mut inputs = 0u32;
    let mut fired = None;
    let mut scale = 1.0;
    let mut shown: Option<f64> = None;
    for reach in 0..reaches {
        p.reset();
        let held = match (operator, shown) {
            (_, None) | (Operator::Direct, _) => 0.0,
            (Operator::Adopter, Some(a)) => a,
            (Operator::Canceller, Some(a)) => -a,
            (Operator::WideOtherSide, Some(a)) => -80f64.to_radians().copysign(a),
            (Operator::HalfMirror, Some(a)) => -a / 2.0,
        };
        let mut s = START;
        let (mut angles, mut n) = (0.0, 0u32);
        let stick = turned((goal - s).normalized().unwrap(), held);
        let mut straight = false;
        for _ in 0..600 {
            if s.distance(&goal) < 0.02 || s.distance(&NOTEPAD) < 0.02 {
                break;
            }
            let toward = (goal - s).normalized().unwrap();
            straight |= stick.dot(&toward) <= 0.0;
            let push = match (hold, straight) {
                (false, _) => turned(toward, held),
                (true, false) => stick,
                (true, true) => toward,
            };
            let out = p.tick(s, push * 0.2, DT).unwrap();
            inputs += 1;
            if out.fighting_detected_now {
                fired.get_or_insert((reach, inputs));
            }
            scale = out.epsilon_scale;
            // What the robot showed for the can, while it helped with the can.
            if out.theta_star == 0 && s.distance(&goal) > 0.06 && out.robot_action.norm() > 1e-9 {
                angles += signed_angle(toward, out.robot_action);
                n += 1;
            }
            s += out.blended * DT;
        }
        // Pushing 80° to the other side ends at the notepad; every other operator
        // gets to the can.
        if operator != Operator::WideOtherSide {
            assert!(
                s.distance(&goal) < 0.03,
                "{operator:?}: reach {reach} ended at {s:?}"
            );
        }
        if n > 0 {
            shown = Some(angles / f64::from(n));
        }
        if p.end_reach(&s) {
            fired.get_or_insert((reach, inputs));
        }
    }
    (scale, fired)
}

#[test]
fn adaptive_epsilon_falls_for_an_adopter_and_rises_for_a_direct_operator() {
    let (adopter, _) = drive(Operator::Adopter, 3, false);
    let (direct, _) = drive(Operator::Direct, 3, false);
    assert!(adopter < 0.8, "adopter's ε scale {adopter}");
    assert!(direct > 1.5, "direct operator's ε scale {direct}");
}

/// The first reach shows the demonstration (nothing is scored: nothing was seen
/// before it); the next ones mirror it, and the second of them fires it when the third
/// reach ends at the can. Pushing to the other side at half the angle shown, or far
/// wider, is no mirror of it.
#[test]
fn the_detector_fires_on_a_canceller_in_the_second_reach_after_a_demonstration_only() {
    let (_, canceller) = drive(Operator::Canceller, 5, true);
    let (reach, _) = canceller.expect("the detector fires on a canceller");
    assert_eq!(reach, 2, "fired in reach {reach} (0-based)");
    for operator in [
        Operator::Direct,
        Operator::Adopter,
        Operator::WideOtherSide,
        Operator::HalfMirror,
    ] {
        let (_, fired) = drive(operator, 6, true);
        assert_eq!(fired, None, "{operator:?}");
    }
}

/// A layout switched live: what the robot showed for the can stays with the can,
/// wherever it is listed, and demonstrates nothing for another object in its place —
/// the first reach for that one is not judged, and shows its own.
#[test]
fn a_demonstration_stays_with_its_object_when_the_layout_changes() {
    let mut p = planner();
    assert!(!straight_reach(&mut p, CAN));
    assert!(
        p.measures().was_demonstrated(0),
        "the can's exaggeration was shown"
    );
    assert!(!straight_reach(&mut p, CAN));
    let judged = p.measures().judged_reaches;
    assert_eq!(judged, 1, "the second reach was judged against the first's");
    // The same two objects, listed the other way round: the can's is kept, as task 1.
    let swapped = vec![
        Task::reach("notepad", NOTEPAD),
        Task::reach("soup_can", CAN),
    ];
    p.set_tasks(swapped, config()).unwrap();
    assert!(!p.measures().was_demonstrated(0) && p.measures().was_demonstrated(1));
    // Other objects: nothing was shown for them.
    let (cup, book) = (Vector::new2(0.75, -0.4), Vector::new2(0.75, 0.4));
    p.set_tasks(
        vec![Task::reach("cup", cup), Task::reach("book", book)],
        config(),
    )
    .unwrap();
    assert!(!p.measures().was_demonstrated(0) && !p.measures().was_demonstrated(1));
    assert!(!straight_reach(&mut p, cup));
    assert_eq!(
        p.measures().judged_reaches,
        judged,
        "judged against the can's"
    );
    assert!(p.measures().was_demonstrated(0), "the cup's was shown");
    // Another convention shows something else: what the old one showed is gone.
    let mut other = config();
    other.convention = convey_math::ConventionSpec::Cosine { beta: 7.5 };
    assert_ne!(other.convention, config().convention);
    p.set_config(other).unwrap();
    assert!(!p.measures().was_demonstrated(0));
}
