//! What every node does with a bad environment before it touches the network: a
//! `ZENOH_RUNTIME` zenoh cannot parse is refused with one clear line and exit code 1,
//! not zenoh's panic at the first call; a command line that would mislead (a controller
//! address with the in-process sim, an empty change request, an unknown input) is refused
//! before anything connects.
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

/// Runs `name` with `args` and returns its exit code and standard error.
fn run(name: &str, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(binary(name).expect("binaries built"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .output()
        .expect("program runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn command_lines_that_would_mislead_are_refused_before_anything_connects() {
    // A controller address with the in-process sim: the user may think they drive
    // the real arm.
    let (code, stderr) = run(
        "convey-robot",
        &[
            "run",
            "--no-multicast",
            "--backend",
            "sim",
            "--controller",
            "127.0.0.9",
        ],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("--backend sim"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    // An empty change request is not a read.
    let (code, stderr) = run("convey-planner", &["config", "--no-multicast", "--set", ""]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("--set needs a JSON change request"),
        "{stderr}"
    );
    // A TOML file (or any text that is not JSON) is refused here, saying what --set takes.
    let (code, stderr) = run(
        "convey-planner",
        &[
            "config",
            "--no-multicast",
            "--set",
            "[assistance.convention]",
        ],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("--set takes a JSON change request"),
        "{stderr}"
    );
    // An input source the station does not have, named by clap's parser.
    let (code, stderr) = run("convey-operator", &["run", "--input", "joystick"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("expected gamepad, keyboard"), "{stderr}");
    let (code, stderr) = run("convey-operator", &["run", "--input", "model:wizard"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("unknown operator model \"wizard\""),
        "{stderr}"
    );
    // A viewer page needs a served stream; the message quotes the target as typed.
    let (code, stderr) = run(
        "convey-dashboard",
        &[
            "--no-multicast",
            "--web",
            "127.0.0.1:0",
            "--rerun",
            "save:x.rrd",
        ],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("not save:x.rrd"), "{stderr}");
}

#[test]
fn a_recording_that_cannot_be_made_stops_the_node_with_each_cause_once() {
    // A folder where the file should be: rerun's own error quotes its cause twice.
    let folder = std::env::temp_dir().join(convey_tests::unique("a-folder"));
    std::fs::create_dir(&folder).unwrap();
    let target = format!("save:{}", folder.display());
    let (code, stderr) = run(
        "convey-planner",
        &[
            "run",
            "--no-multicast",
            "--robot-id",
            &convey_tests::unique("unmade"),
            "--rerun",
            &target,
        ],
    );
    assert_eq!(code, Some(1), "{stderr}");
    let last = stderr.trim().lines().last().unwrap_or_default();
    assert!(last.starts_with("convey-planner: "), "{stderr}");
    assert_eq!(last.matches("(os error").count(), 1, "{last}");
    std::fs::remove_dir(&folder).unwrap();
}
