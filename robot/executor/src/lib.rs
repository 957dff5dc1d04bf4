//! convey-robot: the executor next to the arm — Cartesian limits, watchdog, the control
//! loop and its backends (a kinematic arm, a UR controller over RTDE).

pub mod alloc_guard;
pub mod arm_control;
pub mod backend;
pub mod cartesian_limits;
pub mod command_gate;
pub mod config;
pub mod executor;
pub mod gripper;
pub mod holdback;
pub mod rtde_backend;
pub mod sim;
