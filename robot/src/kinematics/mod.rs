//! Arm kinematics for control: velocity IK with orientation hold and singularity
//! slow-down, joint limits, and the IK that finds the home pose. The chain itself
//! (URDF, forward kinematics, Jacobian) is shared with the dashboards and lives in
//! `convey_common::arm`.

mod home_pose;
mod joint_limits;
mod velocity_ik;

pub use convey_common::arm::{
    ArmModel, Chain, ChainError, DOF, DhLengths, Frames, JointSpec, Joints,
};
pub use home_pose::{HomePoseError, solve_pose};
pub use joint_limits::JointLimits;
pub use velocity_ik::{IkStep, VelocityIk, manipulability};
