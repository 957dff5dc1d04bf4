//! One arm, one planner, one executor, across processes: a second planner or executor
//! on a robot id that is taken refuses to start, the executor follows one planner's
//! command stream at a time (the other's are refused, counted and reported), and the
//! planner follows one executor's states and says when the arm follows someone else;
//! a second station is told that its commands are ignored, and moves nothing.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::unique;

use convey_protocol::wire::{ExecutorCommand, Header, RobotState};
use convey_tests::observer::Observer;
use convey_tests::{NodeProcess, Topology, free_port};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn start(topology: &Topology) -> (NodeProcess, NodeProcess) {
    (
        topology.start_planner(&[]).unwrap(),
        topology.start_robot(&[]).unwrap(),
    )
}

/// Starts `binary` with `args` (logged to a file) and expects it to exit with an error
/// within 20 s; returns its log.
fn refused(name: &str, binary: &str, args: &[String]) -> String {
    let log = std::env::temp_dir().join(format!("{}.log", unique(name)));
    let mut second = NodeProcess::spawn_logged(name, binary, args, &log).unwrap();
    let exit = second
        .wait(Duration::from_secs(20))
        .unwrap_or_else(|| panic!("the second {name} kept running"));
    let text = std::fs::read_to_string(&log).unwrap();
    let _ = std::fs::remove_file(&log);
    assert!(!exit.success(), "the second {name} exited cleanly: {text}");
    text
}

#[test]
fn a_second_planner_or_executor_on_a_taken_robot_id_refuses_to_start() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("taken")).unwrap();
    let (_planner, _robot) = start(&topology);
    let observer = Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
    observer.wait_for("both up", Duration::from_secs(20), |o| {
        o.last_status().filter(|s| s.peers.robot && s.peers.planner)
    });
    // A second of each listens elsewhere and connects to the first (so it sees it).
    let seconds = [
        ("planner", topology.planner_args(&[]), topology.planner_port),
        ("robot", topology.robot_args(&[]), topology.robot_port),
    ];
    for (node, mut args, first) in seconds {
        let listen = args.iter().position(|a| a == "--listen").unwrap();
        args[listen + 1] = format!("tcp/127.0.0.1:{}", free_port().unwrap());
        args.extend(["--connect".into(), topology_endpoint(first)]);
        let log = refused(node, &format!("convey-{node}"), &args);
        let expected = format!("robot id {} already has a {node}", topology.robot_id);
        assert!(log.contains(&expected), "{log}");
    }
    // The first pair is untouched: one of each, no conflict.
    let status = observer.wait_for("a fresh status", Duration::from_secs(5), |o| {
        o.last_status().filter(|s| s.seq > 0)
    });
    assert!(status.peers.duplicated.is_empty(), "{status:?}");
    assert_eq!(status.conflict, None);
}

fn topology_endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// An executor command of the stand-in planner `stream_id`.
fn command(stream_id: u32, seq: u64, vx: f64) -> Vec<u8> {
    ExecutorCommand {
        header: Header::now(stream_id, seq),
        linear: [vx, 0.0, 0.0],
        operator_seq: seq,
        operator_stamp_ns: convey_protocol::clock::now_ns(),
        engaged: true,
        ..Default::default()
    }
    .encode()
    .to_vec()
}

#[test]
fn the_arm_follows_one_planner_and_refuses_the_other_until_the_first_is_gone() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("two-planners")).unwrap();
    let (_planner, _robot) = start(&topology);
    let observer = Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
    observer.wait_for("both up", Duration::from_secs(20), |o| {
        o.last_status().filter(|s| s.peers.robot)
    });
    let start_x = observer
        .wait_for("a state", Duration::from_secs(10), |o| o.last_state())
        .position[0];
    let key = observer.keys.executor_command();
    let publisher = observer.session.declare_publisher(key).wait().unwrap();
    // Two stand-in planners command the arm at 100 Hz each, in opposite directions;
    // planner 0x0a speaks first.
    let (first, second) = (0x0000_000a_u32, 0x0000_000b_u32);
    let send = |stream, seq, vx| publisher.put(command(stream, seq, vx)).wait().unwrap();
    send(first, 1, 0.05);
    let both_until = Instant::now() + Duration::from_millis(1500);
    let mut seq = 1;
    while Instant::now() < both_until {
        seq += 1;
        send(first, seq, 0.05);
        send(second, seq, -0.05);
        std::thread::sleep(Duration::from_millis(10));
    }
    let status = observer.wait_for("the executor's report", Duration::from_secs(2), |o| {
        o.robot_status().filter(|v| v.counters.refused_foreign > 50)
    });
    assert_eq!(
        status.following_planner.as_deref(),
        Some("0000000a"),
        "{status:?}"
    );
    let moved = observer.last_state().unwrap().position[0] - start_x;
    assert!(
        moved > 0.02,
        "the arm followed the second planner too: moved {moved} m"
    );
    // The real planner (not commanding: no station) sees the arm follow another one.
    let planner = observer.wait_for("the planner's conflict", Duration::from_secs(3), |o| {
        o.last_status().filter(|s| s.conflict.is_some())
    });
    let conflict = planner.conflict.unwrap();
    assert!(
        conflict.contains("the arm follows another planner (stream 0000000a)"),
        "{conflict}"
    );
    // The first falls silent: after the release time the other planner is followed.
    let x_before = observer.last_state().unwrap().position[0];
    let until = Instant::now() + Duration::from_millis(2500);
    while Instant::now() < until {
        seq += 1;
        send(second, seq, -0.05);
        std::thread::sleep(Duration::from_millis(10));
    }
    let status = observer.wait_for("the hand-over", Duration::from_secs(2), |o| {
        o.robot_status()
            .filter(|v| v.following_planner.as_deref() == Some("0000000b"))
    });
    assert!(status.counters.accepted > 100, "{status:?}");
    let back = x_before - observer.last_state().unwrap().position[0];
    assert!(
        back > 0.02,
        "the second planner was not followed: moved back {back} m"
    );
}

#[test]
fn the_planner_follows_one_executors_states() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("two-robots")).unwrap();
    let (_planner, _robot) = start(&topology);
    let observer = Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
    let real = observer.wait_for("a state", Duration::from_secs(20), |o| o.last_state());
    // A stand-in second executor publishes states of another arm, far away.
    let publisher = observer
        .session
        .declare_publisher(observer.keys.robot_state())
        .wait()
        .unwrap();
    for seq in 1..=100 {
        let fake = RobotState {
            header: Header {
                stream_id: 0x0bad_0bad,
                seq,
                stamp_ns: convey_protocol::clock::now_ns(),
            },
            position: [9.0, 9.0, 9.0],
            ..real
        };
        publisher.put(fake.encode().to_vec()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = observer.wait_for("refused states", Duration::from_secs(5), |o| {
        o.last_status()
            .filter(|s| s.counters.foreign_robot_states >= 50)
    });
    let seen = status.robot_position.unwrap();
    assert!(
        seen[0] < 2.0,
        "the planner took the other arm's state: {seen:?}"
    );
}

#[test]
fn a_second_station_on_a_robot_is_told_it_is_ignored_and_moves_nothing() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("stations")).unwrap();
    let (_planner, _robot) = start(&topology);
    let observer = Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
    observer.wait_for("both up", Duration::from_secs(20), |o| {
        o.last_status().filter(|s| s.peers.robot && s.peers.planner)
    });
    let station =
        |goal: &str| topology.operator_args("run", &["--input", "simulated", "--goal", goal]);
    // The first person drives to the soup can; a second starts later for the notepad.
    let first_log = std::env::temp_dir().join(format!("{}-first.log", topology.robot_id));
    let mut first = NodeProcess::spawn_logged(
        "first station",
        "convey-operator",
        &station("soup_can"),
        &first_log,
    )
    .unwrap();
    let following = observer.wait_for("the first station followed", Duration::from_secs(20), |o| {
        o.last_status().and_then(|s| s.following_operator)
    });
    let second_log = std::env::temp_dir().join(format!("{}-second.log", topology.robot_id));
    let mut second = NodeProcess::spawn_logged(
        "second station",
        "convey-operator",
        &station("notepad"),
        &second_log,
    )
    .unwrap();
    // Both stations' tokens are up: the planner's status says so in a user's words.
    let status = observer.wait_for("the conflict", Duration::from_secs(20), |o| {
        o.last_status().filter(|s| s.conflict.is_some())
    });
    let conflict = status.conflict.clone().unwrap();
    assert!(
        conflict.contains("more than one station (convey-operator)")
            && conflict.contains("ignores the other's commands"),
        "{conflict}"
    );
    // The arm reaches the first station's goal; the planner never left it.
    let exit = first
        .wait(Duration::from_secs(60))
        .expect("the first station reached its goal");
    assert!(
        exit.success(),
        "{}",
        std::fs::read_to_string(&first_log).unwrap()
    );
    let last = observer.last_status().unwrap();
    assert_eq!(last.theta_star, "soup_can", "{last:?}");
    assert!(
        last.counters.foreign_operator_commands > 0,
        "{:?}",
        last.counters
    );
    let statuses = observer.statuses.lock().unwrap().clone();
    assert!(
        statuses
            .iter()
            .filter_map(|s| s.following_operator.as_ref())
            .all(|s| *s == following),
        "the planner followed the second station while the first drove"
    );
    // The second station's panel told its operator why nothing happened.
    second.signal(libc::SIGTERM);
    let _ = second.wait(Duration::from_secs(10));
    let log = std::fs::read_to_string(&second_log).unwrap();
    let first_said = std::fs::read_to_string(&first_log).unwrap();
    let _ = std::fs::remove_file(&first_log);
    let _ = std::fs::remove_file(&second_log);
    assert!(
        log.contains("the planner follows another station"),
        "the second station's panel did not say it was ignored: {log}"
    );
    // The first station, which saw the second come, says what happens — not that
    // the later one gives way (it does not: it drives once the first has gone).
    assert!(
        first_said.contains("CONFLICT: 2 stations (convey-operator) are up")
            && !first_said.contains("gives way")
            && !log.contains("gives way"),
        "{first_said}"
    );
}
