//! convey's math: tasks and their value functions, conventions — models of how a human
//! conveys a task through joystick inputs —, the Bayesian belief over tasks, the ε
//! schedule and blending. No I/O.
//!
//! Notation follows Jonnavittula & Losey, "Communicating Robot Conventions through
//! Shared Autonomy": state `s` (end-effector position, metres), action `a` (commanded
//! translation velocity, m/s) applied for one step `dt`, tasks Θ, convention π_H(a | s, θ).

pub mod action_set;
pub mod belief;
pub mod blend;
pub mod convention;
pub mod epsilon;
pub mod error;
pub mod quadrature;
pub mod quaternion;
pub mod ring;
pub mod task;
pub mod vector;

pub use action_set::ActionSet;
pub use belief::Belief;
pub use blend::{Blend, certainty};
pub use convention::{Convention, ConventionSpec, Situation};
pub use epsilon::EpsilonSchedule;
pub use error::MathError;
pub use ring::{InputHistory, Ring};
pub use task::{CostShape, Task, TaskKind};
pub use vector::{MAX_DIM, Vector};
