//! The sample files in `deploy/examples/` run: each planner config brings a planner up
//! with its convention, the robot config an arm with its gripper, the station script
//! plays through a running stack, and the fleet's command line serves both robots
//! with their own conventions.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::observer::Observer;
use convey_tests::{Topology, binary, unique, workspace_root};
use std::time::Duration;

fn example(name: &str) -> String {
    workspace_root()
        .join("deploy/examples")
        .join(name)
        .display()
        .to_string()
}

fn observer(topology: &Topology) -> Observer {
    Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap()
}

#[test]
fn each_planner_config_runs_with_its_convention() {
    let _serial = convey_tests::serial();
    for (file, kind) in [
        ("planner-boltzmann.toml", "boltzmann"),
        ("planner-cosine.toml", "cosine"),
        ("planner-directional.toml", "directional"),
        ("planner-amplitude.toml", "amplitude"),
    ] {
        let topology = Topology::new(&unique("example")).unwrap();
        let mut planner = topology
            .start_planner(&["--config", &example(file)])
            .unwrap();
        let status =
            observer(&topology).wait_for(file, Duration::from_secs(20), |o| o.last_status());
        let running = status.convention.as_ref().map(|c| c.name());
        assert_eq!(running, Some(kind), "{file}: {status:?}");
        planner.terminate(Duration::from_secs(5));
    }
}

#[test]
fn the_robot_config_drives_an_arm_with_its_gripper_and_the_script_plays_through() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("example-robot")).unwrap();
    let _planner = topology
        .start_planner(&["--config", &example("planner-boltzmann.toml")])
        .unwrap();
    let _robot = topology
        .start_robot(&["--config", &example("robot-with-gripper.toml")])
        .unwrap();
    let observer = observer(&topology);
    // The gripper opens at start (its output set, then 0.5 s of actuation).
    let status = observer.wait_for("the gripper open", Duration::from_secs(20), |o| {
        o.robot_status().filter(|s| s.gripper.state == "open")
    });
    assert_eq!(status.gripper.driver, "tool digital output 0", "{status:?}");
    let input = format!("script:{}", example("station-script.txt"));
    let out = std::process::Command::new(binary("convey-operator").unwrap())
        .args(topology.operator_args("run", &["--input", &input]))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the script: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let planner = observer.wait_for("the planner's count", Duration::from_secs(5), |o| {
        o.last_status()
            .filter(|s| s.counters.operator_commands > 100)
    });
    eprintln!(
        "the script: {} operator commands, the arm at {:?}",
        planner.counters.operator_commands, planner.robot_position
    );
    // Its first push is forward, as its comment says (a1, the left stick's y).
    let x = planner.robot_position.unwrap()[0];
    assert!(
        x > 0.55,
        "the arm did not go forward from home (x 0.50): x {x}"
    );
}

/// The robot config's 15 cm tool keeps the flange above the paper's goals (10 cm up),
/// so a simulated operator cannot get there — it gives up after its
/// `give_up_after_s` and says how far it stopped and where to look, instead of pushing
/// at the table for ever. On the grasp layout (the amplitude example) it refuses at
/// once: it does not grasp, and says what does.
#[test]
fn a_simulated_operator_that_cannot_reach_its_goal_gives_up_and_says_so() {
    let _serial = convey_tests::serial();
    let grasping = Topology::new(&unique("example-grasp")).unwrap();
    let _grasp_planner = grasping
        .start_planner(&["--config", &example("planner-amplitude.toml")])
        .unwrap();
    let out = std::process::Command::new(binary("convey-operator").unwrap())
        .args(grasping.operator_args("run", &["--input", "simulated", "--goal", "soup_can"]))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("soup_can ends with a grasp") && err.contains("convey-operator episodes"),
        "{err}"
    );

    let topology = Topology::new(&unique("example-tool")).unwrap();
    let _planner = topology
        .start_planner(&["--config", &example("planner-boltzmann.toml")])
        .unwrap();
    let _robot = topology
        .start_robot(&["--config", &example("robot-with-gripper.toml")])
        .unwrap();
    let config = std::env::temp_dir().join(format!("{}-station.toml", topology.robot_id));
    std::fs::write(&config, "[simulated]\ngive_up_after_s = 4.0\n").unwrap();
    let config_arg = config.display().to_string();
    let out = std::process::Command::new(binary("convey-operator").unwrap())
        .args(topology.operator_args(
            "run",
            &[
                "--input",
                "simulated",
                "--goal",
                "soup_can",
                "--config",
                &config_arg,
            ],
        ))
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&config);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let last = err.trim().lines().last().unwrap_or_default();
    assert!(
        last.contains("did not reach soup_can within 4 s") && last.contains("convey-robot status"),
        "{last}"
    );
}

#[test]
fn the_fleet_command_line_serves_both_robots_with_their_own_conventions() {
    let _serial = convey_tests::serial();
    let text = std::fs::read_to_string(workspace_root().join("deploy/examples/fleet.md")).unwrap();
    assert!(text.contains("--robots ur10-a,ur10-b"), "{text}");
    let (a, b) = (unique("fleet-a"), unique("fleet-b"));
    let topology = Topology::new(&a).unwrap();
    // The example's robots under ids of this test's own.
    let (list, cosine, directional) = (
        format!("{a},{b}"),
        format!("{a}={}", example("planner-cosine.toml")),
        format!("{b}={}", example("planner-directional.toml")),
    );
    let args = topology.planner_args(&[
        "--robots",
        &list,
        "--robot-config",
        &cosine,
        "--robot-config",
        &directional,
    ]);
    let mut planner =
        convey_tests::NodeProcess::spawn("planner", "convey-planner", &args, false).unwrap();
    for (id, kind) in [(&a, "cosine"), (&b, "directional")] {
        let observer = Observer::new(topology.client_config().unwrap(), id).unwrap();
        let status = observer.wait_for(id, Duration::from_secs(20), |o| o.last_status());
        let running = status.convention.as_ref().map(|c| c.name());
        assert_eq!(running, Some(kind), "{id}: {status:?}");
    }
    planner.terminate(Duration::from_secs(5));
}
