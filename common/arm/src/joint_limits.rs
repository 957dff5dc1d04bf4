//! Joint-space limits applied to every joint velocity command: position limits with
//! a margin (braking distance included), per-joint speed limits, and acceleration
//! (or the stronger stop deceleration when coming to rest).

use crate::{Chain, DOF, Joints};

/// The limits every joint velocity command is held to.
#[derive(Clone, Copy, Debug)]
pub struct JointLimits {
    /// Lower position limits, margin included (rad).
    pub lower: Joints,
    /// Upper position limits, margin included (rad).
    pub upper: Joints,
    /// Speed limits (rad/s).
    pub max_speed: Joints,
    /// While following commands (rad/s²).
    pub max_acceleration: f64,
    /// When bringing the arm to rest (rad/s², ≥ `max_acceleration`).
    pub stop_deceleration: f64,
}

impl JointLimits {
    /// The URDF's limits, each position limit pulled in by `margin` (rad).
    pub fn from_chain(
        chain: &Chain,
        margin: f64,
        max_acceleration: f64,
        stop_deceleration: f64,
    ) -> Self {
        let mut limits = JointLimits {
            lower: [0.0; DOF],
            upper: [0.0; DOF],
            max_speed: [0.0; DOF],
            max_acceleration,
            stop_deceleration: stop_deceleration.max(max_acceleration),
        };
        for (i, spec) in chain.joints.iter().enumerate() {
            limits.lower[i] = spec.lower + margin;
            limits.upper[i] = spec.upper - margin;
            limits.max_speed[i] = spec.max_speed;
        }
        limits
    }

    /// The fastest speed toward a limit `room` away that can still be braked at
    /// `max_acceleration` within the room, on a discrete `dt` grid: v·dt + v²/2a ≤ room.
    fn braking_speed(&self, room: f64, dt: f64) -> f64 {
        let a = self.max_acceleration;
        if room <= 0.0 {
            return 0.0;
        }
        a * (-dt + (dt * dt + 2.0 * room / a).sqrt())
    }

    /// The joint velocity to apply this tick, moving from `current` toward `wanted`,
    /// and whether a limit changed it. Speed and position limits scale the whole
    /// vector (the Cartesian direction is kept); the acceleration limit scales the
    /// change; a joint next to its position limit is finally clamped on its own.
    pub fn apply(
        &self,
        q: &Joints,
        wanted: &Joints,
        current: &Joints,
        dt: f64,
        stopping: bool,
    ) -> (Joints, bool) {
        let mut scale: f64 = 1.0;
        let mut allowed = [0.0; DOF];
        for i in 0..DOF {
            let room = if wanted[i] > 0.0 {
                self.upper[i] - q[i]
            } else {
                q[i] - self.lower[i]
            };
            allowed[i] = self.braking_speed(room, dt).min(self.max_speed[i]);
            let speed = wanted[i].abs();
            if speed > allowed[i] {
                scale = scale.min(allowed[i] / speed);
            }
        }
        let mut limited = scale < 1.0;
        let rate = if stopping {
            self.stop_deceleration
        } else {
            self.max_acceleration
        };
        let mut change = [0.0; DOF];
        let mut ratio: f64 = 1.0;
        for i in 0..DOF {
            change[i] = wanted[i] * scale - current[i];
            ratio = ratio.max(change[i].abs() / (rate * dt));
        }
        if ratio > 1.0 {
            limited |= !stopping;
        }
        let mut out = [0.0; DOF];
        for i in 0..DOF {
            out[i] = current[i] + change[i] / ratio;
            // Position before acceleration: each joint can always decelerate in time
            // because its braking speed falls by at most max_acceleration·dt per tick.
            let toward = if out[i] > 0.0 {
                self.upper[i] - q[i]
            } else {
                q[i] - self.lower[i]
            };
            let bound = self.braking_speed(toward, dt).min(self.max_speed[i]);
            if out[i].abs() > bound {
                out[i] = out[i].signum() * bound;
                limited = true;
            }
        }
        (out, limited)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ArmModel;
    use proptest::prelude::*;

    proptest! {
        /// Under arbitrary (even absurd) joint velocity requests, no joint ever passes
        /// its position limit, its speed limit or its acceleration limit.
        #[test]
        fn joint_limits_are_never_exceeded(
            start in prop::array::uniform6(-1.0f64..1.0),
            commands in prop::collection::vec((prop::array::uniform6(-20.0f64..20.0), 1usize..200), 1..12),
        ) {
            let chain = ArmModel::Ur10.chain().unwrap();
            let limits = JointLimits::from_chain(&chain, 0.05, 6.0, 15.0);
            // Start near the limits so they are actually reached.
            let mut q = [0.0; DOF];
            for i in 0..DOF {
                q[i] = start[i] * limits.upper[i];
            }
            let mut qd = [0.0; DOF];
            let dt = 0.002;
            for (wanted, ticks) in commands {
                for _ in 0..ticks {
                    let stopping = wanted.iter().all(|v| *v == 0.0);
                    let (next, _) = limits.apply(&q, &wanted, &qd, dt, stopping);
                    for i in 0..DOF {
                        prop_assert!(next[i].abs() <= limits.max_speed[i] + 1e-12);
                        prop_assert!((next[i] - qd[i]).abs() <= limits.max_acceleration * dt + 1e-9,
                            "joint {i}: {} -> {}", qd[i], next[i]);
                        q[i] += next[i] * dt;
                        prop_assert!(q[i] <= limits.upper[i] + 1e-9 && q[i] >= limits.lower[i] - 1e-9,
                            "joint {i} at {} outside [{}, {}]", q[i], limits.lower[i], limits.upper[i]);
                    }
                    qd = next;
                }
            }
        }
    }
}
