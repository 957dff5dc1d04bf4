//! Cartesian safety limits applied to every command before the backend sees it:
//! linear and angular speed, linear and angular acceleration (or the stronger stop
//! deceleration when coming to rest), jerk while following (the acceleration eases in
//! and out: an S-curve), and a workspace box the end effector may not leave.

use convey_arm::approach_acceleration;
use convey_math::Vector;
use convey_protocol::wire::SPEED_SCALE_MIN;

/// The box's braking profile plans with this share of the deceleration, so that the
/// joints (whose own acceleration limits have precedence) can always follow it.
const BOX_BRAKING_SHARE: f64 = 0.5;

/// Limits on the end effector's velocity command.
#[derive(Clone, Copy, Debug)]
pub struct CartesianLimits {
    /// Speed (m/s).
    pub max_speed: f64,
    /// Acceleration while following (m/s²).
    pub max_acceleration: f64,
    /// Deceleration when coming to rest (m/s²).
    pub stop_deceleration: f64,
    /// The workspace box's lower corner (base frame, m).
    pub workspace_min: [f64; 3],
    /// The workspace box's upper corner (base frame, m).
    pub workspace_max: [f64; 3],
    /// Angular speed of the tool (rad/s).
    pub max_angular_speed: f64,
    /// Angular acceleration while following (rad/s²).
    pub max_angular_acceleration: f64,
    /// Angular deceleration when coming to rest (rad/s²).
    pub angular_stop_deceleration: f64,
    /// Jerk while following (m/s³); a stop is held to the joints' jerk bound only.
    pub max_jerk: f64,
    /// Angular jerk while following (rad/s³).
    pub max_angular_jerk: f64,
}

impl CartesianLimits {
    /// The velocity to apply this tick, moving from `current` (reached with
    /// `acceleration`) toward `target`, and whether a limit changed it. `stopping`
    /// selects the stop deceleration.
    pub fn apply(
        &self,
        target: Vector,
        current: Vector,
        acceleration: Vector,
        position: Vector,
        dt: f64,
        stopping: bool,
    ) -> (Vector, bool) {
        let mut wanted = target.clamp_norm(self.max_speed);
        let mut limited = wanted != target;
        let rate = if stopping {
            self.stop_deceleration
        } else {
            self.max_acceleration
        };
        // Toward each face of the workspace, never faster than what can still be
        // braked to rest at `rate` before the face: v ≤ √(2·rate·distance).
        let mut coords = wanted.to_array3();
        for (i, c) in coords.iter_mut().enumerate() {
            let room = if *c > 0.0 {
                self.workspace_max[i] - position.get(i)
            } else {
                position.get(i) - self.workspace_min[i]
            };
            let allowed = (2.0 * BOX_BRAKING_SHARE * rate * room.max(0.0)).sqrt();
            if c.abs() > allowed {
                *c = c.signum() * allowed;
                limited = true;
            }
        }
        wanted = Vector::from(coords);
        let applied = if stopping {
            current + (wanted - current).clamp_norm(rate * dt)
        } else {
            // The speed limit is kept even where easing the acceleration would pass
            // it (a turn at full speed): the joints' own jerk bound still holds.
            let applied = jerk_limited(wanted, current, acceleration, rate, self.max_jerk, dt)
                .clamp_norm(self.max_speed);
            limited |= applied != wanted;
            applied
        };
        // Position before acceleration: a turn that used up the acceleration budget
        // must not cost the braking toward a face. The discrete braking speed falls
        // by at most rate·dt per tick, so this never asks more than that of an axis.
        let mut coords = applied.to_array3();
        for (i, c) in coords.iter_mut().enumerate() {
            let room = if *c > 0.0 {
                self.workspace_max[i] - position.get(i)
            } else {
                position.get(i) - self.workspace_min[i]
            };
            let bound = braking_speed(rate, room, dt);
            if c.abs() > bound {
                *c = c.signum() * bound;
                limited = true;
            }
        }
        (Vector::from(coords), limited)
    }
}

impl CartesianLimits {
    /// The face of the workspace box that slows `target` most at `position` (its axis
    /// and whether it is the upper one), with the share of the commanded speed toward
    /// it that is left — for saying why the arm does not follow; `None` where no face
    /// slows it.
    pub fn face_in_the_way(
        &self,
        target: Vector,
        position: Vector,
    ) -> Option<(crate::holdback::Holdback, f64)> {
        let mut worst: Option<(crate::holdback::Holdback, f64)> = None;
        for (i, c) in target.to_array3().iter().enumerate() {
            if c.abs() < 1e-9 {
                continue;
            }
            let upper = *c > 0.0;
            let room = if upper {
                self.workspace_max[i] - position.get(i)
            } else {
                position.get(i) - self.workspace_min[i]
            };
            let allowed = (2.0 * BOX_BRAKING_SHARE * self.max_acceleration * room.max(0.0)).sqrt();
            let share = (allowed / c.abs()).min(1.0);
            if share < 1.0 && worst.is_none_or(|(_, least)| share < least) {
                let face = crate::holdback::Holdback::Workspace {
                    axis: i as u8,
                    upper,
                };
                worst = Some((face, share));
            }
        }
        worst
    }

    /// These limits with the linear and angular speed scaled by `scale` (the
    /// operator's speed scale, clamped to [`SPEED_SCALE_MIN`, 1]; a non-finite one
    /// counts as the slowest): never faster than unscaled.
    pub fn scaled(&self, scale: f64) -> CartesianLimits {
        let scale = if scale.is_finite() {
            scale.clamp(SPEED_SCALE_MIN, 1.0)
        } else {
            SPEED_SCALE_MIN
        };
        CartesianLimits {
            max_speed: self.max_speed * scale,
            max_angular_speed: self.max_angular_speed * scale,
            ..*self
        }
    }

    /// The angular velocity to apply this tick (rad/s, base frame), moving from
    /// `current` toward `target` within the angular speed and acceleration (or stop
    /// deceleration), and whether a limit changed it.
    pub fn apply_angular(
        &self,
        target: [f64; 3],
        current: [f64; 3],
        acceleration: [f64; 3],
        dt: f64,
        stopping: bool,
    ) -> ([f64; 3], bool) {
        let target = Vector::from(target);
        let wanted = target.clamp_norm(self.max_angular_speed);
        let mut limited = wanted != target;
        let rate = if stopping {
            self.angular_stop_deceleration
        } else {
            self.max_angular_acceleration
        };
        let current = Vector::from(current);
        let applied = if stopping {
            current + (wanted - current).clamp_norm(rate * dt)
        } else {
            let acceleration = Vector::from(acceleration);
            let applied = jerk_limited(
                wanted,
                current,
                acceleration,
                rate,
                self.max_angular_jerk,
                dt,
            )
            .clamp_norm(self.max_angular_speed);
            limited |= applied != wanted;
            applied
        };
        (applied.to_array3(), limited)
    }
}

/// One tick of an S-curve from `current` (reached with `acceleration`) toward
/// `wanted`: the acceleration turns toward the one that arrives without passing the
/// target (at most `rate`), by at most `jerk`·dt.
fn jerk_limited(
    wanted: Vector,
    current: Vector,
    acceleration: Vector,
    rate: f64,
    jerk: f64,
    dt: f64,
) -> Vector {
    let error = wanted - current;
    let distance = error.norm();
    let heading = if distance > 0.0 {
        error * (rate.min(approach_acceleration(distance, jerk, dt)) / distance)
    } else {
        Vector::zeros(3)
    };
    let next = acceleration + (heading - acceleration).clamp_norm(jerk * dt);
    current + next * dt
}

/// The fastest speed toward a face `room` away that still stops before it at
/// deceleration `a` on a `dt` grid: v·dt + v²/2a ≤ room.
fn braking_speed(a: f64, room: f64, dt: f64) -> f64 {
    if room <= 0.0 {
        return 0.0;
    }
    a * (-dt + (dt * dt + 2.0 * room / a).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn limits() -> CartesianLimits {
        CartesianLimits {
            max_speed: 0.5,
            max_acceleration: 2.0,
            stop_deceleration: 25.0,
            workspace_min: [-1.0, -1.0, 0.0],
            workspace_max: [1.0, 1.0, 1.0],
            max_angular_speed: 0.8,
            max_angular_acceleration: 3.0,
            angular_stop_deceleration: 20.0,
            max_jerk: 20.0,
            max_angular_jerk: 30.0,
        }
    }

    proptest! {
        /// Under arbitrary commands the end effector never exceeds the speed limit or
        /// the acceleration limit on any axis, and never leaves the workspace; away
        /// from the workspace's faces (where braking for a face comes first) its
        /// acceleration changes by at most the jerk limit.
        #[test]
        fn limits_are_never_exceeded(commands in prop::collection::vec((-5.0f64..5.0, -5.0f64..5.0, -5.0f64..5.0, 1usize..60), 1..40)) {
            let l = limits();
            let dt = 0.002;
            let mut p = Vector::new3(0.0, 0.0, 0.5);
            let mut v = Vector::zeros(3);
            let mut a = Vector::zeros(3);
            for (x, y, z, ticks) in commands {
              for _ in 0..ticks {
                let (next, _) = l.apply(Vector::new3(x, y, z), v, a, p, dt, false);
                prop_assert!(next.norm() <= l.max_speed + 1e-12);
                for i in 0..3 {
                    prop_assert!((next.get(i) - v.get(i)).abs() <= l.max_acceleration * dt + 1e-12);
                }
                let next_a = (next - v) * (1.0 / dt);
                let clear = (0..3).all(|i| {
                    p.get(i) - l.workspace_min[i] > 0.3 && l.workspace_max[i] - p.get(i) > 0.3
                });
                // On the speed limit's sphere a turn is held to the speed first.
                if clear && next.norm() < l.max_speed - 1e-9 {
                    prop_assert!((next_a - a).norm() <= l.max_jerk * dt + 1e-9,
                        "jerk {} m/s³", (next_a - a).norm() / dt);
                }
                a = next_a;
                v = next;
                p += v * dt;
                for i in 0..3 {
                    prop_assert!(p.get(i) <= l.workspace_max[i] + 1e-12);
                    prop_assert!(p.get(i) >= l.workspace_min[i] - 1e-12);
                }
              }
            }
        }
    }

    proptest! {
        /// Under arbitrary angular commands the tool never turns faster than its
        /// angular speed limit or changes its rate faster than its acceleration, and
        /// while following (not stopping) its angular acceleration changes by at most
        /// the jerk limit.
        #[test]
        fn angular_limits_are_never_exceeded(commands in prop::collection::vec((prop::array::uniform3(-9.0f64..9.0), any::<bool>(), 1usize..60), 1..40)) {
            let l = limits();
            let dt = 0.002;
            let mut w = [0.0; 3];
            let mut a = [0.0; 3];
            for (target, stopping, ticks) in commands {
              for _ in 0..ticks {
                let (next, _) = l.apply_angular(target, w, a, dt, stopping);
                let rate = if stopping { l.angular_stop_deceleration } else { l.max_angular_acceleration };
                prop_assert!(Vector::from(next).norm() <= l.max_angular_speed + 1e-12);
                let change = Vector::from(next) - Vector::from(w);
                // After a stop's harder deceleration the acceleration eases back at the
                // jerk bound, so it may be above the following limit for a few ticks.
                let eased = Vector::from(a).norm() * dt + l.max_angular_jerk * dt * dt;
                prop_assert!(change.norm() <= (rate * dt).max(eased) + 1e-12);
                let next_a = change * (1.0 / dt);
                if !stopping && Vector::from(next).norm() < l.max_angular_speed - 1e-9 {
                    prop_assert!((next_a - Vector::from(a)).norm() <= l.max_angular_jerk * dt + 1e-9);
                }
                a = next_a.to_array3();
                w = next;
              }
            }
        }
    }

    #[test]
    fn stopping_uses_the_stop_deceleration() {
        let l = limits();
        let (v, _) = l.apply(
            Vector::zeros(3),
            Vector::new3(0.25, 0.0, 0.0),
            Vector::zeros(3),
            Vector::zeros(3),
            0.002,
            true,
        );
        assert!((v.get(0) - (0.25 - 0.05)).abs() < 1e-12);
    }
}
