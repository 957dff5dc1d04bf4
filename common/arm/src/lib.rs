//! The arms convey drives: their URDFs, the serial chain read from them (forward
//! kinematics, Jacobian), and the kinematics of control — velocity IK with orientation
//! hold and singularity slow-down, joint limits with jerk (S-curve closed forms), and the IK that finds the home pose.
//! Shared by the executor's control loop, the UR controller simulator and the
//! dashboards.

mod chain;
pub mod collision;
mod home_pose;
mod joint_limits;
mod s_curve;
mod velocity_ik;

pub use chain::{Chain, ChainError, DOF, Frames, JointSpec, Joints};
pub use home_pose::{
    DEFAULT_HOME_POSITION, DEFAULT_HOME_SEED, HomePoseError, home_joints, solve_pose, tool_down,
};
pub use joint_limits::{JointLimits, JointRates};
pub use s_curve::{approach_acceleration, braking_speed, stopping_distance};
pub use velocity_ik::{IkStep, VelocityIk, manipulability};

use serde::{Deserialize, Serialize};

/// The arms convey knows, each with its URDF (written in this project from the
/// published DH parameters, see `common/arm/urdf/`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ArmModel {
    /// UR10, CB3 series.
    Ur10,
    /// UR10e, e-Series.
    Ur10e,
}

/// Standard DH lengths (m); `alpha` is the same for both arms.
#[derive(Clone, Copy, Debug)]
pub struct DhLengths {
    /// shoulder height (m)
    pub d1: f64,
    /// upper arm length (m)
    pub a2: f64,
    /// forearm length (m)
    pub a3: f64,
    /// wrist 1 offset (m)
    pub d4: f64,
    /// wrist 2 offset (m)
    pub d5: f64,
    /// wrist 3 to flange (m)
    pub d6: f64,
}

impl ArmModel {
    /// The arm's URDF text (shipped in `common/arm/urdf/`).
    pub fn urdf(self) -> &'static str {
        match self {
            ArmModel::Ur10 => include_str!("../urdf/ur10.urdf"),
            ArmModel::Ur10e => include_str!("../urdf/ur10e.urdf"),
        }
    }

    /// The chain from `base_link` to the flange `tool0`.
    pub fn chain(self) -> Result<Chain, ChainError> {
        Chain::from_urdf(self.urdf(), "tool0")
    }

    /// The published DH lengths.
    pub fn dh(self) -> DhLengths {
        match self {
            ArmModel::Ur10 => DhLengths {
                d1: 0.1273,
                a2: -0.612,
                a3: -0.5723,
                d4: 0.163941,
                d5: 0.1157,
                d6: 0.0922,
            },
            ArmModel::Ur10e => DhLengths {
                d1: 0.1807,
                a2: -0.6127,
                a3: -0.57155,
                d4: 0.17415,
                d5: 0.11985,
                d6: 0.11655,
            },
        }
    }

    /// The controller's own RTDE output rate: 125 Hz on CB3, 500 Hz on e-Series.
    pub fn rtde_frequency(self) -> f64 {
        match self {
            ArmModel::Ur10 => 125.0,
            ArmModel::Ur10e => 500.0,
        }
    }
}
