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

/// A name no other test run uses at the same time (robot ids, files): `name`, the
/// test process's id and the clock.
pub fn unique(name: &str) -> String {
    format!(
        "{name}-{}-{}",
        std::process::id(),
        convey_protocol::clock::now_ns() % 1_000_000
    )
}
