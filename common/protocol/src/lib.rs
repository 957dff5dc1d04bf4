//! convey's public interface on Zenoh: the key expressions of one robot id, the
//! fixed-size binary messages of the control path, and the typed status messages of
//! the planner and the executor (JSON; readers tolerate fields they do not know).

pub mod keys;
pub mod status;
pub mod wire;
