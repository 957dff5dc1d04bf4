//! Device axes → end-effector velocity: deadband, scaling, remap and inversion. A
//! non-finite axis reading (a misbehaving driver) counts as zero.

use crate::config::Mapping;
use convey_math::Vector;

pub fn map_axes(mapping: &Mapping, axes: [f64; 3]) -> Vector {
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
    let pick = |m: crate::config::AxisMap| {
        let v = clean[m.axis.min(2)];
        if m.invert { -v } else { v }
    };
    let v = Vector::new3(pick(mapping.x), pick(mapping.y), pick(mapping.z));
    (v * mapping.max_speed).clamp_norm(mapping.max_speed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadband_remap_invert_and_nan() {
        let m = Mapping::default();
        assert_eq!(map_axes(&m, [0.05, -0.05, 0.0]), Vector::zeros(3));
        // Stick up (+1 on axis 1) drives +x; stick left (−1 on axis 0) drives +y.
        let v = map_axes(&m, [-1.0, 0.0, 0.0]);
        assert!((v.get(1) - 0.25).abs() < 1e-12);
        let v = map_axes(&m, [0.0, 1.0, f64::NAN]);
        assert!((v.get(0) - 0.25).abs() < 1e-12 && v.get(2) == 0.0);
        assert!(map_axes(&m, [1.0, 1.0, 1.0]).norm() <= 0.25 + 1e-12);
    }
}
