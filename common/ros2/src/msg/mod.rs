//! The standard ROS 2 messages convey sends and reads. Each knows its type name, its
//! RIHS01 type hash (what rmw_zenoh puts in the key, computed by ROS 2 from the type
//! description; checked against PyPI `rosbags`) and its `ros2msg` definition with
//! its dependencies appended (what an MCAP schema holds).

mod convey;
mod joint_state;
mod joy;
mod text;
mod time;
mod twist;

pub use convey::{OperatorCommand, TickInput};
pub use joint_state::JointState;
pub use joy::Joy;
pub use text::StringMessage;
pub use time::{Header, Time};
pub use twist::{Twist, TwistStamped, Vector3};

use crate::Ros2Error;
use crate::cdr::{Reader, Writer};

/// A ROS 2 message type.
pub trait Message: Sized {
    /// `package/msg/Name`.
    const NAME: &'static str;
    /// `RIHS01_<64 hex>`.
    const HASH: &'static str;
    /// The `ros2msg` text: the type's fields, then each dependency after a line of
    /// 80 `=` and `MSG: package/Name`.
    fn definition() -> &'static str;

    /// Writes the fields.
    fn write(&self, w: &mut Writer<'_>);
    /// Reads the fields.
    fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error>;

    /// The CDR payload in `buf` (cleared first; its capacity is reused).
    fn encode_into(&self, buf: &mut Vec<u8>) {
        let mut w = Writer::new(buf);
        self.write(&mut w);
    }

    /// The CDR payload as a new buffer.
    fn encode(&self) -> Vec<u8> {
        let mut buf = Vec::new();
        self.encode_into(&mut buf);
        buf
    }

    /// A message from a CDR payload; malformed or oversized input is an error.
    fn decode(payload: &[u8]) -> Result<Self, Ros2Error> {
        let mut r = Reader::new(payload)?;
        let m = Self::read(&mut r)?;
        r.finish()?;
        Ok(m)
    }
}

/// The separator between a definition and each of its dependencies.
macro_rules! dependency {
    ($name:literal, $def:expr) => {
        concat!(
            "================================================================================\nMSG: ",
            $name,
            "\n",
            $def
        )
    };
}
pub(crate) use dependency;
