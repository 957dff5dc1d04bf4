//! A "monkey" operator through the real processes (issue 29): a seeded random script
//! at the station — pushes (toward a goal and on past it, or anywhere), turns, pauses,
//! deadman flicks, gripper presses, speed steps — while the test changes the
//! convention live, restarts the planner, resets the belief as a turn alone begins and
//! homes the arm, on an arm that starts at
//! random reachable joints, not at home. On the sim backend and on `convey-ursim`
//! over RTDE. Every robot state, status and executor command is watched, and the bags
//! are read back, for what a person at the arm relies on:
//!
//! 1. the tool turns only with angular input (beyond the hold's 0.05 rad);
//! 2. no translation while the operator gives none and the belief is near a tie;
//! 3. no reversal at a goal while the arm is held there (swinging back, or leaving; an arm
//!    that was leaving when the hold began may come back);
//! 4. one commander at a time: the executor never goes back to a planner it left,
//!    and no kind is up twice for longer than the settle time;
//! 5. a fresh command the arm does not follow is reported (`not_following`, or the
//!    controller's refusal) within 0.5 s;
//! 6. no gripper change while the arm moves;
//! 7. every bag reads back, and in the planner's no translation was sent at a tie
//!    with no operator input;
//! 8. the executor's control tick never touched the heap (its allocation guard's
//!    `tick_allocations` stays 0 through restarts, refusals, homing and the gripper).
//!
//! Seeded: `MONKEY_SEEDS=7,8` runs those seeds (default: a fixed few per backend); a
//! failure prints its seed and its script. `MONKEY_SHRINK=1` then drops the script's
//! segments one at a time while the failure stays, and prints the smallest found.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_arm::collision::{self, SELF_PAIRS, UR_CAPSULES};
use convey_protocol::status::{PlannerStatus, RobotStatus};
use convey_protocol::wire::{ExecutorCommand, GripperState, RobotState};
use convey_ros2::Message;
use convey_ros2::msg::{JointState, TickInput, TwistStamped};
use convey_tests::observer::{Observer, lock};
use convey_tests::{NodeProcess, Topology, spawn_ursim_at};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A small deterministic generator (xorshift64*): the seed alone fixes a run's script.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn chance(&mut self, p: f64) -> bool {
        self.next() < p
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[((self.next() * items.len() as f64) as usize).min(items.len() - 1)]
    }
}

/// The layouts' points the arm is held at: (task, point before its grasp, point
/// after). The far layout has no grasps.
fn points(layout: &str) -> Vec<(&'static str, [f64; 3], [f64; 3])> {
    match layout {
        "grasp" => vec![
            ("soup_can", [0.75, 0.35, 0.10], [0.75, 0.35, 0.20]),
            ("drawer", [0.80, -0.35, 0.15], [0.65, -0.35, 0.15]),
        ],
        _ => vec![
            ("soup_can", [0.75, 0.20, 0.10], [0.75, 0.20, 0.10]),
            ("notepad", [0.75, -0.20, 0.10], [0.75, -0.20, 0.10]),
        ],
    }
}

const CONVENTIONS: [&str; 4] = [
    r#"{"convention": {"kind": "boltzmann", "beta": 100}}"#,
    r#"{"convention": {"kind": "cosine", "beta": 8}}"#,
    r#"{"convention": {"kind": "directional", "beta": 4, "directions": [[0, 1, 0], [0, -1, 0]]}}"#,
    r#"{"convention": {"kind": "amplitude", "beta": 125, "axis": [0, 1, 0], "amplitudes": [0.10, 0.03], "window": 8, "period_s": 0.5}}"#,
];

/// One stretch of the script: what the sticks, the deadman and the buttons do.
#[derive(Clone, Debug)]
struct Segment {
    seconds: f64,
    /// Linear velocity (m/s, base frame) and device rotation axes 3–5.
    push: [f64; 3],
    turn: [f64; 3],
    deadman: bool,
    /// Deadman released and held again every this many seconds, if flicking.
    flick: Option<f64>,
    gripper: bool,
    /// A speed button press at the start: +1, -1 or 0.
    speed: i8,
}

/// What the test does on the side, at a time into the script.
#[derive(Clone, Debug)]
enum Event {
    Convention(&'static str),
    RestartPlanner {
        kill: bool,
    },
    Home,
    /// `planner/reset`: the belief back to a tie, just as a turn alone begins.
    Reset,
}

#[derive(Clone, Debug)]
struct Plan {
    seed: u64,
    layout: &'static str,
    start: [f64; 6],
    segments: Vec<Segment>,
    events: Vec<(f64, Event)>,
}

/// Random joints near the home pose that a person could have left the arm at: every
/// joint origin and the flange above the table, the links apart, not near a
/// singularity.
fn reachable_start(rng: &mut Rng) -> [f64; 6] {
    let chain = convey_arm::ArmModel::Ur10.chain().unwrap();
    let home = convey_arm::home_joints(
        &chain,
        &convey_arm::DEFAULT_HOME_SEED,
        convey_arm::DEFAULT_HOME_POSITION,
    )
    .unwrap();
    for _ in 0..100_000 {
        let mut q = home;
        for v in &mut q {
            *v += rng.range(-0.4, 0.4);
        }
        let frames = chain.forward(&q);
        let tip = frames.tip.translation.vector;
        // The shoulder's origin sits 13 cm up on the base; the elbow and the wrists
        // well above the table.
        let high = frames
            .joint
            .iter()
            .skip(2)
            .all(|f| f.translation.vector.z > 0.15)
            && (0.15..0.8).contains(&tip.z);
        let apart = SELF_PAIRS.iter().all(|(a, b)| {
            collision::between(
                &chain,
                &frames,
                &UR_CAPSULES[*a],
                &UR_CAPSULES[*b],
                &[0.0; 6],
            )
            .distance
                > 0.04
        });
        let w = convey_arm::manipulability(&chain.jacobian(&frames));
        if high && apart && w > 0.03 {
            return q;
        }
    }
    panic!("no reachable start found")
}

impl Plan {
    fn new(seed: u64, seconds: f64, restarts: bool) -> Plan {
        let mut rng = Rng::new(seed);
        let layout = if seed.is_multiple_of(2) {
            "far"
        } else {
            "grasp"
        };
        let start = reachable_start(&mut rng);
        let goals = points(layout);
        let mut segments = Vec::new();
        let mut total = 0.0;
        let mut gripper = false;
        let mut resets = Vec::new();
        while total < seconds {
            let mut s = Segment {
                seconds: rng.range(0.3, 2.0),
                push: [0.0; 3],
                turn: [0.0; 3],
                deadman: true,
                flick: None,
                gripper,
                speed: 0,
            };
            // The belief starts at a tie: often the person only turns the tool first.
            let pick = if segments.is_empty() && rng.chance(0.5) {
                3
            } else {
                (rng.next() * 6.0) as usize
            };
            match pick {
                // Toward a goal (from around the start), and on past it.
                0 | 1 => {
                    let (_, goal, _) = *rng.pick(&goals);
                    let from = [0.5, 0.0, 0.4];
                    let d: Vec<f64> = (0..3).map(|i| goal[i] - from[i]).collect();
                    let n = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let speed = rng.range(0.1, 0.25);
                    s.push = [d[0] / n * speed, d[1] / n * speed, d[2] / n * speed];
                    s.seconds = rng.range(1.5, 4.0);
                }
                // Anywhere.
                2 => s.push = [0, 1, 2].map(|_| rng.range(-0.2, 0.2)),
                // Turning, alone or while pushing.
                3 => {
                    let axis = (rng.next() * 3.0) as usize % 3;
                    s.turn[axis] = rng.range(-1.0, 1.0);
                    if rng.chance(0.5) {
                        s.push = [0, 1, 2].map(|_| rng.range(-0.1, 0.1));
                    } else if rng.chance(0.5) {
                        // Right after a reset: a tie, and no translation asked for.
                        s.seconds = rng.range(1.0, 2.5);
                        resets.push(total + 0.1);
                    }
                }
                // A pause: stick centred, deadman held or not.
                4 => s.deadman = rng.chance(0.5),
                // Deadman flicks while pushing.
                _ => {
                    s.push = [0, 1, 2].map(|_| rng.range(-0.15, 0.15));
                    s.flick = Some(rng.range(0.05, 0.2));
                }
            }
            if rng.chance(0.15) {
                gripper = !gripper;
                s.gripper = gripper;
            }
            if rng.chance(0.1) {
                s.speed = if rng.chance(0.5) { 1 } else { -1 };
            }
            total += s.seconds;
            segments.push(s);
        }
        let mut events: Vec<(f64, Event)> =
            resets.into_iter().map(|at| (at, Event::Reset)).collect();
        for _ in 0..2 {
            let at = rng.range(2.0, seconds);
            let convention: &&'static str = rng.pick(&CONVENTIONS);
            events.push((at, Event::Convention(convention)));
        }
        if restarts && rng.chance(0.7) {
            let kill = rng.chance(0.5);
            events.push((
                rng.range(3.0, seconds - 3.0),
                Event::RestartPlanner { kill },
            ));
        }
        if rng.chance(0.4) {
            events.push((rng.range(2.0, seconds - 2.0), Event::Home));
        }
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        Plan {
            seed,
            layout,
            start,
            segments,
            events,
        }
    }

    /// The station script (default mapping: full deflection 0.25 m/s, x from axis 1,
    /// y from axis 0 inverted, z from axis 2; rotation on axes 3–5).
    fn script(&self) -> String {
        let axis = |c: f64| (c / 0.25).clamp(-1.0, 1.0);
        let mut out = String::from("0.000 0 0 0 0 0 0 0 0 0\n");
        let mut t = 0.5;
        for s in &self.segments {
            let mut at = 0.0;
            let mut held = s.deadman;
            let mut speed = s.speed;
            while at < s.seconds {
                out.push_str(&format!(
                    "{:.3} {:.4} {:.4} {:.4} {:.3} {:.3} {:.3} {} {} {}\n",
                    t + at,
                    -axis(s.push[1]),
                    axis(s.push[0]),
                    axis(s.push[2]),
                    s.turn[0],
                    s.turn[1],
                    s.turn[2],
                    u8::from(held),
                    u8::from(s.gripper),
                    speed
                ));
                speed = 0;
                match s.flick {
                    Some(every) => {
                        at += every;
                        held = !held;
                    }
                    None => at = s.seconds,
                }
            }
            t += s.seconds;
        }
        out.push_str(&format!(
            "{t:.3} 0 0 0 0 0 0 0 0 0\n{:.3} 0 0 0 0 0 0 0 0 0\n",
            t + 0.5
        ));
        out
    }
}

/// Everything a run left to check.
struct Run {
    statuses: Vec<PlannerStatus>,
    states: Vec<RobotState>,
    commands: Vec<ExecutorCommand>,
    robot_statuses: Vec<RobotStatus>,
    /// When the test asked for homing and when it was answered (ns).
    homing: Vec<(u64, u64)>,
    planner_bags: Vec<PathBuf>,
    robot_bag: PathBuf,
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("convey-monkey-{name}"))
}

fn run(plan: &Plan, ursim: bool) -> Run {
    let name = format!("monkey{}-{}", plan.seed, std::process::id());
    let topology = Topology::new(&name).unwrap();
    let ursim = ursim.then(|| spawn_ursim_at("ur10", Some(plan.start)).unwrap());
    let mut planner_bags = vec![temp(&format!("{name}-planner-0.mcap"))];
    let planner_args = |bag: &PathBuf| {
        vec![
            "--layout".to_string(),
            plan.layout.into(),
            "--record".into(),
            bag.display().to_string(),
        ]
    };
    let start_planner = |bag: &PathBuf| {
        let args = planner_args(bag);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        topology.start_planner(&args).unwrap()
    };
    let mut planner = start_planner(&planner_bags[0]);
    let config = temp(&format!("{name}.toml"));
    let joints = plan.start.map(|v| format!("{v}")).join(", ");
    let mut text = String::from("[gripper]\ndriver = \"tool_digital_output\"\n");
    if ursim.is_none() {
        text = format!("sim_start_joints = [{joints}]\n{text}");
    }
    std::fs::write(&config, text).unwrap();
    let robot_bag = temp(&format!("{name}-robot.mcap"));
    let config_arg = config.display().to_string();
    let bag_arg = robot_bag.display().to_string();
    let mut robot_args = vec!["--config", &config_arg, "--record", &bag_arg];
    let host = ursim.as_ref().map(|(_, h)| h.to_string());
    if let Some(host) = &host {
        robot_args.extend(["--controller", host.as_str()]);
    }
    let mut robot = topology.start_robot(&robot_args).unwrap();
    let observer = Observer::new(topology.client_config().unwrap(), &topology.robot_id).unwrap();
    observer.wait_for("the arm to accept motion", Duration::from_secs(30), |o| {
        o.robot_status()
            .filter(|s| s.motion_refused.is_none() && s.control_ticks > 0)
    });
    let script = temp(&format!("{name}.txt"));
    std::fs::write(&script, plan.script()).unwrap();
    let input = format!("script:{}", script.display());
    let mut station = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("run", &["--input", &input]),
        true,
    )
    .unwrap();
    let began = Instant::now();
    let mut events = plan.events.iter().peekable();
    let mut homing = Vec::new();
    let limit =
        Duration::from_secs_f64(plan.segments.iter().map(|s| s.seconds).sum::<f64>() + 60.0);
    loop {
        if station.exited().is_some() {
            break;
        }
        assert!(
            began.elapsed() < limit,
            "seed {}: the station did not finish",
            plan.seed
        );
        if let Some((at, event)) = events.peek()
            && began.elapsed().as_secs_f64() >= *at + 0.5
        {
            match event {
                Event::Convention(json) => {
                    let reply = observer.query(&observer.keys.planner_config_change(), Some(json));
                    // A planner restarting may not answer; a refusal would be a bug.
                    if let Err(e) = &reply {
                        assert!(!e.contains("refused"), "seed {}: {json}: {e}", plan.seed);
                    }
                }
                Event::RestartPlanner { kill } => {
                    if *kill {
                        planner.kill();
                    } else {
                        planner.terminate(Duration::from_secs(5));
                    }
                    let bag = temp(&format!("{name}-planner-{}.mcap", planner_bags.len()));
                    planner = start_planner(&bag);
                    planner_bags.push(bag);
                }
                Event::Reset => {
                    // A planner restarting may not answer.
                    let _ = observer.query(&observer.keys.planner_reset(), None);
                }
                Event::Home => {
                    let asked = convey_protocol::clock::now_ns();
                    let _ = observer.query(&observer.keys.robot_home(), None);
                    homing.push((asked, convey_protocol::clock::now_ns()));
                }
            }
            events.next();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let out = Run {
        statuses: lock(&observer.statuses).clone(),
        states: lock(&observer.states).clone(),
        commands: lock(&observer.commands).clone(),
        robot_statuses: lock(&observer.robot_statuses)
            .iter()
            .map(|(_, v)| v.clone())
            .collect(),
        homing,
        planner_bags,
        robot_bag,
    };
    planner.terminate(Duration::from_secs(5));
    robot.terminate(Duration::from_secs(5));
    drop(ursim);
    let _ = std::fs::remove_file(&script);
    let _ = std::fs::remove_file(&config);
    out
}

fn norm(v: &[f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn angle_between(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    2.0 * dot.abs().min(1.0).acos()
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// Merged `[from, to]` windows (ns).
fn merged(mut windows: Vec<(u64, u64)>) -> Vec<(u64, u64)> {
    windows.sort();
    let mut out: Vec<(u64, u64)> = Vec::new();
    for (a, b) in windows {
        match out.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

fn inside(windows: &[(u64, u64)], t: u64) -> bool {
    windows.iter().any(|(a, b)| (*a..=*b).contains(&t))
}

const MS: u64 = 1_000_000;

/// Every invariant broken in `run`, in words.
fn violations(plan: &Plan, run: &Run) -> Vec<String> {
    let mut out = Vec::new();
    let homing: Vec<(u64, u64)> = run
        .homing
        .iter()
        .map(|(a, b)| (*a, b + 1000 * MS))
        .collect();
    // 1. The tool turns only with angular input.
    let mut turning: Vec<(u64, u64)> = run
        .commands
        .iter()
        .filter(|c| norm(&c.angular) > 0.0)
        .map(|c| (c.header.stamp_ns, c.header.stamp_ns + 1000 * MS))
        .collect();
    turning.extend(&homing);
    let turning = merged(turning);
    let mut since: Option<&RobotState> = None;
    let mut worst = (0.0, 0, 0);
    for s in &run.states {
        if inside(&turning, s.header.stamp_ns) {
            since = None;
            continue;
        }
        let from = *since.get_or_insert(s);
        let turned = angle_between(&s.orientation, &from.orientation);
        if turned > worst.0 {
            worst = (turned, from.header.stamp_ns, s.header.stamp_ns);
        }
    }
    if worst.0 > 0.06 {
        let at = |t: u64| (t - run.states[0].header.stamp_ns) as f64 * 1e-9;
        out.push(format!(
            "1: the tool turned {:.3} rad with no angular input (from +{:.2} s to +{:.2} s)",
            worst.0,
            at(worst.1),
            at(worst.2)
        ));
    }
    // 2. No translation sent while the operator gives none at a tie.
    // The certainty is worked out here from the belief the status shows, not taken
    // from the planner's own field.
    for s in &run.statuses {
        let n = s.belief.len().max(1) as f64;
        let top = s.belief.values().copied().fold(0.0, f64::max);
        let certainty = if n > 1.0 {
            (top - 1.0 / n) / (1.0 - 1.0 / n)
        } else {
            1.0
        };
        let at_tie = certainty < 0.2 && s.carrying.is_none();
        if norm(&s.human_action) == 0.0 && at_tie && norm(&s.blended) > 1e-9 {
            out.push(format!(
                "2: {} m/s sent with no input at certainty {certainty:.3}",
                norm(&s.blended)
            ));
            break;
        }
    }
    // 3. No reversal at a goal while held there.
    let goals = points(plan.layout);
    let mut held: Vec<(u64, u64, [f64; 3])> = Vec::new();
    for pair in run.statuses.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.arrived && b.arrived && a.theta_star == b.theta_star && a.carrying == b.carrying {
            let Some((_, before, after)) = goals.iter().find(|(n, ..)| *n == a.theta_star) else {
                continue;
            };
            let point = if a.carrying.is_some() {
                *after
            } else {
                *before
            };
            held.push((a.stamp_ns, b.stamp_ns, point));
        }
    }
    // A reversal: within one hold, a motion (above 5 mm/s) against an earlier one that
    // swings back from the way the arm came in (the earlier motion went toward the
    // point), or that leaves the point. An arm that was leaving when the hold began (the
    // operator turned back to this goal) and then comes back is returning, not
    // dithering.
    let toward = |s: &RobotState, v: &[f64; 3], point: &[f64; 3]| -> f64 {
        (0..3).map(|i| v[i] * (point[i] - s.position[i])).sum()
    };
    for (a, b, point) in &held {
        let mut first: Option<(RobotState, [f64; 3])> = None;
        for s in run
            .states
            .iter()
            .filter(|s| (*a..=*b).contains(&s.header.stamp_ns))
        {
            if inside(&homing, s.header.stamp_ns) || norm(&s.linear_velocity) < 0.005 {
                continue;
            }
            let v = s.linear_velocity;
            let (at_first, earlier) = *first.get_or_insert((*s, v));
            let against: f64 = (0..3).map(|i| v[i] * earlier[i]).sum::<f64>() / norm(&earlier);
            let came_in = toward(&at_first, &earlier, point) > 0.0;
            let leaves = toward(s, &v, point) < 0.0;
            if against < -0.005 && (came_in || leaves) {
                out.push(format!(
                    "3: held at {point:?}, the arm reversed: {:.3} m/s against its motion, {:.3} m from the point, at +{:.2} s",
                    -against,
                    distance(s.position, *point),
                    (s.header.stamp_ns - run.states[0].header.stamp_ns) as f64 * 1e-9
                ));
                break;
            }
        }
    }
    // 4. One commander at a time.
    let mut followed: Vec<String> = Vec::new();
    for s in &run.robot_statuses {
        if let Some(p) = s.following_planner.as_deref()
            && followed.last().map(String::as_str) != Some(p)
        {
            if followed.iter().any(|f| f == p) {
                out.push(format!(
                    "4: the executor went back to planner {p}: {followed:?}"
                ));
            }
            followed.push(p.to_string());
        }
    }
    let mut twice_since: Option<u64> = None;
    for s in &run.statuses {
        if s.peers.duplicated.is_empty() {
            twice_since = None;
        } else {
            let since = *twice_since.get_or_insert(s.stamp_ns);
            if s.stamp_ns - since > 1500 * MS {
                out.push(format!(
                    "4: {:?} up twice for over 1.5 s",
                    s.peers.duplicated
                ));
                break;
            }
        }
    }
    // 5. A fresh command the arm does not follow is reported within 0.5 s.
    let following_at = |t: u64| {
        run.robot_statuses
            .iter()
            .rfind(|s| s.stamp_ns <= t)
            .and_then(|s| s.following_planner.clone())
    };
    let mut reported: Vec<u64> = run
        .robot_statuses
        .iter()
        .filter(|s| s.not_following.is_some() || s.motion_refused.is_some())
        .map(|s| s.stamp_ns)
        .collect();
    reported.sort();
    let mut k = 0;
    while k < run.commands.len() {
        let c = &run.commands[k];
        let asks = |c: &ExecutorCommand| c.engaged && norm(&c.linear) > 0.03;
        if !asks(c) || inside(&homing, c.header.stamp_ns) {
            k += 1;
            continue;
        }
        let t0 = c.header.stamp_ns;
        let stream = wire_stream(c);
        let mut end = k;
        while end + 1 < run.commands.len()
            && asks(&run.commands[end + 1])
            && wire_stream(&run.commands[end + 1]) == stream
        {
            end += 1;
        }
        let t1 = run.commands[end].header.stamp_ns;
        if t1 - t0 > 700 * MS && following_at(t0 + 500 * MS).as_deref() == Some(stream.as_str()) {
            let slowest = run.commands[k..=end]
                .iter()
                .map(|c| norm(&c.linear))
                .fold(f64::INFINITY, f64::min);
            let late: Vec<f64> = run
                .states
                .iter()
                .filter(|s| (t0 + 400 * MS..t0 + 700 * MS).contains(&s.header.stamp_ns))
                .map(|s| norm(&s.linear_velocity))
                .collect();
            let stuck = !late.is_empty() && late.iter().all(|v| *v < 0.1 * slowest);
            let said = reported.iter().any(|t| (t0..=t0 + 1200 * MS).contains(t));
            if stuck && !said {
                out.push(format!(
                    "5: commanded ≥ {slowest:.3} m/s from {t0} on, the arm stayed below 10 % of it and nothing was said"
                ));
            }
        }
        k = end + 1;
    }
    // 6. No gripper change while moving.
    for pair in run.states.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let starts = matches!(
            (a.gripper, b.gripper),
            (GripperState::Open, GripperState::Closing)
                | (GripperState::Closed, GripperState::Opening)
        );
        if starts && (norm(&a.linear_velocity) > 0.005 || norm(&a.angular_velocity) > 0.02) {
            out.push(format!(
                "6: the gripper started to change at {:.4} m/s, {:.4} rad/s",
                norm(&a.linear_velocity),
                norm(&a.angular_velocity)
            ));
        }
    }
    // 7. The bags read back; the planner's sent nothing at a tie with no input.
    for bag in run.planner_bags.iter().chain([&run.robot_bag]) {
        match convey_bag::read(bag) {
            Err(e) => out.push(format!("7: {} does not read: {e}", bag.display())),
            Ok(contents) if contents.messages.is_empty() => {
                out.push(format!("7: {} is empty", bag.display()))
            }
            Ok(_) => {}
        }
    }
    for bag in &run.planner_bags {
        let Ok(contents) = convey_bag::read(bag) else {
            continue;
        };
        let topic = |t: &'static str| contents.messages.iter().filter(move |m| m.topic == t);
        let inputs: Vec<TickInput> = topic("/convey/tick_input")
            .filter_map(|m| TickInput::decode(&m.data).ok())
            .collect();
        let sent: Vec<TwistStamped> = topic("/convey/command")
            .filter_map(|m| TwistStamped::decode(&m.data).ok())
            .collect();
        let beliefs: Vec<JointState> = topic("/convey/belief")
            .filter_map(|m| JointState::decode(&m.data).ok())
            .collect();
        for ((input, command), belief) in inputs.iter().zip(&sent).zip(&beliefs) {
            let n = belief.position.len().max(1) as f64;
            let top = belief.position.iter().copied().fold(0.0, f64::max);
            let certainty = ((top - 1.0 / n) / (1.0 - 1.0 / n)).max(0.0);
            let linear = command.twist.linear;
            let speed = (linear.x * linear.x + linear.y * linear.y + linear.z * linear.z).sqrt();
            if norm(&input.human_action) == 0.0 && certainty < 0.2 && speed > 1e-9 {
                out.push(format!(
                    "7: {} sent {speed} m/s with no input at certainty {certainty:.3}",
                    bag.display()
                ));
                break;
            }
        }
    }
    // 8. The control tick never allocated.
    if let Some(s) = run.robot_statuses.iter().find(|s| s.tick_allocations > 0) {
        out.push(format!(
            "8: the control tick allocated {} times (by {})",
            s.tick_allocations, s.stamp_ns
        ));
    }
    out
}

fn wire_stream(c: &ExecutorCommand) -> String {
    convey_protocol::status::stream_id_text(c.header.stream_id)
}

fn seeds(default: &[u64]) -> Vec<u64> {
    let Ok(list) = std::env::var("MONKEY_SEEDS") else {
        return default.to_vec();
    };
    let seeds: Vec<u64> = list
        .split(',')
        .map(|s| {
            s.trim().parse().unwrap_or_else(|_| {
                panic!("MONKEY_SEEDS={list:?}: {s:?} is not a seed (a comma-separated list of whole numbers, e.g. 4,5,6)")
            })
        })
        .collect();
    seeds
}

/// Runs every seed; on a failure prints the seed, the script and, with
/// `MONKEY_SHRINK=1`, the smallest script found that still fails.
fn monkey(seeds: &[u64], seconds: f64, ursim: bool) {
    assert!(!seeds.is_empty(), "no seed to run");
    let mut failed = Vec::new();
    for &seed in seeds {
        let plan = Plan::new(seed, seconds, !ursim || seed % 2 == 0);
        let run = run(&plan, ursim);
        let broken = violations(&plan, &run);
        eprintln!(
            "seed {seed} ({} layout, start {:?}): {} states, {} statuses, {} commands, {} planner bags, events {:?}: {}",
            plan.layout,
            plan.start.map(|v| (v * 100.0).round() / 100.0),
            run.states.len(),
            run.statuses.len(),
            run.commands.len(),
            run.planner_bags.len(),
            plan.events,
            if broken.is_empty() {
                "every invariant held".into()
            } else {
                broken.join("; ")
            }
        );
        // A failure's bags stay for a look (so do all with MONKEY_KEEP_BAGS=1).
        let keep = !broken.is_empty() || std::env::var_os("MONKEY_KEEP_BAGS").is_some();
        for bag in run.planner_bags.iter().chain([&run.robot_bag]) {
            if keep {
                eprintln!("seed {seed}: bag kept at {}", bag.display());
            } else {
                let _ = std::fs::remove_file(bag);
            }
        }
        if !broken.is_empty() {
            eprintln!("seed {seed} failed; its script:\n{}", plan.script());
            if std::env::var("MONKEY_SHRINK").is_ok() {
                shrink(plan, ursim);
            }
            failed.push(format!("seed {seed}: {}", broken.join("; ")));
        }
    }
    assert!(
        failed.is_empty(),
        "the monkey broke an invariant (rerun with MONKEY_SEEDS=<seed> and --nocapture for the script):\n{}",
        failed.join("\n")
    );
}

/// Drops segments one at a time while the run still breaks an invariant.
fn shrink(mut plan: Plan, ursim: bool) {
    let mut i = 0;
    while i < plan.segments.len() {
        let mut smaller = plan.clone();
        smaller.segments.remove(i);
        if violations(&smaller, &run(&smaller, ursim)).is_empty() {
            i += 1;
        } else {
            plan = smaller;
        }
    }
    eprintln!(
        "the smallest failing script of seed {}:\n{}",
        plan.seed,
        plan.script()
    );
}

#[test]
fn a_monkey_operator_on_the_sim_backend_breaks_no_invariant() {
    let _serial = convey_tests::serial();
    monkey(&seeds(&[1, 2, 3, 6]), 25.0, false);
}

#[test]
fn a_monkey_operator_over_rtde_to_ursim_breaks_no_invariant() {
    let _serial = convey_tests::serial();
    monkey(&seeds(&[11, 12]), 25.0, true);
}
