//! The path a person takes, through the real processes: an arm not started at home,
//! a station script pushing past goals, rotating alone after a reset, the gripper at
//! the goal, the deadman released. Each test stands for one thing a person next to
//! the arm saw go wrong (issue 29), and checks what they would: the tool turns only
//! when asked, the arm says why it does not follow, it holds at a goal while pushed
//! into it, it adds no motion of its own at a tie, it grasps before it lifts, and the
//! status tells what was sent.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_protocol::wire::{self, RobotState};
use convey_tests::observer::{Observer, lock};
use convey_tests::{NodeProcess, Topology, spawn_ursim_at};
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Duration;

/// One at a time: each test runs three processes with 500 Hz loops.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

fn unique(name: &str) -> String {
    format!(
        "{name}-{}-{}",
        std::process::id(),
        wire::now_ns() % 1_000_000
    )
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("convey-{name}"))
}

/// The angle between two orientations `[x, y, z, w]` (rad).
fn angle_between(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    2.0 * dot.abs().min(1.0).acos()
}

fn speed(s: &RobotState) -> f64 {
    s.linear_velocity.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// A planner, an executor and an observer on one robot id; the executor on the sim
/// backend or, with a host, over RTDE to `convey-ursim` there.
struct Cell {
    topology: Topology,
    observer: Observer,
    // Fields drop in order: the executor goes before the controller it talks to.
    _robot: NodeProcess,
    _planner: NodeProcess,
    _ursim: Option<NodeProcess>,
}

impl Cell {
    fn start(
        name: &str,
        planner: &[&str],
        robot_config: &str,
        ursim_joints: Option<[f64; 6]>,
    ) -> Cell {
        let topology = Topology::new(&unique(name)).unwrap();
        let ursim = ursim_joints.map(|q| spawn_ursim_at("ur10", Some(q)).unwrap());
        let planner = topology.start_planner(planner).unwrap();
        let config = temp(&format!("{}.toml", topology.robot_id));
        std::fs::write(&config, robot_config).unwrap();
        let config = config.display().to_string();
        let mut robot_args = vec!["--config", &config];
        let host = ursim.as_ref().map(|(_, host)| host.to_string());
        if let Some(host) = &host {
            robot_args.extend(["--controller", host.as_str()]);
        }
        let robot = topology.start_robot(&robot_args).unwrap();
        let observer =
            Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
        let cell = Cell {
            topology,
            observer,
            _robot: robot,
            _planner: planner,
            _ursim: ursim.map(|(p, _)| p),
        };
        cell.observer
            .wait_for("the arm to accept motion", Duration::from_secs(30), |o| {
                o.robot_status().filter(|s| {
                    s["motion_refused"].is_null() && s["control_ticks"].as_u64() > Some(0)
                })
            });
        cell
    }

    /// Runs the station on `script` (its lines) to its end.
    fn drive(&self, script: &str) {
        let path = temp(&format!(
            "{}-{}.txt",
            self.topology.robot_id,
            wire::now_ns()
        ));
        std::fs::write(&path, script).unwrap();
        let input = format!("script:{}", path.display());
        let mut station = NodeProcess::spawn(
            "operator",
            "convey-operator",
            &self.topology.operator_args("run", &["--input", &input]),
            false,
        )
        .unwrap();
        let exit = station
            .wait(Duration::from_secs(120))
            .expect("the station ends with its script");
        assert!(exit.success(), "the station failed: {exit:?}");
        let _ = std::fs::remove_file(&path);
    }

    fn states(&self) -> Vec<RobotState> {
        lock(&self.observer.states).clone()
    }
}

/// Joints away from home (rad): the pan, shoulder and elbow moved, the wrists
/// turned, the flange still well above the table and inside the box.
const NOT_HOME: [f64; 6] = [2.55, -1.25, 1.65, 1.45, 1.35, 0.85];

/// Over RTDE, started away from home, a push forward and left turns the tool by less
/// than 0.01 rad (it turned by 1 rad: the executor held the home orientation), and a
/// push down into the table, held on once the arm has stopped, is reported in
/// `robot/status.not_following` within 0.5 s (it froze with nothing said).
#[test]
fn over_rtde_from_anywhere_a_push_turns_no_wrist_and_a_blocked_push_says_why() {
    let _serial = serial();
    let cell = Cell::start("rtde-anywhere", &[], "arm = \"ur10\"\n", Some(NOT_HOME));
    let start = cell.observer.last_state().expect("robot states");
    let first_push = 0.5..2.0;
    let down = 2.5..6.5;
    cell.drive(
        "0.0 0 0 0 0 0 0 1\n\
         0.5 -0.6 0.6 0 0 0 0 1\n\
         2.0 0 0 0 0 0 0 0\n\
         2.5 0 0 -1 0 0 0 1\n\
         6.5 0 0 0 0 0 0 0\n\
         7.0 0 0 0 0 0 0 0\n",
    );
    let states = cell.states();
    let t0 = states
        .iter()
        .find(|s| s.last_command_seq > 0)
        .expect("the station's commands reached the arm")
        .header
        .stamp_ns;
    let at = |s: &RobotState| (s.header.stamp_ns as f64 - t0 as f64) * 1e-9;
    let pushed: Vec<&RobotState> = states
        .iter()
        .filter(|s| first_push.contains(&at(s)))
        .collect();
    let moved = pushed.iter().map(|s| speed(s)).fold(0.0, f64::max);
    assert!(moved > 0.1, "the push moved the flange at only {moved} m/s");
    let turned = pushed
        .iter()
        .map(|s| angle_between(&s.orientation, &start.orientation))
        .fold(0.0, f64::max);
    eprintln!("first push: flange up to {moved:.3} m/s, the tool turned {turned:.4} rad");
    assert!(
        turned < 0.01,
        "the tool turned {turned} rad with no turn asked"
    );
    // Pushed down until the arm stops: from then on, every robot status says why.
    let stopped = states
        .iter()
        .filter(|s| at(s) > down.start + 0.5 && at(s) < down.end)
        .find(|s| speed(s) < 0.001)
        .map(|s| s.header.stamp_ns)
        .expect("the push down ends at the table");
    let statuses = lock(&cell.observer.robot_statuses).clone();
    let said: Vec<(f64, Option<String>)> = statuses
        .iter()
        .map(|(_, s)| {
            (
                (s["stamp_ns"].as_u64().unwrap() as f64 - stopped as f64) * 1e-9,
                s["not_following"].as_str().map(String::from),
            )
        })
        .filter(|(t, _)| *t >= 0.0 && *t < (down.end - down.start) - 1.5)
        .collect();
    eprintln!("after the arm stopped: {said:?}");
    assert!(
        said.iter().any(|(t, why)| *t <= 0.5 && why.is_some()),
        "no reason within 0.5 s of stopping: {said:?}"
    );
    assert!(
        said.iter()
            .filter(|(t, _)| *t > 0.5)
            .all(|(_, why)| why.is_some()),
        "the reason went away while the push went on: {said:?}"
    );
    let why = said.iter().find_map(|(_, why)| why.clone()).unwrap();
    assert!(
        why.contains("collision guard") || why.contains("joint limit"),
        "{why}"
    );
}
