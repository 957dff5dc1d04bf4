//! The UR controller's protocols as convey speaks them: RTDE (protocol v2, the
//! variable table, a client), the dashboard server's commands, and convey's control
//! program. Used by the executor's `rtde` backend and by the controller simulator.

pub mod client;
pub mod control_program;
pub mod dashboard;
pub mod protocol;
pub mod variables;
