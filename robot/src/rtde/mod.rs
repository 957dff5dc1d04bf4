//! Talking to a UR controller: the RTDE protocol and variable table, a client, the
//! control program and the `rtde` backend built from them.

pub mod arm;
pub mod client;
pub mod control_program;
pub mod dashboard;
pub mod protocol;
pub mod variables;
