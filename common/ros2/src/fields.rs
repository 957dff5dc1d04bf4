//! convey's own messages in ROS 2, derived from their one field list
//! ([`convey_protocol::fields::Fields`]): the CDR codec is [`Writer`] and [`Reader`]
//! behind the field visitor, and the `ros2msg` definition is written by visiting the
//! fields of a default value. Only the type hash is a constant, checked against the
//! one `rosbags` computes from the definition (`tests/vectors.rs`).

use crate::Ros2Error;
use crate::cdr::{Reader, Writer};
use crate::msg::Time;
use convey_protocol::fields::{FieldReader, FieldWriter, Fields};
use std::fmt::Write as _;

/// The fields of a message, written as CDR.
pub struct CdrFieldWriter<'w, 'b>(pub &'w mut Writer<'b>);

impl FieldWriter for CdrFieldWriter<'_, '_> {
    fn f64(&mut self, _: &'static str, value: f64) {
        self.0.f64(value);
    }
    fn f64_array(&mut self, _: &'static str, values: &[f64]) {
        for value in values {
            self.0.f64(*value);
        }
    }
    fn bool(&mut self, _: &'static str, value: bool) {
        self.0.bool(value);
    }
    fn u8(&mut self, _: &'static str, value: u8) {
        self.0.u8(value);
    }
    fn u16(&mut self, _: &'static str, value: u16) {
        self.0.u16(value);
    }
    fn u32(&mut self, _: &'static str, value: u32) {
        self.0.u32(value);
    }
    fn u64(&mut self, _: &'static str, value: u64) {
        self.0.u64(value);
    }
    fn stamp(&mut self, _: &'static str, ns: u64) {
        let time = Time::from_nanos(ns);
        self.0.i32(time.sec);
        self.0.u32(time.nanosec);
    }
}

/// The fields of a message, read from CDR.
pub struct CdrFieldReader<'r, 'b>(pub &'r mut Reader<'b>);

impl FieldReader for CdrFieldReader<'_, '_> {
    type Error = Ros2Error;
    fn raw_f64(&mut self, name: &'static str) -> Result<f64, Ros2Error> {
        self.0.f64(name)
    }
    fn u8(&mut self, name: &'static str) -> Result<u8, Ros2Error> {
        self.0.u8(name)
    }
    fn u16(&mut self, name: &'static str) -> Result<u16, Ros2Error> {
        self.0.u16(name)
    }
    fn u32(&mut self, name: &'static str) -> Result<u32, Ros2Error> {
        self.0.u32(name)
    }
    fn u64(&mut self, name: &'static str) -> Result<u64, Ros2Error> {
        self.0.u64(name)
    }
    fn at_end(&self) -> bool {
        self.0.at_end()
    }
    /// A `builtin_interfaces/Time`; one before the epoch or with nanoseconds ≥ 10⁹
    /// is refused.
    fn stamp(&mut self, name: &'static str) -> Result<u64, Ros2Error> {
        let time = Time {
            sec: self.0.i32(name)?,
            nanosec: self.0.u32(name)?,
        };
        time.to_nanos().ok_or(Ros2Error::Field(
            convey_protocol::fields::FieldError::Invalid(name),
        ))
    }
}

/// Writes the `ros2msg` lines of the fields it is given (`float64[3] linear`, …) and
/// notes the dependencies they need.
#[derive(Default)]
struct DefinitionWriter {
    text: String,
    uses_time: bool,
}

impl DefinitionWriter {
    fn line(&mut self, ty: &str, name: &str) {
        let _ = writeln!(self.text, "{ty} {name}");
    }
}

impl FieldWriter for DefinitionWriter {
    fn f64(&mut self, name: &'static str, _: f64) {
        self.line("float64", name);
    }
    fn f64_array(&mut self, name: &'static str, values: &[f64]) {
        self.line(&format!("float64[{}]", values.len()), name);
    }
    fn bool(&mut self, name: &'static str, _: bool) {
        self.line("bool", name);
    }
    fn u8(&mut self, name: &'static str, _: u8) {
        self.line("uint8", name);
    }
    fn u16(&mut self, name: &'static str, _: u16) {
        self.line("uint16", name);
    }
    fn u32(&mut self, name: &'static str, _: u32) {
        self.line("uint32", name);
    }
    fn u64(&mut self, name: &'static str, _: u64) {
        self.line("uint64", name);
    }
    fn stamp(&mut self, name: &'static str, _: u64) {
        self.uses_time = true;
        self.line("builtin_interfaces/Time", name);
    }
}

/// The `ros2msg` definition of a message with its dependencies appended, from its
/// field list.
pub fn definition_of<M: Fields + Default>() -> String {
    let mut w = DefinitionWriter::default();
    M::default().write_fields(&mut w);
    if w.uses_time {
        w.text.push_str(crate::msg::dependency!(
            "builtin_interfaces/Time",
            crate::time_fields!()
        ));
    }
    w.text
}

/// `impl Message` for a type whose fields are listed by [`Fields`]: its CDR and
/// definition derived, its name and hash given.
macro_rules! message_from_fields {
    ($ty:ty, $name:literal, $hash:literal) => {
        impl $crate::Message for $ty {
            const NAME: &'static str = $name;
            const HASH: &'static str = $hash;

            fn definition() -> &'static str {
                static DEFINITION: std::sync::OnceLock<String> = std::sync::OnceLock::new();
                DEFINITION.get_or_init($crate::fields::definition_of::<$ty>)
            }

            fn write(&self, w: &mut $crate::cdr::Writer<'_>) {
                convey_protocol::fields::Fields::write_fields(
                    self,
                    &mut $crate::fields::CdrFieldWriter(w),
                );
            }

            fn read(r: &mut $crate::cdr::Reader<'_>) -> Result<Self, $crate::Ros2Error> {
                convey_protocol::fields::Fields::read_fields(&mut $crate::fields::CdrFieldReader(r))
            }
        }
    };
}
pub(crate) use message_from_fields;
