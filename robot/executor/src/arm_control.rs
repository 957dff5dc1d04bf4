//! One control tick from the wanted motion to joint velocities: Cartesian limits on the
//! end effector's twist (an S-curve: acceleration and jerk bounded), velocity IK
//! tracking a held orientation that turns at the commanded angular rate (the measured
//! orientation whenever the arm starts or restarts: at start-up, after the controller
//! refused motion, after homing), the collision guard (the links' and a tool's capsules
//! against the table plane, each other and the workspace's objects), then the joint limits, jerk
//! included. Homing is a joint-space move through the same joint limits.
//! Each tick also says which stage, if any, held a commanded motion back
//! ([`Holdback`]). Fixed-size throughout: nothing allocates per tick.

use crate::backend::Measured;
use crate::cartesian_limits::CartesianLimits;
use crate::holdback::{Holdback, Part};
use convey_arm::collision::{
    self, ABOVE_TABLE, Capsule, MOVING, Obstacle, SELF_PAIRS, TOOL_PAIRS, Tool, UR_CAPSULES,
};
use convey_arm::{Chain, DOF, Frames, JointLimits, JointRates, Joints, VelocityIk};
use convey_math::Vector;
use nalgebra::{UnitQuaternion, Vector3};

/// What the arm should do this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Motion {
    /// Move the end effector with this twist (base frame): linear (m/s) and angular
    /// (rad/s) velocity, with the linear and angular speed limits scaled by
    /// `speed_scale` (the operator's, 0.1–1).
    #[allow(missing_docs)] // named above
    Follow {
        linear: Vector,
        angular: [f64; 3],
        speed_scale: f64,
    },
    /// Come to rest.
    Rest,
    /// Move the joints back to the home pose.
    Home,
}

/// What one control tick decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlStep {
    /// Joint velocities to command (rad/s).
    pub qd: Joints,
    /// Measured end-effector position (m).
    pub position: Vector,
    /// Measured end-effector orientation, `[x, y, z, w]`.
    pub orientation: [f64; 4],
    /// Measured end-effector linear velocity (m/s).
    pub linear_velocity: Vector,
    /// Measured end-effector angular velocity (rad/s).
    pub angular_velocity: [f64; 3],
    /// A Cartesian or joint limit, the table or a singularity changed the command.
    pub limited: bool,
    /// |det J| at the measured joints (m³).
    pub manipulability: f64,
    /// 1 away from singularities, down to 0 where motion toward one stops.
    pub singularity_scale: f64,
    /// At the home pose and at rest (only meaningful for `Motion::Home`).
    pub at_home: bool,
    /// What held the commanded motion back this tick (`Motion::Follow` only): the
    /// stage that slowed it most, if one slowed it below [`HELD_BACK`] of itself.
    pub holdback: Option<Holdback>,
}

/// A stage that leaves less than this share of the commanded motion holds it back.
const HELD_BACK: f64 = 0.9;

/// One control tick from the wanted motion to joint velocities, with every limit.
pub struct ArmController {
    /// The arm's kinematic chain.
    pub chain: Chain,
    /// Velocity IK.
    pub ik: VelocityIk,
    /// Joint position, speed and acceleration limits.
    pub joint_limits: JointLimits,
    /// End-effector speed, acceleration and workspace limits.
    pub cartesian: CartesianLimits,
    /// How far the links' capsules are kept from the table and from each other.
    pub clearances: Clearances,
    /// Fixed objects in the workspace the links are kept clear of.
    pub obstacles: Vec<Obstacle>,
    /// A tool on the flange, kept clear like a link.
    pub tool: Option<Capsule>,
    /// The home joints.
    pub home: Joints,
    /// Cap on joint speed while homing (rad/s).
    pub homing_speed: f64,
    hold: UnitQuaternion<f64>,
    cartesian_velocity: Vector,
    cartesian_acceleration: Vector,
    angular_velocity: [f64; 3],
    angular_acceleration: [f64; 3],
    /// The angular velocity the IK added last tick to turn the tool toward the hold
    /// (rad/s, base frame): not part of the commanded turn.
    correction: Vector3<f64>,
    rates: JointRates,
}

/// The held orientation is kept within this angle of the measured one (rad): where the
/// joints cannot follow a turn (a limit, a singularity, the table), the hold waits for
/// the tool instead of running ahead and snapping it round later.
const MAX_HOLD_LAG: f64 = 0.05;

/// How far the Cartesian S-curve's own twist may lead the joints' (m/s, rad/s).
const CARTESIAN_LEAD: (f64, f64) = (0.02, 0.01);

/// How far the links' capsules are kept from the table, from each other and from the
/// workspace's objects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearances {
    /// Every capsule is kept above this plane (m, base frame).
    pub table_z: f64,
    /// Two capsules are kept this far apart (m).
    pub between_links: f64,
    /// A capsule is kept this far from an object (m).
    pub to_objects: f64,
}

/// The collision guard plans its braking to start this long after it asks for it (s):
/// the joints take up a change of the wanted velocity within about a tick plus their
/// jerk-limited ramp (8 rad/s² at 1000 rad/s³: 8 ms).
const COLLISION_LOOKAHEAD: f64 = 0.01;

/// The collision guard tries scales in steps of 1/this.
const COLLISION_SCALE_STEPS: usize = 20;

/// The collision guard brakes with this share of the Cartesian (and joint) deceleration.
const COLLISION_BRAKING_SHARE: f64 = 0.5;

impl ArmController {
    /// A controller starting at rest, holding the home orientation until
    /// [`ArmController::reset_to`] gives it the measured one.
    pub fn new(
        chain: Chain,
        ik: VelocityIk,
        joint_limits: JointLimits,
        cartesian: CartesianLimits,
        clearances: Clearances,
        home: Joints,
        homing_speed: f64,
    ) -> Self {
        let hold = chain.forward(&home).tip.rotation;
        ArmController {
            chain,
            ik,
            joint_limits,
            cartesian,
            clearances,
            obstacles: Vec::new(),
            tool: None,
            home,
            homing_speed,
            hold,
            cartesian_velocity: Vector::zeros(3),
            cartesian_acceleration: Vector::zeros(3),
            angular_velocity: [0.0; 3],
            angular_acceleration: [0.0; 3],
            correction: Vector3::zeros(),
            rates: JointRates::REST,
        }
    }

    /// This controller keeping the links clear of `obstacles` too (each checked with
    /// [`Obstacle::check`] by the caller).
    pub fn with_obstacles(mut self, obstacles: Vec<Obstacle>) -> Self {
        self.obstacles = obstacles;
        self
    }

    /// This controller with `tool` on the flange (or none).
    pub fn with_tool(mut self, tool: Option<Tool>) -> Self {
        self.tool = tool.map(|t| t.capsule());
        self
    }

    /// The capsules kept above the table: every link but the base, and the tool.
    pub fn above_table(&self) -> impl Iterator<Item = &Capsule> {
        ABOVE_TABLE
            .iter()
            .map(|i| &UR_CAPSULES[*i])
            .chain(self.tool.as_ref())
    }

    /// The capsule pairs kept `between_links` apart: the links' own, and the tool's.
    pub fn pairs(&self) -> impl Iterator<Item = (&Capsule, &Capsule)> {
        let tool_pairs = self
            .tool
            .iter()
            .flat_map(|t| TOOL_PAIRS.iter().map(move |i| (&UR_CAPSULES[*i], t)));
        SELF_PAIRS
            .iter()
            .map(|(i, j)| (&UR_CAPSULES[*i], &UR_CAPSULES[*j]))
            .chain(tool_pairs)
    }

    /// The capsules kept clear of `obstacle`: the links it guards, and the tool unless
    /// the object is to be grasped.
    pub fn clear_of<'a>(&'a self, obstacle: &'a Obstacle) -> impl Iterator<Item = &'a Capsule> {
        let links = MOVING
            .iter()
            .filter(|i| obstacle.guards(**i))
            .map(|i| &UR_CAPSULES[*i]);
        links.chain(self.tool.as_ref().filter(|_| !obstacle.graspable))
    }

    /// The tool orientation being held (it turns with the commanded angular velocity).
    pub fn hold(&self) -> UnitQuaternion<f64> {
        self.hold
    }

    /// Starts again from the arm as measured: at start-up, and while the controller
    /// refuses motion (the arm is wherever the controller stopped it, moving as
    /// measured, and the acceleration that brought it there is not known: it is taken
    /// as zero). The orientation held from then on is the measured one, so the tool
    /// turns only when a turn is commanded.
    pub fn reset_to(&mut self, measured: &Measured) {
        self.rates = JointRates::moving(measured.qd);
        let frames = self.chain.forward(&measured.q);
        self.hold = frames.tip.rotation;
        self.correction = Vector3::zeros();
        self.cartesian_velocity = linear_velocity(&self.chain, &frames, &measured.qd);
        self.cartesian_acceleration = Vector::zeros(3);
        self.angular_velocity = angular_velocity(&self.chain, &frames, &measured.qd);
        self.angular_acceleration = [0.0; 3];
    }

    /// One tick of `dt` toward `motion` from `measured`.
    pub fn step(&mut self, measured: &Measured, motion: Motion, dt: f64) -> ControlStep {
        let q = &measured.q;
        let frames = self.chain.forward(q);
        let tip = frames.tip.translation.vector;
        let position = Vector::new3(tip.x, tip.y, tip.z);
        let velocity = linear_velocity(&self.chain, &frames, &measured.qd);
        let turning = angular_velocity(&self.chain, &frames, &measured.qd);
        let (target, target_angular, speed_scale) = match motion {
            Motion::Follow {
                linear,
                angular,
                speed_scale,
            } => (linear, angular, speed_scale),
            _ => (Vector::zeros(3), [0.0; 3], 1.0),
        };
        // The operator's speed scale lowers the speed limits (never raises them).
        let limits = self.cartesian.scaled(speed_scale);
        let stopping = !matches!(motion, Motion::Follow { .. })
            || (target.norm() == 0.0 && target_angular == [0.0; 3]);
        let mut manipulability = f64::NAN;
        let mut singularity_scale = 1.0;
        // Each stage that can hold a commanded motion back, with the share it left.
        let mut held: Option<(Holdback, f64)> = None;
        let mut note = |why: Holdback, share: f64| {
            if share < HELD_BACK && held.is_none_or(|(_, least)| share < least) {
                held = Some((why, share));
            }
        };
        let (wanted, mut limited) = match motion {
            Motion::Home => (self.homing_velocity(q), false),
            Motion::Rest | Motion::Follow { .. } => {
                self.stay_near_the_joints(&frames);
                let (cartesian, linear_limited) = limits.apply(
                    target,
                    self.cartesian_velocity,
                    self.cartesian_acceleration,
                    position,
                    dt,
                    stopping,
                );
                let (angular, angular_limited) = limits.apply_angular(
                    target_angular,
                    self.angular_velocity,
                    self.angular_acceleration,
                    dt,
                    stopping,
                );
                // The Cartesian S-curve runs on its own state (kept near the joints'
                // twist by `stay_near_the_joints`).
                self.cartesian_acceleration = (cartesian - self.cartesian_velocity) * (1.0 / dt);
                self.cartesian_velocity = cartesian;
                self.angular_acceleration =
                    ((Vector::from(angular) - Vector::from(self.angular_velocity)) * (1.0 / dt))
                        .to_array3();
                self.angular_velocity = angular;
                if let Some((face, share)) =
                    limits.face_in_the_way(target.clamp_norm(limits.max_speed), position)
                {
                    note(face, share);
                }
                let angular = Vector3::from(angular);
                if self.turn_hold(&frames.tip.rotation, &angular, dt) {
                    note(Holdback::TurnHeld, 0.0);
                }
                let linear = Vector3::new(cartesian.get(0), cartesian.get(1), cartesian.get(2));
                // The whole turning rate (commanded plus the hold's correction) is
                // capped by the scaled limit too, and the correction scaled with it.
                let ik = VelocityIk {
                    max_angular_speed: limits.max_angular_speed,
                    max_correction_speed: self.ik.max_correction_speed * limits.max_angular_speed
                        / self.cartesian.max_angular_speed,
                    ..self.ik
                }
                .solve(&self.chain, q, &frames, linear, angular, &self.hold);
                manipulability = ik.manipulability;
                singularity_scale = ik.singularity_scale;
                note(Holdback::Singularity, singularity_scale);
                self.correction = ik.correction;
                let mut wanted = ik.qd;
                // At rest the IK still turns the tool back toward the held
                // orientation; a stopped arm should simply stop.
                if stopping && cartesian.norm() == 0.0 && angular.norm() == 0.0 {
                    wanted = [0.0; DOF];
                }
                let (table, guard) = self.collision_scale(&frames, &wanted);
                if let Some(guard) = guard {
                    note(guard, table);
                }
                for v in &mut wanted {
                    *v *= table;
                }
                if let Some((joint, upper, share)) = self.joint_limits.position_bound(q, &wanted) {
                    note(
                        Holdback::JointLimit {
                            joint: joint as u8,
                            upper,
                        },
                        share,
                    );
                }
                (
                    wanted,
                    linear_limited || angular_limited || singularity_scale < 1.0 || table < 1.0,
                )
            }
        };
        let (rates, joint_limited) = self.joint_limits.apply(
            q,
            &wanted,
            &self.rates,
            dt,
            stopping && motion != Motion::Home,
        );
        limited |= joint_limited;
        self.rates = rates;
        let qd = rates.qd;
        if motion == Motion::Home {
            // Homing moves the joints, not the hold: the tool ends where home puts it,
            // and the Cartesian state follows the joints.
            self.hold = frames.tip.rotation;
            self.correction = Vector3::zeros();
            self.cartesian_velocity = linear_velocity(&self.chain, &frames, &qd);
            self.cartesian_acceleration = Vector::zeros(3);
            self.angular_velocity = angular_velocity(&self.chain, &frames, &qd);
            self.angular_acceleration = [0.0; 3];
        }
        let at_home = motion == Motion::Home
            && (0..DOF).all(|i| (self.home[i] - q[i]).abs() < 2e-3)
            && qd.iter().chain(measured.qd.iter()).all(|v| v.abs() < 1e-2);
        let r = frames.tip.rotation.coords;
        ControlStep {
            qd,
            position,
            orientation: [r.x, r.y, r.z, r.w],
            linear_velocity: velocity,
            angular_velocity: turning,
            limited,
            manipulability,
            singularity_scale,
            at_home,
            holdback: if stopping {
                None
            } else {
                held.map(|(why, _)| why)
            },
        }
    }

    /// Keeps the Cartesian S-curve's own twist within [`CARTESIAN_LEAD`] of the twist
    /// the commanded joint velocities give at the measured joints. Fed back in full,
    /// the joints' small tracking lag would slow the S-curve (each tick would start
    /// from a little less than it asked); left free, the S-curve could run ahead of
    /// joints held back by their acceleration or jerk bounds (near a stretched elbow,
    /// a turn of the tip needs fast changes of joint speed), and the tip then overshoots
    /// the speed limit while the joints catch up.
    fn stay_near_the_joints(&mut self, frames: &Frames) {
        let joints = linear_velocity(&self.chain, frames, &self.rates.qd);
        let lead = self.cartesian_velocity - joints;
        if lead.norm() > CARTESIAN_LEAD.0 {
            self.cartesian_velocity = joints + lead.clamp_norm(CARTESIAN_LEAD.0);
        }
        // The turn may only be slowed to stay within the lead of the joints' turn
        // along it (less the IK's correction toward the hold), never started or
        // redirected by them: fed back, a correction, or the turn a damped IK makes
        // near a singularity when it gives up some of the hold, would become part of
        // the commanded turn, turn the hold with it and keep the tool turning with
        // nothing commanded (0.053 rad pushing toward the base).
        let c = self.correction;
        let turning = Vector::from(angular_velocity(&self.chain, frames, &self.rates.qd))
            - Vector::new3(c.x, c.y, c.z);
        let commanded = Vector::from(self.angular_velocity);
        let speed = commanded.norm();
        if speed > 0.0 {
            let along = (turning.dot(&commanded) / speed).max(0.0);
            let most = along + CARTESIAN_LEAD.1;
            if speed > most {
                self.angular_velocity = (commanded * (most / speed)).to_array3();
            }
        }
    }

    /// Turns the held orientation by the angular velocity applied this tick, then keeps
    /// it within [`MAX_HOLD_LAG`] of the measured orientation `tool`; returns whether
    /// that held a commanded turn back.
    fn turn_hold(&mut self, tool: &UnitQuaternion<f64>, angular: &Vector3<f64>, dt: f64) -> bool {
        let turning = angular.norm() > 0.0;
        if turning {
            self.hold = UnitQuaternion::from_scaled_axis(angular * dt) * self.hold;
        }
        let lag = self.hold.angle_to(tool);
        if lag > MAX_HOLD_LAG {
            self.hold = tool.slerp(&self.hold, MAX_HOLD_LAG / lag);
            return turning;
        }
        false
    }

    /// Proportional joint move home, braked to arrive at rest.
    fn homing_velocity(&self, q: &Joints) -> Joints {
        let mut qd = [0.0; DOF];
        let a = self.joint_limits.max_acceleration;
        for i in 0..DOF {
            let error = self.home[i] - q[i];
            // Slow enough to stop in the remaining distance, and at most homing_speed.
            let speed = (2.0 * 0.5 * a * error.abs())
                .sqrt()
                .min(self.homing_speed)
                .min(4.0 * error.abs());
            qd[i] = error.signum() * speed;
        }
        qd
    }

    /// The factor on `wanted` that keeps the links' capsules above the table and
    /// apart. For each clearance the wanted motion closes, the room left before its
    /// margin has to hold what the arm covers: first while the joints change over from
    /// what they do now to the scaled wanted motion (at half their deceleration, after
    /// a lookahead), at the faster of the two closing speeds; then the stop from the
    /// scaled wanted motion. The largest scale (in steps of 1/20) that fits is taken;
    /// where none fits (the motion under way is already too close) the one that
    /// covers least. A clearance the wanted motion opens is not limited, as with the
    /// singularity guard. Also says which clearance set the scale.
    fn collision_scale(&self, frames: &Frames, wanted: &Joints) -> (f64, Option<Holdback>) {
        let now = self.rates.qd;
        let braking = COLLISION_BRAKING_SHARE * self.joint_limits.max_acceleration;
        let cartesian_braking = COLLISION_BRAKING_SHARE * self.cartesian.max_acceleration;
        let lag = COLLISION_LOOKAHEAD;
        let fastest = wanted.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let mut scale: f64 = 1.0;
        let mut limiting = None;
        let mut keep =
            |who: Holdback, wanted_closing: f64, now_closing: f64, distance: f64, margin: f64| {
                if wanted_closing <= 0.0 {
                    return;
                }
                let before = scale;
                let room = (distance - margin).max(0.0);
                // As for the box: v·lag + v²/2a ≤ room at the Cartesian braking.
                let allowed = cartesian_braking
                    * (-lag + (lag * lag + 2.0 * room / cartesian_braking).sqrt());
                scale = scale.min(allowed / wanted_closing);
                let cover = |s: f64| {
                    let mut change: f64 = 0.0;
                    for i in 0..DOF {
                        change = change.max((s * wanted[i] - now[i]).abs());
                    }
                    let during =
                        now_closing.max(s * wanted_closing).max(0.0) * (change / braking + lag);
                    during + s * wanted_closing * s * fastest / (2.0 * braking)
                };
                let mut least = (f64::INFINITY, 0.0);
                for step in (0..=COLLISION_SCALE_STEPS).rev() {
                    let s = step as f64 / COLLISION_SCALE_STEPS as f64;
                    if s > scale {
                        continue;
                    }
                    let covered = cover(s);
                    if covered <= room {
                        least = (covered, s);
                        break;
                    }
                    if covered < least.0 {
                        least = (covered, s);
                    }
                }
                scale = scale.min(least.1);
                if scale < before {
                    limiting = Some(who);
                }
            };
        let z = self.clearances.table_z;
        for capsule in self.above_table() {
            let ahead = collision::ends_above_plane(&self.chain, frames, capsule, z, wanted);
            let under_way = collision::ends_above_plane(&self.chain, frames, capsule, z, &now);
            let part = self.part_of(capsule);
            for (ahead, under_way) in ahead.iter().zip(under_way) {
                keep(
                    Holdback::Table { part },
                    ahead.closing_speed,
                    under_way.closing_speed,
                    ahead.distance,
                    0.0,
                );
            }
        }
        for (a, b) in self.pairs() {
            let ahead = collision::between(&self.chain, frames, a, b, wanted);
            let under_way = collision::between(&self.chain, frames, a, b, &now);
            keep(
                Holdback::Parts {
                    a: self.part_of(a),
                    b: self.part_of(b),
                },
                ahead.closing_speed,
                under_way.closing_speed,
                ahead.distance,
                self.clearances.between_links,
            );
        }
        for (index, obstacle) in self.obstacles.iter().enumerate() {
            for capsule in self.clear_of(obstacle) {
                let ahead = collision::to_obstacle(&self.chain, frames, capsule, obstacle, wanted);
                let under_way =
                    collision::to_obstacle(&self.chain, frames, capsule, obstacle, &now);
                keep(
                    Holdback::Object {
                        part: self.part_of(capsule),
                        object: index.min(usize::from(u8::MAX)) as u8,
                    },
                    ahead.closing_speed,
                    under_way.closing_speed,
                    ahead.distance,
                    self.clearances.to_objects,
                );
            }
        }
        (scale, limiting)
    }

    /// Which part of the arm `capsule` is: a link's (by name) or the tool.
    fn part_of(&self, capsule: &Capsule) -> Part {
        UR_CAPSULES
            .iter()
            .position(|c| c.name == capsule.name)
            .map_or(Part::Tool, |i| Part::Link(i as u8))
    }
}

fn linear_velocity(chain: &Chain, frames: &Frames, qd: &Joints) -> Vector {
    let tip = frames.tip.translation.vector.into();
    let v = chain.point_velocity(frames, DOF - 1, &tip, qd);
    Vector::new3(v.x, v.y, v.z)
}

fn angular_velocity(chain: &Chain, frames: &Frames, qd: &Joints) -> [f64; 3] {
    let w = chain.angular_velocity(frames, qd);
    [w.x, w.y, w.z]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RobotConfig;
    use proptest::prelude::*;

    fn controller() -> (ArmController, Joints) {
        let config = RobotConfig::default();
        let chain = config.chain().unwrap();
        let home = config.home_joints(&chain).unwrap();
        (config.controller(chain, home), home)
    }

    /// A workcell for the random-command tests: the scene's soup can (to grasp), a
    /// post beside the start and a ball in front of it, all within reach of random
    /// motion from home.
    fn workcell() -> Vec<Obstacle> {
        vec![
            Obstacle::fixed("soup_can", [0.75, 0.35, 0.035], [0.75, 0.35, 0.065], 0.035).to_grasp(),
            Obstacle::fixed("post", [0.45, 0.3, 0.0], [0.45, 0.3, 0.6], 0.04),
            Obstacle::fixed("ball", [0.7, -0.15, 0.35], [0.7, -0.15, 0.35], 0.06),
        ]
    }

    /// The smallest clearance of any guarded capsule to any of `obstacles`.
    fn nearest_object(c: &ArmController, frames: &Frames) -> (f64, String) {
        let mut nearest = (f64::INFINITY, String::new());
        for obstacle in &c.obstacles {
            for capsule in c.clear_of(obstacle) {
                let d = collision::to_obstacle(&c.chain, frames, capsule, obstacle, &[0.0; DOF])
                    .distance;
                if d < nearest.0 {
                    nearest = (d, format!("{} / {}", capsule.name, obstacle.name));
                }
            }
        }
        nearest
    }

    /// The tool the random-command tests carry: a 10 cm gripper.
    const TEST_TOOL: Tool = Tool {
        length: 0.10,
        radius: 0.045,
    };

    /// With a 15 cm tool, driving the flange down stops it with the tool's end at the
    /// table (within the guard's lag), 15 cm higher than without a tool.
    #[test]
    fn a_tool_is_kept_above_the_table() {
        let lowest = |tool: Option<Tool>| {
            let (c, home) = controller();
            let mut c = c.with_tool(tool);
            let (mut q, mut qd) = (home, [0.0; DOF]);
            let down = Motion::Follow {
                linear: Vector::new3(0.0, 0.0, -0.25),
                angular: [0.0; 3],
                speed_scale: 1.0,
            };
            for _ in 0..2000 {
                let step = c.step(&measured(q, qd), down, 0.002);
                for (q, v) in q.iter_mut().zip(step.qd) {
                    *q += v * 0.002;
                }
                qd = step.qd;
            }
            let frames = c.chain.forward(&q);
            let table = c.clearances.table_z;
            let tool_end = c
                .tool
                .map(|t| collision::above_plane(&c.chain, &frames, &t, table, &[0.0; DOF]));
            (frames.tip.translation.vector.z, tool_end)
        };
        let tool = Tool {
            length: 0.15,
            radius: 0.045,
        };
        let (bare, _) = lowest(None);
        let (with_tool, end) = lowest(Some(tool));
        let end = end.unwrap();
        assert!(
            end.distance >= -COLLISION_LAG && end.distance < 0.01,
            "the tool's end {} m above the table",
            end.distance
        );
        assert!(
            with_tool > bare + 0.1,
            "flange at {with_tool} m with the tool, {bare} m without"
        );
    }

    #[test]
    fn the_test_workcell_is_clear_at_home() {
        let (c, home) = controller();
        let c = c.with_obstacles(workcell());
        let (d, which) = nearest_object(&c, &c.chain.forward(&home));
        assert!(d > 0.05, "{which}: {d}");
    }

    /// Driving the tip straight at the post: slowed, stopped at the margin (within the
    /// guard's lag), and free to back away.
    #[test]
    fn motion_into_an_object_stops_at_its_margin_and_backing_off_is_free() {
        let (c, home) = controller();
        let mut c = c.with_obstacles(workcell());
        let (mut q, mut qd) = (home, [0.0; DOF]);
        let dt = 0.002;
        let toward = |x: f64, y: f64| Motion::Follow {
            linear: Vector::new3(x, y, 0.0),
            angular: [0.0; 3],
            speed_scale: 1.0,
        };
        let advance = |c: &mut ArmController, q: &mut Joints, qd: &mut Joints, motion| {
            let step = c.step(&measured(*q, *qd), motion, dt);
            for (q, v) in q.iter_mut().zip(step.qd) {
                *q += v * dt;
            }
            *qd = step.qd;
            step
        };
        for _ in 0..1500 {
            advance(&mut c, &mut q, &mut qd, toward(-0.05, 0.3));
        }
        let (d, which) = nearest_object(&c, &c.chain.forward(&q));
        assert!(which.ends_with("post"), "{which}");
        assert!(
            d >= c.clearances.to_objects - COLLISION_LAG && d < c.clearances.to_objects + 0.01,
            "{which}: {d}"
        );
        assert!(qd.iter().all(|v| v.abs() < 1e-3), "still moving: {qd:?}");
        // Away from it: moves.
        let mut last = None;
        for _ in 0..200 {
            last = Some(advance(&mut c, &mut q, &mut qd, toward(0.05, -0.3)));
        }
        assert!(last.unwrap().linear_velocity.norm() > 0.1);
        assert!(nearest_object(&c, &c.chain.forward(&q)).0 > d + 0.02);
    }

    fn measured(q: Joints, qd: Joints) -> Measured {
        Measured {
            q,
            qd,
            refused: None,
            known: true,
        }
    }

    /// Runs `ticks` of `motion` from `q` at rest, integrating the joints; returns the
    /// tool's largest turn away from where it started and the joints at the end.
    fn turn_while(
        c: &mut ArmController,
        mut q: Joints,
        motion: Motion,
        ticks: usize,
    ) -> (f64, Joints) {
        let dt = 0.002;
        let start = c.chain.forward(&q).tip.rotation;
        let mut qd = [0.0; DOF];
        let mut turned: f64 = 0.0;
        for _ in 0..ticks {
            let step = c.step(&measured(q, qd), motion, dt);
            qd = step.qd;
            for i in 0..DOF {
                q[i] += qd[i] * dt;
            }
            turned = turned.max(c.chain.forward(&q).tip.rotation.angle_to(&start));
        }
        (turned, q)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// Started anywhere (not at home), after ticks before the controller
        /// connected (measured joints all zero, motion refused), a push that commands
        /// no turn leaves the tool's orientation where it was. It used to hold the
        /// home orientation, and the IK's pull toward it became a commanded turn: on
        /// `convey-ursim` the wrist turned by 1 rad within 1.4 s.
        #[test]
        fn the_tool_keeps_its_orientation_from_wherever_the_arm_starts(
            offsets in prop::array::uniform6(-0.35f64..0.35),
            push in prop::array::uniform3(-0.2f64..0.2),
        ) {
            let (mut c, home) = controller();
            let mut q = home;
            for i in 0..DOF {
                q[i] += offsets[i];
            }
            let unconnected = Measured { q: [0.0; DOF], qd: [0.0; DOF], refused: Some(crate::backend::Refusal::Disconnected), known: false };
            for _ in 0..50 {
                c.reset_to(&unconnected);
                c.step(&unconnected, Motion::Rest, 0.002);
            }
            c.reset_to(&measured(q, [0.0; DOF]));
            let push = Motion::Follow { linear: Vector::from(push), angular: [0.0; 3], speed_scale: 1.0 };
            let (turned, _) = turn_while(&mut c, q, push, 1000);
            // Within the hold's tolerance: the damped IK trades a little orientation
            // for position near a singularity (0.019 rad seen pushing toward the base).
            prop_assert!(turned < MAX_HOLD_LAG, "the tool turned {turned} rad with no turn commanded");
        }
    }

    /// Driven down into the table, along y out of a workspace box 30 cm wide, and
    /// freely, the
    /// tick says what holds the motion back: the collision guard (naming the part at
    /// the table), the box's face, nothing.
    #[test]
    fn each_tick_says_what_holds_the_motion_back() {
        let last_holdback = |linear: [f64; 3], ticks: usize| {
            let (mut c, home) = controller();
            c.cartesian.workspace_min[1] = -0.3;
            let (mut q, mut qd) = (home, [0.0; DOF]);
            let motion = Motion::Follow {
                linear: Vector::from(linear),
                angular: [0.0; 3],
                speed_scale: 1.0,
            };
            let mut last = None;
            for _ in 0..ticks {
                let step = c.step(&measured(q, qd), motion, 0.002);
                qd = step.qd;
                for i in 0..DOF {
                    q[i] += qd[i] * 0.002;
                }
                last = step.holdback;
            }
            last
        };
        assert!(matches!(
            last_holdback([0.0, 0.0, -0.25], 2500),
            Some(Holdback::Table { .. })
        ));
        assert_eq!(
            last_holdback([0.0, -0.25, 0.0], 3000),
            Some(Holdback::Workspace {
                axis: 1,
                upper: false
            })
        );
        assert_eq!(last_holdback([0.1, 0.05, 0.0], 200), None);
    }

    /// A held orientation off the tool's (a turn the joints could not follow leaves
    /// the hold up to 0.05 rad ahead) is taken up once, not fed back into the
    /// commanded turn: under a push with no turn the tool turns to the hold and stops
    /// there, instead of turning on at the angular speed limit.
    #[test]
    fn a_hold_ahead_of_the_tool_is_taken_up_once() {
        let (mut c, home) = controller();
        let tool = c.chain.forward(&home).tip.rotation;
        c.hold = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.04, 0.03)) * tool;
        let push = Motion::Follow {
            linear: Vector::new3(0.1, 0.1, 0.0),
            angular: [0.0; 3],
            speed_scale: 1.0,
        };
        let (turned, q) = turn_while(&mut c, home, push, 1000);
        let end = c.chain.forward(&q).tip.rotation;
        assert!(
            turned < 0.06,
            "the tool turned {turned} rad for a 0.05 rad hold"
        );
        assert!(
            end.angle_to(&c.hold()) < 0.005,
            "{} rad from the hold",
            end.angle_to(&c.hold())
        );
    }

    /// A turn about the base z axis with the tip held still: the tool turns at the
    /// commanded rate, within its angular limits, holds the new orientation once the
    /// command stops, and the tip stays where it was.
    #[test]
    fn a_commanded_turn_turns_the_tool_and_the_new_orientation_is_held() {
        let (mut c, home) = controller();
        let (mut q, mut qd) = (home, [0.0; DOF]);
        let dt = 0.002;
        let start = c.chain.forward(&q).tip;
        let turn = Motion::Follow {
            linear: Vector::zeros(3),
            angular: [0.0, 0.0, 0.4],
            speed_scale: 1.0,
        };
        // 1 s at 0.4 rad/s, then 1 s of rest.
        for i in 0..1000 {
            let motion = if i < 500 { turn } else { Motion::Rest };
            let step = c.step(&measured(q, qd), motion, dt);
            qd = step.qd;
            for k in 0..DOF {
                q[k] += qd[k] * dt;
            }
        }
        let end = c.chain.forward(&q).tip;
        let turned = (end.rotation * start.rotation.inverse()).scaled_axis();
        // 0.4 rad/s for 1 s, less what the 3 rad/s² ramps up and down cost.
        let expected = 0.4 - 0.4 * 0.4 / (2.0 * c.cartesian.max_angular_acceleration);
        assert!((turned.z - expected).abs() < 0.02, "turned {turned}");
        assert!(
            turned.x.abs() < 1e-3 && turned.y.abs() < 1e-3,
            "turned {turned}"
        );
        assert!(
            (end.translation.vector - start.translation.vector).norm() < 2e-3,
            "the tip moved"
        );
        assert!(qd.iter().all(|v| *v == 0.0));
        assert!(end.rotation.angle_to(&c.hold()) < 2e-2);
    }

    /// Folding the wrist onto the forearm: the guard lets the flange close in while
    /// it is clear of the margin (slower as it nears it), stops it at the margin, and
    /// lets it unfold at once.
    #[test]
    fn closing_on_the_arm_itself_slows_then_stops_and_opening_is_free() {
        let (c, home) = controller();
        let (forearm, flange) = (&UR_CAPSULES[2], &UR_CAPSULES[5]);
        let margin = c.clearances.between_links;
        // The wrist joint (3 or 4) that closes the gap fastest, and that speed.
        let folding = |q: &Joints| {
            let frames = c.chain.forward(q);
            let mut best = ([0.0; DOF], f64::NEG_INFINITY, 0.0);
            for joint in [3, 4] {
                for sign in [1.0, -1.0] {
                    let mut qd = [0.0; DOF];
                    qd[joint] = sign;
                    let clearance = collision::between(&c.chain, &frames, forearm, flange, &qd);
                    if clearance.closing_speed > best.1 {
                        best = (qd, clearance.closing_speed, clearance.distance);
                    }
                }
            }
            best
        };
        // Wrist 1 and wrist 2 from home, on a grid: one pose inside the margin, one
        // 2–4 cm outside it, each with a wrist motion that closes the gap.
        let (mut inside, mut near) = (None, None);
        for a in 0..160 {
            for b in 0..80 {
                let mut q = home;
                q[3] += -3.1 + a as f64 * 0.039;
                q[4] += -3.1 + b as f64 * 0.078;
                let (qd, closing, distance) = folding(&q);
                if closing <= 0.05 {
                    continue;
                }
                if inside.is_none() && (0.0..margin).contains(&distance) {
                    inside = Some((q, qd));
                }
                if near.is_none() && (margin + 0.02..margin + 0.04).contains(&distance) {
                    near = Some((q, qd));
                }
            }
        }
        let (q, qd) = inside.expect("the wrist folds the flange onto the forearm");
        let frames = c.chain.forward(&q);
        assert_eq!(c.collision_scale(&frames, &qd).0, 0.0);
        assert_eq!(c.collision_scale(&frames, &qd.map(|v| -v)).0, 1.0);
        // Outside the margin a fast fold is slowed to what can still brake there.
        let (q, qd) = near.expect("a pose 2-4 cm outside the margin");
        let frames = c.chain.forward(&q);
        let scale = c.collision_scale(&frames, &qd.map(|v| 10.0 * v)).0;
        assert!(0.0 < scale && scale < 1.0, "scale {scale}");
        assert_eq!(c.collision_scale(&frames, &qd.map(|v| -v)).0, 1.0);
    }

    /// The operator's speed scale caps the arm's linear and angular speed: full-speed
    /// twists in several directions at 30 %, then the scale dropped from 100 % to 30 %
    /// mid-motion, which the arm brakes to at its Cartesian deceleration.
    #[test]
    fn the_speed_scale_caps_the_arm() {
        let dt = 0.002;
        let run =
            |c: &mut ArmController, q: &mut Joints, qd: &mut Joints, motion: Motion, ticks| {
                let mut fastest: (f64, f64) = (0.0, 0.0);
                for _ in 0..ticks {
                    let step = c.step(&measured(*q, *qd), motion, dt);
                    *qd = step.qd;
                    for k in 0..DOF {
                        q[k] += qd[k] * dt;
                    }
                    let frames = c.chain.forward(q);
                    let v = linear_velocity(&c.chain, &frames, qd).norm();
                    let w = Vector::from(angular_velocity(&c.chain, &frames, qd)).norm();
                    fastest = (fastest.0.max(v), fastest.1.max(w));
                }
                fastest
            };
        let follow = |linear: [f64; 3], angular: [f64; 3], speed_scale| Motion::Follow {
            linear: Vector::from(linear),
            angular,
            speed_scale,
        };
        for (linear, angular) in [
            ([1.0, 0.0, 0.0], [0.0; 3]),
            ([0.0, -1.0, 0.3], [0.0, 0.0, 2.0]),
            ([0.0, 0.0, 0.0], [1.0, -1.0, 0.0]),
            ([-0.5, 0.5, 0.5], [0.0, 0.0, -3.0]),
        ] {
            let (mut c, home) = controller();
            let (mut q, mut qd) = (home, [0.0; DOF]);
            let (v, w) = run(&mut c, &mut q, &mut qd, follow(linear, angular, 0.3), 300);
            assert!(v <= 0.3 * c.cartesian.max_speed * 1.02, "{v} m/s at 30 %");
            assert!(
                w <= 0.3 * c.cartesian.max_angular_speed * 1.02,
                "{w} rad/s at 30 %"
            );
            assert!(v > 0.0 || w > 0.0);
        }
        // Dropped mid-motion: from full speed the arm slows to 30 % within what its
        // Cartesian deceleration allows, and stays there.
        let (mut c, home) = controller();
        let (mut q, mut qd) = (home, [0.0; DOF]);
        let (full, _) = run(
            &mut c,
            &mut q,
            &mut qd,
            follow([0.0, 1.0, 0.0], [0.0; 3], 1.0),
            250,
        );
        assert!(full > 0.45, "full speed {full}");
        let braking =
            ((full - 0.3 * c.cartesian.max_speed) / c.cartesian.max_acceleration / dt) as usize;
        run(
            &mut c,
            &mut q,
            &mut qd,
            follow([0.0, 1.0, 0.0], [0.0; 3], 0.3),
            braking + 10,
        );
        let (after, _) = run(
            &mut c,
            &mut q,
            &mut qd,
            follow([0.0, 1.0, 0.0], [0.0; 3], 0.3),
            100,
        );
        assert!(
            after <= 0.3 * c.cartesian.max_speed * 1.02,
            "{after} m/s after braking"
        );
    }

    /// From home, a proportional Cartesian command reaches every goal of the shipped
    /// scene with the tool still pointing down, then homing brings the joints back.
    #[test]
    fn reaches_the_scene_goals_and_homes() {
        let goals = [
            [0.75, 0.35, 0.10],
            [0.75, -0.35, 0.10],
            [0.75, 0.10, 0.10],
            [0.75, -0.10, 0.10],
        ];
        let dt = 0.002;
        for goal in goals {
            let (mut c, home) = controller();
            let (mut q, mut qd) = (home, [0.0; DOF]);
            let goal = Vector::from(goal);
            let mut min_w = f64::INFINITY;
            for _ in 0..5000 {
                let p = c.chain.forward(&q).tip.translation.vector;
                let error = goal - Vector::new3(p.x, p.y, p.z);
                let step = c.step(
                    &measured(q, qd),
                    Motion::Follow {
                        linear: (error * 3.0).clamp_norm(0.25),
                        angular: [0.0; 3],
                        speed_scale: 1.0,
                    },
                    dt,
                );
                min_w = min_w.min(step.manipulability);
                qd = step.qd;
                for i in 0..DOF {
                    q[i] += qd[i] * dt;
                }
            }
            let tip = c.chain.forward(&q).tip;
            let p = tip.translation.vector;
            assert!(
                (Vector::new3(p.x, p.y, p.z) - goal).norm() < 2e-3,
                "{goal:?}: ended at {p}"
            );
            assert!(tip.rotation.angle_to(&c.hold()) < 1e-2);
            assert!(min_w > c.ik.slow_below, "came near a singularity: {min_w}");
            let mut homed = false;
            for _ in 0..10_000 {
                let step = c.step(&measured(q, qd), Motion::Home, dt);
                qd = step.qd;
                for i in 0..DOF {
                    q[i] += qd[i] * dt;
                }
                if step.at_home {
                    homed = true;
                    break;
                }
            }
            assert!(homed, "did not home from {goal:?}: {q:?}");
        }
    }

    /// How far a capsule may pass its margin: the joints follow the guard's braking
    /// within their acceleration and jerk limits (2.6 mm past the table plane and
    /// 0.8 mm into the links' margin seen over 6000 cases); the old table guard's test
    /// gave the joint origins 1 cm.
    const COLLISION_LAG: f64 = 0.01;

    /// How far the end effector may lag the box face: the joints follow the braking
    /// Cartesian command within their acceleration limits, and near a singularity the
    /// damped IK tracks it less exactly (2.1 mm seen once in CI; 5 mm held over 5000 cases).
    const BOX_OVERSHOOT: f64 = 0.005;

    /// Runs `commands` (twist, ticks) from home in the test [`workcell`]; checks after
    /// every tick the joint limits (position, speed, acceleration, jerk: hard, the joint
    /// limiter's), the table, the links' and the objects' margins,
    /// and hands each tick's pose and joint velocities to `check`.
    fn drive(
        commands: &[([f64; 3], [f64; 3], usize)],
        mut check: impl FnMut(
            &ArmController,
            &Frames,
            &Joints,
            &ControlStep,
        ) -> Result<(), TestCaseError>,
    ) -> Result<(), TestCaseError> {
        let (c, home) = controller();
        let mut c = c.with_obstacles(workcell()).with_tool(Some(TEST_TOOL));
        let (mut q, mut qd) = (home, [0.0; DOF]);
        let mut qdd: Joints = [0.0; DOF];
        let dt = 0.002;
        let jl = c.joint_limits;
        for &(v, w, ticks) in commands {
            let motion = Motion::Follow {
                linear: Vector::from(v),
                angular: w,
                speed_scale: 1.0,
            };
            // A zero command is a stop, which may use the stronger deceleration.
            let rate = if v == [0.0; 3] && w == [0.0; 3] {
                jl.stop_deceleration
            } else {
                jl.max_acceleration
            };
            for _ in 0..ticks {
                let step = c.step(&measured(q, qd), motion, dt);
                for i in 0..DOF {
                    prop_assert!(step.qd[i].abs() <= jl.max_speed[i] + 1e-9);
                    let acceleration = (step.qd[i] - qd[i]) / dt;
                    // After a stop's harder deceleration the acceleration eases back
                    // at the jerk bound, so it may stay above the following limit for
                    // a few ticks, falling.
                    prop_assert!(
                        acceleration.abs() <= rate + 1e-6
                            || acceleration.abs() < qdd[i].abs()
                                && acceleration.abs() <= jl.stop_deceleration + 1e-6,
                        "joint {i}: {} -> {acceleration} rad/s²",
                        qdd[i]
                    );
                    prop_assert!(
                        (acceleration - qdd[i]).abs() <= jl.max_jerk * dt + 1e-6,
                        "joint {i}: jerk {} rad/s³",
                        (acceleration - qdd[i]) / dt
                    );
                    qdd[i] = acceleration;
                    q[i] += step.qd[i] * dt;
                    prop_assert!(q[i] >= jl.lower[i] - 1e-9 && q[i] <= jl.upper[i] + 1e-9);
                }
                qd = step.qd;
                let frames = c.chain.forward(&q);
                let still = [0.0; DOF];
                for capsule in c.above_table() {
                    let clearance = collision::above_plane(
                        &c.chain,
                        &frames,
                        capsule,
                        c.clearances.table_z,
                        &still,
                    );
                    prop_assert!(
                        clearance.distance >= -COLLISION_LAG,
                        "{} {} m below the table",
                        capsule.name,
                        -clearance.distance
                    );
                }
                for (a, b) in c.pairs() {
                    let clearance = collision::between(&c.chain, &frames, a, b, &still);
                    prop_assert!(
                        clearance.distance >= c.clearances.between_links - COLLISION_LAG,
                        "{} and {} {} m apart",
                        a.name,
                        b.name,
                        clearance.distance
                    );
                }
                let (nearest, which) = nearest_object(&c, &frames);
                prop_assert!(
                    nearest >= c.clearances.to_objects - COLLISION_LAG,
                    "{which} {nearest} m apart"
                );
                check(&c, &frames, &qd, &step)?;
            }
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// Under random Cartesian commands (including absurd ones) the arm keeps every
        /// joint limit (position, speed, acceleration), the speed limit, the box and
        /// the table.
        #[test]
        fn random_commands_never_break_a_limit(
            commands in prop::collection::vec((prop::array::uniform3(-3.0f64..3.0), 1usize..400), 1..10),
        ) {
            let commands: Vec<_> = commands.into_iter().map(|(v, ticks)| (v, [0.0; 3], ticks)).collect();
            drive(&commands, |c, frames, qd, step| {
                let tip = frames.tip.translation.vector;
                let v = linear_velocity(&c.chain, frames, qd);
                prop_assert!(v.norm() <= c.cartesian.max_speed * 1.05 + 1e-9, "speed {}", v.norm());
                // The box is enforced on the Cartesian command; see BOX_OVERSHOOT.
                for k in 0..3 {
                    prop_assert!(tip[k] >= c.cartesian.workspace_min[k] - BOX_OVERSHOOT && tip[k] <= c.cartesian.workspace_max[k] + BOX_OVERSHOOT, "tip {tip} cart {:?} w {} s {}", step.linear_velocity, step.manipulability, step.singularity_scale);
                }
                Ok(())
            })?;
        }

        /// Under random twists, half of them turning (absurd rates included), every
        /// joint limit (jerk included) and the table hold, and the tool stays within
        /// 6 % of its linear speed limit and, as a gross check, 25 % of its angular one.
        /// The Cartesian limits are not hard here: where a joint brakes alone along its
        /// position limit, or near a singularity, the joints cannot follow the twist's
        /// direction exactly (1.038 and 1.071 times the limits seen over 4000 cases,
        /// 1.102 for the angular one in a case found since, kept in the regressions
        /// file; since the hold's correction is no longer fed back into the commanded
        /// turn, that stored case reaches 1.051 of the linear limit, while 400 fresh
        /// cases stay within 1.008 linear and 1.015 angular, 1.008 and 1.039 before). The box is not
        /// asserted: the damped IK stretched toward the elbow singularity carried the
        /// tip up to 1 cm past the top face before this change.
        #[test]
        fn random_twists_keep_every_joint_limit_and_the_table(
            commands in prop::collection::vec((prop::array::uniform3(-3.0f64..3.0), prop::array::uniform3(-4.0f64..4.0), any::<bool>(), 1usize..400), 1..10),
        ) {
            let commands: Vec<_> = commands.into_iter().map(|(v, w, turning, ticks)| (v, if turning { w } else { [0.0; 3] }, ticks)).collect();
            drive(&commands, |c, frames, qd, _| {
                let v = linear_velocity(&c.chain, frames, qd).norm();
                let w = Vector::from(angular_velocity(&c.chain, frames, qd)).norm();
                prop_assert!(v <= c.cartesian.max_speed * 1.06, "speed {v}");
                prop_assert!(w <= c.cartesian.max_angular_speed * 1.25, "angular speed {w}");
                Ok(())
            })?;
        }
    }
}
