//! The arm's serial chain, read from its URDF: forward kinematics of every joint
//! frame and the geometric Jacobian of the flange. Everything is fixed-size so the
//! control loop can call it every tick without allocating.

use nalgebra::{Isometry3, Matrix6, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

/// Joints of the arms we drive (UR10, UR10e).
pub const DOF: usize = 6;
/// Joint positions or velocities, base to wrist 3 (rad, rad/s).
pub type Joints = [f64; DOF];

/// Why a URDF does not give a chain convey can drive.
#[derive(Debug, Error)]
#[allow(missing_docs)] // the fields are named in each variant's message
pub enum ChainError {
    /// The text is not a URDF.
    #[error("URDF does not parse: {0}")]
    Parse(String),
    /// The tip link is not in the URDF.
    #[error("URDF has no link named {0:?}")]
    MissingLink(String),
    #[error(
        "URDF chain from the root to {tip:?} has {found} movable joints; a {DOF}-DoF arm is needed"
    )]
    /// The chain to the tip does not have six movable joints.
    WrongDof { tip: String, found: usize },
    /// A joint on the chain is neither revolute nor fixed.
    #[error("URDF joint {joint:?} is {kind}; only revolute and fixed joints are supported")]
    UnsupportedJoint { joint: String, kind: String },
    /// A joint's axis or limits are unusable.
    #[error("URDF joint {joint:?}: {problem}")]
    BadJoint { joint: String, problem: String },
}

/// One revolute joint: where it sits on its parent, the axis it turns about, its
/// limits as the URDF states them.
#[derive(Clone, Debug)]
pub struct JointSpec {
    /// The URDF joint name.
    pub name: String,
    /// Its pose on the parent link's frame.
    pub origin: Isometry3<f64>,
    /// The axis it turns about, in its own frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower position limit (rad).
    pub lower: f64,
    /// Upper position limit (rad).
    pub upper: f64,
    /// Maximum speed (rad/s).
    pub max_speed: f64,
}

/// A six-joint serial chain from the base link to the flange.
#[derive(Clone, Debug)]
pub struct Chain {
    /// The movable joints, base first.
    pub joints: [JointSpec; DOF],
    /// Fixed transform from the last joint frame to the tip link (the flange).
    pub tip: Isometry3<f64>,
    /// Link name of every joint's child, then the tip.
    pub link_names: [String; DOF + 1],
}

/// Poses of the joint frames (after each joint's rotation) and of the tip, in the
/// base frame.
#[derive(Clone, Copy, Debug)]
pub struct Frames {
    /// Each joint's frame after its rotation.
    pub joint: [Isometry3<f64>; DOF],
    /// The tip (flange) frame.
    pub tip: Isometry3<f64>,
}

impl Chain {
    /// Builds the chain from the URDF's root link to `tip_link`.
    pub fn from_urdf(text: &str, tip_link: &str) -> Result<Chain, ChainError> {
        let robot =
            urdf_rs::read_from_string(text).map_err(|e| ChainError::Parse(e.to_string()))?;
        if !robot.links.iter().any(|l| l.name == tip_link) {
            return Err(ChainError::MissingLink(tip_link.to_string()));
        }
        // Walk from the tip to the root, then reverse.
        let mut path = Vec::new();
        let mut link = tip_link.to_string();
        while let Some(joint) = robot.joints.iter().find(|j| j.child.link == link) {
            if path.len() > robot.joints.len() {
                return Err(ChainError::BadJoint {
                    joint: joint.name.clone(),
                    problem: "the joint tree has a cycle".into(),
                });
            }
            path.push(joint);
            link = joint.parent.link.clone();
        }
        path.reverse();

        let mut pending = Isometry3::identity();
        let mut joints: Vec<JointSpec> = Vec::new();
        let mut link_names: Vec<String> = Vec::new();
        for joint in path {
            let origin = pose(&joint.origin);
            match joint.joint_type {
                urdf_rs::JointType::Fixed => pending *= origin,
                urdf_rs::JointType::Revolute => {
                    let axis = Vector3::from(joint.axis.xyz.0);
                    let Some(axis) = Unit::try_new(axis, 1e-9) else {
                        return Err(ChainError::BadJoint {
                            joint: joint.name.clone(),
                            problem: "axis has zero length".into(),
                        });
                    };
                    let l = &joint.limit;
                    if !(l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper) {
                        return Err(ChainError::BadJoint {
                            joint: joint.name.clone(),
                            problem: format!(
                                "limits [{}, {}] are not a finite range",
                                l.lower, l.upper
                            ),
                        });
                    }
                    if !(l.velocity.is_finite() && l.velocity > 0.0) {
                        return Err(ChainError::BadJoint {
                            joint: joint.name.clone(),
                            problem: format!("velocity limit {} must be > 0", l.velocity),
                        });
                    }
                    joints.push(JointSpec {
                        name: joint.name.clone(),
                        origin: pending * origin,
                        axis,
                        lower: l.lower,
                        upper: l.upper,
                        max_speed: l.velocity,
                    });
                    link_names.push(joint.child.link.clone());
                    pending = Isometry3::identity();
                }
                ref other => {
                    return Err(ChainError::UnsupportedJoint {
                        joint: joint.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    });
                }
            }
        }
        let found = joints.len();
        let wrong = || ChainError::WrongDof {
            tip: tip_link.to_string(),
            found,
        };
        link_names.push(tip_link.to_string());
        Ok(Chain {
            joints: joints.try_into().map_err(|_| wrong())?,
            tip: pending,
            link_names: link_names.try_into().map_err(|_| wrong())?,
        })
    }

    /// Forward kinematics: every joint frame and the tip for joints `q`.
    pub fn forward(&self, q: &Joints) -> Frames {
        let mut current = Isometry3::identity();
        let mut joint = [Isometry3::identity(); DOF];
        for (i, spec) in self.joints.iter().enumerate() {
            current = current * spec.origin * UnitQuaternion::from_axis_angle(&spec.axis, q[i]);
            joint[i] = current;
        }
        Frames {
            joint,
            tip: current * self.tip,
        }
    }

    /// Geometric Jacobian of the tip: rows 0–2 linear velocity, 3–5 angular velocity,
    /// both in the base frame.
    pub fn jacobian(&self, frames: &Frames) -> Matrix6<f64> {
        let tip = frames.tip.translation.vector;
        let mut j = Matrix6::zeros();
        for (i, spec) in self.joints.iter().enumerate() {
            let z = frames.joint[i].rotation * spec.axis.into_inner();
            let p = frames.joint[i].translation.vector;
            let linear = z.cross(&(tip - p));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&linear);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        j
    }

    /// Angular velocity of the tip (base frame, rad/s) for joint velocities `qd`.
    pub fn angular_velocity(&self, frames: &Frames, qd: &Joints) -> Vector3<f64> {
        let mut w = Vector3::zeros();
        for (i, rate) in qd.iter().enumerate() {
            w += frames.joint[i].rotation * self.joints[i].axis.into_inner() * *rate;
        }
        w
    }

    /// Linear velocity of a point fixed to link `link` (0-based joint index) for
    /// joint velocities `qd`.
    pub fn point_velocity(
        &self,
        frames: &Frames,
        link: usize,
        point: &Point3<f64>,
        qd: &Joints,
    ) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for (i, rate) in qd.iter().enumerate().take(link.min(DOF - 1) + 1) {
            let z = frames.joint[i].rotation * self.joints[i].axis.into_inner();
            let p = frames.joint[i].translation.vector;
            v += z.cross(&(point.coords - p)) * *rate;
        }
        v
    }
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ArmModel;
    use nalgebra::Matrix4;
    use proptest::prelude::*;

    /// The closed-form standard DH product, written independently of the URDF.
    fn dh_forward(model: ArmModel, q: &Joints) -> Matrix4<f64> {
        let dh = model.dh();
        let alpha = [
            std::f64::consts::FRAC_PI_2,
            0.0,
            0.0,
            std::f64::consts::FRAC_PI_2,
            -std::f64::consts::FRAC_PI_2,
            0.0,
        ];
        let a = [0.0, dh.a2, dh.a3, 0.0, 0.0, 0.0];
        let d = [dh.d1, 0.0, 0.0, dh.d4, dh.d5, dh.d6];
        let mut t = Matrix4::identity();
        for i in 0..DOF {
            let (st, ct) = q[i].sin_cos();
            let (sa, ca) = alpha[i].sin_cos();
            #[rustfmt::skip]
            let a_i = Matrix4::new(
                ct, -st * ca,  st * sa, a[i] * ct,
                st,  ct * ca, -ct * sa, a[i] * st,
                0.0,     sa,       ca,      d[i],
                0.0,    0.0,      0.0,       1.0,
            );
            t *= a_i;
        }
        t
    }

    fn joints() -> impl Strategy<Value = Joints> {
        prop::array::uniform6(-3.0f64..3.0)
    }

    proptest! {
        #[test]
        fn forward_kinematics_matches_the_dh_product(q in joints()) {
            for model in [ArmModel::Ur10, ArmModel::Ur10e] {
                let chain = model.chain().unwrap();
                let fk = chain.forward(&q).tip.to_homogeneous();
                let dh = dh_forward(model, &q);
                prop_assert!((fk - dh).abs().max() < 1e-7, "{model:?} {q:?}\n{fk}\n{dh}");
            }
        }

        #[test]
        fn jacobian_matches_finite_differences(q in joints()) {
            let chain = ArmModel::Ur10.chain().unwrap();
            let frames = chain.forward(&q);
            let j = chain.jacobian(&frames);
            let h = 1e-6;
            for i in 0..DOF {
                let mut plus = q;
                let mut minus = q;
                plus[i] += h;
                minus[i] -= h;
                let fp = chain.forward(&plus).tip;
                let fm = chain.forward(&minus).tip;
                let linear = (fp.translation.vector - fm.translation.vector) / (2.0 * h);
                let angular = (fp.rotation * fm.rotation.inverse()).scaled_axis() / (2.0 * h);
                for r in 0..3 {
                    prop_assert!((j[(r, i)] - linear[r]).abs() < 1e-6);
                    prop_assert!((j[(r + 3, i)] - angular[r]).abs() < 1e-6);
                }
            }
        }
    }

    #[test]
    fn urdf_errors_are_reported_not_panicked() {
        assert!(matches!(
            Chain::from_urdf("<robot", "tool0"),
            Err(ChainError::Parse(_))
        ));
        let text = ArmModel::Ur10.urdf();
        assert!(matches!(
            Chain::from_urdf(text, "nope"),
            Err(ChainError::MissingLink(_))
        ));
        assert!(matches!(
            Chain::from_urdf(text, "forearm_link"),
            Err(ChainError::WrongDof { found: 3, .. })
        ));
        let limits = text.replacen("lower=\"-3.14159265\"", "lower=\"4\"", 1);
        assert!(matches!(
            Chain::from_urdf(&limits, "tool0"),
            Err(ChainError::BadJoint { .. })
        ));
    }
}
