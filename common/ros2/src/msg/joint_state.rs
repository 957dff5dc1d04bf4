//! `sensor_msgs/msg/JointState`: what `robot_state_publisher` turns into the arm's TF
//! tree for rviz2; convey also uses it as a stamped, named vector for the belief.

use super::Message;
use super::time::Header;
use crate::Ros2Error;
use crate::cdr::{Reader, Writer};

/// `sensor_msgs/msg/JointState`: per named joint, position, velocity and effort
/// (each sequence empty or as long as `name`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions (rad).
    pub position: Vec<f64>,
    /// Velocities (rad/s).
    pub velocity: Vec<f64>,
    /// Efforts (N·m).
    pub effort: Vec<f64>,
}

impl Message for JointState {
    const NAME: &'static str = "sensor_msgs/msg/JointState";
    const HASH: &'static str =
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
    fn definition() -> &'static str {
        concat!(
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
            crate::header_dependencies!()
        )
    }

    fn write(&self, w: &mut Writer<'_>) {
        self.header.write(w);
        w.strings(self.name.iter().map(String::as_str));
        w.f64s(self.position.iter().copied());
        w.f64s(self.velocity.iter().copied());
        w.f64s(self.effort.iter().copied());
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(JointState {
            header: Header::read(r)?,
            name: r.strings("name")?,
            position: r.f64s("position")?,
            velocity: r.f64s("velocity")?,
            effort: r.f64s("effort")?,
        })
    }
}
