//! Each message's fields, listed once and in order ([`Fields`]). The codecs are visitors
//! over that one list: the wire's packed little-endian bytes ([`crate::wire`]), ROS 2's
//! CDR and the `ros2msg` definition (in `convey-ros2`). A field's name is its name in
//! the definition and in decode errors; the checks a field needs (finite, in range, a
//! known code) are made once, in [`Fields::read_fields`], whichever codec read it.

use thiserror::Error;

/// What a field's value can be wrong with, whatever the encoding.
#[derive(Debug, Error, PartialEq, Eq, Clone, Copy)]
pub enum FieldError {
    /// A NaN or infinite number.
    #[error("non-finite number in field {0}")]
    NonFinite(&'static str),
    /// A value outside its range.
    #[error("invalid value in field {0}")]
    Invalid(&'static str),
}

/// Takes a message's fields in order; one implementation per encoding.
pub trait FieldWriter {
    /// A `float64`.
    fn f64(&mut self, name: &'static str, value: f64);
    /// A fixed-size `float64[N]`.
    fn f64_array(&mut self, name: &'static str, values: &[f64]);
    /// A `bool`.
    fn bool(&mut self, name: &'static str, value: bool);
    /// A `uint8`.
    fn u8(&mut self, name: &'static str, value: u8);
    /// A `uint16`.
    fn u16(&mut self, name: &'static str, value: u16);
    /// A `uint32`.
    fn u32(&mut self, name: &'static str, value: u32);
    /// A `uint64`.
    fn u64(&mut self, name: &'static str, value: u64);
    /// A time stamp in ns since the Unix epoch (`builtin_interfaces/Time` in ROS 2).
    fn stamp(&mut self, name: &'static str, ns: u64);
}

/// Gives a message's fields back in the order they were written. Only the raw values:
/// the checks are [`FieldReader::finite`] and the like, shared by every encoding.
pub trait FieldReader {
    /// What a truncated or malformed payload, or a bad field, is reported as.
    type Error: From<FieldError>;
    /// A `float64`, as sent.
    fn raw_f64(&mut self, name: &'static str) -> Result<f64, Self::Error>;
    /// A `uint8`.
    fn u8(&mut self, name: &'static str) -> Result<u8, Self::Error>;
    /// A `uint16`.
    fn u16(&mut self, name: &'static str) -> Result<u16, Self::Error>;
    /// A `uint32`.
    fn u32(&mut self, name: &'static str) -> Result<u32, Self::Error>;
    /// A `uint64`.
    fn u64(&mut self, name: &'static str) -> Result<u64, Self::Error>;
    /// A time stamp in ns since the Unix epoch.
    fn stamp(&mut self, name: &'static str) -> Result<u64, Self::Error>;

    /// Whether every field has been read: a field added at the end of a message is
    /// absent from what older senders wrote (only CDR bags have such records).
    fn at_end(&self) -> bool {
        false
    }

    /// A finite `float64`.
    fn finite(&mut self, name: &'static str) -> Result<f64, Self::Error> {
        let value = self.raw_f64(name)?;
        if value.is_finite() {
            Ok(value)
        } else {
            Err(FieldError::NonFinite(name).into())
        }
    }

    /// A `float64[N]` of finite numbers.
    fn finite_array<const N: usize>(
        &mut self,
        name: &'static str,
    ) -> Result<[f64; N], Self::Error> {
        let mut out = [0.0; N];
        for value in &mut out {
            *value = self.finite(name)?;
        }
        Ok(out)
    }

    /// A `bool`: a byte of 0 or 1, anything else refused.
    fn bool(&mut self, name: &'static str) -> Result<bool, Self::Error> {
        match self.u8(name)? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(FieldError::Invalid(name).into()),
        }
    }
}

/// A message as its list of fields: written once, read back with every check.
pub trait Fields: Sized {
    /// Hands each field to `w`, in order.
    fn write_fields<W: FieldWriter>(&self, w: &mut W);
    /// Reads the fields in the same order, checking each.
    fn read_fields<R: FieldReader>(r: &mut R) -> Result<Self, R::Error>;
}

/// Counts the bytes the fields take packed (the wire's body): how a fixed-size
/// message's length is checked against its field list.
#[derive(Debug, Default)]
pub struct PackedLen(pub usize);

impl FieldWriter for PackedLen {
    fn f64(&mut self, _: &'static str, _: f64) {
        self.0 += 8;
    }
    fn f64_array(&mut self, _: &'static str, values: &[f64]) {
        self.0 += 8 * values.len();
    }
    fn bool(&mut self, _: &'static str, _: bool) {
        self.0 += 1;
    }
    fn u8(&mut self, _: &'static str, _: u8) {
        self.0 += 1;
    }
    fn u16(&mut self, _: &'static str, _: u16) {
        self.0 += 2;
    }
    fn u32(&mut self, _: &'static str, _: u32) {
        self.0 += 4;
    }
    fn u64(&mut self, _: &'static str, _: u64) {
        self.0 += 8;
    }
    fn stamp(&mut self, _: &'static str, _: u64) {
        self.0 += 8;
    }
}
