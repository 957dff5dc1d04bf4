//! The arm's own geometry as capsules along its kinematic chain (one per link, on the
//! line between successive joint origins), their clearance to the table plane, to
//! each other and to fixed objects in the workspace (capsules too), and how fast each
//! clearance closes for given joint velocities. The
//! executor's collision guard slows motion that closes a clearance toward its margin
//! and stops it there, while motion that opens it is left alone.
//!
//! The capsules follow the DH centre lines of the chain read from the URDF (the
//! shipped URDFs have no collision shapes), with radii that cover a UR10's links. The
//! real upper arm and forearm sit a little off those lines (the shoulder offset that
//! the DH model folds into d4), which the radii and the margin have to absorb.

use crate::{Chain, DOF, Frames, Joints};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// One end of a capsule's segment: the base origin, a joint's origin, the flange, or a
/// point on the flange's axis beyond it (a tool's end).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Anchor {
    /// The base frame's origin (on the table).
    Base,
    /// Joint `i`'s origin.
    Joint(usize),
    /// The flange.
    Tip,
    /// This far (m) from the flange along its z axis (out of the flange).
    AlongTool(f64),
}

/// A capsule: the points within `radius` of the segment between two anchors, moving
/// with link `link` (the joint whose motion, with those before it, moves it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// Its name in messages and tests.
    pub name: &'static str,
    /// The link it moves with (0-based joint index).
    pub link: usize,
    /// One end of its segment.
    pub from: Anchor,
    /// The other end.
    pub to: Anchor,
    /// Its radius (m).
    pub radius: f64,
}

/// How many capsules the arm is made of.
pub const CAPSULES: usize = 6;

/// The UR10's and UR10e's links (the same radii serve both).
pub const UR_CAPSULES: [Capsule; CAPSULES] = [
    Capsule {
        name: "base",
        link: 0,
        from: Anchor::Base,
        to: Anchor::Joint(1),
        radius: 0.09,
    },
    Capsule {
        name: "upper arm",
        link: 1,
        from: Anchor::Joint(1),
        to: Anchor::Joint(2),
        radius: 0.075,
    },
    Capsule {
        name: "forearm",
        link: 2,
        from: Anchor::Joint(2),
        to: Anchor::Joint(3),
        radius: 0.06,
    },
    Capsule {
        name: "wrist 1",
        link: 3,
        from: Anchor::Joint(3),
        to: Anchor::Joint(4),
        radius: 0.055,
    },
    Capsule {
        name: "wrist 2",
        link: 4,
        from: Anchor::Joint(4),
        to: Anchor::Joint(5),
        radius: 0.055,
    },
    Capsule {
        name: "flange",
        link: 5,
        from: Anchor::Joint(5),
        to: Anchor::Tip,
        radius: 0.04,
    },
];

/// The capsule pairs that can meet. Neighbours touch at their shared joint, and two
/// pairs keep the same distance in every pose (forearm and wrist 2: 0.049 m; wrist 1
/// and flange: 0.021 m, over 200 000 random poses), so those are left out, as an SRDF
/// would leave them out.
pub const SELF_PAIRS: [(usize, usize); 8] = [
    (0, 2),
    (0, 3),
    (0, 4),
    (0, 5),
    (1, 3),
    (1, 4),
    (1, 5),
    (2, 5),
];

/// The capsules that are kept above the table (all but the base, which stands on it).
pub const ABOVE_TABLE: [usize; 5] = [1, 2, 3, 4, 5];

/// The capsules that are kept clear of objects: all but the base, which does not move
/// (an object is placed clear of it).
pub const MOVING: [usize; 5] = ABOVE_TABLE;

/// The capsule that may touch an object to grasp (the flange: what carries the tool).
pub const GRASPING: usize = CAPSULES - 1;

/// A tool on the flange (a gripper): a capsule from the flange `length` m out along
/// its axis. It moves with the last joint, is kept above the table and clear of the
/// links it can meet ([`TOOL_PAIRS`]) and of objects, but an object to grasp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tool {
    /// How far it reaches beyond the flange (m).
    pub length: f64,
    /// Its radius (m).
    pub radius: f64,
}

impl Tool {
    /// Its capsule.
    pub fn capsule(&self) -> Capsule {
        Capsule {
            name: "tool",
            link: DOF - 1,
            from: Anchor::Tip,
            to: Anchor::AlongTool(self.length),
            radius: self.radius,
        }
    }
}

/// The links a tool can meet: those the flange can, and wrist 1 (the flange's distance
/// to it is fixed, a tool's is not: it swings with wrist 2).
pub const TOOL_PAIRS: [usize; 4] = [0, 1, 2, 3];

/// A fixed object in the workspace, as a capsule: the points within `radius` of the
/// segment `from`–`to` (base frame, m; `from` = `to` is a sphere, a vertical segment a
/// can with rounded ends).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Its name in messages.
    pub name: String,
    /// One end of its segment.
    pub from: [f64; 3],
    /// The other end.
    pub to: [f64; 3],
    /// Its radius (m).
    pub radius: f64,
    /// An object to grasp: the flange may reach it, the other links are kept clear.
    #[serde(default)]
    pub graspable: bool,
}

impl Obstacle {
    /// A fixed object that is not to be grasped.
    pub fn fixed(name: &str, from: [f64; 3], to: [f64; 3], radius: f64) -> Obstacle {
        Obstacle {
            name: name.into(),
            from,
            to,
            radius,
            graspable: false,
        }
    }

    /// This object, to be grasped (the flange may reach it).
    pub fn to_grasp(self) -> Obstacle {
        Obstacle {
            graspable: true,
            ..self
        }
    }

    /// Why it is not a usable shape (non-finite, or not a positive radius), if it is not.
    pub fn check(&self) -> Result<(), String> {
        if !self.from.iter().chain(&self.to).all(|v| v.is_finite()) {
            return Err(format!(
                "obstacle {:?}: from and to must be finite",
                self.name
            ));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(format!(
                "obstacle {:?}: radius must be > 0, got {}",
                self.name, self.radius
            ));
        }
        Ok(())
    }

    /// Whether capsule `i` of [`UR_CAPSULES`] is kept clear of it.
    pub fn guards(&self, i: usize) -> bool {
        MOVING.contains(&i) && !(self.graspable && i == GRASPING)
    }
}

/// The clearance between `capsule` and the fixed `obstacle`, and how fast it closes
/// under `qd`.
pub fn to_obstacle(
    chain: &Chain,
    frames: &Frames,
    capsule: &Capsule,
    obstacle: &Obstacle,
    qd: &Joints,
) -> Clearance {
    let (a0, a1) = segment(frames, capsule);
    let ends = (Point3::from(obstacle.from), Point3::from(obstacle.to));
    let radii = capsule.radius + obstacle.radius;
    clearance_of((a0, a1), ends, radii, |pa, _| {
        chain.point_velocity(frames, capsule.link, pa, qd)
    })
}

/// The clearance between two capsules given by their segments and summed radii, and
/// how fast it closes: `approach(pa, pb)` is the velocity of the first capsule's
/// closest point relative to the second's (toward the second closes the gap).
fn clearance_of(
    a: (Point3<f64>, Point3<f64>),
    b: (Point3<f64>, Point3<f64>),
    radii: f64,
    approach: impl FnOnce(&Point3<f64>, &Point3<f64>) -> Vector3<f64>,
) -> Clearance {
    let (pa, pb) = closest_points(&a.0, &a.1, &b.0, &b.1);
    let gap = pb - pa;
    let centre_distance = gap.norm();
    let distance = centre_distance - radii;
    if centre_distance < 1e-9 {
        // Axes crossing: no direction to open along; count it as closing.
        return Clearance {
            distance,
            closing_speed: f64::INFINITY,
        };
    }
    Clearance {
        distance,
        closing_speed: (gap / centre_distance).dot(&approach(&pa, &pb)),
    }
}

/// A clearance and how fast it closes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// Surface-to-surface distance (m; negative when they overlap).
    pub distance: f64,
    /// How fast it shrinks for the joint velocities given (m/s; negative: it opens).
    pub closing_speed: f64,
}

/// The segment of `capsule` in the base frame.
pub fn segment(frames: &Frames, capsule: &Capsule) -> (Point3<f64>, Point3<f64>) {
    (anchor(frames, capsule.from), anchor(frames, capsule.to))
}

fn anchor(frames: &Frames, anchor: Anchor) -> Point3<f64> {
    match anchor {
        Anchor::Base => Point3::origin(),
        Anchor::Joint(i) => frames.joint[i.min(DOF - 1)].translation.vector.into(),
        Anchor::Tip => frames.tip.translation.vector.into(),
        Anchor::AlongTool(length) => {
            let out = frames.tip.rotation * Vector3::z() * length;
            (frames.tip.translation.vector + out).into()
        }
    }
}

/// The clearance between capsules `a` and `b` and how fast it closes under `qd`.
pub fn between(chain: &Chain, frames: &Frames, a: &Capsule, b: &Capsule, qd: &Joints) -> Clearance {
    let radii = a.radius + b.radius;
    clearance_of(segment(frames, a), segment(frames, b), radii, |pa, pb| {
        chain.point_velocity(frames, a.link, pa, qd) - chain.point_velocity(frames, b.link, pb, qd)
    })
}

/// The clearance of the self pair `(i, j)` of [`UR_CAPSULES`] and how fast it closes.
pub fn of_pair(chain: &Chain, frames: &Frames, (i, j): (usize, usize), qd: &Joints) -> Clearance {
    between(chain, frames, &UR_CAPSULES[i], &UR_CAPSULES[j], qd)
}

/// The clearance between `capsule` and the plane z = `table_z`, and how fast it closes
/// (at its lower end).
pub fn above_plane(
    chain: &Chain,
    frames: &Frames,
    capsule: &Capsule,
    table_z: f64,
    qd: &Joints,
) -> Clearance {
    let [a, b] = ends_above_plane(chain, frames, capsule, table_z, qd);
    if a.distance <= b.distance { a } else { b }
}

/// The clearance of each end of `capsule` above the plane z = `table_z` and how fast it
/// closes. A guard watches both: the lower end can change over (an upper arm passing
/// the horizontal), and the end that is about to be the lower one may be closing fast.
pub fn ends_above_plane(
    chain: &Chain,
    frames: &Frames,
    capsule: &Capsule,
    table_z: f64,
    qd: &Joints,
) -> [Clearance; 2] {
    let (p0, p1) = segment(frames, capsule);
    [p0, p1].map(|end| Clearance {
        distance: end.z - capsule.radius - table_z,
        closing_speed: -chain.point_velocity(frames, capsule.link, &end, qd).z,
    })
}

/// The closest points of segments p0–p1 and q0–q1 (clamped to both segments;
/// degenerate segments are points).
pub fn closest_points(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> (Point3<f64>, Point3<f64>) {
    let d1: Vector3<f64> = p1 - p0;
    let d2: Vector3<f64> = q1 - q0;
    let r = p0 - q0;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    const TINY: f64 = 1e-12;
    let (s, t) = if a <= TINY && e <= TINY {
        (0.0, 0.0)
    } else if a <= TINY {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= TINY {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denominator = a * e - b * b;
            // Parallel segments: any s; take 0 and let t follow.
            let mut s = if denominator > TINY {
                ((b * f - c * e) / denominator).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (p0 + d1 * s, q0 + d2 * t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ArmModel, DEFAULT_HOME_POSITION, DEFAULT_HOME_SEED, home_joints};
    use proptest::prelude::*;

    fn point(v: [f64; 3]) -> Point3<f64> {
        Point3::from(v)
    }

    #[test]
    fn closest_points_of_known_segments() {
        // Crossing at right angles 1 apart.
        let (a, b) = closest_points(
            &point([-1.0, 0.0, 0.0]),
            &point([1.0, 0.0, 0.0]),
            &point([0.0, -1.0, 1.0]),
            &point([0.0, 1.0, 1.0]),
        );
        assert!((a - point([0.0, 0.0, 0.0])).norm() < 1e-12);
        assert!((b - point([0.0, 0.0, 1.0])).norm() < 1e-12);
        // Parallel, overlapping: distance 2.
        let (a, b) = closest_points(
            &point([0.0, 0.0, 0.0]),
            &point([2.0, 0.0, 0.0]),
            &point([1.0, 2.0, 0.0]),
            &point([3.0, 2.0, 0.0]),
        );
        assert!(((b - a).norm() - 2.0).abs() < 1e-12);
        // End to end.
        let (a, b) = closest_points(
            &point([0.0, 0.0, 0.0]),
            &point([1.0, 0.0, 0.0]),
            &point([2.0, 0.0, 0.0]),
            &point([3.0, 1.0, 0.0]),
        );
        assert!((a - point([1.0, 0.0, 0.0])).norm() < 1e-12);
        assert!((b - point([2.0, 0.0, 0.0])).norm() < 1e-12);
    }

    proptest! {
        /// No pair of points on the two segments is closer than the closest points.
        #[test]
        fn the_closest_points_are_closest(
            ends in prop::array::uniform4(prop::array::uniform3(-1.0f64..1.0)),
            samples in prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), 50),
        ) {
            let [p0, p1, q0, q1] = ends.map(point);
            let (a, b) = closest_points(&p0, &p1, &q0, &q1);
            let best = (b - a).norm();
            for (s, t) in samples {
                let x = p0 + (p1 - p0) * s;
                let y = q0 + (q1 - q0) * t;
                prop_assert!((y - x).norm() >= best - 1e-9);
            }
        }

        /// The closing speed is the clearance's rate of change.
        #[test]
        fn the_closing_speed_is_the_rate_of_change(
            q in prop::array::uniform6(-3.0f64..3.0),
            qd in prop::array::uniform6(-1.0f64..1.0),
        ) {
            let chain = ArmModel::Ur10.chain().unwrap();
            let frames = chain.forward(&q);
            let h = 1e-6;
            let mut later = q;
            for i in 0..DOF {
                later[i] += qd[i] * h;
            }
            let after = chain.forward(&later);
            for (i, j) in SELF_PAIRS {
                let (a, b) = (&UR_CAPSULES[i], &UR_CAPSULES[j]);
                let now = between(&chain, &frames, a, b, &qd);
                let next = between(&chain, &after, a, b, &qd);
                let rate = -(next.distance - now.distance) / h;
                // Where the closest points jump (segments nearly parallel) the rate
                // is not defined; skip those.
                if now.closing_speed.is_finite() && (rate - now.closing_speed).abs() > 1e-3 {
                    let (a0, a1) = segment(&frames, a);
                    let (b0, b1) = segment(&frames, b);
                    let parallel = (a1 - a0).normalize().cross(&(b1 - b0).normalize()).norm() < 1e-3;
                    prop_assert!(parallel, "{} / {}: {rate} vs {}", a.name, b.name, now.closing_speed);
                }
            }
            // The same for a fixed object.
            let object = Obstacle::fixed("can", [0.6, 0.3, 0.0], [0.6, 0.3, 0.1], 0.04);
            for i in MOVING {
                let capsule = &UR_CAPSULES[i];
                let now = to_obstacle(&chain, &frames, capsule, &object, &qd);
                let next = to_obstacle(&chain, &after, capsule, &object, &qd);
                let rate = -(next.distance - now.distance) / h;
                if now.closing_speed.is_finite() && (rate - now.closing_speed).abs() > 1e-3 {
                    let (a0, a1) = segment(&frames, capsule);
                    let vertical = (a1 - a0).normalize().cross(&Vector3::z()).norm() < 1e-3;
                    prop_assert!(vertical, "{}: {rate} vs {}", capsule.name, now.closing_speed);
                }
            }
        }
    }

    /// An object's clearance: surface to surface, from the nearest points; the flange
    /// alone may reach an object to grasp; bad shapes are named.
    #[test]
    fn objects_are_capsules_and_only_the_flange_may_reach_one_to_grasp() {
        let chain = ArmModel::Ur10.chain().unwrap();
        let q = home_joints(&chain, &DEFAULT_HOME_SEED, DEFAULT_HOME_POSITION).unwrap();
        let frames = chain.forward(&q);
        let tip: [f64; 3] = frames.tip.translation.vector.into();
        // A ball 0.2 m below the flange: the flange capsule's lower end is the tip.
        let below = [tip[0], tip[1], tip[2] - 0.2];
        let ball = Obstacle::fixed("ball", below, below, 0.05).to_grasp();
        let c = to_obstacle(&chain, &frames, &UR_CAPSULES[GRASPING], &ball, &[0.0; DOF]);
        assert!((c.distance - (0.2 - 0.05 - 0.04)).abs() < 1e-9, "{c:?}");
        assert!(!ball.guards(GRASPING) && ball.guards(GRASPING - 1) && !ball.guards(0));
        let fixed = Obstacle {
            graspable: false,
            ..ball.clone()
        };
        assert!(fixed.guards(GRASPING));
        assert!(ball.check().is_ok());
        let flat = Obstacle {
            radius: 0.0,
            ..ball.clone()
        };
        assert!(flat.check().unwrap_err().contains("ball"));
        let lost = Obstacle {
            to: [f64::NAN, 0.0, 0.0],
            ..ball
        };
        assert!(lost.check().is_err());
    }

    /// At home every checked pair and the table are clear by more than the margins the
    /// executor keeps (0.02 m by default), so the guard starts free.
    #[test]
    fn home_is_clear() {
        for model in [ArmModel::Ur10, ArmModel::Ur10e] {
            let chain = model.chain().unwrap();
            let q = home_joints(&chain, &DEFAULT_HOME_SEED, DEFAULT_HOME_POSITION).unwrap();
            let frames = chain.forward(&q);
            let still = [0.0; DOF];
            for (i, j) in SELF_PAIRS {
                let c = between(&chain, &frames, &UR_CAPSULES[i], &UR_CAPSULES[j], &still);
                assert!(
                    c.distance > 0.05,
                    "{model:?}: {} / {} {}",
                    UR_CAPSULES[i].name,
                    UR_CAPSULES[j].name,
                    c.distance
                );
            }
            for i in ABOVE_TABLE {
                let c = above_plane(&chain, &frames, &UR_CAPSULES[i], 0.02, &still);
                // The upper arm's shoulder end sits 0.127 m up, on the base.
                assert!(
                    c.distance > 0.03,
                    "{model:?}: {} {}",
                    UR_CAPSULES[i].name,
                    c.distance
                );
            }
        }
    }
}
