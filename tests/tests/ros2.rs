//! convey as a ROS 2 participant (rmw_zenoh's wire), checked with independent
//! implementations only — ROS 2 itself cannot be installed here: PyPI `rosbags`
//! (CDR, RIHS01 hashes, definitions), `eclipse-zenoh` (session, tokens, zenoh-ext's
//! serialiser for the attachment) and `xxhash` (the GID).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use convey_tests::observer::Observer;
use convey_tests::{NodeProcess, Topology, endpoint, venv_or_skip, workspace_root};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const PACKAGES: &[&str] = &["rosbags==0.11.9", "eclipse-zenoh==1.10.2", "xxhash==4.1.0"];

fn venv() -> Option<PathBuf> {
    venv_or_skip("ros2", PACKAGES)
}

/// Runs a Python script of the workspace in the venv; its stdout as JSON.
fn python_json(venv: &Path, script: &str, args: &[&str]) -> serde_json::Value {
    let out = Command::new(venv.join("bin/python"))
        .arg(workspace_root().join(script))
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{script} failed:\n{stderr}");
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{script}: {e}\n{stderr}"))
}

#[test]
fn the_stored_vectors_are_what_the_independent_implementations_produce() {
    let Some(venv) = venv() else { return };
    let fresh = python_json(&venv, "common/ros2/tests/vectors.py", &[]);
    let stored: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(workspace_root().join("common/ros2/tests/vectors.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(fresh, stored, "regenerate common/ros2/tests/vectors.json");
}

/// The displacement of the end effector between two wall-clock instants (ns).
fn moved(observer: &Observer, from_ns: u64, to_ns: u64) -> [f64; 3] {
    let states = observer.states.lock().unwrap();
    let at = |t: u64| {
        states
            .iter()
            .rfind(|s| s.header.stamp_ns <= t)
            .map(|s| s.position)
            .unwrap()
    };
    let (a, b) = (at(from_ns), at(to_ns));
    [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
}

/// Starts planner and robot with `--ros2`, a station reading `input`, and the Python
/// ROS 2 node in `mode`; returns its report and the observer of the stack.
fn drive(input: &str, mode: &str) -> Option<(serde_json::Value, Observer, Stack)> {
    let serial = convey_tests::serial();
    let venv = venv()?;
    let topology = Topology::new(&format!("ros2-{mode}-{}", std::process::id())).unwrap();
    let planner = topology.start_planner(&["--ros2"]).unwrap();
    let robot = topology.start_robot(&["--ros2"]).unwrap();
    let operator = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("run", &["--input", input]),
        false,
    )
    .unwrap();
    let observer = Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
    observer.wait_for("robot states", Duration::from_secs(20), |o| o.last_state());
    let args = serde_json::json!({
        "endpoints": [endpoint(topology.planner_port), endpoint(topology.robot_port)],
        "phase_s": 2.0,
        "gap_s": 1.0,
        "mode": mode,
    });
    let report = python_json(&venv, "tests/python/ros2_node.py", &[&args.to_string()]);
    assert_eq!(report["bad"], serde_json::json!([]), "{report}");
    Some((report, observer, (vec![operator, robot, planner], serial)))
}

/// The processes of a stack, and the turn it holds.
type Stack = (Vec<NodeProcess>, std::sync::MutexGuard<'static, ()>);

/// The proper phase (`good`) drives the arm forward (+x) through the planner, and
/// `/convey/command` shows it; no other phase moves the arm or commands anything.
fn only_the_good_phase_moves(report: &serde_json::Value, observer: &Observer, good: &str) {
    let phases = report["phases"].as_array().unwrap();
    assert!(phases.len() >= 4, "{report}");
    for phase in phases {
        let name = phase["name"].as_str().unwrap();
        let (start, end) = (
            phase["start"].as_u64().unwrap(),
            phase["end"].as_u64().unwrap(),
        );
        let d = moved(observer, start, end + 300_000_000);
        let commanded = report["commands"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| (start..end).contains(&c[0].as_u64().unwrap()))
            .map(|c| c[1].as_f64().unwrap().hypot(c[2].as_f64().unwrap()))
            .fold(0.0, f64::max);
        if name == good {
            assert!(d[0] > 0.1, "{name}: moved {d:?}");
            assert!(
                commanded > 0.05,
                "{name}: /convey/command peaked at {commanded}"
            );
        } else {
            let distance = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!(distance < 0.005, "{name}: moved {d:?}");
            assert!(commanded < 1e-9, "{name}: /convey/command {commanded}");
        }
    }
}

#[test]
fn a_ros2_node_drives_the_stack_with_joy_and_reads_its_topics() {
    let Some((report, observer, _nodes)) = drive("ros2:joy", "joy") else {
        return;
    };
    // joint_states, decoded by rosbags, with the UR description's names and a
    // well-formed attachment whose sequence rises.
    assert!(report["joint_states"].as_u64().unwrap() > 100, "{report}");
    assert_eq!(
        report["joint_names"],
        serde_json::json!([
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ])
    );
    assert_eq!(report["joint_seq_increasing"], true);
    assert_eq!(report["joint_stamp_matches_header"], true);
    // The belief, named by task.
    let belief = &report["belief"];
    assert_eq!(
        belief["name"],
        serde_json::json!(["soup_can", "notepad"]),
        "{belief}"
    );
    let total: f64 = belief["p"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_f64().unwrap())
        .sum();
    assert!((total - 1.0).abs() < 1e-6, "{belief}");

    // The ROS graph sees convey's nodes, publishers and subscription.
    let graph: Vec<String> = serde_json::from_value(report["graph"].clone()).unwrap();
    let has = |needle: &str| graph.iter().any(|t| t.contains(needle));
    for node in ["convey_robot", "convey_planner", "convey_operator"] {
        assert!(
            has(&format!("/NN/%/%/{node}")),
            "{node} missing from {graph:#?}"
        );
    }
    assert!(has(
        "/MP/%/%/convey_robot/%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e"
    ));
    assert!(has(
        "/MP/%/%/convey_planner/%convey%command/geometry_msgs::msg::dds_::TwistStamped_/"
    ));
    assert!(has(
        "/MS/%/%/convey_operator/%joy/sensor_msgs::msg::dds_::Joy_/RIHS01_0d35"
    ));

    // Motion only from the proper Joy; none without the attachment, with a stale
    // stamp, a wrong type hash or malformed CDR.
    only_the_good_phase_moves(&report, &observer, "joy");
}

#[test]
fn a_teleop_twist_drives_the_stack_and_bad_twists_do_not() {
    let Some((report, observer, _nodes)) = drive("ros2:twist", "twist") else {
        return;
    };
    let graph: Vec<String> = serde_json::from_value(report["graph"].clone()).unwrap();
    assert!(
        graph
            .iter()
            .any(|t| t
                .contains("/MS/%/%/convey_operator/%cmd_vel/geometry_msgs::msg::dds_::Twist_/")),
        "{graph:#?}"
    );
    only_the_good_phase_moves(&report, &observer, "twist");
}
