//! An end-effector twist → joint velocity by damped least squares, the angular part
//! tracking a held orientation (which the caller turns at the commanded rate, so the
//! tool neither drifts at rest nor lags while turning). Near a singularity the
//! damping grows and the motion slows;
//! below the stop threshold, motion that would bring the arm closer to the
//! singularity is refused (motion away from it is still allowed).

use crate::{Chain, DOF, Frames, Joints};
use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};

/// |det J| of the 6×6 geometric Jacobian (m³): zero exactly at a singularity. For a
/// UR arm it factors into the elbow, wrist and shoulder singularity terms.
pub fn manipulability(j: &Matrix6<f64>) -> f64 {
    j.determinant().abs()
}

/// An end-effector twist → joint velocities by damped least squares, the tool turned
/// toward a held orientation.
#[derive(Clone, Copy, Debug)]
pub struct VelocityIk {
    /// Orientation error → corrective angular velocity (1/s).
    pub orientation_gain: f64,
    /// Cap on the corrective angular velocity (rad/s), on top of the commanded one.
    pub max_correction_speed: f64,
    /// Cap on the whole angular velocity, commanded plus corrective (rad/s).
    pub max_angular_speed: f64,
    /// Damping at the singularity itself (m); fades to zero at `slow_below`.
    pub damping: f64,
    /// Below this manipulability the damping rises and the speed is scaled down.
    pub slow_below: f64,
    /// At or below this manipulability motion toward the singularity stops.
    pub stop_below: f64,
}

/// One velocity IK solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkStep {
    /// Joint velocities (rad/s).
    pub qd: Joints,
    /// |det J| at the current joints (m³).
    pub manipulability: f64,
    /// 1 away from singularities, down to 0 at `stop_below`.
    pub singularity_scale: f64,
    /// The angular velocity (rad/s, base frame) the solution adds to the commanded one
    /// to turn the tool toward the held orientation (after the caps): a caller that
    /// keeps its own record of the commanded rate tells the two apart with it.
    pub correction: Vector3<f64>,
}

impl VelocityIk {
    /// Joint velocities for the end-effector twist `linear` (m/s) and `angular`
    /// (rad/s), both in the base frame, with the tool turned toward `hold` (the
    /// orientation it should have now).
    pub fn solve(
        &self,
        chain: &Chain,
        q: &Joints,
        frames: &Frames,
        linear: Vector3<f64>,
        angular: Vector3<f64>,
        hold: &UnitQuaternion<f64>,
    ) -> IkStep {
        let j = chain.jacobian(frames);
        let w = manipulability(&j);
        let mut correction =
            (hold * frames.tip.rotation.inverse()).scaled_axis() * self.orientation_gain;
        let speed = correction.norm();
        if speed > self.max_correction_speed {
            correction *= self.max_correction_speed / speed;
        }
        let mut angular = angular + correction;
        let total = angular.norm();
        if total > self.max_angular_speed {
            let cap = self.max_angular_speed / total;
            angular *= cap;
            correction *= cap;
        }
        let twist = Vector6::new(
            linear.x, linear.y, linear.z, angular.x, angular.y, angular.z,
        );
        let qd = self.damped(&j, w, &twist);
        let mut scale =
            ((w - self.stop_below) / (self.slow_below - self.stop_below)).clamp(0.0, 1.0);
        if scale < 1.0 {
            // Only slow what approaches the singularity: look a short step ahead.
            let mut ahead = *q;
            for i in 0..DOF {
                ahead[i] += qd[i] * 0.02;
            }
            let w_ahead = manipulability(&chain.jacobian(&chain.forward(&ahead)));
            if w_ahead >= w {
                scale = 1.0;
            }
        }
        let mut out = [0.0; DOF];
        for i in 0..DOF {
            out[i] = qd[i] * scale;
        }
        IkStep {
            qd: out,
            manipulability: w,
            singularity_scale: scale,
            correction: correction * scale,
        }
    }

    fn damped(&self, j: &Matrix6<f64>, w: f64, twist: &Vector6<f64>) -> Vector6<f64> {
        let fade = if w < self.slow_below {
            1.0 - (w / self.slow_below).powi(2)
        } else {
            0.0
        };
        // A tiny floor keeps J Jᵀ + λ²I positive definite everywhere.
        let lambda2 = (self.damping * self.damping * fade).max(1e-10);
        let a = j * j.transpose() + Matrix6::identity() * lambda2;
        match a.cholesky() {
            Some(c) => j.transpose() * c.solve(twist),
            None => Vector6::zeros(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ArmModel, DEFAULT_HOME_SEED, solve_pose, tool_down};
    use nalgebra::{Point3, Vector3};

    /// The UR10, the tool pointing down, and the joints that put its tip at `start`.
    fn arm_at(start: Point3<f64>) -> (Chain, UnitQuaternion<f64>, Joints) {
        let chain = ArmModel::Ur10.chain().unwrap();
        let down = tool_down();
        let q = solve_pose(&chain, &DEFAULT_HOME_SEED, &start, &down).unwrap();
        (chain, down, q)
    }

    fn ik() -> VelocityIk {
        VelocityIk {
            orientation_gain: 5.0,
            max_correction_speed: 0.5,
            max_angular_speed: 1.0,
            damping: 0.05,
            slow_below: 0.02,
            stop_below: 0.004,
        }
    }

    /// Away from singularities the commanded Cartesian velocity is tracked: the tip
    /// moves along it and the orientation stays put.
    #[test]
    fn commanded_velocity_is_tracked_away_from_singularities() {
        let start = Point3::new(0.5, 0.1, 0.4);
        let (chain, down, mut q) = arm_at(start);
        let dt = 0.002;
        for v in [
            Vector3::new(0.2, 0.0, 0.0),
            Vector3::new(0.0, -0.15, 0.1),
            Vector3::new(-0.1, 0.1, -0.2),
        ] {
            for _ in 0..250 {
                let frames = chain.forward(&q);
                let before = frames.tip.translation.vector;
                let step = ik().solve(&chain, &q, &frames, v, Vector3::zeros(), &down);
                assert_eq!(step.singularity_scale, 1.0);
                for (qi, v) in q.iter_mut().zip(step.qd) {
                    *qi += v * dt;
                }
                let after = chain.forward(&q);
                let moved = (after.tip.translation.vector - before) / dt;
                assert!(
                    (moved - v).norm() < 2e-3 * v.norm().max(1.0),
                    "{moved} vs {v}"
                );
                assert!(after.tip.rotation.angle_to(&down) < 1e-3);
            }
        }
    }

    #[test]
    fn motion_into_a_singularity_stops_and_motion_out_of_it_does_not() {
        let (chain, down, mut q) = arm_at(Point3::new(0.6, 0.15, 0.3));
        // Stretch outward (elbow singularity at full reach) for 10 s at 0.2 m/s.
        let outward = Vector3::new(0.2, 0.0, 0.0);
        let mut last_w = f64::INFINITY;
        for _ in 0..5000 {
            let frames = chain.forward(&q);
            let step = ik().solve(&chain, &q, &frames, outward, Vector3::zeros(), &down);
            last_w = step.manipulability;
            for (qi, v) in q.iter_mut().zip(step.qd) {
                *qi += v * 0.002;
            }
        }
        assert!(
            last_w > 0.9 * ik().stop_below,
            "manipulability fell to {last_w}"
        );
        let frames = chain.forward(&q);
        let stuck = ik().solve(&chain, &q, &frames, outward, Vector3::zeros(), &down);
        assert!(stuck.qd.iter().map(|v| v.abs()).fold(0.0, f64::max) < 0.05);
        let back = ik().solve(&chain, &q, &frames, -outward, Vector3::zeros(), &down);
        assert_eq!(back.singularity_scale, 1.0);
    }

    /// A commanded angular velocity turns the tool at that rate about the base axes
    /// while the tip stays put, as long as the held orientation turns with it.
    #[test]
    fn commanded_angular_velocity_is_tracked() {
        let start = Point3::new(0.5, 0.1, 0.4);
        let (chain, down, mut q) = arm_at(start);
        let dt = 0.002;
        let mut hold = down;
        for w in [
            Vector3::new(0.0, 0.0, 0.4),
            Vector3::new(0.3, 0.0, 0.0),
            Vector3::new(0.0, -0.2, 0.2),
        ] {
            for _ in 0..250 {
                let frames = chain.forward(&q);
                let before = frames.tip;
                hold = UnitQuaternion::from_scaled_axis(w * dt) * hold;
                let step = ik().solve(&chain, &q, &frames, Vector3::zeros(), w, &hold);
                for (qi, v) in q.iter_mut().zip(step.qd) {
                    *qi += v * dt;
                }
                let after = chain.forward(&q).tip;
                let turned = (after.rotation * before.rotation.inverse()).scaled_axis() / dt;
                // The hold is a tick ahead when a turn starts: the first ticks turn up
                // to gain × dt (1 %) faster, then the rate settles on the command (2 % held).
                assert!((turned - w).norm() < 0.02 * w.norm(), "{turned} vs {w}");
                let moved = after.translation.vector - before.translation.vector;
                assert!(moved.norm() / dt < 2e-3, "the tip moved {moved}");
            }
        }
        assert!(chain.forward(&q).tip.rotation.angle_to(&hold) < 1e-3);
        assert!((chain.forward(&q).tip.translation.vector - start.coords).norm() < 1e-3);
    }
}
