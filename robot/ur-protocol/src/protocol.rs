//! RTDE framing and value encoding (protocol version 2): every package is a
//! big-endian `u16` size (header included) and a `u8` type, then its payload.
//! Shared by the RTDE client and the controller simulator's server.

use std::io::{self, Read, Write};
use thiserror::Error;

/// Package type: ask for a protocol version.
pub const REQUEST_PROTOCOL_VERSION: u8 = b'V';
/// Package type: ask for the controller's version.
pub const GET_URCONTROL_VERSION: u8 = b'v';
/// Package type: a text message (to or from the controller).
pub const TEXT_MESSAGE: u8 = b'M';
/// Package type: a data package of a recipe.
pub const DATA_PACKAGE: u8 = b'U';
/// Package type: set up an output recipe.
pub const SETUP_OUTPUTS: u8 = b'O';
/// Package type: set up an input recipe.
pub const SETUP_INPUTS: u8 = b'I';
/// Package type: start the output stream.
pub const START: u8 = b'S';
/// Package type: pause the output stream.
pub const PAUSE: u8 = b'P';

/// Largest package we accept; real ones are well below (a ~60-field recipe is < 2 kB).
pub const MAX_PACKAGE: usize = 16 * 1024;

/// What goes wrong talking RTDE.
#[derive(Debug, Error)]
pub enum ProtocolError {
    /// The connection failed.
    #[error("connection: {0}")]
    Io(#[from] io::Error),
    /// A size below the header's.
    #[error("package size {0} is below the 3-byte header")]
    ShortPackage(usize),
    /// A size above [`MAX_PACKAGE`].
    #[error("package size {0} exceeds {MAX_PACKAGE} bytes")]
    OversizedPackage(usize),
    /// A payload shorter than its contents.
    #[error("package {kind:?} payload ends early")]
    Truncated {
        /// The package type.
        kind: char,
    },
    /// A type name RTDE does not have.
    #[error("unknown variable type {0:?}")]
    UnknownType(String),
    /// The other side refused (its words).
    #[error("{0}")]
    Refused(String),
}

/// RTDE variable types with their wire sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, strum::IntoStaticStr, strum::EnumString)]
#[strum(serialize_all = "UPPERCASE")]
#[allow(missing_docs)] // the variants are the controller's type names
pub enum DataType {
    Bool,
    Uint8,
    Uint32,
    Uint64,
    Int32,
    Double,
    Vector3d,
    Vector6d,
    Vector6Int32,
    Vector6Uint32,
}

impl DataType {
    /// The type's name in recipes (`DOUBLE`, `VECTOR6D`, …).
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// The type a recipe names.
    pub fn parse(name: &str) -> Result<DataType, ProtocolError> {
        name.parse()
            .map_err(|_| ProtocolError::UnknownType(name.to_string()))
    }

    /// Bytes of a value on the wire.
    pub fn size(self) -> usize {
        match self {
            DataType::Bool | DataType::Uint8 => 1,
            DataType::Uint32 | DataType::Int32 => 4,
            DataType::Uint64 | DataType::Double => 8,
            DataType::Vector3d | DataType::Vector6Int32 | DataType::Vector6Uint32 => 24,
            DataType::Vector6d => 48,
        }
    }
}

/// One variable's value. Vectors are fixed arrays, so values never allocate.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)] // one variant per [`DataType`]
pub enum Value {
    Bool(bool),
    Uint8(u8),
    Uint32(u32),
    Uint64(u64),
    Int32(i32),
    Double(f64),
    Vector3d([f64; 3]),
    Vector6d([f64; 6]),
    Vector6Int32([i32; 6]),
    Vector6Uint32([u32; 6]),
}

impl Value {
    /// The zero of type `t`.
    pub fn zero(t: DataType) -> Value {
        match t {
            DataType::Bool => Value::Bool(false),
            DataType::Uint8 => Value::Uint8(0),
            DataType::Uint32 => Value::Uint32(0),
            DataType::Uint64 => Value::Uint64(0),
            DataType::Int32 => Value::Int32(0),
            DataType::Double => Value::Double(0.0),
            DataType::Vector3d => Value::Vector3d([0.0; 3]),
            DataType::Vector6d => Value::Vector6d([0.0; 6]),
            DataType::Vector6Int32 => Value::Vector6Int32([0; 6]),
            DataType::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
        }
    }

    /// The value's type.
    pub fn data_type(&self) -> DataType {
        match self {
            Value::Bool(_) => DataType::Bool,
            Value::Uint8(_) => DataType::Uint8,
            Value::Uint32(_) => DataType::Uint32,
            Value::Uint64(_) => DataType::Uint64,
            Value::Int32(_) => DataType::Int32,
            Value::Double(_) => DataType::Double,
            Value::Vector3d(_) => DataType::Vector3d,
            Value::Vector6d(_) => DataType::Vector6d,
            Value::Vector6Int32(_) => DataType::Vector6Int32,
            Value::Vector6Uint32(_) => DataType::Vector6Uint32,
        }
    }

    /// Appends the value's bytes (big-endian).
    pub fn encode(&self, out: &mut Vec<u8>) {
        match *self {
            Value::Bool(b) => out.push(b as u8),
            Value::Uint8(v) => out.push(v),
            Value::Uint32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Uint64(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Int32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Double(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Vector3d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Int32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Uint32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
        }
    }

    /// Reads a value of type `t`.
    pub fn decode(t: DataType, r: &mut Reader<'_>) -> Result<Value, ProtocolError> {
        Ok(match t {
            DataType::Bool => Value::Bool(r.u8()? != 0),
            DataType::Uint8 => Value::Uint8(r.u8()?),
            DataType::Uint32 => Value::Uint32(r.u32()?),
            DataType::Uint64 => Value::Uint64(r.u64()?),
            DataType::Int32 => Value::Int32(r.u32()? as i32),
            DataType::Double => Value::Double(r.f64()?),
            DataType::Vector3d => Value::Vector3d([r.f64()?, r.f64()?, r.f64()?]),
            DataType::Vector6d => {
                let mut v = [0.0; 6];
                for x in &mut v {
                    *x = r.f64()?;
                }
                Value::Vector6d(v)
            }
            DataType::Vector6Int32 => {
                let mut v = [0; 6];
                for x in &mut v {
                    *x = r.u32()? as i32;
                }
                Value::Vector6Int32(v)
            }
            DataType::Vector6Uint32 => {
                let mut v = [0; 6];
                for x in &mut v {
                    *x = r.u32()?;
                }
                Value::Vector6Uint32(v)
            }
        })
    }
}

/// A bounds-checked reader over one package's payload.
/// Reads a package's payload field by field (big-endian).
pub struct Reader<'a> {
    kind: u8,
    data: &'a [u8],
}

impl<'a> Reader<'a> {
    /// A reader of `data`, the payload of a package of type `kind`.
    pub fn new(kind: u8, data: &'a [u8]) -> Self {
        Reader { kind, data }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], ProtocolError> {
        if self.data.len() < n {
            return Err(ProtocolError::Truncated {
                kind: self.kind as char,
            });
        }
        let (head, tail) = self.data.split_at(n);
        self.data = tail;
        Ok(head)
    }

    /// The next byte.
    pub fn u8(&mut self) -> Result<u8, ProtocolError> {
        Ok(self.take(1)?[0])
    }

    /// The next u16.
    pub fn u16(&mut self) -> Result<u16, ProtocolError> {
        let b = self.take(2)?;
        Ok(u16::from_be_bytes([b[0], b[1]]))
    }

    /// The next u32.
    pub fn u32(&mut self) -> Result<u32, ProtocolError> {
        let b = self.take(4)?;
        Ok(u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// The next u64.
    pub fn u64(&mut self) -> Result<u64, ProtocolError> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_be_bytes(a))
    }

    /// The next f64.
    pub fn f64(&mut self) -> Result<f64, ProtocolError> {
        Ok(f64::from_bits(self.u64()?))
    }

    /// The rest of the payload.
    pub fn rest(&mut self) -> &'a [u8] {
        std::mem::take(&mut self.data)
    }

    /// Whether everything was read.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}

/// Reads one package into `buf` (reused), returning its type; `buf` holds the payload.
pub fn read_package(stream: &mut impl Read, buf: &mut Vec<u8>) -> Result<u8, ProtocolError> {
    let mut header = [0u8; 3];
    stream.read_exact(&mut header)?;
    let size = u16::from_be_bytes([header[0], header[1]]) as usize;
    if size < 3 {
        return Err(ProtocolError::ShortPackage(size));
    }
    if size > MAX_PACKAGE {
        return Err(ProtocolError::OversizedPackage(size));
    }
    buf.resize(size - 3, 0);
    stream.read_exact(buf)?;
    Ok(header[2])
}

/// Frames `payload` as a package of type `kind` into `out` (cleared first).
pub fn frame(kind: u8, payload: &[u8], out: &mut Vec<u8>) {
    out.clear();
    let size = (payload.len() + 3) as u16;
    out.extend_from_slice(&size.to_be_bytes());
    out.push(kind);
    out.extend_from_slice(payload);
}

/// Writes one package of type `kind`.
pub fn write_package(stream: &mut impl Write, kind: u8, payload: &[u8]) -> io::Result<()> {
    let mut out = Vec::with_capacity(payload.len() + 3);
    frame(kind, payload, &mut out);
    stream.write_all(&out)
}

/// Splits an RTDE name list ("a,b,c," — clients may end it with a comma).
pub fn split_names(text: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(text)
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn values_round_trip() {
        let values = [
            Value::Bool(true),
            Value::Uint8(7),
            Value::Uint32(123456),
            Value::Uint64(1 << 40),
            Value::Int32(-5),
            Value::Double(-1.25),
            Value::Vector3d([1.0, 2.0, 3.0]),
            Value::Vector6d([1.0, -2.0, 3.0, 4.0, 5.0, 6.5]),
            Value::Vector6Int32([1, -2, 3, -4, 5, -6]),
            Value::Vector6Uint32([1, 2, 3, 4, 5, 6]),
        ];
        for v in values {
            let mut out = Vec::new();
            v.encode(&mut out);
            assert_eq!(out.len(), v.data_type().size());
            let mut r = Reader::new(b'U', &out);
            assert_eq!(Value::decode(v.data_type(), &mut r).unwrap(), v);
            assert!(r.is_empty());
            assert_eq!(
                DataType::parse(v.data_type().name()).unwrap(),
                v.data_type()
            );
        }
        assert_eq!(
            split_names(b"actual_q,actual_qd,"),
            vec!["actual_q", "actual_qd"]
        );
    }

    proptest! {
        /// Arbitrary bytes never panic the package reader or the value decoder.
        #[test]
        fn arbitrary_bytes_do_not_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
            let mut buf = Vec::new();
            let mut cursor = std::io::Cursor::new(&bytes);
            if let Ok(kind) = read_package(&mut cursor, &mut buf) {
                let mut r = Reader::new(kind, &buf);
                let _ = Value::decode(DataType::Vector6d, &mut r);
            }
        }
    }
}
