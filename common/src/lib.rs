//! What two or more convey programs share: the math (tasks and their value functions,
//! conventions — models of how a human conveys a task through joystick inputs — the
//! Bayesian belief over tasks, the ε schedule and blending), the wire types and key
//! expressions, and (feature `node`) the command-line, config and zenoh plumbing of the
//! three node programs, and (feature `arm`) the arms' URDFs and kinematic chain.
//!
//! Notation follows Jonnavittula & Losey, "Communicating Robot Conventions through
//! Shared Autonomy": state `s` (end-effector position, metres), action `a` (commanded
//! translation velocity, m/s) applied for one step `dt`, tasks Θ, convention π_H(a | s, θ).

pub mod action_set;
#[cfg(feature = "arm")]
pub mod arm;
pub mod belief;
pub mod blend;
pub mod convention;
pub mod epsilon;
pub mod error;
pub mod history;
pub mod keys;
#[cfg(feature = "node")]
pub mod node;
pub mod operator_model;
pub mod quadrature;
pub mod status;
pub mod task;
pub mod vector;
pub mod wire;

pub use action_set::ActionSet;
pub use belief::Belief;
pub use blend::Blend;
pub use convention::{Convention, ConventionSpec, Situation};
pub use epsilon::EpsilonSchedule;
pub use error::MathError;
pub use history::InputHistory;
pub use task::{CostShape, Task, TaskKind};
pub use vector::{MAX_DIM, Vector};
