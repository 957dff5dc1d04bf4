//! One planner process for many robots, and failover between two planner processes,
//! across processes: each robot keeps its own belief, config and status; a planner
//! with `--all-robots` takes up executors as they come, up to its limit; and when the
//! commanding planner of a robot is killed, the standby takes it over with a fresh
//! belief, the executor follows it at once and no command of the dead planner is
//! acted on again.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::unique;

use convey_protocol::keys::{Keys, RobotId};
use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::{Header, OperatorCommand};
use convey_tests::observer::{Observer, lock};
use convey_tests::{NodeProcess, Topology, endpoint, free_port};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Operator streams at 100 Hz, one per robot, pushing at `linear` (m/s) with the
/// deadman held, from an in-process station, until dropped.
struct Operators {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Operators {
    fn start(session: &zenoh::Session, robots: &[&str], linear: [f64; 3]) -> Operators {
        let publishers: Vec<_> = robots
            .iter()
            .map(|id| {
                let keys = Keys::new(&RobotId::new(*id).unwrap());
                session
                    .declare_publisher(keys.operator_command())
                    .wait()
                    .unwrap()
            })
            .collect();
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = stop.clone();
        let thread = std::thread::spawn(move || {
            let stream_id = convey_node::new_stream_id();
            let mut seq = 0;
            while !stopping.load(Ordering::Relaxed) {
                seq += 1;
                for publisher in &publishers {
                    let command = OperatorCommand {
                        header: Header::now(stream_id, seq),
                        linear,
                        deadman: true,
                        ..Default::default()
                    };
                    let _ = publisher.put(command.encode().to_vec()).wait();
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        });
        Operators {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Operators {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[test]
fn one_planner_process_serves_several_robots_each_with_its_own_belief_config_and_status() {
    let _serial = convey_tests::serial();
    let base = unique("fleet");
    let ids = [format!("{base}-a"), format!("{base}-b")];
    let topology = Topology::new(&ids[0]).unwrap();
    let list = format!("{},{}", ids[0], ids[1]);
    let _planner = topology.start_planner(&["--robots", &list]).unwrap();
    // One simulated-fleet executor process stands in for the two arm PCs.
    let _robots = topology.start_robot(&["--robots", &list]).unwrap();
    let observers: Vec<Observer> = ids
        .iter()
        .map(|id| Observer::new(topology.client_config().unwrap(), id).unwrap())
        .collect();
    for (o, id) in observers.iter().zip(&ids) {
        let status = o.wait_for(
            "each robot's planner status",
            Duration::from_secs(20),
            |o| o.last_status().filter(|s| s.peers.robot),
        );
        assert_eq!(&status.robot_id, id);
        assert!(status.peers.duplicated.is_empty(), "{status:?}");
    }
    // Both planners share the process's zenoh session, so their liveliness instance.
    let sessions: Vec<String> = observers
        .iter()
        .map(|o| o.last_status().unwrap().stream_id)
        .collect();
    assert_ne!(
        sessions[0], sessions[1],
        "each robot has its own command stream"
    );
    // Drive robot a only: its belief moves, b's stays the prior.
    let driver = zenoh::open(topology.client_config().unwrap())
        .wait()
        .unwrap();
    // Forward and toward the notepad: straight ahead is as far from both goals, so it
    // says nothing and, at a tie, the robot adds nothing to break it.
    let operators = Operators::start(&driver, &[ids[0].as_str()], [0.1, -0.05, 0.0]);
    let driven = observers[0].wait_for("robot a ticking", Duration::from_secs(10), |o| {
        o.last_status().filter(|s| s.counters.ticks > 100)
    });
    let idle = observers[1].last_status().unwrap();
    assert_eq!(idle.counters.ticks, 0, "{idle:?}");
    let spread = |s: &PlannerStatus| {
        let p: Vec<f64> = s.belief.values().copied().collect();
        p.iter().cloned().fold(0.0, f64::max) - p.iter().cloned().fold(1.0, f64::min)
    };
    assert!(spread(&idle) < 1e-9, "b's belief moved: {:?}", idle.belief);
    assert!(
        spread(&driven) > 0.01,
        "a's belief did not move: {:?}",
        driven.belief
    );
    drop(operators);
    // A live change names its robot: b's ε changes, a's does not.
    let change = observers[1].keys.planner_config_change();
    let reply = observers[1]
        .query(&change, Some(r#"{"epsilon": 0.021}"#))
        .unwrap();
    assert!(reply.contains("0.021"), "{reply}");
    let a = observers[0]
        .query(&observers[0].keys.planner_config(), None)
        .unwrap();
    assert!(!a.contains("0.021"), "{a}");
    observers[1].wait_for("b's new ε in its status", Duration::from_secs(3), |o| {
        o.last_status()
            .filter(|s| (s.epsilon - 0.021).abs() < 1e-12)
    });
}

#[test]
fn with_all_robots_the_planner_serves_each_executor_that_comes_up_up_to_its_limit() {
    let _serial = convey_tests::serial();
    let base = unique("seen");
    let ids = [
        format!("{base}-a"),
        format!("{base}-b"),
        format!("{base}-c"),
    ];
    let topology = Topology::new(&ids[0]).unwrap();
    let log = std::env::temp_dir().join(format!("{base}-planner.log"));
    let mut planner = NodeProcess::spawn_logged(
        "planner",
        "convey-planner",
        &topology.planner_args(&["--all-robots", "--max-robots", "2"]),
        &log,
    )
    .unwrap();
    assert!(convey_tests::wait_for_listener(
        topology.planner_port,
        Duration::from_secs(20)
    ));
    let observers: Vec<Observer> = ids
        .iter()
        .map(|id| Observer::new(topology.client_config().unwrap(), id).unwrap())
        .collect();
    // No executor yet: nothing is served.
    std::thread::sleep(Duration::from_secs(1));
    assert!(observers.iter().all(|o| o.last_status().is_none()));
    let _first = topology.start_robot(&["--robots", &ids[0]]).unwrap();
    observers[0].wait_for(
        "a served once its executor is up",
        Duration::from_secs(10),
        |o| o.last_status().filter(|s| s.peers.robot),
    );
    // Two more come up (one process on its own port); only one fits the limit.
    let second_port = free_port().unwrap();
    let mut args = topology.robot_args(&["--robots", &format!("{},{}", ids[1], ids[2])]);
    let listen = args.iter().position(|a| a == "--listen").unwrap();
    args[listen + 1] = endpoint(second_port);
    let _second = NodeProcess::spawn("robots", "convey-robot", &args, false).unwrap();
    // b and c come up together (their executors declare themselves concurrently):
    // whichever the planner sees first is served, the other is beyond the limit.
    let began = std::time::Instant::now();
    let served = loop {
        if let Some(k) = (1..3).find(|k| observers[*k].last_status().is_some()) {
            break k;
        }
        assert!(
            began.elapsed() < Duration::from_secs(10),
            "neither b nor c was served"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let refused = 3 - served;
    std::thread::sleep(Duration::from_secs(2));
    assert!(
        observers[refused].last_status().is_none(),
        "a third robot was served beyond --max-robots 2"
    );
    planner.signal(libc::SIGTERM);
    planner
        .wait(Duration::from_secs(10))
        .expect("the planner stops");
    let text = std::fs::read_to_string(&log).unwrap();
    let _ = std::fs::remove_file(&log);
    assert!(
        text.contains("beyond --max-robots") && text.contains(&ids[refused]),
        "{text}"
    );
}

#[test]
fn a_standby_planner_takes_over_a_robot_when_the_commanding_one_is_killed() {
    let _serial = convey_tests::serial();
    let topology = Topology::new(&unique("failover")).unwrap();
    let mut first = topology.start_planner(&["--failover"]).unwrap();
    let _robot = topology.start_robot(&[]).unwrap();
    let observer = Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
    let commander = observer.wait_for(
        "the first planner commanding",
        Duration::from_secs(20),
        |o| {
            o.last_status()
                .filter(|s| s.peers.robot && s.counters.takeovers == 1)
        },
    );
    // A live change before the second starts: it takes it from the first.
    observer
        .query(
            &observer.keys.planner_config_change(),
            Some(r#"{"epsilon": {"start": 0.029, "decay_distance": 0.2}}"#),
        )
        .unwrap();
    // The second listens elsewhere and joins the first's network; it stands by.
    let mut args = topology.planner_args(&["--failover"]);
    let listen = args.iter().position(|a| a == "--listen").unwrap();
    args[listen + 1] = endpoint(free_port().unwrap());
    args.extend([
        "--connect".into(),
        endpoint(topology.planner_port),
        "--connect".into(),
        endpoint(topology.robot_port),
    ]);
    let log = std::env::temp_dir().join(format!("{}-standby.log", topology.robot_id));
    let mut second = NodeProcess::spawn_logged("standby", "convey-planner", &args, &log).unwrap();
    let status = observer.wait_for(
        "the executor seeing the standby",
        Duration::from_secs(20),
        |o| o.robot_status().filter(|v| v.peers.standby == 1),
    );
    assert_eq!(status.peers.duplicated, Vec::<String>::new(), "{status:?}");
    // The operator drives; the first planner commands, the standby is silent.
    let driver = zenoh::open(topology.client_config().unwrap())
        .wait()
        .unwrap();
    let operators = Operators::start(&driver, &[topology.robot_id.as_str()], [0.05, 0.0, 0.0]);
    observer.wait_for(
        "the arm following the first",
        Duration::from_secs(10),
        |o| {
            o.robot_status().filter(|v| {
                v.following_planner.as_deref() == Some(commander.stream_id.as_str())
                    && v.counters.accepted > 100
            })
        },
    );
    // A live change after it started reaches the standby too.
    observer
        .query(
            &observer.keys.planner_config_change(),
            Some(r#"{"epsilon": 0.031}"#),
        )
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let before = lock(&observer.statuses).len();
    assert_eq!(
        lock(&observer.statuses)
            .iter()
            .filter(|s| s.stream_id != commander.stream_id)
            .count(),
        0,
        "the standby published a status"
    );
    assert!(before > 0);
    let ticks_before = observer.last_status().unwrap().counters.ticks;
    assert!(ticks_before > 100, "{ticks_before}");

    let killed_ns = convey_protocol::clock::now_ns();
    let killed = Instant::now();
    first.signal(libc::SIGKILL);
    let _ = first.wait(Duration::from_secs(5));
    let taken = observer.wait_for("the standby commanding", Duration::from_secs(10), |o| {
        lock(&o.statuses)
            .iter()
            .find(|s| s.stream_id != commander.stream_id)
            .cloned()
    });
    assert_eq!(taken.counters.takeovers, 1, "{taken:?}");
    let first_command =
        observer.wait_for("the new planner's commands", Duration::from_secs(5), |o| {
            lock(&o.commands).iter().position(|c| {
                convey_protocol::status::stream_id_text(c.header.stream_id) == taken.stream_id
            })
        });
    let following = observer.wait_for(
        "the arm following the new planner",
        Duration::from_secs(5),
        |o| {
            lock(&o.robot_statuses)
                .iter()
                .find(|(_, v)| v.following_planner.as_deref() == Some(taken.stream_id.as_str()))
                .map(|(at, _)| *at)
        },
    );
    let first_stamp = lock(&observer.commands)[first_command].header.stamp_ns;
    let takeover = following.duration_since(killed);
    eprintln!(
        "takeover: the standby's first command {} ms after the kill; the executor reports following it {} ms after (its status comes at 5 Hz)",
        first_stamp.saturating_sub(killed_ns) / 1_000_000,
        takeover.as_millis()
    );
    assert!(takeover < Duration::from_secs(3), "{takeover:?}");
    // The new stream starts afresh and answers only operator commands sent after the
    // first planner died; the arm never heard a second commander.
    let commands = lock(&observer.commands)[first_command..].to_vec();
    let new: Vec<_> = commands
        .iter()
        .filter(|c| convey_protocol::status::stream_id_text(c.header.stream_id) == taken.stream_id)
        .collect();
    assert_eq!(new[0].header.seq, 1, "{:?}", new[0]);
    assert!(
        new.iter().all(|c| c.operator_stamp_ns > killed_ns),
        "a command answered an operator command from before the takeover"
    );
    // A fresh belief: the new planner's ticks count from the takeover.
    let later = observer.wait_for("the new planner ticking", Duration::from_secs(5), |o| {
        o.last_status()
            .filter(|s| s.stream_id == taken.stream_id && s.counters.ticks > 20)
    });
    let elapsed = killed.elapsed().as_secs_f64();
    assert!(
        (later.counters.ticks as f64) < elapsed * 100.0 + 10.0,
        "{} ticks in {elapsed} s",
        later.counters.ticks
    );
    let robot = observer.wait_for("the executor's counters", Duration::from_secs(2), |o| {
        o.robot_status()
            .filter(|v| v.following_planner.as_deref() == Some(taken.stream_id.as_str()))
    });
    assert_eq!(robot.counters.refused_foreign, 0, "{robot:?}");
    // Both live changes made before the kill hold.
    let config = observer
        .query(&observer.keys.planner_config(), None)
        .unwrap();
    assert!(
        config.contains(r#""epsilon":{"start":0.031,"decay_distance":0.2}"#),
        "{config}"
    );
    drop(operators);
    second.signal(libc::SIGTERM);
    let _ = second.wait(Duration::from_secs(10));
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    assert!(text.contains("commanding robot"), "{text}");
    // Taking over is the one thing worth a warning: no stray zenoh query noise
    // (`Received ResponseFinal for unknown Request`) or transport errors around it.
    let unexpected: Vec<&str> = text
        .lines()
        .filter(|l| l.contains(" WARN ") || l.contains(" ERROR "))
        .filter(|l| !l.contains("commanding robot"))
        .collect();
    assert!(unexpected.is_empty(), "the standby logged {unexpected:#?}");
}
