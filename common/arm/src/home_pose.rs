//! Position + orientation IK by Newton steps on the pose error (damped least
//! squares), from a seed that picks the branch (elbow up, wrist down). Used off the
//! control path: to find the joints of the configured start pose.

use crate::{Chain, DOF, Joints};
use nalgebra::{Matrix6, Point3, UnitQuaternion, Vector6};
use thiserror::Error;

/// Why a pose has no joint solution.
#[derive(Debug, Error, PartialEq)]
#[allow(missing_docs)] // the fields are named in each variant's message
pub enum HomePoseError {
    /// Newton's steps did not reach the position from the seed.
    #[error("no joint solution reaches {target:?} from the seed (position error {residual:.4} m)")]
    Unreachable { target: [f64; 3], residual: f64 },
    /// The solution puts a joint outside its limits.
    #[error("the solution for {target:?} puts joint {joint} at {value:.3} rad, outside its limits")]
    OutsideLimits {
        target: [f64; 3],
        joint: usize,
        value: f64,
    },
}

/// The default home of the flange (m, base frame): the paper scene's start, 0.40 m
/// above the table, with the tool pointing down.
pub const DEFAULT_HOME_POSITION: [f64; 3] = [0.5, 0.0, 0.4];

/// The joints that select the IK branch of the home pose (rad): elbow up, wrist down.
pub const DEFAULT_HOME_SEED: Joints = [2.8, -1.46, 1.9, 1.13, 1.57, 1.24];

/// Tool z axis pointing straight down the base z axis.
pub fn tool_down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), std::f64::consts::PI)
}

/// The joints of the flange at `position` with the tool pointing down, on the branch
/// that `seed` selects.
pub fn home_joints(
    chain: &Chain,
    seed: &Joints,
    position: [f64; 3],
) -> Result<Joints, HomePoseError> {
    let [x, y, z] = position;
    solve_pose(chain, seed, &Point3::new(x, y, z), &tool_down())
}

/// The joints that put the flange at `position` with `orientation`, from `seed`
/// (which picks the branch), within the joint limits.
pub fn solve_pose(
    chain: &Chain,
    seed: &Joints,
    position: &Point3<f64>,
    orientation: &UnitQuaternion<f64>,
) -> Result<Joints, HomePoseError> {
    let target = [position.x, position.y, position.z];
    let mut q = *seed;
    let mut residual = f64::INFINITY;
    for _ in 0..500 {
        let frames = chain.forward(&q);
        let dp = position.coords - frames.tip.translation.vector;
        let dr = (orientation * frames.tip.rotation.inverse()).scaled_axis();
        residual = dp.norm();
        if residual < 1e-10 && dr.norm() < 1e-9 {
            break;
        }
        let error = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
        let j = chain.jacobian(&frames);
        let a = j * j.transpose() + Matrix6::identity() * 1e-6;
        let Some(c) = a.cholesky() else { break };
        let step = j.transpose() * c.solve(&error);
        let longest = step.amax();
        let shrink = if longest > 0.2 { 0.2 / longest } else { 1.0 };
        for i in 0..DOF {
            q[i] += step[i] * shrink;
        }
    }
    if residual > 1e-6 {
        return Err(HomePoseError::Unreachable { target, residual });
    }
    for (i, spec) in chain.joints.iter().enumerate() {
        if q[i] < spec.lower || q[i] > spec.upper {
            return Err(HomePoseError::OutsideLimits {
                target,
                joint: i,
                value: q[i],
            });
        }
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ArmModel;

    #[test]
    fn reaches_a_pose_and_refuses_one_out_of_reach() {
        let chain = ArmModel::Ur10.chain().unwrap();
        let down = tool_down();
        let seed = DEFAULT_HOME_SEED;
        let target = Point3::new(0.3, 0.0, 0.4);
        let q = solve_pose(&chain, &seed, &target, &down).unwrap();
        let tip = chain.forward(&q).tip;
        assert!((tip.translation.vector - target.coords).norm() < 1e-8);
        assert!(tip.rotation.angle_to(&down) < 1e-8);
        assert!(matches!(
            solve_pose(&chain, &seed, &Point3::new(2.0, 0.0, 0.4), &down),
            Err(HomePoseError::Unreachable { .. })
        ));
    }
}
