//! The executor's RTDE backend against `convey-ursim`, and the simulator
//! against the independent ur-rtde client: the same bytes a real UR controller sees.
//! Timing claims are checked on the simulated controller's own clock (its RTDE
//! `timestamp`), not on the shared machine's wall clock.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_protocol::keys::{Keys, RobotId};
use convey_protocol::status::RobotStatus;
use convey_protocol::wire::{ExecutorCommand, Header, RobotState, StateFlags};
use convey_tests::{
    NodeProcess, Topology, poll_until, spawn_ursim, wait_for_listener, workspace_root,
};
use convey_ur_protocol::client::RtdeClient;
use convey_ur_protocol::protocol::{Reader, Value};
use std::io::{BufRead, BufReader, Write};
use std::net::{IpAddr, SocketAddr, TcpStream};
use std::path::Path;
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// One sample of the simulated controller, as an RTDE client sees it.
#[derive(Clone, Copy, Debug)]
struct Sample {
    timestamp: f64,
    q: [f64; 6],
    qd: [f64; 6],
    heartbeat: i32,
    program_state: i32,
    runtime_state: u32,
}

/// Watches the simulator over RTDE from the test process.
struct ControllerWatch {
    samples: Arc<Mutex<Vec<Sample>>>,
}

impl ControllerWatch {
    fn start(host: IpAddr) -> ControllerWatch {
        let mut client =
            RtdeClient::connect(SocketAddr::new(host, 30004), Duration::from_secs(5)).unwrap();
        client.negotiate_protocol_version().unwrap();
        let frequency = client.controller_version().unwrap().max_frequency();
        let names = [
            "timestamp",
            "actual_q",
            "actual_qd",
            "input_int_register_24",
            "output_int_register_24",
            "runtime_state",
        ];
        let recipe = client.setup_outputs(frequency, &names).unwrap();
        client.start().unwrap();
        let samples = Arc::new(Mutex::new(Vec::new()));
        let store = samples.clone();
        std::thread::spawn(move || {
            while let Ok((id, payload)) = client.receive() {
                if id != recipe.id {
                    continue;
                }
                let mut r = Reader::new(b'U', payload);
                let mut values = recipe
                    .types
                    .iter()
                    .map(|t| Value::decode(*t, &mut r).unwrap());
                let (
                    Some(Value::Double(timestamp)),
                    Some(Value::Vector6d(q)),
                    Some(Value::Vector6d(qd)),
                ) = (values.next(), values.next(), values.next())
                else {
                    panic!("unexpected recipe types")
                };
                let (
                    Some(Value::Int32(heartbeat)),
                    Some(Value::Int32(program_state)),
                    Some(Value::Uint32(runtime_state)),
                ) = (values.next(), values.next(), values.next())
                else {
                    panic!("unexpected recipe types")
                };
                store.lock().unwrap().push(Sample {
                    timestamp,
                    q,
                    qd,
                    heartbeat,
                    program_state,
                    runtime_state,
                });
            }
        });
        ControllerWatch { samples }
    }

    fn last(&self) -> Option<Sample> {
        self.samples.lock().unwrap().last().copied()
    }

    fn wait_for(&self, what: &str, limit: Duration, f: impl Fn(&Sample) -> bool) -> Sample {
        poll_until(limit, || self.last().filter(|s| f(s)))
            .unwrap_or_else(|| panic!("timed out waiting for {what}; last {:?}", self.last()))
    }
}

fn speed(s: &Sample) -> f64 {
    s.qd.iter().map(|v| v.abs()).fold(0.0, f64::max)
}

fn dashboard(host: IpAddr, command: &str) -> String {
    let stream = TcpStream::connect((host, 29999)).unwrap();
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    assert!(
        line.starts_with("Connected: Universal Robots Dashboard Server"),
        "{line}"
    );
    (&stream)
        .write_all(format!("{command}\n").as_bytes())
        .unwrap();
    line.clear();
    reader.read_line(&mut line).unwrap();
    line.trim().to_string()
}

/// Planner + executor (rtde backend) against a fresh simulator, and a zenoh client
/// that plays the planner's command stream.
struct Stack {
    // Fields drop in order: the executor goes before the controller it talks to.
    robot: NodeProcess,
    _planner: NodeProcess,
    ursim: NodeProcess,
    host: IpAddr,
    session: zenoh::Session,
    keys: Keys,
    states: Arc<Mutex<Vec<RobotState>>>,
    robot_status: Arc<Mutex<Option<RobotStatus>>>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    seq: u64,
}

impl Stack {
    fn start(name: &str, arm: &str) -> Stack {
        let (ursim, host) = spawn_ursim(arm).unwrap();
        let topology = Topology::new(&format!("{name}-{}", std::process::id())).unwrap();
        let planner = topology.start_planner(&[]).unwrap();
        let config =
            std::env::temp_dir().join(format!("convey-{name}-{}.toml", std::process::id()));
        std::fs::write(&config, format!("arm = \"{arm}\"\n")).unwrap();
        let robot = NodeProcess::spawn(
            "robot",
            "convey-robot",
            &topology.robot_args(&[
                "--backend",
                "rtde",
                "--controller",
                &host.to_string(),
                "--config",
                &config.display().to_string(),
            ]),
            false,
        )
        .unwrap();
        assert!(wait_for_listener(
            topology.robot_port,
            Duration::from_secs(20)
        ));
        let session = zenoh::open(topology.client_config().unwrap())
            .wait()
            .unwrap();
        let keys = Keys::new(&RobotId::new(topology.robot_id.clone()).unwrap());
        let states = Arc::new(Mutex::new(Vec::new()));
        let robot_status = Arc::new(Mutex::new(None));
        let (a, b) = (states.clone(), robot_status.clone());
        let subs = vec![
            session
                .declare_subscriber(keys.robot_state())
                .callback(move |s| {
                    if let Ok(st) = RobotState::decode(&s.payload().to_bytes()) {
                        a.lock().unwrap().push(st);
                    }
                })
                .wait()
                .unwrap(),
            session
                .declare_subscriber(keys.robot_status())
                .callback(move |s| {
                    if let Ok(v) = RobotStatus::decode(&s.payload().to_bytes()) {
                        *b.lock().unwrap() = Some(v);
                    }
                })
                .wait()
                .unwrap(),
        ];
        Stack {
            ursim,
            _planner: planner,
            robot,
            host,
            session,
            keys,
            states,
            robot_status,
            _subs: subs,
            seq: 0,
        }
    }

    fn command(&mut self, velocity: [f64; 3]) {
        self.seq += 1;
        let c = ExecutorCommand {
            header: Header::now(4242, self.seq),
            linear: velocity,
            operator_seq: self.seq,
            operator_stamp_ns: convey_protocol::clock::now_ns(),
            engaged: true,
            ..Default::default()
        };
        self.session
            .put(self.keys.executor_command(), c.encode().to_vec())
            .wait()
            .unwrap();
    }

    /// Sends commands at 100 Hz for `duration`.
    fn drive(&mut self, velocity: [f64; 3], duration: Duration) {
        let end = Instant::now() + duration;
        while Instant::now() < end {
            self.command(velocity);
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn status(&self) -> Option<RobotStatus> {
        self.robot_status.lock().unwrap().clone()
    }

    fn wait_status(&self, what: &str, f: impl Fn(&RobotStatus) -> bool) -> RobotStatus {
        poll_until(Duration::from_secs(20), || self.status().filter(|s| f(s)))
            .unwrap_or_else(|| panic!("timed out waiting for {what}; last {:?}", self.status()))
    }
}

/// The arm moves through executor → RTDE → simulator; then the executor is
/// SIGKILLed mid-motion and the control program's own read timeout stops the arm.
#[test]
fn killing_the_executor_mid_motion_the_program_timeout_stops_the_arm() {
    let _serial = convey_tests::serial();
    let mut stack = Stack::start("ursim-kill", "ur10");
    let watch = ControllerWatch::start(stack.host);
    stack.wait_status("the controller to accept motion", |s| {
        s.motion_refused.is_none()
    });
    stack.drive([0.0, 0.15, 0.0], Duration::from_millis(800));
    let moving = watch.wait_for("motion", Duration::from_secs(5), |s| speed(s) > 0.05);
    assert_eq!(moving.program_state, 1);
    stack.robot.kill();
    // Commands keep flowing on the network; nobody relays them any more.
    stack.drive([0.0, 0.15, 0.0], Duration::from_millis(400));
    let rest = watch.wait_for("the arm at rest", Duration::from_secs(5), |s| {
        speed(s) == 0.0 && s.runtime_state == 1
    });
    assert_eq!(
        rest.program_state, 2,
        "the program should have stopped on its timeout"
    );
    let samples = watch.samples.lock().unwrap().clone();
    let last_beat = samples.last().unwrap().heartbeat;
    let beat_time = samples
        .iter()
        .find(|s| s.heartbeat == last_beat)
        .unwrap()
        .timestamp;
    let peak = samples
        .iter()
        .filter(|s| s.timestamp >= beat_time)
        .map(speed)
        .fold(0.0, f64::max);
    let stopped = samples
        .iter()
        .find(|s| s.timestamp > beat_time && speed(s) == 0.0)
        .unwrap()
        .timestamp;
    // 100 ms program timeout, then stopj at 15 rad/s², on the controller's clock
    // (plus one 8 ms CB3 step for where in the step the last heartbeat landed).
    let allowed = 0.100 + peak / 15.0 + 2.0 * 0.008;
    eprintln!(
        "arm at rest {:.1} ms after the last heartbeat (peak joint speed {peak:.3} rad/s)",
        (stopped - beat_time) * 1e3
    );
    assert!(
        stopped - beat_time <= allowed,
        "stopped {:.3} s after the last heartbeat",
        stopped - beat_time
    );
    std::thread::sleep(Duration::from_millis(500));
    let later = watch.last().unwrap();
    assert_eq!(later.q, rest.q, "the arm moved after it stopped");
}

/// A protective stop on the controller is reported in the robot state and status,
/// motion is refused while it lasts, and after it is unlocked the executor restarts
/// its program and follows fresh commands again.
#[test]
fn protective_stop_is_reported_and_motion_refused_until_it_clears() {
    let _serial = convey_tests::serial();
    let mut stack = Stack::start("ursim-pstop", "ur10e");
    let watch = ControllerWatch::start(stack.host);
    stack.wait_status("the controller to accept motion", |s| {
        s.motion_refused.is_none()
    });
    assert_eq!(
        dashboard(stack.host, "simulate protective stop"),
        "Protective stop triggered (ursim)"
    );
    stack.wait_status("the protective stop", |s| {
        s.motion_refused.as_deref() == Some("protective stop")
    });
    let start = watch.last().unwrap();
    stack.drive([0.1, 0.0, 0.0], Duration::from_millis(500));
    let state = *stack.states.lock().unwrap().last().unwrap();
    assert!(state.flags.contains(StateFlags::MOTION_REFUSED));
    assert_eq!(
        watch.last().unwrap().q,
        start.q,
        "the arm moved during a protective stop"
    );
    assert_eq!(
        dashboard(stack.host, "safetystatus"),
        "Safetystatus: PROTECTIVE_STOP"
    );
    assert_eq!(
        dashboard(stack.host, "unlock protective stop"),
        "Protective stop releasing"
    );
    stack.wait_status("motion to be accepted again", |s| {
        s.motion_refused.is_none()
    });
    stack.drive([0.1, 0.0, 0.0], Duration::from_millis(600));
    watch.wait_for(
        "motion after the stop cleared",
        Duration::from_secs(5),
        |s| speed(s) > 0.01,
    );
}

/// A controller that stops reading its RTDE socket (`simulate input stall`: the
/// executor's input packages pile up until the socket is full) stalls nothing but the
/// executor's writer: the control loop keeps its rate, says "controller not taking
/// commands", and the program's own timeout stops the arm although commands keep
/// coming; once the controller reads again, motion resumes.
#[test]
fn a_controller_that_stops_reading_stalls_only_the_executors_writer() {
    let _serial = convey_tests::serial();
    let mut stack = Stack::start("ursim-stall", "ur10e");
    let watch = ControllerWatch::start(stack.host);
    stack.wait_status("the controller to accept motion", |s| {
        s.motion_refused.is_none()
    });
    let ticks = |stack: &Stack| stack.status().unwrap().control_ticks;
    // The loop's rate before the stall, measured here, is the baseline.
    let (t0, before) = (Instant::now(), ticks(&stack));
    stack.drive([0.0, 0.1, 0.0], Duration::from_secs(1));
    let rate_before = (ticks(&stack) - before) as f64 / t0.elapsed().as_secs_f64();
    watch.wait_for("motion", Duration::from_secs(5), |s| speed(s) > 0.01);
    assert_eq!(
        dashboard(stack.host, "simulate input stall 12000"),
        "RTDE input stalled for 12000 ms (ursim)"
    );
    let stalled = Instant::now();
    let mut said = None;
    while said.is_none() && stalled.elapsed() < Duration::from_secs(11) {
        stack.drive([0.0, 0.1, 0.0], Duration::from_millis(50));
        said = stack
            .status()
            .filter(|s| s.motion_refused.as_deref() == Some("controller not taking commands"))
            .map(|_| stalled.elapsed());
    }
    let said = said.unwrap_or_else(|| {
        panic!(
            "the stall was never reported; last status {:?}",
            stack.status()
        )
    });
    // The socket is full now, and the loop still runs at its rate.
    let (t1, during) = (Instant::now(), ticks(&stack));
    stack.drive([0.0, 0.1, 0.0], Duration::from_secs(1));
    let rate_during = (ticks(&stack) - during) as f64 / t1.elapsed().as_secs_f64();
    eprintln!(
        "stall reported {:.1} s in; control loop {rate_before:.0} Hz before, {rate_during:.0} Hz with the socket full",
        said.as_secs_f64()
    );
    assert!(
        rate_during >= 0.5 * rate_before,
        "the control loop slowed to {rate_during:.0} Hz from {rate_before:.0} Hz on a stalled socket"
    );
    let state = *stack.states.lock().unwrap().last().unwrap();
    assert!(state.flags.contains(StateFlags::MOTION_REFUSED));
    // The controller read no heartbeat since the stall began: its program stopped the
    // arm on its own timeout while commands kept coming.
    let rest = watch.last().unwrap();
    assert_eq!(
        speed(&rest),
        0.0,
        "the arm moves during the stall: {rest:?}"
    );
    assert_eq!(rest.program_state, 2, "the program should have timed out");
    // Once the controller reads again, the executor sends its program again and the
    // arm follows fresh commands.
    stack.wait_status("motion to be accepted after the stall", |s| {
        s.motion_refused.is_none()
    });
    stack.drive([0.0, 0.1, 0.0], Duration::from_millis(600));
    watch.wait_for("motion after the stall", Duration::from_secs(5), |s| {
        speed(s) > 0.01
    });
}

/// The controller's speed slider, set over RTDE as a teach pendant or the UR driver
/// would set it, reaches `robot/status` (and so the station's panel).
#[test]
fn the_controllers_speed_slider_is_reported() {
    let _serial = convey_tests::serial();
    let stack = Stack::start("ursim-slider", "ur10e");
    stack.wait_status("the full slider", |s| s.speed_slider == Some(1.0));
    let mut client =
        RtdeClient::connect(SocketAddr::new(stack.host, 30004), Duration::from_secs(5)).unwrap();
    client.negotiate_protocol_version().unwrap();
    let recipe = client
        .setup_inputs(&["speed_slider_mask", "speed_slider_fraction"])
        .unwrap();
    let set = |client: &mut RtdeClient, mask: u32, fraction: f64| {
        let mut payload = vec![recipe.id];
        Value::Uint32(mask).encode(&mut payload);
        Value::Double(fraction).encode(&mut payload);
        let mut package = Vec::new();
        convey_ur_protocol::protocol::frame(b'U', &payload, &mut package);
        client.stream().write_all(&package).unwrap();
    };
    set(&mut client, 1, 0.3);
    stack.wait_status("the slider at 30 %", |s| s.speed_slider == Some(0.3));
    // Without the mask, or out of range, the slider stays where it is.
    set(&mut client, 0, 0.8);
    set(&mut client, 1, 1.7);
    std::thread::sleep(Duration::from_millis(600));
    assert_eq!(stack.status().unwrap().speed_slider, Some(0.3));
    set(&mut client, 1, 1.0);
    stack.wait_status("the slider back at 100 %", |s| s.speed_slider == Some(1.0));
}

/// The controller going away is reported as "controller disconnected" and refuses
/// motion; when a controller is back on the same address the executor reconnects,
/// re-sends its program and follows fresh commands again. Garbage on every
/// controller port in between neither crashes the simulator nor disturbs it.
#[test]
fn controller_loss_is_reported_and_the_executor_reconnects() {
    let _serial = convey_tests::serial();
    let mut stack = Stack::start("ursim-reconnect", "ur10");
    stack.wait_status("the controller to accept motion", |s| {
        s.motion_refused.is_none()
    });
    stack.ursim.kill();
    stack.wait_status("the controller loss", |s| {
        s.motion_refused.as_deref() == Some("controller disconnected")
    });
    let state = *stack.states.lock().unwrap().last().unwrap();
    assert!(state.flags.contains(StateFlags::MOTION_REFUSED));
    let restarted = NodeProcess::spawn(
        "ursim",
        "convey-ursim",
        &["--host".into(), stack.host.to_string()],
        false,
    )
    .unwrap();
    assert!(convey_tests::wait_for_address(
        SocketAddr::new(stack.host, 30004),
        Duration::from_secs(20)
    ));
    stack.ursim = restarted;
    for port in [30004, 29999, 30001, 30002, 30003] {
        for garbage in [
            &b"\x00\x01"[..],
            &[0xff; 4096][..],
            b"\x00\x03V",
            b"def x():\nmovej([1,2])\nend\n",
        ] {
            if let Ok(mut s) = TcpStream::connect((stack.host, port)) {
                let _ = s.write_all(garbage);
            }
        }
    }
    // An unknown program replaces ours, as on a controller; the executor re-sends it.
    std::thread::sleep(Duration::from_millis(500));
    stack.wait_status("the reconnection", |s| s.motion_refused.is_none());
    let watch = ControllerWatch::start(stack.host);
    stack.drive([0.0, 0.1, 0.0], Duration::from_millis(600));
    watch.wait_for(
        "motion after the reconnection",
        Duration::from_secs(5),
        |s| speed(s) > 0.01,
    );
    assert_eq!(dashboard(stack.host, "robotmode"), "Robotmode: RUNNING");
}

/// The one-command demo through the simulator: operator → planner → executor (rtde
/// backend) → ursim, every goal of the shipped scene reached.
#[test]
fn demo_reaches_every_goal_through_the_controller_simulator() {
    let _serial = convey_tests::serial();
    let out = std::env::temp_dir().join(format!("convey-demo-ursim-{}", std::process::id()));
    let status = Command::new(convey_tests::binary("convey-demo").unwrap())
        .arg("--out")
        .arg(&out)
        .args([
            "--backend",
            "ursim",
            "--arm",
            "ur10e",
            "--timeout",
            "30",
            "--rerun",
            "off",
        ])
        .status()
        .unwrap();
    assert!(status.success(), "convey-demo --backend ursim failed");
}

/// A controller answers START before its first data package; ur-rtde reads the package
/// after its START request as the reply, and a data package there is a failed start.
/// Many starts and pauses on one connection, the fastest recipe the arm allows.
#[test]
fn the_start_reply_precedes_the_first_data_package() {
    use convey_ur_protocol::protocol::{
        self, PAUSE, REQUEST_PROTOCOL_VERSION, SETUP_OUTPUTS, START,
    };
    let _serial = convey_tests::serial();
    let (_ursim, host) = spawn_ursim("ur10e").unwrap();
    let mut stream = TcpStream::connect((host, 30004)).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut buf = Vec::new();
    let request = |stream: &mut TcpStream, kind: u8, payload: &[u8]| {
        protocol::write_package(stream, kind, payload).unwrap()
    };
    request(&mut stream, REQUEST_PROTOCOL_VERSION, &2u16.to_be_bytes());
    assert_eq!(
        protocol::read_package(&mut stream, &mut buf).unwrap(),
        REQUEST_PROTOCOL_VERSION
    );
    let mut setup = 500f64.to_be_bytes().to_vec();
    setup.extend_from_slice(b"timestamp");
    request(&mut stream, SETUP_OUTPUTS, &setup);
    assert_eq!(
        protocol::read_package(&mut stream, &mut buf).unwrap(),
        SETUP_OUTPUTS
    );
    assert_eq!(buf[0], 1, "the recipe was refused");
    for round in 0..2000 {
        request(&mut stream, START, &[]);
        let first = protocol::read_package(&mut stream, &mut buf).unwrap();
        assert_eq!(
            first as char, START as char,
            "round {round}: the package after START is not its reply"
        );
        assert_eq!(buf, [1]);
        request(&mut stream, PAUSE, &[]);
        while protocol::read_package(&mut stream, &mut buf).unwrap() != PAUSE {}
    }
}

#[test]
fn the_ur_rtde_client_reads_and_moves_the_simulated_arm() {
    let _serial = convey_tests::serial();
    let Some(venv) = convey_tests::venv_or_skip("ur-rtde", &["ur-rtde==1.6.5"]) else {
        return;
    };
    let python = venv.join("bin/python");
    let script = workspace_root().join("tests/python/ur_rtde_check.py");
    for arm in ["ur10", "ur10e"] {
        let (_ursim, host) = spawn_ursim(arm).unwrap();
        let output = run_python(&python, &script, host);
        assert!(
            output.status.success(),
            "{arm}: ur-rtde check failed:\n{}\n{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
        eprintln!("{arm}: {}", String::from_utf8_lossy(&output.stdout).trim());
    }
}

fn run_python(python: &Path, script: &Path, host: IpAddr) -> std::process::Output {
    Command::new(python)
        .arg(script)
        .arg(host.to_string())
        .output()
        .unwrap()
}
