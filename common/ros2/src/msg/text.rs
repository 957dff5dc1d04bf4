//! `std_msgs/msg/String`: one UTF-8 string (convey's JSON documents in a bag).

use super::Message;
use crate::Ros2Error;
use crate::cdr::{Reader, Writer};

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StringMessage {
    /// The text.
    pub data: String,
}

impl Message for StringMessage {
    const NAME: &'static str = "std_msgs/msg/String";
    const HASH: &'static str =
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
    fn definition() -> &'static str {
        "string data\n"
    }

    fn write(&self, w: &mut Writer<'_>) {
        w.string(&self.data);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(StringMessage {
            data: r.string("data")?,
        })
    }
}
