//! The three programs on three hosts — Linux network namespaces — talking through a
//! router on a fourth, as across sites: cut links, lossy and late links, and nodes
//! killed and restarted. Needs root (CI runs as root); elsewhere each test says why
//! it did not run and passes, except under `CI=true`, where it fails.
//!
//! The router is `convey-router`, the same zenoh crate and options as the nodes (see
//! its module doc for why not `zenohd`). The operator and the planner are zenoh
//! clients of the router, as `deploy/zenoh/client.json5` sets up. The executor is a
//! peer connected to the router that also listens on its own host's loopback, where a
//! local monitor (`convey-probe`) watches the arm while the host's uplink is down.
//! Deadlines are checked on the executor's own state stamps, never on the test's
//! sleeps.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_protocol::wire::{RobotState, StateFlags};
use convey_tests::netns::{self, Lab};
use convey_tests::observer::{Observer, lock};
use convey_tests::{NodeProcess, poll_until, workspace_root};
use std::io::BufRead;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The executor's watchdog and staleness limit (its default config).
const TIMEOUT_S: f64 = 0.100;
/// One executor control tick (500 Hz). The executor here publishes its state every
/// tick (`state_rate_hz = 500`), so every command it executes shows in its states.
const TICK_S: f64 = 0.002;
const STATE_PERIOD_S: f64 = TICK_S;
/// Bounds below add a slack for the scheduler: the executor's loop runs on a shared,
/// non-real-time kernel, and a state can be stamped a few ms after the tick it reports.
/// It is at least this, and more when the run shows the loop stalling longer
/// ([`scheduling_slack`]). A replayed command would be hundreds of ms old, far beyond.
const MIN_SCHEDULING_SLACK_S: f64 = 0.010;
/// The executor's joint stop deceleration (its default config), rad/s².
const JOINT_STOP_DECELERATION: f64 = 20.0;
/// The executor's default joint jerk bound (rad/s³): a stop's deceleration ramps in and out.
const JOINT_MAX_JERK: f64 = 1000.0;
/// The link lease of every node and the router: a silent link is dropped after it.
const LEASE_MS: u32 = 1000;
/// Where the executor listens on its own host for the local monitor.
const ROBOT_LOCAL: &str = "tcp/127.0.0.1:7450";

/// `None` (and a note on stderr) when namespaces cannot be made here.
fn lab_or_skip(test: &str, emulated: &[&str]) -> Option<Lab> {
    if let Err(why) = netns::available() {
        convey_tests::cannot_run(
            &format!("multi-host test {test:?}"),
            &format!("network namespaces need root ({why})"),
        );
        return None;
    }
    Some(Lab::new(&["operator", "planner", "robot"], emulated).expect("creating the namespaces"))
}

/// The operator's input: full-speed pushes back and forth along x (1.5 s each way)
/// with the deadman held, for five minutes, so the arm is moving whenever the stack is
/// whole and never runs into its workspace limits.
fn write_script(robot_id: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("{robot_id}.script"));
    let mut text = String::from("# t ax ay az deadman\n");
    for i in 0..200 {
        let sign = if i % 2 == 0 { 0.8 } else { -0.8 };
        text.push_str(&format!("{:.1} {sign} 0 0 1\n", i as f64 * 1.5));
    }
    std::fs::write(&path, text).expect("writing the operator script");
    path
}

/// One robot's stack on the lab's hosts.
struct Site {
    lab: Lab,
    robot_id: String,
    script: std::path::PathBuf,
    robot_config: std::path::PathBuf,
    router: NodeProcess,
}

/// The router on the router host, once it accepts connections.
fn start_router(lab: &Lab) -> NodeProcess {
    let router = NodeProcess::spawn_in(
        &lab.router_netns,
        "router",
        "convey-router",
        &args(&[
            "--listen",
            &format!("tcp/0.0.0.0:{}", netns::ROUTER_PORT),
            "--no-multicast",
            "--cfg",
            &format!("transport/link/tx/lease:{LEASE_MS}"),
        ]),
        false,
    )
    .expect("starting the router");
    let monitor = lab.host("monitor").router_endpoint();
    let addr: std::net::SocketAddr = monitor
        .trim_start_matches("tcp/")
        .parse()
        .expect("router address");
    assert!(
        convey_tests::wait_for_address(addr, Duration::from_secs(20)),
        "the router did not start listening"
    );
    router
}

impl Site {
    fn new(lab: Lab, name: &str) -> Site {
        let robot_id = format!("{name}-{}", std::process::id());
        let router = start_router(&lab);
        let script = write_script(&robot_id);
        let robot_config = std::env::temp_dir().join(format!("{robot_id}-robot.toml"));
        std::fs::write(&robot_config, "state_rate_hz = 500.0\n").expect("robot config");
        Site {
            lab,
            robot_id,
            script,
            robot_config,
            router,
        }
    }

    fn common(&self, host: &str) -> Vec<String> {
        args(&[
            "--robot-id",
            &self.robot_id,
            "--no-multicast",
            "--connect",
            &self.lab.host(host).router_endpoint(),
            "--cfg",
            &format!("transport/link/tx/lease:{LEASE_MS}"),
        ])
    }

    fn start(&self, node: &str) -> NodeProcess {
        let host = self.lab.host(node);
        let ns = host.netns.as_deref().expect("a node host");
        let mut a = self.common(node);
        let (binary, mut extra) = match node {
            "planner" => (
                "convey-planner",
                args(&[
                    "--mode",
                    "client",
                    "--scene",
                    &workspace_root()
                        .join("deploy/scenes/paper.toml")
                        .display()
                        .to_string(),
                    "--layout",
                    "middle",
                ]),
            ),
            "robot" => (
                "convey-robot",
                args(&[
                    "--mode",
                    "peer",
                    "--listen",
                    ROBOT_LOCAL,
                    // Only the router and the local monitor: no direct links to other
                    // hosts learnt by gossip.
                    "--cfg",
                    "scouting/gossip/enabled:false",
                    "--config",
                    &self.robot_config.display().to_string(),
                ]),
            ),
            _ => (
                "convey-operator",
                args(&[
                    "--mode",
                    "client",
                    "--input",
                    &format!("script:{}", self.script.display()),
                ]),
            ),
        };
        a.append(&mut extra);
        a.insert(0, "run".into());
        NodeProcess::spawn_in(ns, node, binary, &a, false)
            .unwrap_or_else(|e| panic!("starting the {node}: {e:#}"))
    }

    /// The monitoring host's view, through the router.
    fn observer(&self) -> Observer {
        let config = convey_tests::client_config_for(&self.lab.host("monitor").router_endpoint())
            .expect("observer config");
        Observer::new(config, &self.robot_id).expect("the observer session")
    }

    /// The robot host's local monitor: every state the executor publishes, even while
    /// the host is cut off.
    fn probe(&self) -> (NodeProcess, Arc<Mutex<Vec<RobotState>>>) {
        let ns = self.lab.host("robot").netns.clone().expect("robot host");
        let mut command = std::process::Command::new("ip");
        command
            .args(["netns", "exec", &ns])
            .arg(convey_tests::binary("convey-probe").expect("convey-probe"))
            .args(args(&[
                "--robot-id",
                &self.robot_id,
                "--mode",
                "client",
                "--no-multicast",
                "--connect",
                ROBOT_LOCAL,
                // Wait for the executor to listen, however long it takes to start.
                "--cfg",
                "connect/timeout_ms:-1",
                "--cfg",
                "connect/exit_on_failure:false",
            ]));
        let (process, stdout) = NodeProcess::spawn_piped("probe", command).expect("probe");
        let states: Arc<Mutex<Vec<RobotState>>> = Arc::default();
        let sink = states.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                let bytes: Option<Vec<u8>> = (0..line.len() / 2)
                    .map(|i| u8::from_str_radix(line.get(2 * i..2 * i + 2)?, 16).ok())
                    .collect();
                if let Some(state) = bytes.and_then(|b| RobotState::decode(&b).ok()) {
                    lock(&sink).push(state);
                }
            }
        });
        (process, states)
    }
}

impl Drop for Site {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.script);
        let _ = std::fs::remove_file(&self.robot_config);
    }
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

fn speed(s: &RobotState) -> f64 {
    s.linear_velocity.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn wait_moving(states: &Mutex<Vec<RobotState>>, after_ns: u64, limit: Duration, what: &str) {
    poll_until(limit, || {
        lock(states)
            .iter()
            .any(|s| s.header.stamp_ns > after_ns && speed(s) > 0.02)
            .then_some(())
    })
    .unwrap_or_else(|| panic!("timed out waiting for {what}"));
}

/// Waits for motion, then lets the arm move for `run` more.
fn moving_for(states: &Mutex<Vec<RobotState>>, after_ns: u64, run: Duration, what: &str) {
    wait_moving(states, after_ns, Duration::from_secs(30), what);
    std::thread::sleep(run);
}

/// Every command the executor took up: the first state that reports a new
/// `last_command_seq`, with the age of that command (planner stamp → that state, on
/// the one clock these hosts share). Commands the monitor did not see are left out.
fn acceptances(states: &[RobotState], observer: &Observer) -> Vec<(u64, f64)> {
    let commands = lock(&observer.commands).clone();
    let stamp_of = |seq: u64| {
        commands
            .iter()
            .rev()
            .find(|c| c.header.seq == seq)
            .map(|c| c.header.stamp_ns)
    };
    let mut out = Vec::new();
    let mut last = 0;
    for s in states {
        if s.last_command_seq != last && s.last_command_seq != 0 {
            last = s.last_command_seq;
            if let Some(sent) = stamp_of(last) {
                out.push((
                    s.header.stamp_ns,
                    convey_protocol::clock::age_s(sent, s.header.stamp_ns),
                ));
            }
        }
    }
    out
}

/// The scheduling slack of this run: the longest the executor's state stream stalled
/// beyond one state period (its stamps' largest gap, from `states`), at least
/// [`MIN_SCHEDULING_SLACK_S`]; printed, since the bounds that add it depend on it.
fn scheduling_slack(states: &[RobotState], what: &str) -> f64 {
    let stall = states
        .windows(2)
        .map(|w| w[1].header.stamp_ns.saturating_sub(w[0].header.stamp_ns) as f64 * 1e-9)
        .fold(0.0, f64::max)
        - STATE_PERIOD_S;
    let slack = stall.max(MIN_SCHEDULING_SLACK_S);
    eprintln!(
        "{what}: the executor's states stalled up to {:.1} ms beyond their period: slack {:.1} ms",
        stall.max(0.0) * 1e3,
        slack * 1e3
    );
    slack
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v.get(((v.len().max(1) - 1) as f64 * p).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

/// Cuts the robot host off for `cut`, then checks on the executor's clock that the arm
/// came to rest within the watchdog timeout of the last command it got and stayed
/// there until the link came back.
fn cut_and_check(site: &Site, probe: &Mutex<Vec<RobotState>>, cut: Duration) -> u64 {
    moving_for(
        probe,
        convey_protocol::clock::now_ns(),
        Duration::from_secs(1),
        "motion before the cut",
    );
    let cut_ns = convey_protocol::clock::now_ns();
    site.lab.set_link("robot", false).expect("cutting the link");
    std::thread::sleep(cut);
    let heal_ns = convey_protocol::clock::now_ns();
    site.lab.set_link("robot", true).expect("healing the link");

    let states = lock(probe).clone();
    let slack = scheduling_slack(&states, &format!("cut {:.1} s", cut.as_secs_f64()));
    let after_cut = || states.iter().filter(|s| s.header.stamp_ns > cut_ns);
    let stopping = after_cut()
        .find(|s| s.flags.contains(StateFlags::WATCHDOG))
        .copied()
        .expect("the watchdog engaged after the cut");
    let rest = after_cut()
        .find(|s| s.header.stamp_ns >= stopping.header.stamp_ns && s.linear_velocity == [0.0; 3])
        .copied()
        .expect("the arm at rest after the cut");
    let first_with_last = states
        .iter()
        .find(|s| s.last_command_seq == stopping.last_command_seq)
        .expect("the last command reported");
    let watchdog_after = (stopping.header.stamp_ns - first_with_last.header.stamp_ns) as f64 * 1e-9;
    let braking = (rest.header.stamp_ns - stopping.header.stamp_ns) as f64 * 1e-9;
    eprintln!(
        "cut {:.1} s: watchdog stop {:.1} ms after the last command the executor took \
         ({:.1} ms after the cut), braked from {:.3} m/s to rest in {:.1} ms",
        cut.as_secs_f64(),
        watchdog_after * 1e3,
        convey_protocol::clock::age_s(cut_ns, stopping.header.stamp_ns) * 1e3,
        speed(&stopping),
        braking * 1e3
    );
    // Timeout + one control tick, plus the state stream's granularity at both ends
    // (the first state showing the command, the first showing the stop).
    assert!(
        watchdog_after <= TIMEOUT_S + TICK_S + 2.0 * STATE_PERIOD_S + slack,
        "the watchdog stopped the arm {watchdog_after:.3} s after the last command"
    );
    // Then braking: each joint at the joint stop deceleration from the speed it had
    // (from the two states before the stop), ramped in and out at the joint jerk
    // bound, to within a tick and the granularity of the state stream at both ends.
    let at = states
        .iter()
        .position(|s| s.header.stamp_ns == stopping.header.stamp_ns)
        .expect("the stopping state");
    let (before, prev, earlier) = (
        states[at.saturating_sub(1)],
        states[at.saturating_sub(2)],
        states[at.saturating_sub(3)],
    );
    let velocity = |a: &RobotState, b: &RobotState, i: usize| {
        let dt = (a.header.stamp_ns - b.header.stamp_ns).max(1) as f64 * 1e-9;
        ((a.joints[i] - b.joints[i]) / dt, dt)
    };
    let joint_speed = (0..6)
        .map(|i| velocity(&before, &prev, i).0.abs())
        .fold(0.0, f64::max);
    // A joint still accelerating when the stop begins first ramps its acceleration
    // down at the jerk bound, and gains speed meanwhile.
    let joint_acceleration = (0..6)
        .map(|i| {
            let ((now, dt), (then, _)) =
                (velocity(&before, &prev, i), velocity(&prev, &earlier, i));
            ((now - then) / dt).abs()
        })
        .fold(0.0, f64::max)
        .min(JOINT_STOP_DECELERATION);
    let ramp_down = joint_acceleration / JOINT_MAX_JERK;
    let gained = joint_acceleration * joint_acceleration / (2.0 * JOINT_MAX_JERK);
    let allowed = ramp_down
        + jerk_limited_stop_s(joint_speed + gained)
        + TICK_S
        + 2.0 * STATE_PERIOD_S
        + slack;
    eprintln!(
        "  joints at the stop: {joint_speed:.3} rad/s, {joint_acceleration:.2} rad/s²; allowed {:.1} ms",
        allowed * 1e3
    );
    assert!(
        braking <= allowed,
        "braking took {braking:.3} s (allowed {allowed:.3} s from {joint_speed:.2} rad/s at \
         {joint_acceleration:.1} rad/s²)"
    );
    let moved = states.iter().any(|s| {
        s.header.stamp_ns > rest.header.stamp_ns
            && s.header.stamp_ns < heal_ns
            && (s.linear_velocity != [0.0; 3] || s.position != rest.position)
    });
    assert!(!moved, "the arm moved while its host was cut off");
    heal_ns
}

#[test]
fn a_cut_link_stops_the_arm_and_only_fresh_commands_move_it_again() {
    let _serial = convey_tests::serial();
    let Some(lab) = lab_or_skip("cut link", &[]) else {
        return;
    };
    let site = Site::new(lab, "cut");
    let observer = site.observer();
    let _planner = site.start("planner");
    let _robot = site.start("robot");
    let (_probe_process, probe) = site.probe();
    let _operator = site.start("operator");
    wait_moving(
        &probe,
        0,
        Duration::from_secs(30),
        "the arm moving through the router",
    );

    // Shorter than the lease: the sessions survive, and TCP delivers what it queued
    // during the cut once the link is back. All of it is too old to act on.
    let stale_before = robot_counter(&observer, "dropped_stale");
    let heal = cut_and_check(&site, &probe, Duration::from_millis(600));
    wait_moving(
        &probe,
        heal,
        Duration::from_secs(20),
        "motion after a short cut",
    );
    let stale_after = poll_until(Duration::from_secs(5), || {
        robot_counter(&observer, "dropped_stale").filter(|&n| Some(n) != stale_before)
    });
    eprintln!(
        "short cut: executor dropped {} stale commands delivered after the heal",
        stale_after.unwrap_or(0) - stale_before.unwrap_or(0)
    );

    // Longer than the lease: every session across the link is closed, the others see
    // the executor gone, and the nodes reconnect by themselves when it heals.
    let heal = cut_and_check(&site, &probe, Duration::from_secs(3));
    observer.wait_for(
        "the planner to see the robot again",
        Duration::from_secs(30),
        |o| o.last_status().filter(|s| s.peers.robot),
    );
    moving_for(
        &probe,
        heal,
        Duration::from_secs(1),
        "motion after a long cut",
    );

    // No replay, ever: every command the executor took up, in the whole run, was
    // fresh when it did.
    let taken = acceptances(&lock(&probe), &observer);
    let slack = scheduling_slack(&lock(&probe), "the whole run");
    assert!(taken.len() > 250, "only {} commands taken", taken.len());
    let worst = taken.iter().map(|t| t.1).fold(0.0, f64::max);
    eprintln!(
        "{} commands taken; oldest {:.1} ms when taken",
        taken.len(),
        worst * 1e3
    );
    assert!(
        worst <= TIMEOUT_S + TICK_S + STATE_PERIOD_S + slack,
        "a command {worst:.3} s old was executed"
    );
    let planner_saw_gone = lock(&observer.statuses).iter().any(|s| !s.peers.robot);
    assert!(
        planner_saw_gone,
        "the planner never reported the robot gone"
    );
}

fn robot_counter(observer: &Observer, name: &str) -> Option<u64> {
    let counters = observer.robot_status()?.counters;
    Some(match name {
        "accepted" => counters.accepted,
        "bad_payloads" => counters.bad_payloads,
        "wrong_version" => counters.wrong_version,
        "dropped_stale" => counters.dropped_stale,
        "dropped_out_of_order" => counters.dropped_out_of_order,
        "refused_foreign" => counters.refused_foreign,
        other => panic!("no robot counter {other}"),
    })
}

#[test]
fn a_lossy_late_link_never_executes_an_old_command() {
    let _serial = convey_tests::serial();
    let Some(lab) = lab_or_skip("netem", &["robot"]) else {
        return;
    };
    let mut site = Site::new(lab, "netem");
    let observer = site.observer();
    let _planner = site.start("planner");
    let _robot = site.start("robot");
    let (_probe_process, probe) = site.probe();
    let _operator = site.start("operator");
    wait_moving(&probe, 0, Duration::from_secs(30), "the arm moving");

    let accepted_before = robot_counter(&observer, "accepted").unwrap_or(0);
    let stale_before = robot_counter(&observer, "dropped_stale").unwrap_or(0);
    let start_ns = convey_protocol::clock::now_ns();
    let start = Instant::now();
    site.lab
        .impair("robot", "loss 20% delay 50ms 20ms")
        .expect("impairing the robot's link");
    std::thread::sleep(Duration::from_secs(12));
    site.lab
        .impair("robot", "clear")
        .expect("clearing the impairment");
    let end = Instant::now();
    let end_ns = convey_protocol::clock::now_ns();
    std::thread::sleep(Duration::from_millis(500));

    // Nothing older than the timeout was executed.
    let taken: Vec<(u64, f64)> = acceptances(&lock(&probe), &observer)
        .into_iter()
        .filter(|(at, _)| *at > start_ns && *at < end_ns)
        .collect();
    let ages: Vec<f64> = taken.iter().map(|t| t.1).collect();
    let worst = ages.iter().copied().fold(0.0, f64::max);
    let during: Vec<RobotState> = lock(&probe)
        .iter()
        .filter(|s| s.header.stamp_ns > start_ns && s.header.stamp_ns < end_ns)
        .copied()
        .collect();
    let slack = scheduling_slack(&during, "netem 12 s");
    let accepted = robot_counter(&observer, "accepted").unwrap_or(0) - accepted_before;
    let stale = robot_counter(&observer, "dropped_stale").unwrap_or(0) - stale_before;
    eprintln!(
        "netem 12 s: {} commands taken (age p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms); \
         executor accepted {accepted}, dropped {stale} as stale",
        taken.len(),
        percentile(ages.clone(), 0.5) * 1e3,
        percentile(ages.clone(), 0.99) * 1e3,
        worst * 1e3
    );
    assert!(!taken.is_empty(), "no command got through at all");
    assert!(
        worst <= TIMEOUT_S + TICK_S + STATE_PERIOD_S + slack,
        "a command {worst:.3} s old was executed"
    );
    // And the arm never ran on a command past its watchdog: while it moved, the
    // command it followed had been taken no longer than the timeout ago.
    let states = lock(&probe).clone();
    let mut taken_at = 0u64;
    let mut last = 0u64;
    for s in states
        .iter()
        .filter(|s| s.header.stamp_ns > start_ns && s.header.stamp_ns < end_ns)
    {
        if s.last_command_seq != last {
            last = s.last_command_seq;
            taken_at = s.header.stamp_ns;
        }
        if s.linear_velocity != [0.0; 3] && !s.flags.contains(StateFlags::WATCHDOG) && taken_at > 0
        {
            let held = convey_protocol::clock::age_s(taken_at, s.header.stamp_ns);
            assert!(
                held <= TIMEOUT_S + 2.0 * STATE_PERIOD_S + slack,
                "the arm followed a command {held:.3} s after taking it"
            );
        }
    }

    // Status kept flowing to the monitoring host.
    let gaps = |times: Vec<Instant>| {
        times
            .windows(2)
            .map(|w| (w[1] - w[0]).as_secs_f64())
            .fold(0.0, f64::max)
    };
    let robot_times: Vec<Instant> = lock(&observer.robot_statuses)
        .iter()
        .map(|(t, _)| *t)
        .filter(|t| *t > start && *t < end)
        .collect();
    let robot_gap = gaps(robot_times.clone());
    eprintln!(
        "robot status through the lossy link: {} messages, longest gap {:.2} s",
        robot_times.len(),
        robot_gap
    );
    assert!(
        robot_times.len() >= 20,
        "robot status stopped flowing ({} in 12 s)",
        robot_times.len()
    );
    // The status must keep flowing, not arrive within a period: over TCP with 20 %
    // loss each way, a segment or its acknowledgement is lost on about a third of the
    // tries, and the retransmission timer doubles from 200 ms, so three or four lost
    // tries in a row (1.4 s, 3.0 s) happen in a 12 s run now and then (2.65 s once).
    assert!(robot_gap < 4.0, "robot status gap of {robot_gap:.2} s");

    // The belief stayed a distribution and the planner kept working through it.
    let statuses: Vec<_> = lock(&observer.statuses).clone();
    assert!(statuses.len() > 100);
    for s in &statuses {
        let sum: f64 = s.belief.values().sum();
        assert!(
            (sum - 1.0).abs() < 1e-6 && s.belief.values().all(|b| (0.0..=1.0).contains(b)),
            "belief {:?}",
            s.belief
        );
    }
    let ticks = |s: &convey_protocol::status::PlannerStatus| s.counters.ticks;
    let during: Vec<u64> = statuses
        .iter()
        .filter(|s| s.stamp_ns > start_ns && s.stamp_ns < end_ns)
        .map(ticks)
        .collect();
    assert!(
        during.last() > during.first(),
        "the planner stopped ticking under loss"
    );
}

/// The nodes' view of each other, as their statuses report it.
fn seen(observer: &Observer, by: &str, node: &str) -> Option<bool> {
    match by {
        "planner" => {
            let p = observer.last_status()?.peers;
            Some(match node {
                "operator" => p.operator,
                "robot" => p.robot,
                _ => p.planner,
            })
        }
        _ => {
            let peers = observer.robot_status()?.peers;
            Some(match node {
                "operator" => peers.operator,
                "planner" => peers.planner,
                "robot" => peers.robot,
                other => panic!("no peer kind {other}"),
            })
        }
    }
}

#[test]
fn each_node_killed_and_restarted_is_seen_gone_and_the_others_recover() {
    let _serial = convey_tests::serial();
    let Some(lab) = lab_or_skip("restarts", &[]) else {
        return;
    };
    let mut site = Site::new(lab, "restart");
    let observer = site.observer();
    let mut nodes = [
        ("planner", site.start("planner")),
        ("robot", site.start("robot")),
        ("operator", site.start("operator")),
    ];
    wait_moving(
        &observer.states,
        0,
        Duration::from_secs(30),
        "the arm moving",
    );

    for i in [2, 1, 0] {
        let name = nodes[i].0;
        let watchers: Vec<&str> = ["planner", "robot"]
            .into_iter()
            .filter(|w| *w != name)
            .collect();
        nodes[i].1.kill();
        let killed = Instant::now();
        for by in &watchers {
            observer.wait_for(
                &format!("the {by} to report the {name} gone"),
                Duration::from_secs(15),
                |o| (seen(o, by, name) == Some(false)).then_some(()),
            );
        }
        eprintln!(
            "{name} killed: reported gone after {:.2} s",
            killed.elapsed().as_secs_f64()
        );
        if name != "robot" {
            // Without that node nothing fresh reaches the arm: it rests.
            let killed_ns = convey_protocol::clock::now_ns();
            observer.wait_for("the arm at rest", Duration::from_secs(5), |o| {
                lock(&o.states)
                    .iter()
                    .find(|s| s.header.stamp_ns > killed_ns && s.linear_velocity == [0.0; 3])
                    .copied()
            });
        }
        nodes[i].1 = site.start(name);
        let restarted_ns = convey_protocol::clock::now_ns();
        for by in &watchers {
            observer.wait_for(
                &format!("the {by} to see the {name} again"),
                Duration::from_secs(30),
                |o| (seen(o, by, name) == Some(true)).then_some(()),
            );
        }
        wait_moving(
            &observer.states,
            restarted_ns,
            Duration::from_secs(30),
            &format!("motion after restarting the {name}"),
        );
        eprintln!("{name} restarted: the stack moves again");
    }

    // The router itself: every link goes, the arm rests (seen by the executor host's
    // own monitor), and when it is back everyone reconnects by themselves.
    let (_probe_process, probe) = site.probe();
    wait_moving(
        &probe,
        0,
        Duration::from_secs(30),
        "the monitor seeing motion",
    );
    site.router.kill();
    let killed_ns = convey_protocol::clock::now_ns();
    let rest = poll_until(Duration::from_secs(5), || {
        lock(&probe)
            .iter()
            .find(|s| s.header.stamp_ns > killed_ns && s.linear_velocity == [0.0; 3])
            .copied()
    })
    .expect("the arm at rest without the router");
    std::thread::sleep(Duration::from_secs(2));
    let moved = lock(&probe)
        .iter()
        .any(|s| s.header.stamp_ns > rest.header.stamp_ns && s.linear_velocity != [0.0; 3]);
    assert!(!moved, "the arm moved while the router was down");
    site.router = start_router(&site.lab);
    let restarted = Instant::now();
    let restarted_ns = convey_protocol::clock::now_ns();
    observer.wait_for(
        "the planner to see operator and robot through the new router",
        Duration::from_secs(30),
        |o| {
            o.last_status()
                .filter(|s| s.stamp_ns > restarted_ns && s.peers.operator && s.peers.robot)
        },
    );
    wait_moving(
        &probe,
        restarted_ns,
        Duration::from_secs(30),
        "motion after restarting the router",
    );
    eprintln!(
        "router restarted: everyone reconnected and the arm moves again after {:.1} s",
        restarted.elapsed().as_secs_f64()
    );
}

/// How long the fastest stop from `speed` (rad/s) takes at the joint stop deceleration
/// and jerk bound: a trapezoid in acceleration, or a triangle when the speed is too low
/// to reach the full deceleration.
fn jerk_limited_stop_s(speed: f64) -> f64 {
    let (d, j) = (JOINT_STOP_DECELERATION, JOINT_MAX_JERK);
    if speed * j > d * d {
        speed / d + d / j
    } else {
        2.0 * (speed / j).sqrt()
    }
}
