//! `sensor_msgs/msg/Joy`, as `joy_node` publishes a gamepad: axes in [−1, 1] and
//! buttons 0/1.

use super::Message;
use super::time::Header;
use crate::Ros2Error;
use crate::cdr::{Reader, Writer};

/// `sensor_msgs/msg/Joy`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Joy {
    /// Stamp and frame.
    pub header: Header,
    /// Axis values.
    pub axes: Vec<f32>,
    /// Button states (1 pressed).
    pub buttons: Vec<i32>,
}

impl Message for Joy {
    const NAME: &'static str = "sensor_msgs/msg/Joy";
    const HASH: &'static str =
        "RIHS01_0d356c79cad3401e35ffeb75a96a96e08be3ef896b8b83841d73e890989372c5";
    fn definition() -> &'static str {
        concat!(
            "std_msgs/Header header\nfloat32[] axes\nint32[] buttons\n",
            crate::header_dependencies!()
        )
    }

    fn write(&self, w: &mut Writer<'_>) {
        self.header.write(w);
        w.f32s(self.axes.iter().copied());
        w.i32s(self.buttons.iter().copied());
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(Joy {
            header: Header::read(r)?,
            axes: r.f32s("axes")?,
            buttons: r.i32s("buttons")?,
        })
    }
}
