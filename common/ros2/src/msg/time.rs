//! `builtin_interfaces/msg/Time` and `std_msgs/msg/Header`: the stamp every stamped
//! message starts with.

use crate::Ros2Error;
use crate::cdr::{Reader, Writer};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

/// Its `ros2msg` fields.
#[macro_export]
#[doc(hidden)]
macro_rules! time_fields {
    () => {
        "int32 sec\nuint32 nanosec\n"
    };
}

/// `std_msgs/msg/Header`'s fields.
#[macro_export]
#[doc(hidden)]
macro_rules! header_fields {
    () => {
        "builtin_interfaces/Time stamp\nstring frame_id\n"
    };
}

/// A header's definition and its dependency, appended after a stamped message's fields.
#[macro_export]
#[doc(hidden)]
macro_rules! header_dependencies {
    () => {
        concat!(
            $crate::msg::dependency!("std_msgs/Header", $crate::header_fields!()),
            $crate::msg::dependency!("builtin_interfaces/Time", $crate::time_fields!())
        )
    };
}

impl Time {
    /// From nanoseconds since the epoch (negative or beyond 2038 saturates).
    pub fn from_nanos(ns: u64) -> Time {
        let sec = i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX);
        Time {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch (`None` before it or with nanoseconds ≥ 10⁹).
    pub fn to_nanos(self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        (self.nanosec < 1_000_000_000).then(|| sec * 1_000_000_000 + u64::from(self.nanosec))
    }

    pub(crate) fn write(&self, w: &mut Writer<'_>) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }

    pub(crate) fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(Time {
            sec: r.i32("stamp.sec")?,
            nanosec: r.u32("stamp.nanosec")?,
        })
    }
}

/// `std_msgs/msg/Header`: a stamp and the frame the data is in.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The coordinate frame (e.g. `base`).
    pub frame_id: String,
}

impl Header {
    pub(crate) fn write(&self, w: &mut Writer<'_>) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }

    pub(crate) fn read(r: &mut Reader<'_>) -> Result<Self, Ros2Error> {
        Ok(Header {
            stamp: Time::read(r)?,
            frame_id: r.string("header.frame_id")?,
        })
    }
}
