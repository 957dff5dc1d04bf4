//! What convey's cross-process tests share beyond starting processes (which is
//! `convey-launch`, re-exported here): network-namespace hosts, a zenoh observer of
//! the public keys, and Python environments for the independent clients.

pub use convey_launch::*;

pub mod netns;
pub mod observer;
mod python;

pub use python::{VenvError, python_venv, venv_or_skip};
