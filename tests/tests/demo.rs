//! The one-command demo as a process: its arguments are checked when they are parsed,
//! a child that dies at start is reported at once (not after a listening timeout) and
//! leaves no recording behind, and SIGTERM to the demo stops its children.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::binary;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A fresh `--out` directory for one demo run of this test process.
fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("convey-demo-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The `.rrd` recordings under `dir`, in the runs' directories.
fn recordings(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
        .flat_map(|run| std::fs::read_dir(run.path()).into_iter().flatten())
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "rrd"))
        .count()
}

#[test]
fn a_bad_layout_or_condition_is_refused_before_anything_starts() {
    for (flag, value) in [("--layout", "nowhere"), ("--condition", "sideways")] {
        let started = Instant::now();
        let out = Command::new(binary("convey-demo").unwrap())
            .args([flag, value])
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains("possible values"), "{stderr}");
        assert!(started.elapsed() < Duration::from_secs(5));
    }
}

#[test]
fn a_child_that_dies_at_start_is_reported_at_once_and_leaves_no_recording() {
    let _serial = convey_tests::serial();
    let dir = out_dir("dies");
    let started = Instant::now();
    // Every node refuses a ZENOH_RUNTIME it cannot parse, at once; the demo itself
    // does not read it.
    let out = Command::new(binary("convey-demo").unwrap())
        .arg("--out")
        .arg(&dir)
        .env("ZENOH_RUNTIME", "garbage")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("the planner exited at start"), "{stderr}");
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "took {:?}",
        started.elapsed()
    );
    assert_eq!(recordings(&dir), 0, "a failed start left a recording");
}

/// The pids of `pid`'s children.
fn children(pid: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .collect()
}

fn alive(pid: u32) -> bool {
    // A zombie is gone for our purpose (its parent reaps it).
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| !s.contains(") Z "))
        .unwrap_or(false)
}

#[test]
fn sigterm_to_the_demo_stops_its_children() {
    let _serial = convey_tests::serial();
    let mut demo = Command::new(binary("convey-demo").unwrap())
        .arg("--out")
        .arg(out_dir("sigterm"))
        .args(["--rerun", "off"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let pid = demo.id();
    // Wait for the planner, the robot and the operator.
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut kids = children(pid);
    while kids.len() < 3 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
        kids = children(pid);
    }
    if kids.len() != 3 {
        let _ = demo.kill();
        let _ = demo.wait();
        panic!("the demo's children: {kids:?}");
    }
    convey_tests::NodeProcess::signal_pid(pid, libc::SIGTERM);
    let exited = Instant::now() + Duration::from_secs(15);
    let mut status = None;
    while status.is_none() && Instant::now() < exited {
        status = demo.try_wait().unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let Some(status) = status else {
        let _ = demo.kill();
        let _ = demo.wait();
        panic!("the demo did not exit on SIGTERM");
    };
    assert!(!status.success());
    let left: Vec<u32> = kids.into_iter().filter(|k| alive(*k)).collect();
    assert!(left.is_empty(), "children left behind: {left:?}");
}
