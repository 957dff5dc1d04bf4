//! What every node does with a bad environment before it touches the network: a
//! `ZENOH_RUNTIME` zenoh cannot parse is refused with one clear line and exit code 1,
//! not zenoh's panic at the first call.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::binary;
use std::process::{Command, Stdio};

#[test]
fn a_bad_zenoh_runtime_variable_is_refused_with_a_clear_error() {
    let nodes: [(&str, &[&str]); 4] = [
        ("convey-planner", &["run", "--no-multicast"]),
        ("convey-robot", &["run", "--no-multicast"]),
        ("convey-operator", &["run", "--no-multicast"]),
        ("convey-router", &["--no-multicast"]),
    ];
    for (name, args) in nodes {
        for bad in ["garbage", "(app: (worker_threads: \"two\"))", "(gpu: ())"] {
            let out = Command::new(binary(name).expect("binaries built"))
                .args(args)
                .env("ZENOH_RUNTIME", bad)
                .env("RUST_BACKTRACE", "0")
                .stdin(Stdio::null())
                .output()
                .expect("node runs");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{name} with {bad:?}: {stderr}");
            assert!(
                stderr.contains("ZENOH_RUNTIME is not a zenoh runtime configuration"),
                "{name} with {bad:?}: {stderr}"
            );
            assert!(
                !stderr.contains("panicked"),
                "{name} with {bad:?}: {stderr}"
            );
            assert_eq!(stderr.trim().lines().count(), 1, "{name}: {stderr}");
        }
    }
}
