//! The path a person takes, through the real processes: an arm not started at home,
//! a station script pushing past goals, rotating alone after a reset, the gripper at
//! the goal, the deadman released. Each test stands for one thing a person next to
//! the arm saw go wrong (issue 29), and checks what they would: the tool turns only
//! when asked, the arm says why it does not follow, it holds at a goal while pushed
//! into it, it adds no motion of its own at a tie, it grasps before it lifts, and the
//! status tells what was sent.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_tests::unique;

use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::{self, RobotState};
use convey_tests::observer::{Observer, lock};
use convey_tests::{NodeProcess, Topology, spawn_ursim_at};
use std::path::PathBuf;
use std::time::Duration;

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
                o.robot_status()
                    .filter(|s| s.motion_refused.is_none() && s.control_ticks > 0)
            });
        cell
    }

    /// Runs the station on `script` (its lines) to its end.
    fn drive(&self, script: &str) {
        let path = temp(&format!(
            "{}-{}.txt",
            self.topology.robot_id,
            convey_protocol::clock::now_ns()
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

    fn statuses(&self) -> Vec<PlannerStatus> {
        lock(&self.observer.statuses).clone()
    }

    /// A live change on the planner; panics if it is refused.
    fn change(&self, json: &str) {
        self.observer
            .query(&self.observer.keys.planner_config_change(), Some(json))
            .unwrap_or_else(|e| panic!("{json}: {e}"));
    }

    /// A new interaction (the belief back to a tie).
    fn reset(&self) {
        self.observer
            .query(&self.observer.keys.planner_reset(), None)
            .unwrap();
    }

    fn position(&self) -> [f64; 3] {
        self.observer.last_state().expect("robot states").position
    }

    /// Stops the planner (SIGTERM), so that its bag is closed.
    fn stop_planner(&mut self) {
        let exit = self._planner.terminate(Duration::from_secs(10));
        assert!(exit.is_some_and(|e| e.success()), "the planner: {exit:?}");
    }
}

/// A station script line at `t` moving the flange at `v` (m/s, base frame) with the
/// default mapping (full deflection 0.25 m/s: x from axis 1, y from axis 0 inverted, z
/// from axis 2), the deadman as given, and the gripper column if any.
fn line(t: f64, v: [f64; 3], deadman: bool, gripper: Option<bool>) -> String {
    let axis = |c: f64| (c / 0.25).clamp(-1.0, 1.0);
    let mut l = format!(
        "{t:.3} {:.4} {:.4} {:.4} 0 0 0 {}",
        -axis(v[1]),
        axis(v[0]),
        axis(v[2]),
        u8::from(deadman)
    );
    if let Some(g) = gripper {
        l.push_str(if g { " 1" } else { " 0" });
    }
    l + "\n"
}

/// `speed` m/s from `from` toward `to` (unit direction times speed).
fn toward(from: [f64; 3], to: [f64; 3], speed: f64) -> [f64; 3] {
    let d: Vec<f64> = (0..3).map(|i| to[i] - from[i]).collect();
    let n = d.iter().map(|x| x * x).sum::<f64>().sqrt();
    [d[0] / n * speed, d[1] / n * speed, d[2] / n * speed]
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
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
    let _serial = convey_tests::serial();
    let cell = Cell::start("rtde-anywhere", &[], "arm = \"ur10\"\n", Some(NOT_HOME));
    // The planner passes the operator through (teleop): what holds the arm back is the
    // executor's to say.
    cell.change(r#"{"condition": "teleop"}"#);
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
                (s.stamp_ns as f64 - stopped as f64) * 1e-9,
                s.not_following.clone(),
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

/// The far layout's soup can and notepad, and the flange's home.
const CAN: [f64; 3] = [0.75, 0.20, 0.10];
const NOTEPAD: [f64; 3] = [0.75, -0.20, 0.10];
/// The grasp layout's soup can and drawer handle.
const GRASP_CAN: [f64; 3] = [0.75, 0.35, 0.10];
const DRAWER: [f64; 3] = [0.80, -0.35, 0.15];
const HOME: [f64; 3] = [0.5, 0.0, 0.4];

/// For every convention the planner offers, switched live, an operator pushes from
/// home toward the can for 5 s — about 2 s on past arriving — as stick users do: the
/// arm comes to rest at the can and, from 0.5 s after arrival, its flange stays
/// within a 5 mm range, its speed toward the can never reverses and θ* stays the can.
/// (Under cosine θ* flipped every 0.3 s and the flange swung 4–5 cm; under Boltzmann
/// on ursim it wandered 4.5 cm.) The amplitude convention's operator wiggles at the
/// can's amplitude on the way.
#[test]
fn pushing_on_past_the_goal_the_arm_holds_there_under_every_convention() {
    let _serial = convey_tests::serial();
    let cell = Cell::start("past-the-goal", &[], "", None);
    let conventions = [
        r#"{"convention": {"kind": "boltzmann", "beta": 100}}"#,
        r#"{"convention": {"kind": "cosine", "beta": 8}}"#,
        r#"{"convention": {"kind": "directional", "beta": 4, "directions": [[0, 1, 0], [0, -1, 0]]}}"#,
        r#"{"convention": {"kind": "amplitude", "beta": 125, "axis": [0, 1, 0], "amplitudes": [0.10, 0.03], "window": 8, "period_s": 0.5}}"#,
    ];
    for convention in conventions {
        let wiggles = convention.contains("amplitude");
        cell.change(convention);
        cell.observer
            .query(&cell.observer.keys.robot_home(), None)
            .unwrap();
        cell.reset();
        let mut script = line(0.0, [0.0; 3], false, None);
        let v = toward(HOME, CAN, 0.2);
        // The wiggler goes at half speed: it pushes on longer.
        let (step, until): (f64, f64) = if wiggles { (0.02, 7.0) } else { (1.0, 5.0) };
        for k in 0..(until / step).round() as usize {
            let t = 0.2 + k as f64 * step;
            let mut push = if wiggles { v.map(|c| c * 0.5) } else { v };
            if wiggles {
                push[1] += 0.10 * (std::f64::consts::TAU * t / 0.5).sin();
            }
            script += &line(t, push, true, None);
        }
        script += &line(until + 0.2, [0.0; 3], false, None);
        script += &line(until + 0.5, [0.0; 3], false, None);
        let (states_before, statuses_before) = (cell.states().len(), cell.statuses().len());
        cell.drive(&script);
        let statuses: Vec<PlannerStatus> = cell.statuses().split_off(statuses_before);
        let states: Vec<RobotState> = cell.states().split_off(states_before);
        let arrival = statuses.iter().find(|s| s.arrived).unwrap_or_else(|| {
            panic!(
                "{convention}: never arrived; ended at {:?}",
                cell.position()
            )
        });
        let pushed_until = statuses
            .iter()
            .rev()
            .find(|s| s.human_action != [0.0; 3])
            .map(|s| s.stamp_ns)
            .unwrap();
        let pushed_past = (pushed_until as f64 - arrival.stamp_ns as f64) * 1e-9;
        assert!(
            pushed_past > 1.5,
            "{convention}: pushed only {pushed_past:.2} s past arriving"
        );
        for s in statuses
            .iter()
            .filter(|s| (arrival.stamp_ns..pushed_until).contains(&s.stamp_ns))
        {
            assert_eq!(s.theta_star, "soup_can", "{convention}: θ* left the can");
        }
        let held: Vec<&RobotState> = states
            .iter()
            .filter(|s| (arrival.stamp_ns + 500_000_000..pushed_until).contains(&s.header.stamp_ns))
            .collect();
        let mut range: f64 = 0.0;
        for a in &held {
            for b in &held {
                range = range.max(distance(a.position, b.position));
            }
        }
        // From 0.5 s after arrival, as the range: arriving while wiggling sideways the
        // flange may pass a few millimetres by the point before the hold settles it
        // (once under CI load: 55 mm/s "away" in the arrival's first ticks).
        let worst_reversal = held
            .iter()
            .filter(|s| distance(s.position, CAN) > 0.003)
            .map(|s| {
                let u = toward(s.position, CAN, 1.0);
                (0..3).map(|i| s.linear_velocity[i] * u[i]).sum::<f64>()
            })
            .fold(0.0, f64::min);
        let off = held
            .iter()
            .map(|s| distance(s.position, CAN))
            .fold(0.0, f64::max);
        eprintln!(
            "{convention}: held {:.2} s past arrival, flange range {:.1} mm, up to {:.1} mm from the can, worst speed away from it {:.1} mm/s",
            pushed_past - 0.5,
            range * 1e3,
            off * 1e3,
            -worst_reversal * 1e3
        );
        assert!(
            range < 0.005,
            "{convention}: the flange wandered {range} m at the goal"
        );
        assert!(
            worst_reversal > -0.005,
            "{convention}: reversed at {worst_reversal} m/s"
        );
    }
}

/// After a reset (a tie), an operator who only turns the tool for 3 s gets no
/// translation: the flange stays within 5 mm (it moved 10 cm toward the first task at
/// 3.4 cm/s), and the status shows no blended motion.
#[test]
fn after_a_reset_turning_alone_translates_nothing() {
    let _serial = convey_tests::serial();
    let cell = Cell::start("turn-alone", &[], "", None);
    cell.reset();
    let start = cell.position();
    let statuses_before = cell.statuses().len();
    cell.drive("0.0 0 0 0 0 0 0 1\n0.3 0 0 0 1 0 0 1\n3.3 0 0 0 0 0 0 0\n3.6 0 0 0 0 0 0 0\n");
    let end = cell.position();
    let moved = distance(start, end);
    let statuses = cell.statuses().split_off(statuses_before);
    let blended = statuses
        .iter()
        .map(|s| s.blended.iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    let turned = statuses.iter().filter(|s| s.certainty == 0.0).count();
    eprintln!(
        "turning alone: the flange moved {:.1} mm, blended up to {blended} m/s",
        moved * 1e3
    );
    assert!(
        moved < 0.005,
        "the flange moved {moved} m with no translation asked"
    );
    assert!(blended < 1e-9, "the planner blended {blended} m/s");
    assert!(turned > 10, "the belief did not stay a tie");
}

/// The grasp layout with a gripper: driven to the can and left there with the deadman
/// held and the stick centred, the arm holds at the grasp point while the gripper is
/// open (it lifted from z 0.096 to 0.20); the gripper closes with the deadman held;
/// the robot lifts the can while the operator pushes toward the drawer, and the belief
/// does not move (it went to the drawer and pulled the arm away); the gripper opens:
/// a new interaction.
#[test]
fn a_grasp_holds_at_the_handle_until_the_gripper_closes_and_the_carry_is_no_evidence() {
    let _serial = convey_tests::serial();
    let cell = Cell::start(
        "grasp",
        &["--layout", "grasp"],
        "[gripper]\ndriver = \"tool_digital_output\"\n",
        None,
    );
    let v = toward(HOME, GRASP_CAN, 0.2);
    let mut script = line(0.0, [0.0; 3], true, Some(false));
    script += &line(0.2, v, true, Some(false));
    script += &line(3.2, [0.0; 3], true, Some(false)); // centred, deadman held
    script += &line(5.5, [0.0; 3], true, Some(true)); // close, deadman held
    script += &line(7.0, toward(GRASP_CAN, DRAWER, 0.15), true, Some(true)); // carry
    script += &line(9.0, [0.0; 3], false, Some(true));
    script += &line(9.5, [0.0; 3], false, Some(false)); // open
    script += &line(11.0, [0.0; 3], false, Some(false));
    let statuses_before = cell.statuses().len();
    let states_before = cell.states().len();
    cell.drive(&script);
    let statuses = cell.statuses().split_off(statuses_before);
    let states = cell.states().split_off(states_before);
    let t0 = states[0].header.stamp_ns;
    let at = |ns: u64| (ns as f64 - t0 as f64) * 1e-9;
    // Held at the can, the gripper open: no lift.
    let arrived = statuses
        .iter()
        .find(|s| s.arrived)
        .expect("arrived at the can");
    let arrival_z = states
        .iter()
        .find(|s| s.header.stamp_ns >= arrived.stamp_ns)
        .unwrap()
        .position[2];
    let open_and_held = states.iter().filter(|s| {
        s.header.stamp_ns >= arrived.stamp_ns && s.gripper != wire::GripperState::Closed
    });
    let closing_at = states
        .iter()
        .find(|s| s.gripper != wire::GripperState::Open && at(s.header.stamp_ns) > 1.0)
        .map(|s| s.header.stamp_ns)
        .expect("the gripper closed");
    let highest = open_and_held
        .filter(|s| s.header.stamp_ns < closing_at)
        .map(|s| s.position[2])
        .fold(f64::MIN, f64::max);
    eprintln!(
        "held at the can from z {arrival_z:.3}: up to z {highest:.3} before the gripper closed"
    );
    assert!(
        highest <= arrival_z + 0.005,
        "lifted to {highest} before the grasp"
    );
    // Carried: θ* the can, the belief fixed, lifted.
    let carrying: Vec<&PlannerStatus> = statuses.iter().filter(|s| s.carrying.is_some()).collect();
    assert!(
        carrying.len() > 20,
        "no carry ({} statuses)",
        carrying.len()
    );
    let first = carrying[0].belief["soup_can"];
    for s in &carrying {
        assert_eq!(s.theta_star, "soup_can");
        assert_eq!(
            s.belief["soup_can"], first,
            "the carry was taken as evidence"
        );
    }
    let lifted = states
        .iter()
        .filter(|s| s.gripper == wire::GripperState::Closed)
        .map(|s| s.position[2])
        .fold(f64::MIN, f64::max);
    eprintln!("carried: lifted to z {lifted:.3}");
    assert!(lifted > arrival_z + 0.05, "not lifted: {lifted}");
    // Opened: a new interaction.
    let last = statuses.last().unwrap();
    assert!(last.carrying.is_none() && last.certainty < 0.01, "{last:?}");
}

/// With the deadman released, `planner/status.blended` is what was sent: zero, as the
/// executor commands on the wire are (it showed [0.091, −0.149, 0]); `proposed` says
/// what would be sent.
#[test]
fn the_status_shows_what_was_sent() {
    let _serial = convey_tests::serial();
    let cell = Cell::start("sent", &[], "", None);
    let v = toward(HOME, CAN, 0.2);
    let script = line(0.0, v, true, None)
        + &line(1.5, [0.0; 3], false, None)
        + &line(3.0, [0.0; 3], false, None);
    let statuses_before = cell.statuses().len();
    let commands_before = lock(&cell.observer.commands).len();
    cell.drive(&script);
    let released: Vec<PlannerStatus> = cell
        .statuses()
        .split_off(statuses_before)
        .into_iter()
        .filter(|s| s.human_action == [0.0; 3] && s.counters.ticks > 0)
        .collect();
    assert!(released.len() > 10);
    for s in &released[3..] {
        assert_eq!(
            s.blended, [0.0; 3],
            "blended with the deadman released: {s:?}"
        );
    }
    let proposed = released
        .iter()
        .map(|s| s.proposed.iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    eprintln!("deadman released: blended 0, proposed up to {proposed:.3} m/s");
    assert!(proposed > 0.01, "nothing proposed: the test shows nothing");
    let commands = lock(&cell.observer.commands).split_off(commands_before);
    let unengaged = commands.iter().filter(|c| !c.engaged).count();
    assert!(unengaged > 50);
    assert!(
        commands
            .iter()
            .filter(|c| !c.engaged)
            .all(|c| c.linear == [0.0; 3])
    );
}

/// A change of mind at a goal, on the stack: driven to the can (pushing on 1 s past
/// it), the stick let go, then pushed straight at the notepad, and again 20° to the
/// side. θ* leaves the can within 1.5 s of the push and the arm is at the notepad
/// within 8 s. (The arm stayed held at the can for the whole 15 s push: at rest 1.9 mm
/// past it, a push straight at the notepad read as the can's best input.)
#[test]
fn at_a_goal_pushing_for_another_one_leaves_for_it() {
    let _serial = convey_tests::serial();
    let cell = Cell::start("change-of-mind", &[], "", None);
    let notepad = NOTEPAD;
    for offset_deg in [0.0f64, 20.0] {
        cell.observer
            .query(&cell.observer.keys.robot_home(), None)
            .unwrap();
        cell.reset();
        let mut script = line(0.0, [0.0; 3], false, None);
        script += &line(0.2, toward(HOME, CAN, 0.2), true, None);
        script += &line(4.5, [0.0; 3], false, None);
        let v = toward(CAN, notepad, 0.2);
        let (cos, sin) = (offset_deg.to_radians().cos(), offset_deg.to_radians().sin());
        let v = [cos * v[0] - sin * v[1], sin * v[0] + cos * v[1], v[2]];
        // Straight (or 20° off) from the can, as a person re-aims while the arm moves.
        for k in 0..80 {
            script += &line(5.0 + 0.1 * k as f64, v, true, None);
        }
        script += &line(13.0, [0.0; 3], false, None);
        script += &line(13.3, [0.0; 3], false, None);
        let (states_before, statuses_before) = (cell.states().len(), cell.statuses().len());
        cell.drive(&script);
        let statuses = cell.statuses().split_off(statuses_before);
        let states = cell.states().split_off(states_before);
        let case = format!("{offset_deg:+}°");
        let held = statuses
            .iter()
            .find(|s| s.arrived && s.theta_star == "soup_can")
            .unwrap_or_else(|| panic!("{case}: never held at the can"));
        let pushed = statuses
            .iter()
            .filter(|s| s.stamp_ns > held.stamp_ns)
            .find(|s| s.human_action[1] < -0.05)
            .unwrap_or_else(|| panic!("{case}: no push for the notepad seen"));
        let left = statuses
            .iter()
            .find(|s| s.stamp_ns > pushed.stamp_ns && s.theta_star == "notepad")
            .map(|s| (s.stamp_ns - pushed.stamp_ns) as f64 * 1e-9)
            .unwrap_or_else(|| {
                panic!(
                    "{case}: θ* never left the can; the arm at {:?}",
                    cell.position()
                )
            });
        let there = states
            .iter()
            .find(|s| s.header.stamp_ns > pushed.stamp_ns && distance(s.position, notepad) <= 0.02)
            .map(|s| (s.header.stamp_ns - pushed.stamp_ns) as f64 * 1e-9)
            .unwrap_or_else(|| {
                panic!(
                    "{case}: never at the notepad; the arm at {:?}",
                    cell.position()
                )
            });
        eprintln!("{case}: θ* the notepad {left:.2} s after the push, at it after {there:.2} s");
        assert!(left < 1.5, "{case}: θ* left the can only after {left:.2} s");
        assert!(
            there < 8.0,
            "{case}: at the notepad only after {there:.2} s"
        );
    }
}

/// `Σ x_j·basis_j(t)` fitted to `(t, y)` by least squares (normal equations, Gaussian
/// elimination): the coefficients.
#[allow(clippy::needless_range_loop)] // Gaussian elimination reads by index
fn least_squares<const N: usize>(
    samples: &[(f64, f64)],
    basis: impl Fn(f64) -> [f64; N],
) -> [f64; N] {
    let mut m = [[0.0; N]; N];
    let mut r = [0.0; N];
    for &(t, y) in samples {
        let b = basis(t);
        for i in 0..N {
            r[i] += b[i] * y;
            for j in 0..N {
                m[i][j] += b[i] * b[j];
            }
        }
    }
    for col in 0..N {
        for row in col + 1..N {
            let f = m[row][col] / m[col][col];
            for k in col..N {
                m[row][k] -= f * m[col][k];
            }
            r[row] -= f * r[col];
        }
    }
    let mut x = [0.0; N];
    for row in (0..N).rev() {
        let known: f64 = (row + 1..N).map(|k| m[row][k] * x[k]).sum();
        x[row] = (r[row] - known) / m[row][row];
    }
    x
}

/// Under the amplitude convention the robot shows each task its own wiggle, as the
/// planner's bag records it: the operator wiggles forward at the task's amplitude
/// until θ* is that task, then lets go of the stick with the deadman held; while it
/// carries them, the robot's revealing action (`planner_status.robot_action`, in
/// `/convey/planner_status`) is a sinusoid of the convention's period whose fitted
/// amplitude is the task's, ± 20 %. (Before, it pushed to one side at a constant
/// speed once the operator stopped wiggling, and a straight push read as the
/// notepad's.)
#[test]
fn the_planners_bag_shows_each_task_demonstrated_at_its_own_amplitude() {
    use convey_ros2::Message;
    let _serial = convey_tests::serial();
    let bag = temp(&format!("{}-revealing.mcap", unique("bag")));
    let bag_arg = bag.display().to_string();
    // Both tasks straight ahead (the wiggle across the approach, as the study's part
    // 3 has them): where an approach runs along the wiggle's axis, ε and the speed
    // bound narrow one side of the wiggle.
    let scene = temp(&format!("{}-ahead.toml", unique("scene")));
    std::fs::write(
        &scene,
        "name = \"ahead\"\nstart = [0.50, 0.0, 0.40]\n[[layouts]]\nname = \"ahead\"\ntasks = [\n  \
         { name = \"soup_can\", goal = [1.05, 0.04, 0.40] },\n  \
         { name = \"drawer\", goal = [1.05, -0.04, 0.40] },\n]\n",
    )
    .unwrap();
    let scene_arg = scene.display().to_string();
    let mut cell = Cell::start(
        "revealing",
        &[
            "--record", &bag_arg, "--scene", &scene_arg, "--layout", "ahead",
        ],
        "",
        None,
    );
    let _ = std::fs::remove_file(&scene);
    cell.change(
        r#"{"convention": {"kind": "amplitude", "beta": 125, "axis": [0, 1, 0], "amplitudes": [0.10, 0.03], "window": 8, "period_s": 0.5}}"#,
    );
    let tasks = [("soup_can", 0.10), ("drawer", 0.03)];
    let mut runs = Vec::new();
    for (task, amplitude) in tasks {
        cell.observer
            .query(&cell.observer.keys.robot_home(), None)
            .unwrap();
        cell.reset();
        // Forward only (no left-right of its own), the wiggle across it.
        let mut script = line(0.0, [0.0; 3], false, None);
        // (The station's deadband eats much of the drawer's small wiggle, so it is read
        // slowly: 1.5 s of it.)
        for k in 0..75 {
            let t = 0.2 + 0.02 * f64::from(k);
            let side = amplitude * (std::f64::consts::TAU * t / 0.5).sin();
            script += &line(t, [0.08, side, 0.0], true, None);
        }
        script += &line(1.7, [0.0; 3], true, None);
        script += &line(2.9, [0.0; 3], true, None);
        script += &line(3.1, [0.0; 3], false, None);
        let from = convey_protocol::clock::now_ns();
        cell.drive(&script);
        runs.push((task, amplitude, from, convey_protocol::clock::now_ns()));
    }
    cell.stop_planner();
    let contents = convey_bag::read(&bag).unwrap();
    let _ = std::fs::remove_file(&bag);
    let statuses: Vec<PlannerStatus> = contents
        .messages
        .iter()
        .filter(|m| m.topic == "/convey/planner_status")
        .map(|m| {
            let text = convey_ros2::msg::StringMessage::decode(&m.data).unwrap();
            PlannerStatus::decode(text.data.as_bytes()).unwrap()
        })
        .collect();
    for (task, amplitude, from, until) in runs {
        // Carried toward θ* = the task with no input, ε not yet decaying.
        let shown: Vec<(f64, f64)> = statuses
            .iter()
            .filter(|s| (from..until).contains(&s.stamp_ns))
            // (θ* by certainty, not by the tie before the first push.)
            .filter(|s| s.theta_star == task && s.certainty >= 0.5 && s.human_action == [0.0; 3])
            .filter(|s| s.epsilon >= 0.04 - 1e-9 && !s.arrived)
            .map(|s| ((s.stamp_ns - from) as f64 * 1e-9, s.robot_action[1]))
            .collect();
        assert!(
            shown.len() >= 12,
            "{task}: {} carried statuses at full ε",
            shown.len()
        );
        // The assistive part drifts slowly as the arm moves: a line is taken out, and
        // the wiggle's amplitude is √2 times what is left's RMS. (Not a sinusoid fitted
        // against the statuses' stamps: a status goes out up to a few tens of ms after
        // the tick it shows, which on a loaded machine smears a fitted phase and shrinks
        // a fitted amplitude; the values themselves are the ticks'.)
        let [c, slope] = least_squares(&shown, |t| [1.0, t]);
        let mean_square = shown
            .iter()
            .map(|&(t, y)| (y - c - slope * t).powi(2))
            .sum::<f64>()
            / shown.len() as f64;
        let fitted = (2.0 * mean_square).sqrt();
        eprintln!(
            "{task}: the robot's wiggle {fitted:.4} m/s over {} statuses (the task's {amplitude})",
            shown.len()
        );
        assert!(
            (0.8 * amplitude..=1.2 * amplitude).contains(&fitted),
            "{task}: the robot's wiggle is {fitted:.4} m/s, the task's {amplitude}"
        );
    }
}
