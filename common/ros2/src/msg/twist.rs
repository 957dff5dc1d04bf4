//! `geometry_msgs/msg/Twist` and `TwistStamped`: a linear and an angular velocity, as
//! `teleop_twist_joy` and MoveIt Servo take and send them.

use super::Message;
use super::time::Header;
use crate::Ros2Error;
use crate::cdr::{Reader, Writer};

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl Vector3 {
    /// As an array.
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }

    /// From an array.
    pub fn from_array([x, y, z]: [f64; 3]) -> Self {
        Vector3 { x, y, z }
    }

    fn write(&self, w: &mut Writer<'_>) {
        w.f64(self.x);
        w.f64(self.y);
        w.f64(self.z);
    }

    fn read(r: &mut Reader<'_>, field: &'static str) -> Result<Self, Ros2Error> {
        Ok(Vector3 {
            x: r.f64(field)?,
            y: r.f64(field)?,
            z: r.f64(field)?,
        })
    }
}

macro_rules! twist_fields {
    () => {
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"
    };
}
macro_rules! vector3_fields {
    () => {
        "float64 x\nfloat64 y\nfloat64 z\n"
    };
}

/// `geometry_msgs/msg/Twist`: m/s and rad/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Linear velocity.
    pub linear: Vector3,
    /// Angular velocity.
    pub angular: Vector3,
}

impl Message for Twist {
    const NAME: &'static str = "geometry_msgs/msg/Twist";
    const HASH: &'static str =
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a";
    fn definition() -> &'static str {
        concat!(
            twist_fields!(),
            super::dependency!("geometry_msgs/Vector3", vector3_fields!())
        )
    }

    fn write(&self, w: &mut Writer<'_>) {
        self.linear.write(w);
        self.angular.write(w);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(Twist {
            linear: Vector3::read(r, "linear")?,
            angular: Vector3::read(r, "angular")?,
        })
    }
}

/// `geometry_msgs/msg/TwistStamped`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TwistStamped {
    /// Stamp and the frame the twist is in.
    pub header: Header,
    /// The twist.
    pub twist: Twist,
}

impl Message for TwistStamped {
    const NAME: &'static str = "geometry_msgs/msg/TwistStamped";
    const HASH: &'static str =
        "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64";
    fn definition() -> &'static str {
        concat!(
            "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
            crate::header_dependencies!(),
            super::dependency!("geometry_msgs/Twist", twist_fields!()),
            super::dependency!("geometry_msgs/Vector3", vector3_fields!())
        )
    }

    fn write(&self, w: &mut Writer<'_>) {
        self.header.write(w);
        self.twist.write(w);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(TwistStamped {
            header: Header::read(r)?,
            twist: Twist::read(r)?,
        })
    }
}
