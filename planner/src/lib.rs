//! The convey planner: Bayesian goal inference under a chosen convention, the
//! revealing and assistive action of eq. (opt), blending (Algorithm 1), and the
//! `solve` audit contract.

pub mod assistance;
pub mod config_command;
pub mod fixtures;
pub mod hint;
pub mod json_input;
pub mod live_config;
pub mod reveal;
pub mod scenario;
pub mod scene;
pub mod service;
pub mod study;
