//! The three programs as separate processes on loopback (multicast scouting off).
//! Tests wait with bounded timeouts but assert on behaviour, not on speed: where the
//! issue states a deadline it is checked on the executor's own state stamps.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::unique;

use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::{self, ExecutorCommand, Header, OperatorCommand, RobotState};
use convey_tests::observer::Observer;
use convey_tests::{NodeProcess, Topology};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn observer(topology: &Topology) -> Observer {
    Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap()
}

fn start_planner_and_robot(topology: &Topology) -> (NodeProcess, NodeProcess) {
    (
        topology.start_planner(&["--layout", "middle"]).unwrap(),
        topology.start_robot(&[]).unwrap(),
    )
}

/// Runs `convey-operator episodes` (30 s per reach) with `extra` arguments; returns
/// its exit status and the episode summary.
fn run_episodes(
    topology: &Topology,
    extra: &[&str],
    limit: Duration,
) -> (std::process::ExitStatus, Vec<serde_json::Value>) {
    let summary = std::env::temp_dir().join(format!("{}.json", topology.robot_id));
    let summary_arg = summary.display().to_string();
    let mut args = vec!["--timeout", "30", "--summary", &summary_arg];
    args.extend_from_slice(extra);
    let mut operator = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("episodes", &args),
        false,
    )
    .unwrap();
    let exit = operator.wait(limit).expect("operator finished");
    let results = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let _ = std::fs::remove_file(&summary);
    (exit, results)
}

#[test]
fn simulated_operator_reaches_every_goal_and_the_planner_infers_it() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("episodes")).unwrap();
    let (_planner, _robot) = start_planner_and_robot(&topology);
    let (exit, results) = run_episodes(&topology, &[], Duration::from_secs(150));
    assert_eq!(results.len(), 2, "{results:?}");
    for r in &results {
        assert_eq!(r["reached"], true, "{r}");
        assert_eq!(r["theta_star"], r["task"], "{r}");
        assert!(r["belief_in_task"].as_f64().unwrap() > 0.5, "{r}");
        assert!(
            r["pushed_commands"].as_u64().unwrap() > 0
                && r["pushed_seconds"].as_f64().unwrap() > 0.0
        );
    }
    assert!(exit.success());
}

/// The grasp layout end to end, with a gripper on the simulated arm's tool output: the
/// simulated operator picks up the soup can and opens the drawer (each closes the
/// gripper at the object, holds it to the goal, and opens it again). Then a station
/// asks to close the gripper while it drives the arm: refused and counted, the
/// gripper stays open; asked again with the arm at rest, it closes.
#[test]
fn the_grasp_layout_picks_up_the_can_and_a_request_while_moving_is_refused() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("grasp")).unwrap();
    let config = std::env::temp_dir().join(format!("{}-robot.toml", topology.robot_id));
    std::fs::write(&config, "[gripper]\ndriver = \"tool_digital_output\"\n").unwrap();
    let config_arg = config.display().to_string();
    let _planner = topology.start_planner(&["--layout", "grasp"]).unwrap();
    let _robot = topology.start_robot(&["--config", &config_arg]).unwrap();
    let observer = observer(&topology);
    let (exit, results) = run_episodes(&topology, &[], Duration::from_secs(150));
    let _ = std::fs::remove_file(&config);
    assert_eq!(results.len(), 2, "{results:?}");
    for r in &results {
        assert_eq!(r["reached"], true, "{r}");
        assert_eq!(r["grasped"], true, "{r}");
        assert_eq!(r["theta_star"], r["task"], "{r}");
    }
    assert!(exit.success());
    let gripper = |o: &Observer| o.robot_status().map(|s| s.gripper);
    let after = observer.wait_for("the gripper open again", Duration::from_secs(5), |o| {
        gripper(o).filter(|g| g.state == "open" && g.done == 4)
    });
    assert_eq!(after.refused_moving, 0, "{after:?}");
    assert_eq!(after.driver, "tool digital output 0", "{after:?}");
    // A new station: the planner takes it up once the episodes' one has gone quiet —
    // until then its commands are counted as foreign.
    let mut seq = 0;
    let mut send = |linear: [f64; 3], deadman: bool, id: u16, ms: u64| {
        for _ in 0..ms / 10 {
            seq += 1;
            let command = OperatorCommand {
                header: Header::now(0x5eed, seq),
                linear,
                deadman,
                gripper: convey_protocol::wire::GripperRequest { id, close: id > 0 },
                ..Default::default()
            };
            observer
                .session
                .put(observer.keys.operator_command(), command.encode().to_vec())
                .wait()
                .unwrap();
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    // The episodes' station has exited: a status from after now has counted all it sent.
    let after = convey_protocol::clock::now_ns() + 50_000_000;
    let accepted_before = observer
        .wait_for("a status after the episodes", Duration::from_secs(5), |o| {
            o.last_status().filter(|s| s.stamp_ns > after)
        })
        .counters
        .operator_commands;
    let waiting = Instant::now();
    while observer
        .last_status()
        .is_some_and(|s| s.counters.operator_commands <= accepted_before)
    {
        assert!(
            waiting.elapsed() < Duration::from_secs(5),
            "the planner did not take up the new station within 5 s"
        );
        send([0.0; 3], false, 0, 10);
    }
    send([0.0, 0.1, 0.0], true, 0, 400);
    send([0.0, 0.1, 0.0], true, 1, 400);
    send([0.0; 3], false, 1, 500);
    let refused = observer.wait_for("the refusal counted", Duration::from_secs(5), |o| {
        gripper(o).filter(|g| g.refused_moving == 1)
    });
    assert_eq!(refused.state, "open", "{refused:?}");
    assert_eq!(refused.done, 4, "{refused:?}");
    assert!(
        refused
            .last_refusal
            .as_deref()
            .is_some_and(|why| why.contains("moving")),
        "{refused:?}"
    );
    // At rest, asked again (a new request): closed.
    send([0.0; 3], false, 2, 1000);
    let closed = observer.wait_for("the gripper closed", Duration::from_secs(5), |o| {
        gripper(o).filter(|g| g.state == "closed")
    });
    assert_eq!(closed.done, 5, "{closed:?}");
    let state = observer.wait_for("robot state", Duration::from_secs(5), |o| o.last_state());
    assert_eq!(state.gripper, convey_protocol::wire::GripperState::Closed);
}

/// A study operator model — the default one, the paper's adapting participant —
/// drives the real stack and learns across reaches; its styles are those its seed
/// draws (+0°, +0°, +30°, −30°), whatever the machine's timing. (They used to depend on
/// how many ticks the reaches took: in about half the runs the notepad's was +75°,
/// which from home points at the soup can, and a model holds its style for the whole
/// reach — it drove the arm to the can and pushed on into it for 30 s.)
#[test]
fn an_adapter_operator_model_drives_the_stack_reach_after_reach() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("adapter")).unwrap();
    let (_planner, _robot) = start_planner_and_robot(&topology);
    let (exit, results) = run_episodes(
        &topology,
        &["--model", "adapter", "--rounds", "2"],
        Duration::from_secs(300),
    );
    assert_eq!(results.len(), 4, "{results:?}");
    for r in &results {
        assert_eq!(r["reached"], true, "{r}");
        assert_eq!(r["theta_star"], r["task"], "{r}");
    }
    assert_eq!(results[3]["round"], 1);
    assert!(exit.success());
}

/// The paper's non-adapting participant on the real stack: a cancelling operator
/// model drives, the planner's fighting detector fires, and the planner switches it to
/// Written + Ours — its status says so and carries the hint the station then shows.
#[test]
fn a_cancelling_operator_is_detected_and_given_the_hint() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("fight")).unwrap();
    let (_planner, _robot) = start_planner_and_robot(&topology);
    let observer = observer(&topology);
    let before = switch_on(&observer, "fighting", |s| s.adaptation.detector);
    assert!(!before.adaptation.fighting_detected);
    let (peak, last) = watch_during(&observer, &topology, "canceller", "3", |s| {
        s.adaptation.detector.then_some(s.adaptation.fighting)
    });
    let status = observer.wait_for("a status after the episodes", Duration::from_secs(5), |o| {
        o.last_status().filter(|s| s.seq > before.seq)
    });
    let a = &status.adaptation;
    assert!(a.fighting_detected && a.written_added, "{a:?}");
    assert!(peak > 0.25, "the cancelling was seen: peak {peak}");
    assert!(status.hint.contains("push"), "{}", status.hint);
    // Having read the hint, the operator pushes with the guidance: cancelling stops.
    let last = last.unwrap();
    assert!(
        last < peak - 0.2,
        "the push against the guidance went from {peak} to {last}"
    );
}

#[test]
fn an_adapting_operator_lowers_adaptive_epsilon() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("adapt")).unwrap();
    // The near layout: the goals are close, so a direct push says little and the
    // operator pushes long enough per reach for their informativeness to be measured.
    let _planner = topology.start_planner(&["--layout", "near"]).unwrap();
    let _robot = topology.start_robot(&[]).unwrap();
    let observer = observer(&topology);
    switch_on(&observer, "adaptive_epsilon", |s| {
        s.adaptation.adaptive_epsilon
    });
    // The adapter starts direct and adopts what the robot shows over the reaches.
    let (highest, last) = watch_during(&observer, &topology, "adapter", "6", |s| {
        (s.adaptation.adaptive_epsilon && s.adaptation.informativeness.is_some())
            .then_some(s.adaptation.epsilon_scale)
    });
    let last = last.unwrap();
    assert!(highest > 1.8, "ε's scale starts near its most: {highest}");
    assert!(last < 1.2, "ε's scale fell from {highest} to {last}");
    let status = observer.last_status().unwrap();
    let measured = status.adaptation.informativeness.unwrap();
    assert!(measured > 0.4, "informativeness {measured}");
}

/// Switches the planner's option `name` on with its defaults (`{"name": true}`) once
/// the planner is up, and waits for the first status that `shows` it.
fn switch_on(
    observer: &Observer,
    name: &str,
    shows: impl Fn(&PlannerStatus) -> bool,
) -> PlannerStatus {
    observer.wait_for("planner status", Duration::from_secs(20), |o| {
        o.last_status()
    });
    let reply = observer
        .query(
            &observer.keys.planner_config_change(),
            Some(&format!(r#"{{"{name}": true}}"#)),
        )
        .unwrap();
    assert!(reply.contains(name), "{reply}");
    observer.wait_for(name, Duration::from_secs(5), |o| {
        o.last_status().filter(|s| shows(s))
    })
}

/// A figure of the planner's status while `model` drives `rounds` rounds: its peak and
/// its last value (over the statuses where `figure` gives one).
fn watch_during(
    observer: &Observer,
    topology: &Topology,
    model: &str,
    rounds: &str,
    figure: impl Fn(&PlannerStatus) -> Option<f64> + Sync,
) -> (f64, Option<f64>) {
    let done = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        let watcher = scope.spawn(|| {
            let mut peak = f64::NEG_INFINITY;
            let mut last = None;
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                if let Some(v) = observer.last_status().as_ref().and_then(&figure) {
                    peak = peak.max(v);
                    last = Some(v);
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            (peak, last)
        });
        let (exit, results) = run_episodes(
            topology,
            &["--model", model, "--rounds", rounds],
            Duration::from_secs(400),
        );
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        assert!(exit.success(), "{results:?}");
        watcher.join().unwrap()
    })
}

#[test]
fn live_swap_through_the_config_queryable() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("swap")).unwrap();
    let (_planner, _robot) = start_planner_and_robot(&topology);
    let observer = observer(&topology);
    observer.wait_for("planner status", Duration::from_secs(20), |o| {
        o.last_status()
    });
    let current = observer
        .query(&observer.keys.planner_config(), None)
        .unwrap();
    let current: serde_json::Value = serde_json::from_str(&current).unwrap();
    assert_eq!(current["convention"]["kind"], "boltzmann");

    let reply = observer
        .query(
            &observer.keys.planner_config_change(),
            Some(r#"{"convention": {"kind": "cosine", "beta": 8}, "epsilon": 0.02}"#),
        )
        .unwrap();
    let reply: serde_json::Value = serde_json::from_str(&reply).unwrap();
    assert_eq!(reply["convention"]["kind"], "cosine");
    assert_eq!(reply["epsilon"]["start"], 0.02);
    // The next status published after the reply (one status period, 40 ms) shows it.
    let seq_at_reply = observer.last_status().map(|s| s.seq).unwrap_or(0);
    let next = observer.wait_for("a status after the swap", Duration::from_secs(5), |o| {
        o.statuses
            .lock()
            .unwrap()
            .iter()
            .find(|s| s.seq > seq_at_reply + 1)
            .cloned()
    });
    assert_eq!(next.convention.as_ref().map(|c| c.name()), Some("cosine"));
    assert_eq!(next.counters.config_changes, 1);

    // Invalid requests are refused with a one-line reason; cosine keeps running.
    for bad in [
        r#"{"convention": {"kind": "directional", "beta": 1, "directions": [[0, 0, 1]]}}"#,
        r#"{"epsilon": -1}"#,
        r#"{"convention": {"kind": "telepathy"}}"#,
        r#"{"bogus": true}"#,
        "not json",
    ] {
        let reason = observer
            .query(&observer.keys.planner_config_change(), Some(bad))
            .unwrap_err();
        assert!(
            !reason.is_empty() && !reason.contains('\n'),
            "{bad}: {reason:?}"
        );
    }
    // The read key only reads: a change sent there is refused and points to the
    // change key (access control gives changes their own identity).
    let refused = observer
        .query(
            &observer.keys.planner_config(),
            Some(r#"{"epsilon": 0.05}"#),
        )
        .unwrap_err();
    assert!(refused.contains("planner/config/change"), "{refused}");
    let after = observer
        .query(&observer.keys.planner_config(), None)
        .unwrap();
    assert!(after.contains(r#""kind":"cosine""#), "{after}");
    assert!(after.contains(r#""start":0.02"#), "{after}");
    let seq = observer.last_status().unwrap().seq;
    let later = observer.wait_for("a later status", Duration::from_secs(5), |o| {
        o.last_status().filter(|s| s.seq > seq + 1)
    });
    assert_eq!(later.convention.as_ref().map(|c| c.name()), Some("cosine"));
    assert_eq!(later.counters.config_rejections, 6);
}

#[test]
fn killing_the_planner_mid_motion_brings_the_arm_to_rest() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("kill")).unwrap();
    let (mut planner, _robot) = start_planner_and_robot(&topology);
    let observer = observer(&topology);
    observer.wait_for("planner status", Duration::from_secs(20), |o| {
        o.last_status()
    });
    let _operator = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("run", &["--input", "simulated", "--goal", "notepad"]),
        false,
    )
    .unwrap();
    observer.wait_for("the arm moving", Duration::from_secs(20), |o| {
        o.last_state()
            .filter(|s| s.linear_velocity.iter().map(|v| v * v).sum::<f64>().sqrt() > 0.05)
    });
    planner.kill();
    let killed_at = convey_protocol::clock::now_ns();
    let rest = observer.wait_for("the arm at rest", Duration::from_secs(5), |o| {
        o.states
            .lock()
            .unwrap()
            .iter()
            .find(|s| s.header.stamp_ns > killed_at && s.linear_velocity == [0.0; 3])
            .copied()
    });
    // On the executor's own clock: from the first state that reported the last command
    // it ever got, to rest, at most the watchdog timeout (100 ms) + one operator tick
    // (10 ms) + one state period (4 ms) of reporting granularity + the stop itself,
    // whose deceleration ramps in and out at the joint jerk bound (60 ms from the
    // speeds of a reach; the step response takes 50 ms from 0.25 m/s).
    let states = observer.states.lock().unwrap().clone();
    let last_command = rest.last_command_seq;
    let first_with_last = states
        .iter()
        .find(|s| s.last_command_seq == last_command)
        .expect("last command reported");
    let stopped_after = (rest.header.stamp_ns - first_with_last.header.stamp_ns) as f64 * 1e-9;
    eprintln!(
        "arm at rest {:.1} ms after the last command it received",
        stopped_after * 1e3
    );
    assert!(
        stopped_after <= 0.100 + 0.010 + 0.004 + 0.004 + 0.060,
        "at rest {stopped_after:.3} s after the last command"
    );
    assert!(rest.flags.contains(wire::StateFlags::WATCHDOG));
    // And it stays at rest: no commands arrive, so nothing moves.
    let count = states.len();
    std::thread::sleep(Duration::from_millis(500));
    let after: Vec<RobotState> = observer.states.lock().unwrap()[count..].to_vec();
    assert!(!after.is_empty());
    assert!(
        after
            .iter()
            .all(|s| s.linear_velocity == [0.0; 3] && s.position == rest.position),
        "the arm moved without commands"
    );

    // The executor notices the planner is gone (liveliness, after the 1 s lease)...
    observer.wait_for(
        "the robot to report the planner gone",
        Duration::from_secs(10),
        |o| o.robot_status().filter(|v| !v.peers.planner),
    );
    // ...and a restarted planner is picked up without restarting anything else: the
    // still-running operator's fresh commands move the arm again.
    let _restarted = NodeProcess::spawn(
        "planner",
        "convey-planner",
        &topology.planner_args(&["--layout", "middle"]),
        false,
    )
    .unwrap();
    observer.wait_for(
        "the robot to see the planner again",
        Duration::from_secs(20),
        |o| o.robot_status().filter(|v| v.peers.planner),
    );
    let resumed_from = observer.states.lock().unwrap().len();
    observer.wait_for("motion to resume", Duration::from_secs(20), |o| {
        o.states.lock().unwrap()[resumed_from..]
            .iter()
            .find(|s| s.last_command_seq > 0 && s.linear_velocity.iter().any(|v| v.abs() > 1e-3))
            .copied()
    });
}

#[test]
fn garbage_on_every_key_is_counted_and_never_moves_the_arm() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("garbage")).unwrap();
    let (_planner, _robot) = start_planner_and_robot(&topology);
    let observer = observer(&topology);
    observer.wait_for("planner status", Duration::from_secs(20), |o| {
        o.last_status()
    });
    let start = observer.wait_for("robot state", Duration::from_secs(20), |o| o.last_state());
    let k = &observer.keys;
    let header = Header {
        stream_id: 99,
        seq: 1,
        stamp_ns: convey_protocol::clock::now_ns(),
    };
    let mut nan_exec = ExecutorCommand {
        header,
        linear: [0.3, 0.0, 0.0],
        operator_seq: 1,
        engaged: true,
        ..Default::default()
    }
    .encode()
    .to_vec();
    nan_exec[28..36].copy_from_slice(&f64::NAN.to_le_bytes());
    let mut nan_op = OperatorCommand {
        header,
        linear: [0.2, 0.0, 0.0],
        deadman: true,
        ..Default::default()
    }
    .encode()
    .to_vec();
    nan_op[36..44].copy_from_slice(&f64::INFINITY.to_le_bytes());
    let valid_exec = ExecutorCommand {
        header,
        linear: [0.3, 0.0, 0.0],
        operator_seq: 1,
        engaged: true,
        ..Default::default()
    }
    .encode()
    .to_vec();
    let payloads: Vec<Vec<u8>> = vec![
        b"garbage".to_vec(),
        vec![],
        valid_exec[..20].to_vec(),
        [valid_exec.clone(), vec![0; 4096]].concat(),
        vec![0xff; 1 << 16],
        nan_exec,
        nan_op,
    ];
    // Blocking puts: under load a dropped sample would look like a missed count.
    for key in [k.operator_command(), k.executor_command(), k.robot_state()] {
        for p in &payloads {
            observer
                .session
                .put(&key, p.clone())
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .unwrap();
        }
    }
    // Version-1 messages (translation only: an older station, planner or executor),
    // well formed for their version, fresh and engaged: refused and counted as such.
    let version_one = |kind: u8, body: usize, first: f64| {
        let mut bytes = vec![0u8; 28 + body];
        bytes[..4].copy_from_slice(&[b'C', b'V', 1, kind]);
        bytes[4..8].copy_from_slice(&97u32.to_le_bytes());
        bytes[8..16].copy_from_slice(&1u64.to_le_bytes());
        bytes[16..24].copy_from_slice(&convey_protocol::clock::now_ns().to_le_bytes());
        bytes[24..28].copy_from_slice(&(body as u32).to_le_bytes());
        bytes[28..36].copy_from_slice(&first.to_le_bytes());
        *bytes.last_mut().unwrap() = 1;
        bytes
    };
    for (key, kind, body) in [
        (k.operator_command(), 1, 25),
        (k.executor_command(), 2, 41),
        (k.robot_state(), 3, 105),
    ] {
        observer
            .session
            .put(&key, version_one(kind, body, 0.3))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .unwrap();
    }
    // A valid-looking executor command from the past (stale) must not move the arm either.
    let stale = ExecutorCommand {
        header: Header::new(98, 5, convey_protocol::clock::now_ns() - 5_000_000_000),
        linear: [0.3, 0.0, 0.0],
        operator_seq: 1,
        engaged: true,
        ..Default::default()
    };
    observer
        .session
        .put(k.executor_command(), stale.encode().to_vec())
        .wait()
        .unwrap();
    for bad in ["{", "[1, 2]", r#"{"epsilon": NaN}"#, "\u{0}\u{1}"] {
        assert!(
            observer
                .query(&k.planner_config_change(), Some(bad))
                .is_err()
        );
    }
    let planner = observer.wait_for("planner counters", Duration::from_secs(15), |o| {
        o.last_status().filter(|s| {
            s.counters.bad_payloads >= 2 * payloads.len() as u64 && s.counters.wrong_version >= 2
        })
    });
    assert_eq!(planner.counters.operator_commands, 0);
    assert_eq!(planner.counters.wrong_version, 2, "{:?}", planner.counters);
    let robot = observer.wait_for("robot counters", Duration::from_secs(15), |o| {
        o.robot_status().filter(|v| {
            v.counters.bad_payloads >= payloads.len() as u64 - 1 && v.counters.wrong_version >= 1
        })
    });
    assert_eq!(robot.counters.accepted, 0, "{robot:?}");
    assert_eq!(robot.counters.wrong_version, 1, "{robot:?}");
    assert!(robot.counters.dropped_stale >= 1, "{robot:?}");
    std::thread::sleep(Duration::from_millis(300));
    let now = observer.last_state().unwrap();
    assert_eq!(now.position, start.position, "the arm moved");
    assert_eq!(now.linear_velocity, [0.0; 3]);
}

/// The whole twist through the stack: a script holds the right stick's x (yaw, in the
/// tool frame by default) with the deadman for 2 s. The tool turns about its own axis —
/// the base's −z, as it points down — at the station's angular speed, the robot state
/// reports the turn, and once the stick is let go the new orientation is held.
#[test]
fn the_operator_turns_the_tool_about_its_own_axis_through_the_stack() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("turn")).unwrap();
    let (_planner, _robot) = start_planner_and_robot(&topology);
    let observer = observer(&topology);
    let start = observer.wait_for("robot state", Duration::from_secs(20), |o| o.last_state());
    let script = std::env::temp_dir().join(format!("{}.script", topology.robot_id));
    std::fs::write(
        &script,
        "# t a0 a1 a2 a3 a4 a5 deadman\n0 0 0 0 1 0 0 1\n2 0 0 0 0 0 0 1\n2.5 0 0 0 0 0 0 0\n",
    )
    .unwrap();
    let input = format!("script:{}", script.display());
    let mut operator = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("run", &["--input", &input]),
        false,
    )
    .unwrap();
    let exit = operator
        .wait(Duration::from_secs(30))
        .expect("operator finished");
    let _ = std::fs::remove_file(&script);
    assert!(exit.success(), "operator: {exit:?}");
    std::thread::sleep(Duration::from_millis(500));
    let end = observer.last_state().unwrap();
    let turned = rotation_vector(&end.orientation, &start.orientation);
    // 0.5 rad/s for 2 s about the tool's +z (the base's −z), less the ramps (≈ 0.04 rad).
    assert!(
        (turned[2] + 1.0).abs() < 0.1 && turned[0].abs() < 0.02 && turned[1].abs() < 0.02,
        "turned {turned:?}"
    );
    let fastest = observer
        .states
        .lock()
        .unwrap()
        .iter()
        .map(|s| s.angular_velocity[2])
        .fold(0.0, f64::min);
    assert!((fastest + 0.5).abs() < 0.05, "fastest turn {fastest} rad/s");
    assert_eq!(end.angular_velocity, [0.0; 3], "still turning");
}

/// The rotation from orientation `from` to `to` (unit quaternions `[x, y, z, w]`), as
/// a rotation vector in the base frame: axis × angle of `to · from⁻¹`.
fn rotation_vector(to: &[f64; 4], from: &[f64; 4]) -> [f64; 3] {
    let [ax, ay, az, aw] = *to;
    let [bx, by, bz, bw] = [-from[0], -from[1], -from[2], from[3]];
    let x = aw * bx + ax * bw + ay * bz - az * by;
    let y = aw * by - ax * bz + ay * bw + az * bx;
    let z = aw * bz + ax * by - ay * bx + az * bw;
    let w = aw * bw - ax * bx - ay * by - az * bz;
    let (x, y, z, w) = if w < 0.0 {
        (-x, -y, -z, -w)
    } else {
        (x, y, z, w)
    };
    let sin = (x * x + y * y + z * z).sqrt();
    if sin < 1e-12 {
        return [0.0; 3];
    }
    let angle = 2.0 * sin.atan2(w);
    [x / sin * angle, y / sin * angle, z / sin * angle]
}

/// The speed scale through the stack: a station started at 30 % pushes the stick fully
/// forward; the planner reports the scale, and the arm moves at no more than 30 % of
/// the station's full speed (0.25 m/s) — the planner scaled what it sent and the
/// executor its limits.
#[test]
fn the_speed_scale_slows_the_arm() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("speed")).unwrap();
    let (_planner, _robot) = start_planner_and_robot(&topology);
    let observer = observer(&topology);
    observer.wait_for("robot state", Duration::from_secs(20), |o| o.last_state());
    let dir = std::env::temp_dir();
    let script = dir.join(format!("{}.script", topology.robot_id));
    std::fs::write(&script, "0 0 1 0 1\n2 0 0 0 0\n").unwrap();
    let config = dir.join(format!("{}.toml", topology.robot_id));
    std::fs::write(&config, "[speed]\nstart = 0.3\n").unwrap();
    let (input, config_arg) = (
        format!("script:{}", script.display()),
        config.display().to_string(),
    );
    let mut operator = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("run", &["--input", &input, "--config", &config_arg]),
        false,
    )
    .unwrap();
    let status = observer.wait_for("the scale in the status", Duration::from_secs(20), |o| {
        o.last_status().filter(|s| s.speed_scale.is_some())
    });
    assert_eq!(status.speed_scale, Some(0.3));
    let exit = operator
        .wait(Duration::from_secs(30))
        .expect("operator finished");
    let _ = std::fs::remove_file(&script);
    let _ = std::fs::remove_file(&config);
    assert!(exit.success(), "operator: {exit:?}");
    let fastest = observer
        .states
        .lock()
        .unwrap()
        .iter()
        .map(|s| s.linear_velocity.iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    // Full stick is 0.25 m/s (the planner's blend stays near it), the executor's
    // limit 0.5 m/s: at 30 % the planner sends about 0.075 m/s and the executor
    // allows at most 0.15 m/s.
    assert!(fastest > 0.03, "the arm did not move: {fastest} m/s");
    assert!(fastest <= 0.3 * 0.5 * 1.05, "{fastest} m/s at a 30 % scale");
}
