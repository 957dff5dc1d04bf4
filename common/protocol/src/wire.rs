//! The compact binary encoding of the high-rate messages: operator command, executor
//! command, robot state. Little-endian, fixed size per kind:
//!
//! ```text
//! header (28 bytes): magic "CV" | version u8 | kind u8 | session u32 | seq u64 | stamp_ns u64 | len u32
//! body:              kind-specific, `len` bytes
//! ```
//!
//! Version 2 carried the whole twist: linear and angular velocity, with the frame each
//! is meant in for operator commands, and the tool's orientation and angular velocity
//! in the robot state. Version 3 adds the gripper: the operator's latest request in
//! both commands, the gripper's state in the robot state. A message of another version
//! is refused as [`DecodeError::Version`] whatever its length, so receivers count old
//! senders as such.
//!
//! `session` is random per sending process, so a restarted sender's sequence numbers
//! are not mistaken for replays; `stamp_ns` is the sender's wall clock (ns since the
//! Unix epoch). Decoding checks every field and never panics; non-finite numbers are
//! refused.

use thiserror::Error;

/// The first two bytes of every message.
pub const MAGIC: [u8; 2] = *b"CV";
/// The wire version this build speaks; any other is refused.
pub const VERSION: u8 = 3;
/// Bytes of the header in front of every body.
pub const HEADER_LEN: usize = 28;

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

/// What every message starts with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Random per sending process, so a restarted sender is not taken for a replay.
    pub session: u32,
    /// Increases by one per message within a session.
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

    fn bits(self) -> u8 {
        (self.linear == Frame::Tool) as u8 | ((self.angular == Frame::Tool) as u8) << 1
    }

    fn from_bits(bits: u8) -> Option<TwistFrames> {
        let frame = |bit: u8| {
            if bits & bit != 0 {
                Frame::Tool
            } else {
                Frame::Base
            }
        };
        (bits & !3 == 0).then(|| TwistFrames {
            linear: frame(1),
            angular: frame(2),
        })
    }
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

/// A [`GripperRequest`] on the wire: id u16, close u8.
const GRIPPER_REQUEST: usize = 2 + 1;
const OPERATOR_BODY: usize = 3 * 8 + 3 * 8 + 8 + 1 + 1 + GRIPPER_REQUEST;
const EXECUTOR_BODY: usize = 3 * 8 + 3 * 8 + 8 + 8 + 8 + 1 + GRIPPER_REQUEST;
const STATE_BODY: usize = 3 * 8 + 4 * 8 + 3 * 8 + 3 * 8 + 6 * 8 + 1 + 8 + 1;

/// Bytes of an encoded [`OperatorCommand`].
pub const OPERATOR_COMMAND_LEN: usize = HEADER_LEN + OPERATOR_BODY;
/// Bytes of an encoded [`ExecutorCommand`].
pub const EXECUTOR_COMMAND_LEN: usize = HEADER_LEN + EXECUTOR_BODY;
/// Bytes of an encoded [`RobotState`].
pub const ROBOT_STATE_LEN: usize = HEADER_LEN + STATE_BODY;

struct Writer<const N: usize> {
    buf: [u8; N],
    at: usize,
}

impl<const N: usize> Writer<N> {
    fn new(kind: Kind, header: &Header) -> Self {
        let mut w = Writer { buf: [0; N], at: 0 };
        w.bytes(&MAGIC);
        w.bytes(&[VERSION, kind as u8]);
        w.bytes(&header.session.to_le_bytes());
        w.bytes(&header.seq.to_le_bytes());
        w.bytes(&header.stamp_ns.to_le_bytes());
        w.bytes(&((N - HEADER_LEN) as u32).to_le_bytes());
        w
    }
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_le_bytes());
        }
    }
    fn gripper(&mut self, request: &GripperRequest) {
        self.bytes(&request.id.to_le_bytes());
        self.bytes(&[request.close as u8]);
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// Checks magic, version, length, kind and body length; returns the header. The
    /// version is checked before the length: another version's messages have other
    /// sizes, and are to be told apart from garbage.
    fn open(buf: &'a [u8], kind: Kind, len: usize) -> Result<(Self, Header), DecodeError> {
        let length = || DecodeError::Length {
            expected: len,
            got: buf.len(),
        };
        let mut r = Reader { buf, at: 0 };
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
        if buf.len() != len {
            return Err(length());
        }
        let [got_kind] = r.take::<1>();
        if got_kind != kind as u8 {
            return Err(DecodeError::Kind {
                expected: kind as u8,
                got: got_kind,
            });
        }
        let header = Header {
            session: u32::from_le_bytes(r.take()),
            seq: u64::from_le_bytes(r.take()),
            stamp_ns: u64::from_le_bytes(r.take()),
        };
        let body = u32::from_le_bytes(r.take()) as usize;
        if body != len - HEADER_LEN {
            return Err(DecodeError::Invalid("len"));
        }
        Ok((r, header))
    }

    /// Reads `N` bytes; the caller has checked the total length, and a short read
    /// yields zeros rather than a panic.
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0; N];
        if let Some(src) = self.buf.get(self.at..self.at + N) {
            out.copy_from_slice(src);
        }
        self.at += N;
        out
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, DecodeError> {
        let v = f64::from_le_bytes(self.take());
        if v.is_finite() {
            Ok(v)
        } else {
            Err(DecodeError::NonFinite(field))
        }
    }

    fn vec<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], DecodeError> {
        let mut out = [0.0; N];
        for x in &mut out {
            *x = self.f64(field)?;
        }
        Ok(out)
    }

    fn speed_scale(&mut self) -> Result<f64, DecodeError> {
        let scale = self.f64("speed_scale")?;
        if (SPEED_SCALE_MIN..=1.0).contains(&scale) {
            Ok(scale)
        } else {
            Err(DecodeError::Invalid("speed_scale"))
        }
    }

    /// A gripper request; "close" before any request (id 0) is refused.
    fn gripper(&mut self) -> Result<GripperRequest, DecodeError> {
        let id = u16::from_le_bytes(self.take());
        let close = self.bool("gripper")?;
        if id == 0 && close {
            return Err(DecodeError::Invalid("gripper"));
        }
        Ok(GripperRequest { id, close })
    }

    fn bool(&mut self, field: &'static str) -> Result<bool, DecodeError> {
        match self.take::<1>()[0] {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(DecodeError::Invalid(field)),
        }
    }
}

impl OperatorCommand {
    /// The message's bytes.
    pub fn encode(&self) -> [u8; OPERATOR_COMMAND_LEN] {
        let mut w = Writer::<OPERATOR_COMMAND_LEN>::new(Kind::OperatorCommand, &self.header);
        w.f64s(&self.linear);
        w.f64s(&self.angular);
        w.f64s(&[self.speed_scale]);
        w.bytes(&[self.frames.bits(), self.deadman as u8]);
        w.gripper(&self.gripper);
        w.buf
    }

    /// Reads a message, checking every field; never panics.
    pub fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        let (mut r, header) = Reader::open(buf, Kind::OperatorCommand, OPERATOR_COMMAND_LEN)?;
        let linear = r.vec("linear")?;
        let angular = r.vec("angular")?;
        let speed_scale = r.speed_scale()?;
        let frames =
            TwistFrames::from_bits(r.take::<1>()[0]).ok_or(DecodeError::Invalid("frames"))?;
        Ok(OperatorCommand {
            header,
            linear,
            angular,
            speed_scale,
            frames,
            deadman: r.bool("deadman")?,
            gripper: r.gripper()?,
        })
    }
}

impl OperatorCommand {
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
        let mut w = Writer::<EXECUTOR_COMMAND_LEN>::new(Kind::ExecutorCommand, &self.header);
        w.f64s(&self.linear);
        w.f64s(&self.angular);
        w.f64s(&[self.speed_scale]);
        w.bytes(&self.operator_seq.to_le_bytes());
        w.bytes(&self.operator_stamp_ns.to_le_bytes());
        w.bytes(&[self.engaged as u8]);
        w.gripper(&self.gripper);
        w.buf
    }

    /// Reads a message, checking every field; never panics.
    pub fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        let (mut r, header) = Reader::open(buf, Kind::ExecutorCommand, EXECUTOR_COMMAND_LEN)?;
        Ok(ExecutorCommand {
            header,
            linear: r.vec("linear")?,
            angular: r.vec("angular")?,
            speed_scale: r.speed_scale()?,
            operator_seq: u64::from_le_bytes(r.take()),
            operator_stamp_ns: u64::from_le_bytes(r.take()),
            engaged: r.bool("engaged")?,
            gripper: r.gripper()?,
        })
    }
}

impl RobotState {
    /// The message's bytes.
    pub fn encode(&self) -> [u8; ROBOT_STATE_LEN] {
        let mut w = Writer::<ROBOT_STATE_LEN>::new(Kind::RobotState, &self.header);
        w.f64s(&self.position);
        w.f64s(&self.orientation);
        w.f64s(&self.linear_velocity);
        w.f64s(&self.angular_velocity);
        w.f64s(&self.joints);
        w.bytes(&[self.flags.bits()]);
        w.bytes(&self.last_command_seq.to_le_bytes());
        w.bytes(&[self.gripper as u8]);
        w.buf
    }

    /// Reads a message, checking every field (flags included); never panics.
    pub fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        let (mut r, header) = Reader::open(buf, Kind::RobotState, ROBOT_STATE_LEN)?;
        let position = r.vec("position")?;
        let orientation: [f64; 4] = r.vec("orientation")?;
        let norm = orientation.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(DecodeError::Invalid("orientation"));
        }
        let linear_velocity = r.vec("linear_velocity")?;
        let angular_velocity = r.vec("angular_velocity")?;
        let joints = r.vec("joints")?;
        let flags = StateFlags::from_bits(r.take::<1>()[0]).ok_or(DecodeError::Invalid("flags"))?;
        Ok(RobotState {
            header,
            position,
            orientation,
            linear_velocity,
            angular_velocity,
            joints,
            flags,
            last_command_seq: u64::from_le_bytes(r.take()),
            gripper: GripperState::from_code(r.take::<1>()[0])
                .ok_or(DecodeError::Invalid("gripper"))?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn header() -> Header {
        Header {
            session: 7,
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

    /// A version-1 (translation only) or version-2 (no gripper) message, each of its
    /// own length, is a version error, not a length error or garbage, so that
    /// receivers count old senders as such.
    #[test]
    fn older_versions_are_refused_as_another_version() {
        // The older layouts: header, then their bodies.
        let old = |version: u8, kind: Kind, body: usize| {
            let mut bytes = vec![0u8; HEADER_LEN + body];
            bytes[..4].copy_from_slice(&[b'C', b'V', version, kind as u8]);
            bytes[24..28].copy_from_slice(&(body as u32).to_le_bytes());
            bytes
        };
        for (version, operator, executor, state) in [(1, 25, 41, 105), (2, 58, 73, 161)] {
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
            Err(DecodeError::Invalid("gripper"))
        );
        let mut bytes = operator_command().encode();
        bytes[OPERATOR_COMMAND_LEN - 1] = 2;
        assert_eq!(
            OperatorCommand::decode(&bytes),
            Err(DecodeError::Invalid("gripper"))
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
        let mut bytes = operator_command().encode();
        bytes[OPERATOR_COMMAND_LEN - 2 - GRIPPER_REQUEST] = 4;
        assert_eq!(
            OperatorCommand::decode(&bytes),
            Err(DecodeError::Invalid("frames"))
        );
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
        bad[OPERATOR_COMMAND_LEN - 1 - GRIPPER_REQUEST] = 2;
        assert_eq!(
            OperatorCommand::decode(&bad),
            Err(DecodeError::Invalid("deadman"))
        );
    }

    proptest! {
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
