//! Device axes → the end effector's twist: deadband, scaling, remap and inversion, per
//! axis group (translation, rotation). A non-finite axis reading (a misbehaving
//! driver) counts as zero.

use crate::config::{AxisMap, DEVICE_AXES, Mapping};
use convey_math::Vector;

/// What the operator commands: linear (m/s) and angular (rad/s) velocity, in the
/// mapping's frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Twist {
    pub linear: Vector,
    pub angular: [f64; 3],
}

impl Twist {
    /// No motion.
    pub fn zero() -> Twist {
        Twist {
            linear: Vector::zeros(3),
            angular: [0.0; 3],
        }
    }

    /// This twist with each part clamped to the mapping's speeds, and non-finite
    /// parts (from a network source) zeroed.
    pub fn clamped(self, mapping: &Mapping) -> Twist {
        let finite = |v: [f64; 3]| {
            if v.iter().all(|x| x.is_finite()) {
                v
            } else {
                [0.0; 3]
            }
        };
        let linear = Vector::from(finite(self.linear.to_array3())).clamp_norm(mapping.max_speed);
        let angular = Vector::from(finite(self.angular)).clamp_norm(mapping.max_angular_speed);
        Twist {
            linear,
            angular: angular.to_array3(),
        }
    }
}

pub fn map_axes(mapping: &Mapping, axes: [f64; DEVICE_AXES]) -> Twist {
    let clean = axes.map(|a| {
        if !a.is_finite() {
            return 0.0;
        }
        let a = a.clamp(-1.0, 1.0);
        if a.abs() < mapping.deadband {
            0.0
        } else {
            // Rescale so that output starts at 0 just outside the deadband.
            a.signum() * (a.abs() - mapping.deadband) / (1.0 - mapping.deadband)
        }
    });
    let pick = |m: AxisMap| {
        let v = clean[m.axis.min(DEVICE_AXES - 1)];
        if m.invert { -v } else { v }
    };
    let linear = Vector::new3(pick(mapping.x), pick(mapping.y), pick(mapping.z));
    let angular = Vector::new3(pick(mapping.roll), pick(mapping.pitch), pick(mapping.yaw));
    Twist {
        linear: (linear * mapping.max_speed).clamp_norm(mapping.max_speed),
        angular: (angular * mapping.max_angular_speed)
            .clamp_norm(mapping.max_angular_speed)
            .to_array3(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadband_remap_invert_and_nan() {
        let m = Mapping::default();
        let t = map_axes(&m, [0.05, -0.05, 0.0, 0.07, 0.0, 0.0]);
        assert_eq!(t, Twist::zero());
        // Stick up (+1 on axis 1) drives +x; stick left (−1 on axis 0) drives +y.
        let t = map_axes(&m, [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!((t.linear.get(1) - 0.25).abs() < 1e-12);
        let t = map_axes(&m, [0.0, 1.0, f64::NAN, 0.0, 0.0, f64::NAN]);
        assert!((t.linear.get(0) - 0.25).abs() < 1e-12 && t.linear.get(2) == 0.0);
        assert_eq!(t.angular, [0.0; 3]);
        assert!(map_axes(&m, [1.0; 6]).linear.norm() <= 0.25 + 1e-12);
        assert!(Vector::from(map_axes(&m, [1.0; 6]).angular).norm() <= 0.5 + 1e-12);
    }

    /// The rotation group: right stick x is yaw, D-pad up is pitch, D-pad right is
    /// negative roll; translation stays zero.
    #[test]
    fn the_rotation_axes_drive_the_angular_velocity() {
        let m = Mapping::default();
        let t = map_axes(&m, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(t.angular, [0.0, 0.0, 0.5]);
        assert_eq!(t.linear, Vector::zeros(3));
        let t = map_axes(&m, [0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
        let h = 0.5 / 2f64.sqrt();
        assert!((t.angular[0] + h).abs() < 1e-12 && (t.angular[1] - h).abs() < 1e-12);
    }

    #[test]
    fn clamping_bounds_both_parts_and_drops_non_finite_ones() {
        let m = Mapping::default();
        let t = Twist {
            linear: Vector::new3(3.0, 0.0, 0.0),
            angular: [0.0, f64::NAN, 0.0],
        }
        .clamped(&m);
        assert!((t.linear.norm() - 0.25).abs() < 1e-12);
        assert_eq!(t.angular, [0.0; 3]);
        let t = Twist {
            linear: Vector::zeros(3),
            angular: [0.0, 0.0, -9.0],
        }
        .clamped(&m);
        assert_eq!(t.angular, [0.0, 0.0, -0.5]);
    }
}
