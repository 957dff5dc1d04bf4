//! convey's public interface on Zenoh: the key expressions of one robot id, the
//! fixed-size binary messages of the control path, and the typed status messages of
//! the planner and the executor (JSON; readers tolerate fields they do not know); the
//! wire clock and the one-sender gate that readers of a stream apply.

pub mod clock;
pub mod fields;
pub mod hold;
pub mod keys;
pub mod prompt;
pub mod sender_gate;
pub mod status;
pub mod status_line;
pub mod wire;
