//! CDR as ROS 2 sends it: a 4-byte encapsulation header (`00 01 00 00`, plain CDR,
//! little-endian), then the fields in order, each aligned to its own size counted
//! from the byte after the header; strings are a `u32` length that counts the NUL,
//! the bytes and the NUL; sequences a `u32` count and the elements.

use crate::Ros2Error;

/// Little-endian plain CDR (XCDR1), as rmw_zenoh and every DDS vendor send it.
pub const ENCAPSULATION: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Appends CDR to a caller's buffer (cleared first), so a publisher reuses one buffer.
pub struct Writer<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    /// Starts a payload in `buf`: clears it and writes the encapsulation header.
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&ENCAPSULATION);
        Writer { buf }
    }

    fn align(&mut self, size: usize) {
        while !(self.buf.len() - ENCAPSULATION.len()).is_multiple_of(size) {
            self.buf.push(0);
        }
    }

    /// A `bool` (one byte, 0 or 1).
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// A `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `uint64`.
    pub fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `uint16`.
    pub fn u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `string` (a NUL inside is sent as is; ROS strings do not contain one).
    pub fn string(&mut self, s: &str) {
        self.u32(len_u32(s.len() + 1));
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A sequence's element count.
    pub fn count(&mut self, n: usize) {
        self.u32(len_u32(n));
    }

    /// A `float64[]`.
    pub fn f64s(&mut self, values: impl ExactSizeIterator<Item = f64>) {
        self.count(values.len());
        for v in values {
            self.f64(v);
        }
    }

    /// A `float32[]`.
    pub fn f32s(&mut self, values: impl ExactSizeIterator<Item = f32>) {
        self.count(values.len());
        for v in values {
            self.f32(v);
        }
    }

    /// An `int32[]`.
    pub fn i32s(&mut self, values: impl ExactSizeIterator<Item = i32>) {
        self.count(values.len());
        for v in values {
            self.i32(v);
        }
    }

    /// A `string[]`.
    pub fn strings<'s>(&mut self, values: impl ExactSizeIterator<Item = &'s str>) {
        self.count(values.len());
        for v in values {
            self.string(v);
        }
    }
}

/// Lengths beyond `u32` cannot be sent; convey's messages are far below that.
fn len_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// Reads CDR from a received payload; every read is bounds-checked, so a malformed
/// payload is an error and never a panic or a huge allocation.
pub struct Reader<'a> {
    body: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// Checks the encapsulation header and starts at the body.
    pub fn new(payload: &'a [u8]) -> Result<Self, Ros2Error> {
        let Some((header, body)) = payload.split_first_chunk::<4>() else {
            return Err(Ros2Error::Truncated {
                field: "encapsulation header",
                needed: 4,
                at: 0,
                left: payload.len(),
            });
        };
        // The options bytes (2, 3) carry padding hints some vendors set; only the
        // representation (0, 1) decides how to read.
        if header[..2] != ENCAPSULATION[..2] {
            return Err(Ros2Error::Encapsulation(*header));
        }
        Ok(Reader { body, at: 0 })
    }

    fn take(
        &mut self,
        field: &'static str,
        size: usize,
        align: usize,
    ) -> Result<&'a [u8], Ros2Error> {
        let start = self.at.next_multiple_of(align);
        let end = start.checked_add(size).filter(|&e| e <= self.body.len());
        let Some(end) = end else {
            return Err(Ros2Error::Truncated {
                field,
                needed: size,
                at: start + ENCAPSULATION.len(),
                left: self.body.len().saturating_sub(start),
            });
        };
        self.at = end;
        Ok(&self.body[start..end])
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], Ros2Error> {
        let bytes = self.take(field, N, N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }

    /// A `bool`: any byte but 0 or 1 is an error.
    pub fn bool(&mut self, field: &'static str) -> Result<bool, Ros2Error> {
        match self.array::<1>(field)? {
            [0] => Ok(false),
            [1] => Ok(true),
            _ => Err(Ros2Error::BadBool(field)),
        }
    }

    /// A `uint8`.
    pub fn u8(&mut self, field: &'static str) -> Result<u8, Ros2Error> {
        self.array::<1>(field).map(|[b]| b)
    }

    /// Whether the body has been read to its end (a field an older sender did not
    /// write yet is then absent).
    pub fn at_end(&self) -> bool {
        self.at >= self.body.len()
    }

    /// A `uint64`.
    pub fn u64(&mut self, field: &'static str) -> Result<u64, Ros2Error> {
        self.array::<8>(field).map(u64::from_le_bytes)
    }

    /// A `float64[N]` (fixed size: no count on the wire).
    pub fn f64_array<const N: usize>(
        &mut self,
        field: &'static str,
    ) -> Result<[f64; N], Ros2Error> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// A `uint16`.
    pub fn u16(&mut self, field: &'static str) -> Result<u16, Ros2Error> {
        self.array::<2>(field).map(u16::from_le_bytes)
    }

    /// A `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, Ros2Error> {
        self.array::<4>(field).map(u32::from_le_bytes)
    }

    /// An `int32`.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, Ros2Error> {
        self.array::<4>(field).map(i32::from_le_bytes)
    }

    /// A `float32`.
    pub fn f32(&mut self, field: &'static str) -> Result<f32, Ros2Error> {
        self.array::<4>(field).map(f32::from_le_bytes)
    }

    /// A `float64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64, Ros2Error> {
        self.array::<8>(field).map(f64::from_le_bytes)
    }

    /// A `string`.
    pub fn string(&mut self, field: &'static str) -> Result<String, Ros2Error> {
        let len = self.u32(field)? as usize;
        if len == 0 {
            // Some vendors send an empty string as length 0.
            return Ok(String::new());
        }
        let bytes = self.take(field, len, 1)?;
        match bytes.split_last() {
            Some((0, text)) => std::str::from_utf8(text)
                .map(str::to_owned)
                .map_err(|_| Ros2Error::BadString(field)),
            _ => Err(Ros2Error::BadString(field)),
        }
    }

    /// A sequence's element count, checked against the bytes left (each element takes
    /// at least `min_size`), so a forged count cannot make the reader allocate.
    pub fn count(&mut self, field: &'static str, min_size: usize) -> Result<usize, Ros2Error> {
        let n = self.u32(field)? as usize;
        let left = self.body.len() - self.at;
        let needed = n.saturating_mul(min_size.max(1));
        if needed > left {
            return Err(Ros2Error::Truncated {
                field,
                needed,
                at: self.at + ENCAPSULATION.len(),
                left,
            });
        }
        Ok(n)
    }

    /// A `float64[]`.
    pub fn f64s(&mut self, field: &'static str) -> Result<Vec<f64>, Ros2Error> {
        let n = self.count(field, 8)?;
        (0..n).map(|_| self.f64(field)).collect()
    }

    /// A `float32[]`.
    pub fn f32s(&mut self, field: &'static str) -> Result<Vec<f32>, Ros2Error> {
        let n = self.count(field, 4)?;
        (0..n).map(|_| self.f32(field)).collect()
    }

    /// An `int32[]`.
    pub fn i32s(&mut self, field: &'static str) -> Result<Vec<i32>, Ros2Error> {
        let n = self.count(field, 4)?;
        (0..n).map(|_| self.i32(field)).collect()
    }

    /// A `string[]`.
    pub fn strings(&mut self, field: &'static str) -> Result<Vec<String>, Ros2Error> {
        // An empty string still takes its 4-byte length.
        let n = self.count(field, 4)?;
        (0..n).map(|_| self.string(field)).collect()
    }

    /// Ends the message: padding up to 8 bytes may follow (vendors pad the payload to
    /// a multiple of 4 or 8); anything more is an error.
    pub fn finish(self) -> Result<(), Ros2Error> {
        let left = self.body.len() - self.at;
        if left >= 8 {
            return Err(Ros2Error::Trailing(left));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        let mut buf = Vec::new();
        let mut w = Writer::new(&mut buf);
        w.u32(1);
        w.f64(2.0);
        // 4 header + 4 u32 + 4 padding + 8 f64.
        assert_eq!(buf.len(), 20);
        assert_eq!(&buf[8..12], &[0, 0, 0, 0]);
        let mut r = Reader::new(&buf).unwrap();
        assert_eq!(r.u32("a").unwrap(), 1);
        assert_eq!(r.f64("b").unwrap(), 2.0);
        r.finish().unwrap();
    }

    #[test]
    fn malformed_payloads_are_errors() {
        assert!(matches!(
            Reader::new(&[0, 1]),
            Err(Ros2Error::Truncated { .. })
        ));
        assert!(matches!(
            Reader::new(&[0, 0, 0, 0]),
            Err(Ros2Error::Encapsulation(_))
        ));
        // A count of 2^32-1 doubles in a 4-byte body: refused, not allocated.
        let mut r = Reader::new(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff]).unwrap();
        assert!(matches!(r.f64s("x"), Err(Ros2Error::Truncated { .. })));
        // A string without its NUL.
        let mut r = Reader::new(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b']).unwrap();
        assert_eq!(r.string("s"), Err(Ros2Error::BadString("s")));
    }
}
