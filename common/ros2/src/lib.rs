//! ROS 2 on Zenoh, as rmw_zenoh (Jazzy and later) puts it on the wire — everything
//! convey needs to be a ROS 2 participant without ROS 2 installed:
//!
//! - [`cdr`]: the CDR encoding of message payloads (little-endian, with its
//!   encapsulation header);
//! - [`msg`]: the standard message types convey sends and reads, each with its type
//!   name, RIHS01 type hash and `ros2msg` definition;
//! - [`keys`]: topic key expressions and the liveliness tokens that make a node and its
//!   publishers and subscriptions visible to `ros2 node list` / `ros2 topic list`;
//! - [`attachment`]: the sequence number, source timestamp and publisher GID that ride
//!   on every sample (an rmw_zenoh subscriber drops a sample without them).
//!
//! No I/O here: the zenoh side lives in `convey-node`.

pub mod attachment;
pub mod cdr;
pub mod fields;
pub mod keys;
pub mod msg;

pub use attachment::Attachment;
pub use keys::{Domain, EntityKind, Graph, Qos};
pub use msg::Message;

/// What can be wrong with a ROS 2 sample.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Ros2Error {
    /// The payload ends before the field it should hold.
    #[error("CDR payload truncated: {field} needs {needed} bytes at offset {at}, {left} left")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Bytes it needs.
        needed: usize,
        /// Where it starts.
        at: usize,
        /// Bytes that were left.
        left: usize,
    },
    /// The encapsulation header is not little-endian plain CDR.
    #[error(
        "CDR encapsulation {0:02x?} is not supported (expected little-endian CDR, 00 01 00 00)"
    )]
    Encapsulation([u8; 4]),
    /// A string is not NUL-terminated UTF-8.
    #[error("CDR string {0} is not NUL-terminated UTF-8")]
    BadString(&'static str),
    /// A `bool` that is neither 0 nor 1.
    #[error("CDR bool {0} is neither 0 nor 1")]
    BadBool(&'static str),
    /// A field's value is refused (not finite, out of range, an unknown code).
    #[error(transparent)]
    Field(#[from] convey_protocol::fields::FieldError),
    /// Bytes are left after the message.
    #[error("{0} bytes left over after the message")]
    Trailing(usize),
    /// The attachment is not rmw_zenoh's.
    #[error("attachment: {0}")]
    Attachment(String),
    /// The sample's key names another type or type hash.
    #[error("wrong type on {topic}: got {got}, expected {expected}")]
    WrongType {
        /// The topic.
        topic: String,
        /// What the key says.
        got: String,
        /// What convey reads there.
        expected: String,
    },
    /// A name that ROS 2 does not accept.
    #[error("invalid ROS 2 name {name:?}: {why}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        why: &'static str,
    },
}
