//! Joint-space limits applied to every joint velocity command: position limits with
//! a margin, per-joint speed limits, acceleration (or the stronger stop deceleration
//! when coming to rest) and jerk. Each tick moves every joint's acceleration by at
//! most jerk·dt, toward the wanted velocity along one shared fraction (so the joints
//! keep their proportions, and the tool its direction, unless one joint meets a
//! bound of its own), and only to accelerations from which a jerk-limited stop still
//! fits before the position limit and under the speed limit.

use crate::s_curve::{approach_acceleration, braking_speed, stopping_distance};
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
    /// Jerk, always, stops included (rad/s³).
    pub max_jerk: f64,
}

/// The commanded joint motion a limiter starts each tick from: the velocity it
/// commanded last tick and the acceleration that got there.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointRates {
    /// Commanded joint velocities (rad/s).
    pub qd: Joints,
    /// The acceleration of the last tick, (qd − previous qd)/dt (rad/s²).
    pub qdd: Joints,
}

impl JointRates {
    /// At rest.
    pub const REST: JointRates = JointRates {
        qd: [0.0; DOF],
        qdd: [0.0; DOF],
    };

    /// Moving at `qd` with no acceleration.
    pub fn moving(qd: Joints) -> JointRates {
        JointRates {
            qd,
            qdd: [0.0; DOF],
        }
    }
}

/// Bisection steps for the largest acceleration that keeps a stop before a position
/// limit: the interval is 2·jerk·dt wide, so this resolves it to 1/1024 of that.
const VIABILITY_STEPS: usize = 10;

impl JointLimits {
    /// The URDF's limits, each position limit pulled in by `margin` (rad).
    pub fn from_chain(
        chain: &Chain,
        margin: f64,
        max_acceleration: f64,
        stop_deceleration: f64,
        max_jerk: f64,
    ) -> Self {
        let mut limits = JointLimits {
            lower: [0.0; DOF],
            upper: [0.0; DOF],
            max_speed: [0.0; DOF],
            max_acceleration,
            stop_deceleration: stop_deceleration.max(max_acceleration),
            max_jerk,
        };
        for (i, spec) in chain.joints.iter().enumerate() {
            limits.lower[i] = spec.lower + margin;
            limits.upper[i] = spec.upper - margin;
            limits.max_speed[i] = spec.max_speed;
        }
        limits
    }

    /// The joint velocity to apply this tick, moving from `current` toward `wanted`,
    /// and whether a limit changed it.
    ///
    /// The wanted vector is first scaled as a whole to the speed limits and to the
    /// speeds that can still stop before a position limit (the direction is kept).
    /// The acceleration toward it eases in and out at the jerk bound; all joints move
    /// their acceleration along one shared fraction of the way; then each joint is
    /// held inside its own bounds: jerk, acceleration, a stop before its position
    /// limits, its speed limit.
    #[allow(clippy::needless_range_loop)] // six arrays indexed by joint, side by side
    pub fn apply(
        &self,
        q: &Joints,
        wanted: &Joints,
        current: &JointRates,
        dt: f64,
        stopping: bool,
    ) -> (JointRates, bool) {
        let jerk = self.max_jerk;
        let rate = if stopping {
            self.stop_deceleration
        } else {
            self.max_acceleration
        };
        let target = self.shaped_target(q, wanted);
        let mut limited = target != *wanted;

        // The acceleration that heads for the target and eases off in time to arrive
        // there without passing it, shared by all joints in proportion to their error.
        // A moving target is followed a little behind (by about a²/2j), never past.
        let mut largest: f64 = 0.0;
        for i in 0..DOF {
            largest = largest.max((target[i] - current.qd[i]).abs());
        }
        let peak = if largest > 0.0 {
            rate.min(approach_acceleration(largest, jerk, dt)) / largest
        } else {
            0.0
        };
        let mut heading = [0.0; DOF];
        let mut bounds = [(0.0, 0.0); DOF];
        for i in 0..DOF {
            heading[i] = (target[i] - current.qd[i]) * peak;
            bounds[i] = self.acceleration_bounds(i, q[i], current, dt, rate);
        }

        // Straight toward the target where every joint's bounds allow it: the velocity
        // changes along the error (a share `step` of it, at most the heading's), so the
        // joints move in proportion and the tool along its commanded direction.
        let (mut least, mut most): (f64, f64) = (0.0, peak * dt);
        for i in 0..DOF {
            let error = target[i] - current.qd[i];
            let (lo, hi) = bounds[i];
            if error == 0.0 {
                if lo > 0.0 || hi < 0.0 {
                    most = -1.0;
                }
                continue;
            }
            let (a, b) = if error > 0.0 {
                (lo * dt / error, hi * dt / error)
            } else {
                (hi * dt / error, lo * dt / error)
            };
            least = least.max(a);
            most = most.min(b);
        }
        if most >= least && most > 0.0 {
            let mut next = JointRates::REST;
            for i in 0..DOF {
                let change = most * (target[i] - current.qd[i]);
                next.qd[i] = current.qd[i] + change;
                next.qdd[i] = change / dt;
            }
            return (next, limited || (most < peak * dt && !stopping));
        }

        // Otherwise one fraction of the way from the last acceleration to the heading
        // for all joints whose last acceleration is inside their bounds.
        let mut fraction: f64 = 1.0;
        for i in 0..DOF {
            let (lo, hi) = bounds[i];
            let from = current.qdd[i];
            if from < lo || from > hi {
                continue;
            }
            let step = heading[i] - from;
            if from + step > hi {
                fraction = fraction.min((hi - from) / step);
            } else if from + step < lo {
                fraction = fraction.min((lo - from) / step);
            }
        }
        if fraction < 1.0 && !stopping {
            limited = true;
        }
        // Within one tick of the target, by an acceleration inside every bound that
        // the next tick can take back to zero: arrive exactly (at rest is at rest).
        let arrives = (0..DOF).all(|i| {
            let a = (target[i] - current.qd[i]) / dt;
            a >= bounds[i].0 && a <= bounds[i].1 && a.abs() <= jerk * dt
        });
        if arrives {
            let mut next = JointRates {
                qd: target,
                qdd: [0.0; DOF],
            };
            for i in 0..DOF {
                next.qdd[i] = (target[i] - current.qd[i]) / dt;
            }
            return (next, limited);
        }
        let mut next = JointRates::REST;
        for i in 0..DOF {
            let (lo, hi) = bounds[i];
            let from = current.qdd[i];
            let chosen = from + fraction * (heading[i] - from);
            let held = chosen.clamp(lo, hi);
            limited |= held != chosen;
            next.qdd[i] = held;
            next.qd[i] = current.qd[i] + held * dt;
        }
        (next, limited)
    }

    /// The joint whose position limit slows `wanted` most at `q` (its index, whether
    /// it is the upper limit, and the share of `wanted` it leaves), if one does: for
    /// saying why the arm does not follow.
    pub fn position_bound(&self, q: &Joints, wanted: &Joints) -> Option<(usize, bool, f64)> {
        let mut worst: Option<(usize, bool, f64)> = None;
        for i in 0..DOF {
            if wanted[i] == 0.0 {
                continue;
            }
            let upper = wanted[i] > 0.0;
            let room = if upper {
                self.upper[i] - q[i]
            } else {
                q[i] - self.lower[i]
            };
            let allowed = braking_speed(room, self.max_jerk, self.max_acceleration);
            let share = (allowed / wanted[i].abs()).min(1.0);
            if share < 1.0 && worst.is_none_or(|(_, _, least)| share < least) {
                worst = Some((i, upper, share));
            }
        }
        worst
    }

    /// `wanted` scaled as a whole so that no joint exceeds its speed limit or the
    /// speed from which a jerk-limited stop just fits before its position limit.
    fn shaped_target(&self, q: &Joints, wanted: &Joints) -> Joints {
        let mut scale: f64 = 1.0;
        for i in 0..DOF {
            let room = if wanted[i] > 0.0 {
                self.upper[i] - q[i]
            } else {
                q[i] - self.lower[i]
            };
            let allowed =
                braking_speed(room, self.max_jerk, self.max_acceleration).min(self.max_speed[i]);
            if wanted[i].abs() > allowed {
                scale = scale.min(allowed / wanted[i].abs());
            }
        }
        let mut target = *wanted;
        if scale < 1.0 {
            for v in &mut target {
                *v *= scale;
            }
        }
        target
    }

    /// Joint `i`'s bounds on this tick's acceleration, narrowed in order of
    /// precedence — jerk, acceleration, the stops before both position limits, the
    /// speed limit — each only as far as the earlier ones leave room.
    fn acceleration_bounds(
        &self,
        i: usize,
        q: f64,
        current: &JointRates,
        dt: f64,
        rate: f64,
    ) -> (f64, f64) {
        let (v, a) = (current.qd[i], current.qdd[i]);
        let step = self.max_jerk * dt;
        let mut bounds = (a - step, a + step);
        bounds = narrow(bounds, -rate, rate);
        let hi = self.largest_safe(bounds, |x| self.stops_before(x, q, v, dt, self.upper[i]));
        let lo = -self.largest_safe((-bounds.1, -bounds.0), |x| {
            self.stops_before(x, -q, -v, dt, -self.lower[i])
        });
        bounds = narrow(bounds, lo, hi);
        let speed = self.max_speed[i];
        narrow(
            bounds,
            -approach_acceleration(speed + v, self.max_jerk, dt),
            approach_acceleration(speed - v, self.max_jerk, dt),
        )
    }

    /// Whether accelerating at `acceleration` this tick, from position `q` and
    /// velocity `v`, leaves a jerk-limited stop (at the following deceleration) that
    /// ends before `limit` above. One tick at the new speed is kept in hand for the
    /// discrete steps.
    fn stops_before(&self, acceleration: f64, q: f64, v: f64, dt: f64, limit: f64) -> bool {
        let v_next = v + acceleration * dt;
        let q_next = q + v_next * dt;
        let stop = stopping_distance(v_next, acceleration, self.max_jerk, self.max_acceleration);
        q_next + stop + v_next.max(0.0) * dt <= limit
    }

    /// The largest acceleration in `(lo, hi)` that `safe` accepts, by bisection (it
    /// accepts every lower one too); `lo` when none is accepted: the hardest braking
    /// the jerk bound allows.
    fn largest_safe(&self, (lo, hi): (f64, f64), safe: impl Fn(f64) -> bool) -> f64 {
        if safe(hi) {
            return hi;
        }
        if !safe(lo) {
            return lo;
        }
        let (mut good, mut bad) = (lo, hi);
        for _ in 0..VIABILITY_STEPS {
            let mid = (good + bad) / 2.0;
            if safe(mid) {
                good = mid;
            } else {
                bad = mid;
            }
        }
        good
    }
}

/// `(lo, hi)` narrowed to `[floor, ceiling]` as far as it stays non-empty: a bound
/// that would leave nothing is met at the nearest end instead.
fn narrow((lo, hi): (f64, f64), floor: f64, ceiling: f64) -> (f64, f64) {
    let lo = lo.max(floor).min(hi);
    let hi = hi.min(ceiling).max(lo);
    (lo, hi)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // joints indexed side by side
mod tests {
    use super::*;
    use crate::ArmModel;
    use proptest::prelude::*;

    fn limits() -> JointLimits {
        let chain = ArmModel::Ur10.chain().unwrap();
        JointLimits::from_chain(&chain, 0.05, 6.0, 15.0, 300.0)
    }

    /// A step in the wanted velocity is followed along an S-curve: the acceleration
    /// ramps at the jerk bound, the velocity arrives without overshoot.
    #[test]
    fn a_step_is_followed_with_bounded_jerk_and_no_overshoot() {
        let limits = limits();
        let dt = 0.002;
        let q = [0.0; DOF];
        let wanted = [1.0, -0.5, 0.25, 0.0, 0.0, 0.0];
        let mut rates = JointRates::REST;
        let mut settled_at = None;
        for tick in 0..400 {
            let (next, _) = limits.apply(&q, &wanted, &rates, dt, false);
            for i in 0..DOF {
                assert!((next.qdd[i] - rates.qdd[i]).abs() <= limits.max_jerk * dt + 1e-9);
                assert!(next.qdd[i].abs() <= limits.max_acceleration + 1e-9);
                assert!(next.qd[i].abs() <= wanted[i].abs() + 1e-9, "overshoot");
                // The proportions between the joints are kept all the way.
                assert!((next.qd[i] - wanted[i] * next.qd[0]).abs() < 1e-9);
            }
            rates = next;
            if settled_at.is_none() && (rates.qd[0] - 1.0).abs() < 1e-6 {
                settled_at = Some(tick);
            }
        }
        // Ramp up for 6/300 s, 1 rad/s at 6 rad/s² less the ramps, ramp down:
        // 1/6 + 6/300 = 0.187 s, 93 ticks.
        let settled = settled_at.expect("settles") as f64 * dt;
        assert!((settled - 0.187).abs() < 0.01, "settled after {settled} s");
    }

    proptest! {
        /// Under arbitrary (even absurd) joint velocity requests, no joint ever passes
        /// its position limit, its speed limit, its acceleration limit or its jerk
        /// limit.
        #[test]
        fn joint_limits_are_never_exceeded(
            start in prop::array::uniform6(-1.0f64..1.0),
            commands in prop::collection::vec((prop::array::uniform6(-20.0f64..20.0), 1usize..200), 1..12),
        ) {
            let limits = limits();
            // Start near the limits so they are actually reached.
            let mut q = [0.0; DOF];
            for i in 0..DOF {
                q[i] = start[i] * limits.upper[i];
            }
            let mut rates = JointRates::REST;
            let dt = 0.002;
            for (wanted, ticks) in commands {
                for _ in 0..ticks {
                    let stopping = wanted.iter().all(|v| *v == 0.0);
                    let (next, _) = limits.apply(&q, &wanted, &rates, dt, stopping);
                    for i in 0..DOF {
                        prop_assert!(next.qd[i].abs() <= limits.max_speed[i] + 1e-9,
                            "joint {i} at {} rad/s", next.qd[i]);
                        prop_assert!(next.qdd[i].abs() <= limits.stop_deceleration + 1e-9);
                        prop_assert!(stopping || next.qdd[i].abs() <= limits.max_acceleration + 1e-9
                            || next.qdd[i].abs() < rates.qdd[i].abs(),
                            "joint {i}: {} -> {} rad/s²", rates.qdd[i], next.qdd[i]);
                        prop_assert!((next.qdd[i] - rates.qdd[i]).abs() <= limits.max_jerk * dt + 1e-9,
                            "joint {i}: jerk {} rad/s³", (next.qdd[i] - rates.qdd[i]) / dt);
                        q[i] += next.qd[i] * dt;
                        prop_assert!(q[i] <= limits.upper[i] + 1e-9 && q[i] >= limits.lower[i] - 1e-9,
                            "joint {i} at {} outside [{}, {}]", q[i], limits.lower[i], limits.upper[i]);
                    }
                    rates = next;
                }
            }
        }
    }
}
