//! Runs as MCAP bags: recorded by the three programs, read back by independent
//! readers (PyPI `mcap` + `mcap-ros2-support`, `rerun mcap convert`), replayed by the
//! planner exactly, and a killed node's bag readable up to its last second.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use convey_tests::{NodeProcess, Topology, binary, venv_or_skip, workspace_root};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn scratch(name: &str) -> PathBuf {
    let dir = workspace_root().join(format!("target/bag-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn replay(bag: &Path, extra: &[&str]) -> (bool, String, String) {
    let out = Command::new(binary("convey-planner").unwrap())
        .arg("replay")
        .arg(bag)
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_recorded_run_replays_exactly_and_reads_in_independent_tools() {
    let dir = scratch("run");
    let (planner_bag, robot_bag, operator_bag) = (
        dir.join("planner.mcap"),
        dir.join("robot.mcap"),
        dir.join("operator.mcap"),
    );
    let arg = |p: &Path| p.display().to_string();
    let topology = Topology::new(&format!("bag-{}", std::process::id())).unwrap();
    let mut planner = topology
        .start_planner(&["--record", &arg(&planner_bag)])
        .unwrap();
    let mut robot = topology
        .start_robot(&["--record", &arg(&robot_bag)])
        .unwrap();
    // At a 60 % speed scale, so that the replay is exact with what the scale changed.
    let operator_config = dir.join("operator.toml");
    std::fs::write(&operator_config, "[speed]\nstart = 0.6\n").unwrap();
    let mut operator = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args(
            "episodes",
            &[
                "--record",
                &arg(&operator_bag),
                "--config",
                &arg(&operator_config),
            ],
        ),
        false,
    )
    .unwrap();
    assert!(operator.wait(Duration::from_secs(120)).unwrap().success());
    assert!(
        planner
            .terminate(Duration::from_secs(10))
            .unwrap()
            .success()
    );
    assert!(robot.terminate(Duration::from_secs(10)).unwrap().success());

    // The planner's own tick, run again over the bag, gives every command and belief
    // as recorded; a counterfactual convention gives a second row.
    let (ok, stdout, stderr) = replay(
        &planner_bag,
        &[
            "--json",
            "--set",
            r#"{"convention": {"kind": "cosine", "beta": 8}}"#,
            "--rerun",
            // `run --rerun`'s form; the bare path works too.
            &format!("save:{}", arg(&dir.join("replay.rrd"))),
        ],
    );
    assert!(ok, "{stderr}");
    assert!(
        stderr.contains("every command and belief as recorded"),
        "{stderr}"
    );
    let rows: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 2, "{rows}");
    for row in rows.as_array().unwrap() {
        let interactions = row["interactions"].as_array().unwrap();
        assert_eq!(interactions.len(), 2, "{row}");
        let goals: Vec<&str> = interactions
            .iter()
            .map(|i| i["goal"].as_str().unwrap())
            .collect();
        assert_eq!(goals, ["soup_can", "notepad"], "{row}");
        assert!(row["mean_confident_s"].as_f64().is_some(), "{row}");
    }
    assert!(dir.join("replay.rrd").metadata().unwrap().len() > 0);

    // Independent readers.
    let Some(mcap) = venv_or_skip("mcap", &["mcap==1.6.0", "mcap-ros2-support==0.6.0"]) else {
        return;
    };
    let out = Command::new(mcap.join("bin/python"))
        .arg(workspace_root().join("tests/python/read_bags.py"))
        .args([&planner_bag, &robot_bag, &operator_bag])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let topics = |bag: &Path| read[arg(bag)]["topics"].clone();
    let planner_topics = topics(&planner_bag);
    for topic in [
        "/convey/config",
        "/convey/tick_input",
        "/convey/command",
        "/convey/belief",
        "/convey/planner_status",
        "/convey/reset",
    ] {
        assert!(
            planner_topics[topic]["count"].as_u64().unwrap_or(0) > 0,
            "{topic} in {planner_topics}"
        );
    }
    assert_eq!(
        planner_topics["/convey/belief"]["last"]["name"],
        serde_json::json!(["soup_can", "notepad"])
    );
    assert_eq!(
        planner_topics["/convey/tick_input"]["count"],
        planner_topics["/convey/command"]["count"]
    );
    assert_eq!(read[arg(&planner_bag)]["indexed"], true);
    let robot_topics = topics(&robot_bag);
    assert!(
        robot_topics["/joint_states"]["count"].as_u64().unwrap() > 100,
        "{robot_topics}"
    );
    assert_eq!(
        robot_topics["/joint_states"]["last"]["name"][0],
        "shoulder_pan_joint"
    );
    assert!(
        robot_topics["/convey/executor_command"]["count"]
            .as_u64()
            .unwrap()
            > 100
    );
    let operator_topics = topics(&operator_bag);
    assert!(
        operator_topics["/convey/operator_command"]["count"]
            .as_u64()
            .unwrap()
            > 100
    );
    assert!(
        operator_topics["/convey/planner_status"]["count"]
            .as_u64()
            .unwrap()
            > 10
    );

    // rerun's own MCAP importer.
    if let Some(rerun) = venv_or_skip("rerun", &["rerun-sdk==0.36.3"]) {
        let rrd = dir.join("planner-from-mcap.rrd");
        let out = Command::new(rerun.join("bin/rerun"))
            .env("CI", "1")
            .args(["mcap", "convert"])
            .arg(&planner_bag)
            .arg("-o")
            .arg(&rrd)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "rerun mcap convert: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(rrd.metadata().unwrap().len() > 0);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_node_loses_at_most_its_last_second() {
    let dir = scratch("killed");
    let bag = dir.join("robot.mcap");
    let topology = Topology::new(&format!("bag-kill-{}", std::process::id())).unwrap();
    let mut robot = topology
        .start_robot(&["--record", &bag.display().to_string()])
        .unwrap();
    std::thread::sleep(Duration::from_secs(4));
    let killed_at = convey_protocol::clock::now_ns();
    robot.kill();
    let contents = convey_bag::read(&bag).unwrap();
    let last = contents.messages.last().expect("messages before the kill");
    let lost_s = (killed_at - last.log_time) as f64 / 1e9;
    assert!(
        lost_s < 1.5,
        "the last message is {lost_s:.2} s before the kill"
    );
    assert!(
        contents.messages.len() > 250,
        "{} messages",
        contents.messages.len()
    );
    // Replaying a bag that is not a planner's is a clear error.
    let (ok, _, stderr) = replay(&bag, &[]);
    assert!(!ok && stderr.contains("not a planner's bag"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
