//! The small tools a person reaches for instead of writing a client: `convey-planner
//! status` / `reset`, `convey-robot status` / `home` — against a running stack, with
//! nothing up, and with their output piped into a reader that stops early.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::unique;

use convey_protocol::status::{PlannerStatus, RobotStatus};
use convey_tests::{NodeProcess, Topology, binary};
use std::io::{BufRead, BufReader};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `program` with `args` to its end; its output.
fn run(program: &str, args: &[String]) -> Output {
    Command::new(binary(program).unwrap())
        .args(args)
        .output()
        .unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn the_status_reset_and_home_tools_work_on_a_running_stack_and_say_when_nothing_is_up() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("tools")).unwrap();
    let arg = |tool: &str, extra: &[&str]| topology.client_args(tool, extra);

    // Nothing up: each tool fails within its timeout and says what to check.
    for (program, tool, expect) in [
        ("convey-planner", "status", "no planner status"),
        ("convey-robot", "status", "no robot status"),
        ("convey-planner", "reset", "no planner node for robot"),
        ("convey-robot", "home", "no robot node for robot"),
    ] {
        let started = Instant::now();
        let out = run(program, &arg(tool, &["--timeout", "1"]));
        let err = text(&out.stderr);
        assert!(
            !out.status.success(),
            "{program} {tool} with nothing up: {err}"
        );
        assert!(err.contains(expect), "{program} {tool}: {err}");
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "{program} {tool} took {:?} with --timeout 1",
            started.elapsed()
        );
        eprintln!("{program} {tool}, nothing up: {}", err.trim());
    }

    // The nodes' logs are kept: a tool's visit must leave no warning in them.
    let planner_log = std::env::temp_dir().join(format!("{}-planner.log", topology.robot_id));
    let robot_log = std::env::temp_dir().join(format!("{}-robot.log", topology.robot_id));
    let never = std::sync::atomic::AtomicBool::new(false);
    let mut planner = NodeProcess::spawn_logged(
        "planner",
        "convey-planner",
        &topology.planner_args(&["--layout", "middle"]),
        &planner_log,
    )
    .unwrap();
    planner
        .wait_listening(topology.planner_port, Duration::from_secs(20), &never)
        .unwrap();
    let mut robot = NodeProcess::spawn_logged(
        "robot",
        "convey-robot",
        &topology.robot_args(&[]),
        &robot_log,
    )
    .unwrap();
    robot
        .wait_listening(topology.robot_port, Duration::from_secs(20), &never)
        .unwrap();

    // A tool pointed at a robot id nobody serves names the ones that are up.
    for (program, tool) in [
        ("convey-planner", "status"),
        ("convey-planner", "reset"),
        ("convey-planner", "config"),
    ] {
        let mut args = arg(tool, &["--timeout", "1"]);
        let id = args.iter().position(|a| a == "--robot-id").unwrap();
        args[id + 1] = "nobody".into();
        let out = run(program, &args);
        let err = text(&out.stderr);
        assert!(!out.status.success(), "{err}");
        assert!(
            err.contains(&format!(
                "Robot ids with nodes up here: {}",
                topology.robot_id
            )) || err.contains(&format!(", {}", topology.robot_id)),
            "{program} {tool} --robot-id nobody: {err}"
        );
    }

    // One readable line each.
    let out = run("convey-planner", &arg("status", &["--timeout", "20"]));
    let line = text(&out.stdout);
    assert!(
        out.status.success(),
        "planner status: {}",
        text(&out.stderr)
    );
    assert_eq!(line.lines().count(), 1, "{line}");
    for part in [topology.robot_id.as_str(), "planner", "θ*", "belief", "ε"] {
        assert!(line.contains(part), "{part:?} not in {line:?}");
    }
    eprintln!("convey-planner status: {}", line.trim());
    let out = run("convey-robot", &arg("status", &["--timeout", "20"]));
    let line = text(&out.stdout);
    assert!(out.status.success(), "robot status: {}", text(&out.stderr));
    assert!(line.contains("robot (sim)"), "{line}");
    eprintln!("convey-robot status: {}", line.trim());

    // --json: the status itself, decodable.
    let out = run(
        "convey-planner",
        &arg("status", &["--json", "--timeout", "20"]),
    );
    let status = PlannerStatus::decode(out.stdout.trim_ascii()).unwrap();
    assert_eq!(status.robot_id, topology.robot_id);
    let out = run(
        "convey-robot",
        &arg("status", &["--json", "--timeout", "20"]),
    );
    let status = RobotStatus::decode(out.stdout.trim_ascii()).unwrap();
    assert_eq!(status.backend, "sim");

    // --follow into a reader that stops after two lines (`| head -2`): a quiet exit 0.
    let mut follow = Command::new(binary("convey-planner").unwrap())
        .args(arg("status", &["--follow", "--timeout", "20"]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(follow.stdout.take().unwrap()).lines();
    for _ in 0..2 {
        let line = lines.next().unwrap().unwrap();
        assert!(line.contains("planner"), "{line}");
    }
    drop(lines);
    let started = Instant::now();
    let exit = loop {
        if let Some(exit) = follow.try_wait().unwrap() {
            break exit;
        }
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "status --follow kept running after its reader left"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut follow.stderr.take().unwrap(), &mut err).unwrap();
    assert!(
        exit.success(),
        "status --follow after its reader left: {exit:?} {err}"
    );

    // reset and home answer once done.
    let out = run("convey-planner", &arg("reset", &[]));
    assert!(out.status.success(), "reset: {}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("belief reset"),
        "{}",
        text(&out.stdout)
    );
    let out = run("convey-robot", &arg("home", &[]));
    assert!(out.status.success(), "home: {}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("the arm is home"),
        "{}",
        text(&out.stdout)
    );
    let out = run("convey-planner", &arg("config", &[]));
    assert!(out.status.success(), "config: {}", text(&out.stderr));

    // The station's episodes into a reader that has already gone (`| head -0`): the
    // reaches run, the table finds no reader, the exit is clean (it was a panic, 101).
    let mut episodes = Command::new(binary("convey-operator").unwrap())
        .args(arg("episodes", &[]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(episodes.stdout.take());
    let exit = episodes.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut episodes.stderr.take().unwrap(), &mut err).unwrap();
    assert!(
        exit.success(),
        "episodes into a closed pipe: {exit:?} {err}"
    );

    // Each tool came and went; the nodes said nothing about it (zenoh once logged
    // `Error syncing transport with peer` after every `convey-planner config`).
    std::thread::sleep(Duration::from_millis(500));
    for (node, process, log) in [
        ("planner", &mut planner, &planner_log),
        ("robot", &mut robot, &robot_log),
    ] {
        process.signal(libc::SIGTERM);
        assert!(
            process.wait(Duration::from_secs(10)).is_some(),
            "{node} kept running"
        );
        let text = std::fs::read_to_string(log).unwrap();
        let _ = std::fs::remove_file(log);
        let noisy: Vec<&str> = text
            .lines()
            .filter(|l| l.contains(" WARN ") || l.contains(" ERROR "))
            .collect();
        assert!(noisy.is_empty(), "the {node} logged {noisy:#?}");
    }
}

/// `--robot-id X` with `--robots a,b` (or `--all-robots`) names two answers to one
/// question: refused at parse time, not X silently ignored.
#[test]
fn a_robot_id_beside_a_robot_list_is_refused() {
    for (program, extra) in [
        ("convey-planner", &["--robots", "a,b"][..]),
        ("convey-planner", &["--all-robots"][..]),
        ("convey-robot", &["--robots", "a,b"][..]),
    ] {
        let mut args = vec!["run".to_string(), "--robot-id".into(), "x".into()];
        args.extend(extra.iter().map(|s| s.to_string()));
        let out = run(program, &args);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{program} {args:?}: {err}");
        assert!(
            err.contains("cannot be used with"),
            "{program} {args:?}: {err}"
        );
    }
}

/// A script plays once: with no planner up it is not played into nothing (exit 0, as
/// it was) but refused within the station's setup wait, saying why.
#[test]
fn a_script_with_no_planner_up_is_refused_not_played_into_nothing() {
    let topology = Topology::new(&unique("script")).unwrap();
    let script = std::env::temp_dir().join(format!("{}.script", unique("push")));
    std::fs::write(&script, "0 0.5 0 0 1\n1 0 0 0 0\n").unwrap();
    let started = Instant::now();
    let input = format!("script:{}", script.display());
    let out = run(
        "convey-operator",
        &topology.operator_args("run", &["--input", &input]),
    );
    let err = text(&out.stderr);
    let _ = std::fs::remove_file(&script);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("a script plays only into a running planner"),
        "{err}"
    );
    assert!(err.contains("no planner node for robot"), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "{:?}",
        started.elapsed()
    );
}
