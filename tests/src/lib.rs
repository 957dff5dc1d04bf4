//! What convey's cross-process tests share beyond starting processes (which is
//! `convey-launch`, re-exported here): network-namespace hosts, a zenoh observer of
//! the public keys, Python environments for the independent clients, and what a test
//! does when something it needs is missing (fail under CI, skip visibly elsewhere).

pub use convey_launch::*;

pub mod netns;
pub mod observer;
mod python;
mod skip;

pub use python::{VenvError, python_venv, venv_or_skip};
pub use skip::{cannot_run, in_ci, serial};
