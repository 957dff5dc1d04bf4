//! The planner without I/O: Bayesian goal inference under a chosen convention, the
//! revealing and assistive action of eq. (opt), blending (Algorithm 1's tick), the
//! written hint, scenes, live configuration requests and the `solve` audit contract.

pub mod adaptation;
pub mod assistance;
pub mod fixtures;
pub mod hint;
pub mod json_input;
pub mod live_config;
pub mod reveal;
pub mod scenario;
pub mod scene;
pub mod status;
