//! convey-robot: the executor next to the arm (kinematics, limits, watchdog, control
//! loop, backends) and the UR controller simulator.

pub mod arm_control;
pub mod backend;
pub mod cartesian_limits;
pub mod command_gate;
pub mod config;
pub mod executor;
pub mod kinematics;
pub mod loop_bench;
pub mod rtde;
pub mod sim;
pub mod ursim;
