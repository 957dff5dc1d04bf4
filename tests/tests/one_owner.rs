//! One owner per kind per robot, always, across processes started in the odd orders
//! a person uses: a second planner started while the executor restarts, a second
//! executor started while a standby planner comes and goes, two of a kind started
//! together. And a standby planner misses no live change, whenever it is made after
//! the standby is up.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::unique;

use convey_tests::observer::{Observer, lock};
use convey_tests::{NodeProcess, Topology, endpoint, free_port};
use std::path::PathBuf;
use std::time::Duration;

/// `args` (a node's, for `topology`) listening on a port of its own and connecting to
/// `also` besides.
fn elsewhere(mut args: Vec<String>, also: &[u16]) -> Vec<String> {
    let listen = args.iter().position(|a| a == "--listen").unwrap();
    args[listen + 1] = endpoint(free_port().unwrap());
    for port in also {
        args.extend(["--connect".into(), endpoint(*port)]);
    }
    args
}

/// A node started with its output in a log file.
struct Logged {
    process: NodeProcess,
    log: PathBuf,
}

impl Logged {
    fn spawn(name: &str, binary: &str, args: &[String]) -> Logged {
        let log = std::env::temp_dir().join(format!("{}.log", unique(name)));
        let process = NodeProcess::spawn_logged(name, binary, args, &log).unwrap();
        Logged { process, log }
    }

    fn text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Whether it exited (with an error) within `limit`.
    fn gave_way(&mut self, limit: Duration) -> bool {
        match self.process.wait(limit) {
            Some(exit) => {
                assert!(
                    !exit.success(),
                    "{} exited cleanly: {}",
                    self.process.name,
                    self.text()
                );
                true
            }
            None => false,
        }
    }
}

impl Drop for Logged {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.log);
    }
}

/// With a planner up, the executor is stopped and at once a new executor and a second
/// planner are started (the issue's "2 of 4 tries" both planners stayed up): the
/// second planner gives way naming the first's kind, the new executor comes up and
/// follows the first planner. Five rounds.
#[test]
fn a_second_planner_started_while_the_executor_restarts_gives_way() {
    let _serial = convey_tests::serial();
    for round in 0..5 {
        let topology = Topology::new(&unique(&format!("restart-{round}"))).unwrap();
        let planner = topology.start_planner(&[]).unwrap();
        let robot = topology.start_robot(&[]).unwrap();
        let observer =
            Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
        let first = observer.wait_for("both up", Duration::from_secs(20), |o| {
            o.last_status().filter(|s| s.peers.robot)
        });
        robot.signal(libc::SIGTERM);
        let new_robot = Logged::spawn(
            "robot",
            "convey-robot",
            &elsewhere(topology.robot_args(&[]), &[]),
        );
        let mut second = Logged::spawn(
            "planner",
            "convey-planner",
            &elsewhere(topology.planner_args(&[]), &[topology.planner_port]),
        );
        assert!(
            second.gave_way(Duration::from_secs(20)),
            "round {round}: the second planner stayed up: {}",
            second.text()
        );
        let text = second.text();
        assert!(
            text.contains(&format!(
                "robot id {} already has a planner",
                topology.robot_id
            )),
            "round {round}: {text}"
        );
        // The new executor follows the first planner, and nobody is up twice.
        let after = convey_protocol::clock::now_ns();
        let status = observer.wait_for("the new executor's status", Duration::from_secs(20), |o| {
            o.robot_status()
                .filter(|s| s.stamp_ns > after && s.peers.planner)
        });
        assert_eq!(status.peers.duplicated, Vec::<String>::new(), "{status:?}");
        let last = observer.last_status().unwrap();
        assert_eq!(
            last.stream_id, first.stream_id,
            "round {round}: another planner commands"
        );
        drop((new_robot, planner));
    }
}

/// A `--failover` planner commands, a standby comes up and is stopped, and at that
/// moment a second executor is started on the live robot id (the issue's "2 of 3
/// tries" it came up): it gives way, the first executor is untouched. Three rounds.
#[test]
fn a_second_executor_started_while_a_standby_comes_and_goes_gives_way() {
    let _serial = convey_tests::serial();
    for round in 0..3 {
        let topology = Topology::new(&unique(&format!("standby-{round}"))).unwrap();
        let _planner = topology.start_planner(&["--failover"]).unwrap();
        let _robot = topology.start_robot(&[]).unwrap();
        let observer =
            Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
        observer.wait_for("the planner commanding", Duration::from_secs(20), |o| {
            o.last_status()
                .filter(|s| s.peers.robot && s.counters.takeovers == 1)
        });
        let standby = Logged::spawn(
            "standby",
            "convey-planner",
            &elsewhere(
                topology.planner_args(&["--failover"]),
                &[topology.planner_port, topology.robot_port],
            ),
        );
        observer.wait_for("the standby up", Duration::from_secs(20), |o| {
            o.robot_status().filter(|v| v.peers.standby == 1)
        });
        standby.process.signal(libc::SIGTERM);
        let mut second = Logged::spawn(
            "robot",
            "convey-robot",
            &elsewhere(topology.robot_args(&[]), &[topology.robot_port]),
        );
        assert!(
            second.gave_way(Duration::from_secs(20)),
            "round {round}: the second executor stayed up: {}",
            second.text()
        );
        let text = second.text();
        assert!(
            text.contains(&format!(
                "robot id {} already has a robot",
                topology.robot_id
            )),
            "round {round}: {text}"
        );
        let before = lock(&observer.robot_statuses).len();
        let status =
            observer.wait_for("the first executor still up", Duration::from_secs(5), |o| {
                let heard = lock(&o.robot_statuses).len();
                (heard > before + 2).then(|| o.robot_status()).flatten()
            });
        assert_eq!(status.peers.duplicated, Vec::<String>::new(), "{status:?}");
        drop(standby);
    }
}

/// Two planners and two executors of one robot id started at the same moment, each
/// pair connected: exactly one of each kind stays up, and the log of the one that
/// gave way names the kind. Three rounds.
#[test]
fn of_two_nodes_of_a_kind_started_together_one_stays() {
    let _serial = convey_tests::serial();
    for round in 0..3 {
        let topology = Topology::new(&unique(&format!("together-{round}"))).unwrap();
        for (kind, binary, args, port) in [
            (
                "planner",
                "convey-planner",
                topology.planner_args(&[]),
                topology.planner_port,
            ),
            (
                "robot",
                "convey-robot",
                topology.robot_args(&[]),
                topology.robot_port,
            ),
        ] {
            let mut a = Logged::spawn(kind, binary, &args);
            let mut b = Logged::spawn(kind, binary, &elsewhere(args.clone(), &[port]));
            let (gone_a, gone_b) = (
                a.gave_way(Duration::from_secs(10)),
                b.gave_way(Duration::from_secs(1)),
            );
            assert!(
                gone_a != gone_b,
                "round {round}: {} of two {kind}s gave way:\n{}\n{}",
                if gone_a { "both" } else { "neither" },
                a.text(),
                b.text()
            );
            let loser = if gone_a { &a } else { &b };
            let text = loser.text();
            assert!(
                text.contains(&format!(
                    "robot id {} already has a {kind}",
                    topology.robot_id
                )),
                "round {round}: {text}"
            );
        }
    }
}

/// Two `--failover` planners; a live change is made 0, 50, 200 and 1000 ms after the
/// standby is up, and right after its reply the commanding planner is killed: the
/// standby takes over with the change (it lost changes made in its first 2–3 s).
#[test]
fn a_standby_misses_no_live_change_made_after_it_is_up() {
    let _serial = convey_tests::serial();
    for delay_ms in [0u64, 50, 200, 1000] {
        let topology = Topology::new(&unique(&format!("live-{delay_ms}"))).unwrap();
        let mut first = topology.start_planner(&["--failover"]).unwrap();
        let _robot = topology.start_robot(&[]).unwrap();
        let observer =
            Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
        let commander = observer.wait_for(
            "the first planner commanding",
            Duration::from_secs(20),
            |o| {
                o.last_status()
                    .filter(|s| s.peers.robot && s.counters.takeovers == 1)
            },
        );
        let _standby = Logged::spawn(
            "standby",
            "convey-planner",
            &elsewhere(
                topology.planner_args(&["--failover"]),
                &[topology.planner_port, topology.robot_port],
            ),
        );
        observer.wait_for("the standby up", Duration::from_secs(20), |o| {
            o.robot_status().filter(|v| v.peers.standby == 1)
        });
        std::thread::sleep(Duration::from_millis(delay_ms));
        let epsilon = 0.011 + delay_ms as f64 * 1e-5;
        let reply = observer
            .query(
                &observer.keys.planner_config_change(),
                Some(&format!(r#"{{"epsilon": {epsilon}}}"#)),
            )
            .unwrap();
        assert!(reply.contains(&format!("{epsilon}")), "{reply}");
        first.kill();
        observer.wait_for("the standby commanding", Duration::from_secs(20), |o| {
            o.last_status()
                .filter(|s| s.stream_id != commander.stream_id && s.counters.takeovers == 1)
        });
        let config: serde_json::Value = serde_json::from_str(
            &observer
                .query(&observer.keys.planner_config(), None)
                .unwrap(),
        )
        .unwrap();
        assert_eq!(
            config["epsilon"]["start"].as_f64(),
            Some(epsilon),
            "a change {delay_ms} ms after the standby was up was lost: {config}"
        );
    }
}
