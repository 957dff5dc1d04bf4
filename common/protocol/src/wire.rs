//! The compact binary encoding of the high-rate messages: operator command, executor
//! command, robot state. Little-endian, packed, fixed size per kind:
//!
//! ```text
//! frame (8 bytes): magic "CV" | version u8 | kind u8 | len u32 (the bytes after the frame)
//! fields:          stamp_ns u64 | stream_id u32 | seq u64 | the kind's fields, in order
//! ```
//!
//! Each message's fields are listed once ([`Fields`]); this encoding and ROS 2's CDR
//! (`convey-ros2`) are both derived from that list, so the two cannot disagree. A
//! message's `write_fields` and `read_fields` name the fields in the same order; the
//! round-trip tests (every field a distinct value) hold the two together.
//! Version 2 carried the whole twist, version 3 added the gripper, version 4 is the
//! same fields in the order of their one list (the header's fields after the frame,
//! the tool-frame flags as two bytes). A message of another version is refused as
//! [`DecodeError::Version`] whatever its length, so receivers count old senders as
//! such.
//!
//! `stream_id` is random per sending process, so a restarted sender's sequence numbers
//! are not mistaken for replays; `stamp_ns` is the sender's wall clock (ns since the
//! Unix epoch). Decoding checks every field and never panics; non-finite numbers are
//! refused.

use crate::fields::{FieldError, FieldReader, FieldWriter, Fields};
use thiserror::Error;

/// The first two bytes of every message.
pub const MAGIC: [u8; 2] = *b"CV";
/// The wire version this build speaks; any other is refused.
pub const VERSION: u8 = 4;
/// Bytes of the frame in front of every message's fields.
pub const FRAME_LEN: usize = 8;

/// Which message a payload is (the header's kind byte).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// [`OperatorCommand`].
    OperatorCommand = 1,
    /// [`ExecutorCommand`].
    ExecutorCommand = 2,
    /// [`RobotState`].
    RobotState = 3,
}

/// What every message starts with: which stream it belongs to, where in it, and when.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Header {
    /// Random per sending process, so a restarted sender is not taken for a replay
    /// (not a zenoh session: one process may send several streams).
    pub stream_id: u32,
    /// Increases by one per message within a stream.
    pub seq: u64,
    /// The sender's wall clock when it sent (ns since the Unix epoch).
    pub stamp_ns: u64,
}

/// Why a payload is not a message of the expected kind.
#[allow(missing_docs)] // the fields are named in each variant's message
#[derive(Debug, Error, PartialEq, Eq, Clone, Copy)]
pub enum DecodeError {
    /// The payload is not the kind's size.
    #[error("payload of {got} bytes, expected {expected}")]
    Length { expected: usize, got: usize },
    /// The payload does not start with [`MAGIC`].
    #[error("not a convey message (bad magic)")]
    Magic,
    /// Another wire version.
    #[error("unsupported wire version {0} (this build speaks {VERSION})")]
    Version(u8),
    /// Another kind of message.
    #[error("message kind {got}, expected {expected}")]
    Kind { expected: u8, got: u8 },
    /// A NaN or infinite number.
    #[error("non-finite number in field {0}")]
    NonFinite(&'static str),
    /// A value outside its range.
    #[error("invalid value in field {0}")]
    Invalid(&'static str),
}

impl From<FieldError> for DecodeError {
    fn from(e: FieldError) -> Self {
        match e {
            FieldError::NonFinite(name) => DecodeError::NonFinite(name),
            FieldError::Invalid(name) => DecodeError::Invalid(name),
        }
    }
}

/// The frame a velocity is given in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Frame {
    /// The robot's base frame.
    #[default]
    Base,
    /// The tool (flange) frame: it turns with the tool.
    Tool,
}

/// The frames an operator command's two velocities are given in (MoveIt Servo's
/// "linear in base, angular in tool" is `{ linear: Base, angular: Tool }`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TwistFrames {
    /// The frame of the linear velocity.
    pub linear: Frame,
    /// The frame of the angular velocity.
    pub angular: Frame,
}

impl TwistFrames {
    /// Both in the base frame.
    pub const BASE: TwistFrames = TwistFrames {
        linear: Frame::Base,
        angular: Frame::Base,
    };
}

/// The operator's latest request for the gripper. Every command repeats it, so a lost
/// message loses nothing; `id` tells a new request from a repeated one, and the
/// receiver acts once per `id`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GripperRequest {
    /// 0 before the sender's first request, then one more per request (wrapping past
    /// 0 to 1).
    pub id: u16,
    /// Close (true) or open the gripper.
    pub close: bool,
}

impl GripperRequest {
    /// The request after this one, asking to `close` (or open).
    pub fn next(self, close: bool) -> GripperRequest {
        GripperRequest {
            id: self.id.checked_add(1).unwrap_or(1),
            close,
        }
    }

    /// Whether a request has been made at all.
    pub fn made(&self) -> bool {
        self.id != 0
    }
}

/// What the gripper is doing, as the executor reports it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, strum::IntoStaticStr, strum::EnumIter)]
#[strum(serialize_all = "snake_case")]
#[repr(u8)]
pub enum GripperState {
    /// The arm has no gripper configured.
    #[default]
    Absent = 0,
    /// Open.
    Open = 1,
    /// Told to close, not yet closed.
    Closing = 2,
    /// Closed.
    Closed = 3,
    /// Told to open, not yet open.
    Opening = 4,
}

impl GripperState {
    /// Its name in statuses and on the panel (`open`, `closing`, …).
    pub fn as_str(self) -> &'static str {
        self.into()
    }

    /// Closed or closing: what it was last told is to close.
    pub fn closing_or_closed(self) -> bool {
        matches!(self, GripperState::Closing | GripperState::Closed)
    }

    /// The state of a wire code (`state as u8`), if it is one.
    pub fn from_code(code: u8) -> Option<GripperState> {
        use strum::IntoEnumIterator;
        GripperState::iter().find(|s| *s as u8 == code)
    }
}

/// Operator → planner, at the operator's publish rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OperatorCommand {
    /// Sender, sequence and stamp.
    pub header: Header,
    /// Desired end-effector linear velocity (m/s), in `frames.linear`.
    pub linear: [f64; 3],
    /// Desired end-effector angular velocity (rad/s, a rotation vector rate), in
    /// `frames.angular`.
    pub angular: [f64; 3],
    /// The frames of the two velocities.
    pub frames: TwistFrames,
    /// The operator's speed scale, in [`SPEED_SCALE_MIN`, 1]: the planner scales what
    /// it sends by it and the executor its speed limits.
    pub speed_scale: f64,
    /// The enable (deadman) button is held.
    pub deadman: bool,
    /// The operator's latest gripper request.
    pub gripper: GripperRequest,
}

/// The lowest speed scale a command may carry (10 %); decoding refuses a scale below it
/// or above 1.
pub const SPEED_SCALE_MIN: f64 = 0.1;

/// Planner → executor, one per operator command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExecutorCommand {
    /// Sender, sequence and stamp.
    pub header: Header,
    /// Blended end-effector linear velocity to execute (m/s, base frame).
    pub linear: [f64; 3],
    /// End-effector angular velocity to execute (rad/s, base frame).
    pub angular: [f64; 3],
    /// The operator's speed scale (see [`OperatorCommand::speed_scale`]): the executor
    /// scales its speed limits by it.
    pub speed_scale: f64,
    /// Sequence number and stamp of the operator command this answers.
    pub operator_seq: u64,
    /// The answered operator command's stamp (ns since the Unix epoch).
    pub operator_stamp_ns: u64,
    /// False when the operator's deadman is released: the executor must stop.
    pub engaged: bool,
    /// The latest gripper request passed on from the operator, numbered by the
    /// planner (its own ids: one per new operator request).
    pub gripper: GripperRequest,
}

bitflags::bitflags! {
    /// Executor state flags.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub struct StateFlags: u8 {
        /// The watchdog is holding the arm at rest (no fresh command).
        const WATCHDOG = 1;
        /// Motion is refused (protective stop, e-stop, fault).
        const MOTION_REFUSED = 2;
        /// A limit (speed, acceleration, workspace, joint) clipped the command.
        const LIMITED = 4;
    }
}

/// Executor → everyone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotState {
    /// Sender, sequence and stamp.
    pub header: Header,
    /// End-effector position in the base frame (m).
    pub position: [f64; 3],
    /// End-effector orientation in the base frame: a unit quaternion `[x, y, z, w]`
    /// (decoding refuses one whose norm is off by more than 1e-6).
    pub orientation: [f64; 4],
    /// End-effector linear velocity (m/s, base frame).
    pub linear_velocity: [f64; 3],
    /// End-effector angular velocity (rad/s, base frame).
    pub angular_velocity: [f64; 3],
    /// Joint positions (rad); zeros for a point-mass simulation.
    pub joints: [f64; 6],
    /// What the executor is doing about the arm.
    pub flags: StateFlags,
    /// Sequence number of the last executor command applied (0 = none).
    pub last_command_seq: u64,
    /// The gripper's state.
    pub gripper: GripperState,
}

impl Header {
    /// The header of message `seq` of stream `stream_id`, sent at `stamp_ns`.
    pub const fn new(stream_id: u32, seq: u64, stamp_ns: u64) -> Header {
        Header {
            stream_id,
            seq,
            stamp_ns,
        }
    }

    /// The header of message `seq` of stream `stream_id`, stamped now.
    pub fn now(stream_id: u32, seq: u64) -> Header {
        Header::new(stream_id, seq, crate::clock::now_ns())
    }
}

impl Default for OperatorCommand {
    /// At rest: no velocity, both in the base frame, full speed scale, the deadman
    /// released, no gripper request.
    fn default() -> Self {
        OperatorCommand {
            header: Header::default(),
            linear: [0.0; 3],
            angular: [0.0; 3],
            frames: TwistFrames::BASE,
            speed_scale: 1.0,
            deadman: false,
            gripper: GripperRequest::default(),
        }
    }
}

impl Default for ExecutorCommand {
    /// At rest and disengaged, at full speed scale, no gripper request.
    fn default() -> Self {
        ExecutorCommand {
            header: Header::default(),
            linear: [0.0; 3],
            angular: [0.0; 3],
            speed_scale: 1.0,
            operator_seq: 0,
            operator_stamp_ns: 0,
            engaged: false,
            gripper: GripperRequest::default(),
        }
    }
}

impl Default for RobotState {
    /// At the origin, the tool unturned (the identity quaternion), still, no flags.
    fn default() -> Self {
        RobotState {
            header: Header::default(),
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            linear_velocity: [0.0; 3],
            angular_velocity: [0.0; 3],
            joints: [0.0; 6],
            flags: StateFlags::empty(),
            last_command_seq: 0,
            gripper: GripperState::Absent,
        }
    }
}

impl Fields for Header {
    fn write_fields<W: FieldWriter>(&self, w: &mut W) {
        w.stamp("stamp", self.stamp_ns);
        w.u32("stream_id", self.stream_id);
        w.u64("seq", self.seq);
    }

    fn read_fields<R: FieldReader>(r: &mut R) -> Result<Self, R::Error> {
        let stamp_ns = r.stamp("stamp")?;
        Ok(Header {
            stamp_ns,
            stream_id: r.u32("stream_id")?,
            seq: r.u64("seq")?,
        })
    }
}

impl Fields for GripperRequest {
    fn write_fields<W: FieldWriter>(&self, w: &mut W) {
        w.u16("gripper_request", self.id);
        w.bool("gripper_close", self.close);
    }

    /// "Close" before any request was made (id 0) is refused.
    fn read_fields<R: FieldReader>(r: &mut R) -> Result<Self, R::Error> {
        let id = r.u16("gripper_request")?;
        let close = r.bool("gripper_close")?;
        if id == 0 && close {
            return Err(FieldError::Invalid("gripper_close").into());
        }
        Ok(GripperRequest { id, close })
    }
}

/// A speed scale in [`SPEED_SCALE_MIN`, 1].
fn read_speed_scale<R: FieldReader>(r: &mut R) -> Result<f64, R::Error> {
    let scale = r.finite("speed_scale")?;
    if (SPEED_SCALE_MIN..=1.0).contains(&scale) {
        Ok(scale)
    } else {
        Err(FieldError::Invalid("speed_scale").into())
    }
}

impl Fields for OperatorCommand {
    fn write_fields<W: FieldWriter>(&self, w: &mut W) {
        self.header.write_fields(w);
        w.f64_array("linear", &self.linear);
        w.f64_array("angular", &self.angular);
        w.bool("linear_in_tool", self.frames.linear == Frame::Tool);
        w.bool("angular_in_tool", self.frames.angular == Frame::Tool);
        w.f64("speed_scale", self.speed_scale);
        w.bool("deadman", self.deadman);
        self.gripper.write_fields(w);
    }

    fn read_fields<R: FieldReader>(r: &mut R) -> Result<Self, R::Error> {
        let frame = |tool: bool| if tool { Frame::Tool } else { Frame::Base };
        Ok(OperatorCommand {
            header: Header::read_fields(r)?,
            linear: r.finite_array("linear")?,
            angular: r.finite_array("angular")?,
            frames: TwistFrames {
                linear: frame(r.bool("linear_in_tool")?),
                angular: frame(r.bool("angular_in_tool")?),
            },
            speed_scale: read_speed_scale(r)?,
            deadman: r.bool("deadman")?,
            gripper: GripperRequest::read_fields(r)?,
        })
    }
}

impl Fields for ExecutorCommand {
    fn write_fields<W: FieldWriter>(&self, w: &mut W) {
        self.header.write_fields(w);
        w.f64_array("linear", &self.linear);
        w.f64_array("angular", &self.angular);
        w.f64("speed_scale", self.speed_scale);
        w.u64("operator_seq", self.operator_seq);
        w.stamp("operator_stamp", self.operator_stamp_ns);
        w.bool("engaged", self.engaged);
        self.gripper.write_fields(w);
    }

    fn read_fields<R: FieldReader>(r: &mut R) -> Result<Self, R::Error> {
        Ok(ExecutorCommand {
            header: Header::read_fields(r)?,
            linear: r.finite_array("linear")?,
            angular: r.finite_array("angular")?,
            speed_scale: read_speed_scale(r)?,
            operator_seq: r.u64("operator_seq")?,
            operator_stamp_ns: r.stamp("operator_stamp")?,
            engaged: r.bool("engaged")?,
            gripper: GripperRequest::read_fields(r)?,
        })
    }
}

impl Fields for RobotState {
    fn write_fields<W: FieldWriter>(&self, w: &mut W) {
        self.header.write_fields(w);
        w.f64_array("position", &self.position);
        w.f64_array("orientation", &self.orientation);
        w.f64_array("linear_velocity", &self.linear_velocity);
        w.f64_array("angular_velocity", &self.angular_velocity);
        w.f64_array("joints", &self.joints);
        w.u8("flags", self.flags.bits());
        w.u64("last_command_seq", self.last_command_seq);
        w.u8("gripper", self.gripper as u8);
    }

    /// The orientation must be a unit quaternion (to 1e-6), the flags and the gripper
    /// known codes.
    fn read_fields<R: FieldReader>(r: &mut R) -> Result<Self, R::Error> {
        let header = Header::read_fields(r)?;
        let position = r.finite_array("position")?;
        let orientation: [f64; 4] = r.finite_array("orientation")?;
        let norm = orientation.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(FieldError::Invalid("orientation").into());
        }
        Ok(RobotState {
            header,
            position,
            orientation,
            linear_velocity: r.finite_array("linear_velocity")?,
            angular_velocity: r.finite_array("angular_velocity")?,
            joints: r.finite_array("joints")?,
            flags: StateFlags::from_bits(r.u8("flags")?).ok_or(FieldError::Invalid("flags"))?,
            last_command_seq: r.u64("last_command_seq")?,
            gripper: GripperState::from_code(r.u8("gripper")?)
                .ok_or(FieldError::Invalid("gripper"))?,
        })
    }
}

/// A message with its place on the wire: its kind byte and its fixed length.
pub trait WireMessage: Fields {
    /// The frame's kind byte.
    const KIND: Kind;
    /// Bytes of the whole message, frame included.
    const LEN: usize;
}

/// Bytes of an encoded [`OperatorCommand`].
pub const OPERATOR_COMMAND_LEN: usize = FRAME_LEN + 82;
/// Bytes of an encoded [`ExecutorCommand`].
pub const EXECUTOR_COMMAND_LEN: usize = FRAME_LEN + 96;
/// Bytes of an encoded [`RobotState`].
pub const ROBOT_STATE_LEN: usize = FRAME_LEN + 182;

impl WireMessage for OperatorCommand {
    const KIND: Kind = Kind::OperatorCommand;
    const LEN: usize = OPERATOR_COMMAND_LEN;
}

impl WireMessage for ExecutorCommand {
    const KIND: Kind = Kind::ExecutorCommand;
    const LEN: usize = EXECUTOR_COMMAND_LEN;
}

impl WireMessage for RobotState {
    const KIND: Kind = Kind::RobotState;
    const LEN: usize = ROBOT_STATE_LEN;
}

/// Packs fields into a fixed-size buffer. `N` is the message's [`WireMessage::LEN`],
/// which a test checks against the field list; a write past it is dropped, not a
/// panic.
struct PackedWriter<const N: usize> {
    buf: [u8; N],
    at: usize,
}

impl<const N: usize> PackedWriter<N> {
    fn bytes(&mut self, b: &[u8]) {
        if let Some(dst) = self.buf.get_mut(self.at..self.at + b.len()) {
            dst.copy_from_slice(b);
        }
        self.at += b.len();
    }
}

impl<const N: usize> FieldWriter for PackedWriter<N> {
    fn f64(&mut self, _: &'static str, value: f64) {
        self.bytes(&value.to_le_bytes());
    }
    fn f64_array(&mut self, _: &'static str, values: &[f64]) {
        for value in values {
            self.bytes(&value.to_le_bytes());
        }
    }
    fn bool(&mut self, _: &'static str, value: bool) {
        self.bytes(&[u8::from(value)]);
    }
    fn u8(&mut self, _: &'static str, value: u8) {
        self.bytes(&[value]);
    }
    fn u16(&mut self, _: &'static str, value: u16) {
        self.bytes(&value.to_le_bytes());
    }
    fn u32(&mut self, _: &'static str, value: u32) {
        self.bytes(&value.to_le_bytes());
    }
    fn u64(&mut self, _: &'static str, value: u64) {
        self.bytes(&value.to_le_bytes());
    }
    fn stamp(&mut self, _: &'static str, ns: u64) {
        self.bytes(&ns.to_le_bytes());
    }
}

/// Reads packed fields; the frame has checked the total length, and a short read
/// yields zeros rather than a panic.
struct PackedReader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl PackedReader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0; N];
        if let Some(src) = self.buf.get(self.at..self.at + N) {
            out.copy_from_slice(src);
        }
        self.at += N;
        out
    }
}

impl FieldReader for PackedReader<'_> {
    type Error = DecodeError;
    fn raw_f64(&mut self, _: &'static str) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.take()))
    }
    fn u8(&mut self, _: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take::<1>()[0])
    }
    fn u16(&mut self, _: &'static str) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.take()))
    }
    fn u32(&mut self, _: &'static str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.take()))
    }
    fn u64(&mut self, _: &'static str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.take()))
    }
    fn stamp(&mut self, _: &'static str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.take()))
    }
}

/// The message's bytes: the frame, then its fields packed.
fn encode<M: WireMessage, const N: usize>(message: &M) -> [u8; N] {
    const { assert!(N == M::LEN) };
    let mut w = PackedWriter { buf: [0; N], at: 0 };
    w.bytes(&MAGIC);
    w.bytes(&[VERSION, M::KIND as u8]);
    w.bytes(&((N - FRAME_LEN) as u32).to_le_bytes());
    message.write_fields(&mut w);
    w.buf
}

/// Reads a message, checking the frame, then every field; never panics. The version
/// is checked before the length: another version's messages have other sizes, and
/// are to be told apart from garbage.
fn decode<M: WireMessage>(buf: &[u8]) -> Result<M, DecodeError> {
    let length = || DecodeError::Length {
        expected: M::LEN,
        got: buf.len(),
    };
    let mut r = PackedReader { buf, at: 0 };
    if buf.len() < 3 {
        return Err(length());
    }
    if r.take::<2>() != MAGIC {
        return Err(DecodeError::Magic);
    }
    let [version] = r.take::<1>();
    if version != VERSION {
        return Err(DecodeError::Version(version));
    }
    if buf.len() != M::LEN {
        return Err(length());
    }
    let [kind] = r.take::<1>();
    if kind != M::KIND as u8 {
        return Err(DecodeError::Kind {
            expected: M::KIND as u8,
            got: kind,
        });
    }
    if u32::from_le_bytes(r.take()) as usize != M::LEN - FRAME_LEN {
        return Err(DecodeError::Invalid("len"));
    }
    M::read_fields(&mut r)
}

impl OperatorCommand {
    /// The message's bytes.
    pub fn encode(&self) -> [u8; OPERATOR_COMMAND_LEN] {
        encode(self)
    }

    /// Reads a message, checking every field; never panics.
    pub fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        decode(buf)
    }

    /// The linear and angular velocity in the base frame, for a tool at orientation
    /// `tool` (a unit quaternion `[x, y, z, w]`, as [`RobotState::orientation`]).
    pub fn in_base(&self, tool: &[f64; 4]) -> ([f64; 3], [f64; 3]) {
        let to_base = |frame: Frame, v: &[f64; 3]| match frame {
            Frame::Base => *v,
            Frame::Tool => convey_math::quaternion::rotate(tool, v),
        };
        (
            to_base(self.frames.linear, &self.linear),
            to_base(self.frames.angular, &self.angular),
        )
    }
}

impl ExecutorCommand {
    /// The message's bytes.
    pub fn encode(&self) -> [u8; EXECUTOR_COMMAND_LEN] {
        encode(self)
    }

    /// Reads a message, checking every field; never panics.
    pub fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        decode(buf)
    }
}

impl RobotState {
    /// The message's bytes.
    pub fn encode(&self) -> [u8; ROBOT_STATE_LEN] {
        encode(self)
    }

    /// Reads a message, checking every field (flags included); never panics.
    pub fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        decode(buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn header() -> Header {
        Header {
            stream_id: 7,
            seq: 42,
            stamp_ns: 1_700_000_000_000_000_000,
        }
    }

    #[test]
    fn round_trips() {
        for frames in [
            TwistFrames::BASE,
            TwistFrames {
                linear: Frame::Base,
                angular: Frame::Tool,
            },
            TwistFrames {
                linear: Frame::Tool,
                angular: Frame::Base,
            },
        ] {
            let op = OperatorCommand {
                header: header(),
                linear: [0.1, -0.2, 0.3],
                angular: [-0.4, 0.5, 0.6],
                speed_scale: 0.3,
                frames,
                deadman: true,
                gripper: GripperRequest {
                    id: 513,
                    close: true,
                },
            };
            assert_eq!(OperatorCommand::decode(&op.encode()), Ok(op));
        }
        let ex = ExecutorCommand {
            header: header(),
            linear: [0.0, 1.0, -1.0],
            angular: [0.25, 0.0, -0.5],
            speed_scale: 1.0,
            operator_seq: 9,
            operator_stamp_ns: 5,
            engaged: false,
            gripper: GripperRequest {
                id: 7,
                close: false,
            },
        };
        assert_eq!(ExecutorCommand::decode(&ex.encode()), Ok(ex));
        use strum::IntoEnumIterator;
        for gripper in GripperState::iter() {
            let st = RobotState { gripper, ..state() };
            assert_eq!(RobotState::decode(&st.encode()), Ok(st));
        }
    }

    fn state() -> RobotState {
        RobotState {
            header: header(),
            position: [1.0, 2.0, 3.0],
            orientation: [1.0, 0.0, 0.0, 0.0],
            linear_velocity: [0.0; 3],
            angular_velocity: [0.1, 0.0, 0.0],
            joints: [0.5; 6],
            flags: StateFlags::WATCHDOG,
            last_command_seq: 3,
            gripper: GripperState::Closing,
        }
    }

    fn operator_command() -> OperatorCommand {
        OperatorCommand {
            header: header(),
            linear: [0.1, 0.0, 0.0],
            angular: [0.0; 3],
            speed_scale: 1.0,
            frames: TwistFrames::BASE,
            deadman: true,
            gripper: GripperRequest::default(),
        }
    }

    /// A version-1 (translation only), version-2 (no gripper) or version-3 (the
    /// header's old place) message, each of its own length, is a version error, not a length error or garbage, so that
    /// receivers count old senders as such.
    #[test]
    fn older_versions_are_refused_as_another_version() {
        // The older layouts: a 28-byte header, then their bodies.
        let old = |version: u8, kind: Kind, body: usize| {
            let mut bytes = vec![0u8; 28 + body];
            bytes[..4].copy_from_slice(&[b'C', b'V', version, kind as u8]);
            bytes[24..28].copy_from_slice(&(body as u32).to_le_bytes());
            bytes
        };
        for (version, operator, executor, state) in
            [(1, 25, 41, 105), (2, 58, 73, 161), (3, 61, 76, 162)]
        {
            assert_eq!(
                OperatorCommand::decode(&old(version, Kind::OperatorCommand, operator)),
                Err(DecodeError::Version(version))
            );
            assert_eq!(
                ExecutorCommand::decode(&old(version, Kind::ExecutorCommand, executor)),
                Err(DecodeError::Version(version))
            );
            assert_eq!(
                RobotState::decode(&old(version, Kind::RobotState, state)),
                Err(DecodeError::Version(version))
            );
        }
        assert!(matches!(
            OperatorCommand::decode(b"CV"),
            Err(DecodeError::Length { .. })
        ));
    }

    /// Tool-frame velocities turn with the tool: pointing down (a half turn about x),
    /// the tool's +z is the base's −z and its +y the base's −y.
    #[test]
    fn tool_frame_velocities_are_turned_into_the_base_frame() {
        let down = [1.0, 0.0, 0.0, 0.0];
        let mut op = operator_command();
        op.linear = [0.1, 0.2, 0.3];
        op.angular = [0.0, 0.0, 0.5];
        op.frames = TwistFrames {
            linear: Frame::Base,
            angular: Frame::Tool,
        };
        let (linear, angular) = op.in_base(&down);
        assert_eq!(linear, [0.1, 0.2, 0.3]);
        assert!((angular[2] + 0.5).abs() < 1e-12 && angular[0].abs() < 1e-12);
        op.frames.linear = Frame::Tool;
        let (linear, _) = op.in_base(&down);
        for (got, want) in linear.iter().zip([0.1, -0.2, -0.3]) {
            assert!((got - want).abs() < 1e-12, "{linear:?}");
        }
        // A quarter turn about z: the tool's x is the base's y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let turned = convey_math::quaternion::rotate(&[0.0, 0.0, h, h], &[1.0, 0.0, 0.0]);
        assert!((turned[1] - 1.0).abs() < 1e-12 && turned[0].abs() < 1e-12);
    }

    #[test]
    fn refuses_a_speed_scale_outside_its_range() {
        for scale in [0.0, 0.09, 1.01, -1.0, 5.0] {
            let mut op = operator_command();
            op.speed_scale = scale;
            assert_eq!(
                OperatorCommand::decode(&op.encode()),
                Err(DecodeError::Invalid("speed_scale")),
                "{scale}"
            );
        }
        let mut op = operator_command();
        op.speed_scale = f64::NAN;
        assert_eq!(
            OperatorCommand::decode(&op.encode()),
            Err(DecodeError::NonFinite("speed_scale"))
        );
        op.speed_scale = SPEED_SCALE_MIN;
        assert!(OperatorCommand::decode(&op.encode()).is_ok());
    }

    /// A request to close before any request was made (id 0), a close byte other
    /// than 0 or 1, and a gripper state no executor sends are refused.
    #[test]
    fn refuses_bad_gripper_fields() {
        let mut op = operator_command();
        op.gripper = GripperRequest { id: 0, close: true };
        assert_eq!(
            OperatorCommand::decode(&op.encode()),
            Err(DecodeError::Invalid("gripper_close"))
        );
        let mut bytes = operator_command().encode();
        bytes[OPERATOR_COMMAND_LEN - 1] = 2;
        assert_eq!(
            OperatorCommand::decode(&bytes),
            Err(DecodeError::Invalid("gripper_close"))
        );
        let mut bytes = state().encode();
        bytes[ROBOT_STATE_LEN - 1] = 5;
        assert_eq!(
            RobotState::decode(&bytes),
            Err(DecodeError::Invalid("gripper"))
        );
        // Ids wrap past 0 to 1: 0 stays "no request yet".
        let last = GripperRequest {
            id: u16::MAX,
            close: false,
        };
        assert_eq!(last.next(true), GripperRequest { id: 1, close: true });
        assert!(!GripperRequest::default().made() && last.made());
    }

    #[test]
    fn refuses_bad_frames_and_orientations() {
        // The tool-frame flags: linear_in_tool, angular_in_tool, then speed_scale (8),
        // deadman (1) and the gripper request (3) at the end.
        for (at, field) in [(14, "linear_in_tool"), (13, "angular_in_tool")] {
            let mut bytes = operator_command().encode();
            bytes[OPERATOR_COMMAND_LEN - at] = 4;
            assert_eq!(
                OperatorCommand::decode(&bytes),
                Err(DecodeError::Invalid(field))
            );
        }
        let mut st = state();
        st.orientation = [0.5, 0.0, 0.0, 0.5];
        assert_eq!(
            RobotState::decode(&st.encode()),
            Err(DecodeError::Invalid("orientation"))
        );
        st.orientation = [0.0, 0.0, 0.0, f64::NAN];
        assert_eq!(
            RobotState::decode(&st.encode()),
            Err(DecodeError::NonFinite("orientation"))
        );
    }

    #[test]
    fn refuses_non_finite_wrong_kind_truncated_and_oversized() {
        let mut op = operator_command();
        op.linear[1] = f64::NAN;
        assert_eq!(
            OperatorCommand::decode(&op.encode()),
            Err(DecodeError::NonFinite("linear"))
        );
        op.linear[1] = 0.0;
        op.angular[2] = f64::INFINITY;
        assert_eq!(
            OperatorCommand::decode(&op.encode()),
            Err(DecodeError::NonFinite("angular"))
        );
        op.angular[2] = 0.0;
        let bytes = op.encode();
        assert!(matches!(
            ExecutorCommand::decode(&bytes),
            Err(DecodeError::Length { .. })
        ));
        assert!(matches!(
            OperatorCommand::decode(&bytes[..10]),
            Err(DecodeError::Length { .. })
        ));
        let mut big = bytes.to_vec();
        big.push(0);
        assert!(OperatorCommand::decode(&big).is_err());
        let mut bad = bytes;
        bad[2] = 9;
        assert_eq!(OperatorCommand::decode(&bad), Err(DecodeError::Version(9)));
        let mut bad = bytes;
        bad[OPERATOR_COMMAND_LEN - 4] = 2;
        assert_eq!(
            OperatorCommand::decode(&bad),
            Err(DecodeError::Invalid("deadman"))
        );
    }

    /// Each kind's fixed length is what its one field list packs to, and the layout is
    /// pinned: the frame, then stamp, stream id and seq, then the fields in order.
    #[test]
    fn lengths_and_layout_follow_the_field_list() {
        use crate::fields::PackedLen;
        let packed = |m: &dyn Fn(&mut PackedLen)| {
            let mut len = PackedLen::default();
            m(&mut len);
            FRAME_LEN + len.0
        };
        assert_eq!(
            packed(&|w| operator_command().write_fields(w)),
            OPERATOR_COMMAND_LEN
        );
        assert_eq!(
            packed(&|w| ExecutorCommand::default().write_fields(w)),
            EXECUTOR_COMMAND_LEN
        );
        assert_eq!(packed(&|w| state().write_fields(w)), ROBOT_STATE_LEN);
        let mut op = operator_command();
        op.frames.angular = Frame::Tool;
        op.gripper = GripperRequest {
            id: 513,
            close: true,
        };
        let bytes = op.encode();
        assert_eq!(&bytes[..8], &[b'C', b'V', VERSION, 1, 82, 0, 0, 0]);
        assert_eq!(&bytes[8..16], &header().stamp_ns.to_le_bytes());
        assert_eq!(&bytes[16..20], &7u32.to_le_bytes());
        assert_eq!(&bytes[20..28], &42u64.to_le_bytes());
        assert_eq!(&bytes[28..36], &0.1f64.to_le_bytes());
        assert_eq!(&bytes[76..78], &[0, 1], "linear_in_tool, angular_in_tool");
        assert_eq!(&bytes[78..86], &1.0f64.to_le_bytes());
        assert_eq!(
            &bytes[86..],
            &[1, 0x01, 0x02, 1],
            "deadman, request 513, close"
        );
    }

    proptest! {
        /// Any valid message comes back field for field: a field read in another
        /// order than it was written gets another field's value.
        #[test]
        fn every_valid_message_round_trips(
            seed in any::<[u64; 3]>(),
            v in prop::array::uniform12(-10.0f64..10.0),
            q in prop::array::uniform4(0.1f64..1.0),
            scale in SPEED_SCALE_MIN..=1.0,
            bools in any::<[bool; 4]>(),
            id in 1u16..,
            code in 0u8..8,
        ) {
            let header = Header::new(seed[0] as u32, seed[1], seed[2]);
            let frame = |tool: bool| if tool { Frame::Tool } else { Frame::Base };
            let gripper = GripperRequest { id, close: bools[3] };
            let op = OperatorCommand {
                header,
                linear: [v[0], v[1], v[2]],
                angular: [v[3], v[4], v[5]],
                frames: TwistFrames { linear: frame(bools[0]), angular: frame(bools[1]) },
                speed_scale: scale,
                deadman: bools[2],
                gripper,
            };
            prop_assert_eq!(OperatorCommand::decode(&op.encode()), Ok(op));
            let ex = ExecutorCommand {
                header,
                linear: [v[6], v[7], v[8]],
                angular: [v[9], v[10], v[11]],
                speed_scale: scale,
                operator_seq: seed[2],
                operator_stamp_ns: seed[1],
                engaged: bools[0],
                gripper,
            };
            prop_assert_eq!(ExecutorCommand::decode(&ex.encode()), Ok(ex));
            let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            let st = RobotState {
                header,
                position: [v[0], v[1], v[2]],
                orientation: q.map(|x| x / norm),
                linear_velocity: [v[3], v[4], v[5]],
                angular_velocity: [v[6], v[7], v[8]],
                joints: [v[9], v[10], v[11], v[0], v[4], v[8]],
                flags: StateFlags::from_bits_truncate(code),
                last_command_seq: seed[0],
                gripper: GripperState::from_code(code % 5).unwrap_or_default(),
            };
            prop_assert_eq!(RobotState::decode(&st.encode()), Ok(st));
        }

        #[test]
        fn decoding_arbitrary_bytes_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
            let _ = OperatorCommand::decode(&bytes);
            let _ = ExecutorCommand::decode(&bytes);
            let _ = RobotState::decode(&bytes);
        }

        #[test]
        fn decoding_mutated_messages_never_panics_and_finite_results_stay_finite(
            position in 0usize..ROBOT_STATE_LEN, value in any::<u8>()
        ) {
            let mut bytes = state().encode();
            bytes[position] = value;
            if let Ok(decoded) = RobotState::decode(&bytes) {
                prop_assert!(decoded.position.iter().chain(&decoded.orientation).chain(&decoded.linear_velocity).chain(&decoded.angular_velocity).chain(&decoded.joints).all(|x| x.is_finite()));
            }
        }
    }
}
