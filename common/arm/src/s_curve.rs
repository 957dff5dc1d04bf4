//! Jerk-limited (S-curve) motion along one axis in closed form: how far a motion
//! travels while it is braked to rest, how fast it may move toward a limit, and how
//! hard it may accelerate toward a speed without overshooting it. The joint limiter
//! and the Cartesian limiter share these.
//!
//! The stop used throughout is the fastest one with both bounds: the acceleration
//! ramps at the jerk bound to at most the deceleration bound, is held there, and ramps
//! back to zero exactly as the velocity reaches zero (a trapezoid in acceleration,
//! or a triangle when the speed is too low to reach the deceleration bound).

/// Forward distance covered while braking from velocity `v` and acceleration `a`
/// (positive toward the limit) to rest, with jerk at most `jerk` and deceleration at
/// most `decel` (both > 0). A motion that only moves away gives 0.
pub fn stopping_distance(v: f64, a: f64, jerk: f64, decel: f64) -> f64 {
    // Braking harder than `decel` is counted as braking at `decel`: that only
    // over-estimates the distance, the safe side.
    let mut a = a.max(-decel);
    let mut v = v;
    if v < 0.0 {
        if a <= 0.0 {
            return 0.0;
        }
        // Ramping the acceleration down, the velocity peaks at v + a²/2j; if that is
        // still backward, the motion never comes forward.
        if v + a * a / (2.0 * jerk) <= 0.0 {
            return 0.0;
        }
        // It turns forward at t0 (v + a·t − j·t²/2 = 0, the first root), with a − j·t0
        // left; what it covered backward before is not counted.
        let t0 = (a - (a * a + 2.0 * jerk * v).sqrt()) / jerk;
        a -= jerk * t0;
        v = 0.0;
    }
    if a >= 0.0 {
        // The stop starts with the ramp from a down through zero: the part to zero,
        // then the stop from zero acceleration.
        let t = a / jerk;
        let ramp = v * t + a * t * t / 2.0 - jerk * t * t * t / 6.0;
        return ramp + from_zero_acceleration(v + a * a / (2.0 * jerk), jerk, decel);
    }
    let braking = -a;
    if v <= braking * braking / (2.0 * jerk) {
        // Easing the braking off at once still stops it: v + a·t + j·t²/2 = 0.
        let t = (braking - (braking * braking - 2.0 * jerk * v).max(0.0).sqrt()) / jerk;
        return v * t + a * t * t / 2.0 + jerk * t * t * t / 6.0;
    }
    // Already inside a stop's first ramp: the stop from the speed v0 at which that
    // ramp began, less the part of the ramp already behind.
    let v0 = v + braking * braking / (2.0 * jerk);
    let tau = braking / jerk;
    let behind = v0 * tau - jerk * tau * tau * tau / 6.0;
    from_zero_acceleration(v0, jerk, decel) - behind
}

/// The stop's distance from speed `v` at zero acceleration. The velocity profile is
/// symmetric about its middle, so the distance is v/2 times the stop's duration.
fn from_zero_acceleration(v: f64, jerk: f64, decel: f64) -> f64 {
    if v <= 0.0 {
        0.0
    } else if jerk * v <= decel * decel {
        // Triangle: the deceleration peaks at √(j·v) below the bound.
        v * (v / jerk).sqrt()
    } else {
        // Trapezoid: two ramps of decel/j and a hold.
        v * decel / (2.0 * jerk) + v * v / (2.0 * decel)
    }
}

/// The fastest speed at zero acceleration from which the stop fits in `room`: the
/// inverse of the stop's distance.
pub fn braking_speed(room: f64, jerk: f64, decel: f64) -> f64 {
    if room <= 0.0 {
        return 0.0;
    }
    // The speed whose stop just reaches the deceleration bound, and that stop's room.
    let corner = decel * decel / jerk;
    if room <= corner * decel / jerk {
        (room * jerk.sqrt()).powf(2.0 / 3.0)
    } else {
        (-corner + (corner * corner + 8.0 * decel * room).sqrt()) / 2.0
    }
}

/// The largest acceleration for the next tick of `dt` from which a velocity `room`
/// short of a bound (or of a target) still reaches it without passing it, easing off
/// at the jerk bound afterwards: v + a·dt + a²/2j ≤ bound. A negative room (already
/// past) asks for the acceleration that is back on the bound after one tick.
pub fn approach_acceleration(room: f64, jerk: f64, dt: f64) -> f64 {
    if room >= 0.0 {
        jerk * (-dt + (dt * dt + 2.0 * room / jerk).sqrt())
    } else {
        room / dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The stop this module describes, integrated in fine steps: jerk −j down to
    /// −decel, hold, and ease off once easing off from there just reaches rest. The
    /// distance counts from where the motion first moves forward.
    fn simulated_stop(v: f64, a: f64, jerk: f64, decel: f64) -> f64 {
        let h = 1e-5;
        let (mut v, mut a) = (v, a.max(-decel));
        let mut x = 0.0;
        let mut turned_at = (v >= 0.0).then_some(0.0);
        let mut farthest: f64 = 0.0;
        let mut easing = false;
        for _ in 0..10_000_000 {
            easing |= a < 0.0 && v <= a * a / (2.0 * jerk);
            let next_a = if easing {
                (a + jerk * h).min(0.0)
            } else {
                (a - jerk * h).max(-decel)
            };
            let next_v = v + (a + next_a) / 2.0 * h;
            x += (v + next_v) / 2.0 * h;
            if turned_at.is_none() && next_v >= 0.0 {
                turned_at = Some(x);
            }
            match turned_at {
                Some(from) => {
                    farthest = farthest.max(x - from);
                    if next_v <= 0.0 || (easing && next_a >= 0.0) {
                        break;
                    }
                }
                // Decelerating while still moving backward: it never comes forward.
                None if next_a <= 0.0 => break,
                None => {}
            }
            v = next_v;
            a = next_a;
        }
        farthest
    }

    #[test]
    fn the_stop_of_a_known_case_matches_its_closed_form() {
        // 1 m/s, no acceleration, j = 10, decel = 2: trapezoid with 0.2 s ramps.
        // Duration 2/10 + 1/2 = 0.7 s, distance 0.35 m.
        assert!((stopping_distance(1.0, 0.0, 10.0, 2.0) - 0.35).abs() < 1e-12);
        assert!((braking_speed(0.35, 10.0, 2.0) - 1.0).abs() < 1e-12);
        // Triangle: 0.1 m/s, j = 10: peak 1 m/s², 0.1 s ramps, distance 0.1·√0.01.
        assert!((stopping_distance(0.1, 0.0, 10.0, 2.0) - 0.01).abs() < 1e-12);
        assert!((braking_speed(0.01, 10.0, 2.0) - 0.1).abs() < 1e-12);
        assert_eq!(stopping_distance(-0.5, -1.0, 10.0, 2.0), 0.0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The closed form agrees with the stop integrated in 10 µs steps, from
        /// any velocity and acceleration.
        #[test]
        fn the_closed_form_matches_the_integrated_stop(
            v in -1.0f64..2.0,
            a in -3.0f64..3.0,
            jerk in 5.0f64..200.0,
            decel in 0.5f64..4.0,
        ) {
            let closed = stopping_distance(v, a, jerk, decel);
            let simulated = simulated_stop(v, a, jerk, decel);
            prop_assert!((closed - simulated).abs() < 1e-4 * (1.0 + simulated),
                "closed {closed} vs simulated {simulated}");
        }

        /// The braking speed's stop uses exactly the room it was given.
        #[test]
        fn the_braking_speed_inverts_the_stop(
            room in 0.0f64..3.0,
            jerk in 5.0f64..500.0,
            decel in 0.5f64..25.0,
        ) {
            let v = braking_speed(room, jerk, decel);
            prop_assert!((stopping_distance(v, 0.0, jerk, decel) - room).abs() < 1e-9 * (1.0 + room));
        }

        /// Accelerating at the approach acceleration, then easing off at the jerk
        /// bound tick by tick, never passes the bound.
        #[test]
        fn the_approach_never_overshoots(room in 0.0f64..3.0, jerk in 5.0f64..500.0) {
            let dt = 0.002;
            let mut a = approach_acceleration(room, jerk, dt);
            let mut v = a * dt;
            while a > 0.0 {
                a = (a - jerk * dt).max(0.0);
                v += a * dt;
            }
            prop_assert!(v <= room + 1e-12, "{v} past {room}");
        }
    }
}
