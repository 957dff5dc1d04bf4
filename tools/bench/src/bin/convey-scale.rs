//! Scale benchmark: N cells — a planner and an executor each, with their own robot
//! ids — through one router on this machine, every cell driven at 100 Hz by its own
//! operator stream. Measures joystick publish → blended command delivered through the
//! router (the executor's path), p50/p99 per N; and one watcher session subscribed to
//! every robot's and planner's status, as an operator station watching a fleet.
//!
//! Rows (`--rows`): the floor (relays in this process), a planner and an executor
//! process per cell, one planner process for every cell with an executor process per
//! cell, and one planner process with one simulated-fleet executor process standing
//! in for the N arm PCs.
//!
//! `cargo build --release --workspace --bins && ./target/release/convey-scale`

use anyhow::{Context, Result, bail};
use clap::Parser;
use convey_launch::{NodeProcess, free_port, wait_for_listener, workspace_root};
use convey_protocol::keys::{Keys, RobotId};
use convey_protocol::wire::{ExecutorCommand, Header, OperatorCommand, RobotState};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

#[derive(Parser)]
#[command(
    name = "convey-scale",
    about = "N planner+executor cells through one router"
)]
struct Args {
    /// Cell counts to measure, in order.
    #[arg(long, value_delimiter = ',', default_value = "1,8,32")]
    cells: Vec<usize>,
    /// Measured seconds per cell count (after 3 s of warm-up).
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Operator command rate per cell (Hz).
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// A config file for every executor (e.g. a lower `state_rate_hz`); default: the
    /// executor's defaults.
    #[arg(long, value_name = "FILE")]
    robot_config: Option<std::path::PathBuf>,
    /// Also measure the cells with one `convey-dashboard --robot-id '*'` watching them
    /// all (a third row per cell count): its CPU, the frames it dropped, and whether
    /// the cells' latency moves.
    #[arg(long)]
    dashboard: bool,
    /// The dashboard's `--rate` (Hz; default: the dashboard's own).
    #[arg(long, value_name = "HZ", requires = "dashboard")]
    dashboard_rate: Option<f64>,
    /// Which rows to measure per cell count, in order.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "relays,per-cell,one-planner,one-planner-sim-fleet"
    )]
    rows: Vec<Cells>,
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

fn main() -> std::process::ExitCode {
    convey_node::init_logging();
    match run(Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("convey-scale: {}", convey_node::error_chain(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<()> {
    if args.cells.iter().any(|&n| n == 0 || n > 64) {
        bail!("--cells must be between 1 and 64");
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds must be positive");
    }
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 1000.0) {
        bail!("--rate must be in (0, 1000] Hz");
    }
    println!(
        "{} Hz per cell, {:.0} s measured per row; latency = operator publish → blended command \
         delivered through the router (µs)",
        args.rate, args.seconds
    );
    println!(
        "{:>5}  {:<26} {:>8} {:>8} {:>8} {:>8} {:>7} {:>16} {:>16} {:>9} {:>9}",
        "cells",
        "cells are",
        "p50",
        "p99",
        "max",
        "mean",
        "lost",
        "robot status",
        "planner status",
        "CPU/cell",
        "(planner)"
    );
    for &n in &args.cells {
        let mut kinds: Vec<(Cells, &str)> = args.rows.iter().map(|&k| (k, k.name())).collect();
        if args.dashboard {
            kinds.push((Cells::NodesWatched, Cells::NodesWatched.name()));
        }
        for (kind, name) in kinds {
            let r = measure(n, kind, &args).with_context(|| format!("{n} cells"))?;
            let status = |seen: usize, hz: f64| {
                if kind == Cells::Relays {
                    "—".to_string()
                } else {
                    format!("{seen}/{n} ≥{hz:.1} Hz")
                }
            };
            println!(
                "{:>5}  {:<26} {:>8.0} {:>8.0} {:>8.0} {:>8.0} {:>6.2}% {:>16} {:>16} {:>9} {:>9}",
                n,
                name,
                r.p50,
                r.p99,
                r.max,
                r.mean,
                r.lost * 100.0,
                status(r.robots_seen, r.robot_status_hz),
                status(r.planners_seen, r.planner_status_hz),
                r.cell_cpu.map_or("—".to_string(), |c| format!("{c:.1} %")),
                r.planner_cpu
                    .map_or("—".to_string(), |c| format!("{c:.1} %"))
            );
            if let Some(p) = &r.refused
                && r.lost > 0.001
            {
                println!(
                    "       planners (whole run): {} operator commands acted on, {} refused as stale, {} out of order",
                    p.accepted, p.stale, p.out_of_order
                );
            }
            if let Some(d) = &r.dashboard {
                println!(
                    "       dashboard: {:.1} % of a core, {} robots shown, {} frames dropped, {} payloads unreadable",
                    d.cpu_percent, d.robots, d.dropped, d.unreadable
                );
            }
        }
    }
    Ok(())
}

struct Row {
    /// The planner and executor processes' CPU per cell (% of a core).
    cell_cpu: Option<f64>,
    /// Of which the planner processes'.
    planner_cpu: Option<f64>,
    p50: f64,
    p99: f64,
    max: f64,
    mean: f64,
    lost: f64,
    robots_seen: usize,
    robot_status_hz: f64,
    planners_seen: usize,
    planner_status_hz: f64,
    dashboard: Option<DashboardCost>,
    /// The planners' own counts of operator commands they did not answer.
    refused: Option<PlannerRefusals>,
}

/// Operator commands the planners received but did not act on, summed over cells.
#[derive(Default)]
struct PlannerRefusals {
    accepted: u64,
    stale: u64,
    out_of_order: u64,
}

/// What one dashboard watching every cell cost.
struct DashboardCost {
    cpu_percent: f64,
    robots: u64,
    dropped: u64,
    unreadable: u64,
}

/// The CPU seconds all of `nodes` have used (none for no nodes).
fn total_cpu_seconds(nodes: &[NodeProcess]) -> Option<f64> {
    if nodes.is_empty() {
        return None;
    }
    nodes
        .iter()
        .map(|node| node.pid().and_then(cpu_seconds))
        .sum()
}

/// CPU seconds (user + system) the process `pid` has used.
fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces) in parentheses.
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    #[allow(unsafe_code)] // sysconf(3) takes an integer and returns one
    // SAFETY: no memory is involved.
    let per_second = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (per_second > 0.0).then(|| ticks / per_second)
}

/// The numbers in the dashboard's last words ("dashboard stopped: N robots, X frames
/// dropped (queue full), Y payloads unreadable").
fn dashboard_counts(log: &str) -> Option<(u64, u64, u64)> {
    let line = log
        .lines()
        .rev()
        .find(|l| l.contains("dashboard stopped:"))?;
    let numbers: Vec<u64> = line
        .rsplit_once("dashboard stopped:")?
        .1
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    Some((*numbers.first()?, *numbers.get(1)?, *numbers.get(2)?))
}

fn client_config(port: u16) -> Result<zenoh::Config> {
    convey_launch::client_config_for(&format!("tcp/127.0.0.1:{port}"))
}

/// Per robot id, how many status messages arrived while `counting`.
type Tally = Arc<Mutex<HashMap<String, u64>>>;

fn count_status(
    session: &zenoh::Session,
    key: &str,
    tally: Tally,
    counting: Arc<AtomicBool>,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    session
        .declare_subscriber(key)
        .callback(move |sample| {
            if !counting.load(Ordering::Relaxed) {
                return;
            }
            // convey/<robot_id>/...
            if let Some(id) = sample.key_expr().as_str().split('/').nth(1) {
                *lock(&tally).entry(id.to_string()).or_default() += 1;
            }
        })
        .wait()
        .map_err(err)
}

/// Waits until every cell's planner and executor publish their status (a planner
/// process serving 64 robots takes a few seconds to declare them all).
fn wait_until_up(watcher: &zenoh::Session, ids: &[String]) -> Result<()> {
    let always = Arc::new(AtomicBool::new(true));
    let robots: Tally = Arc::default();
    let planners: Tally = Arc::default();
    let _r = count_status(
        watcher,
        "convey/*/robot/status",
        robots.clone(),
        always.clone(),
    )?;
    let _p = count_status(watcher, "convey/*/planner/status", planners.clone(), always)?;
    let up = |t: &Tally| {
        let t = lock(t);
        ids.iter().filter(|id| t.contains_key(*id)).count()
    };
    let limit = Instant::now() + Duration::from_secs(120);
    while up(&robots) < ids.len() || up(&planners) < ids.len() {
        if Instant::now() > limit {
            bail!(
                "not every cell came up within 120 s: {}/{} executors, {}/{} planners",
                up(&robots),
                ids.len(),
                up(&planners),
                ids.len()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(())
}

/// What a cell is made of.
#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum Cells {
    /// The baseline: the same message streams with no work behind them, every cell in
    /// this process (see [`RelayCells`]).
    Relays,
    /// The real programs: a `convey-planner` and a `convey-robot` process per cell.
    #[value(name = "per-cell")]
    Nodes,
    /// One `convey-planner --robots` process for every cell, a `convey-robot`
    /// process per cell.
    OnePlanner,
    /// One `convey-planner --robots` process and one `convey-robot --robots` process
    /// simulating every arm (a stand-in for N arm PCs).
    OnePlannerSimFleet,
    /// Per-cell processes, and one `convey-dashboard` watching every cell.
    #[value(skip)]
    NodesWatched,
}

impl Cells {
    fn name(self) -> &'static str {
        match self {
            Cells::Relays => "relays, in-process (floor)",
            Cells::Nodes => "planner + robot per cell",
            Cells::OnePlanner => "1 planner, robot per cell",
            Cells::OnePlannerSimFleet => "1 planner, 1 sim-fleet",
            Cells::NodesWatched => "per cell + one dashboard",
        }
    }
}

/// Per cell, one session in the planner's place that answers each operator command at
/// once with an executor command, and one in the executor's place that subscribes to
/// those and publishes a robot state at 250 Hz, which the first subscribes to. All in
/// this process, so what is left is the router and zenoh's own cost per message.
struct RelayCells {
    _sessions: Vec<zenoh::Session>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    stop: Arc<AtomicBool>,
    states: Option<std::thread::JoinHandle<()>>,
}

impl RelayCells {
    fn start(ids: &[String], port: u16) -> Result<RelayCells> {
        let mut sessions = Vec::new();
        let mut subscribers = Vec::new();
        let mut state_publishers = Vec::new();
        for id in ids {
            let keys = Keys::new(&RobotId::new(id.clone())?);
            let planner = zenoh::open(client_config(port)?).wait().map_err(err)?;
            let executor = zenoh::open(client_config(port)?).wait().map_err(err)?;
            let publisher = convey_node::control_publisher(&planner, keys.executor_command())
                .wait()
                .map_err(err)?;
            let stream_id = convey_node::new_stream_id();
            subscribers.push(
                planner
                    .declare_subscriber(keys.operator_command())
                    .callback(move |sample| {
                        let Ok(op) = OperatorCommand::decode(&sample.payload().to_bytes()) else {
                            return;
                        };
                        let command = ExecutorCommand {
                            header: Header::now(stream_id, op.header.seq),
                            linear: op.linear,
                            speed_scale: op.speed_scale,
                            operator_seq: op.header.seq,
                            operator_stamp_ns: op.header.stamp_ns,
                            engaged: op.deadman,
                            ..Default::default()
                        };
                        let _ = publisher.put(command.encode()).wait();
                    })
                    .wait()
                    .map_err(err)?,
            );
            subscribers.push(
                planner
                    .declare_subscriber(keys.robot_state())
                    .callback(|_| {})
                    .wait()
                    .map_err(err)?,
            );
            subscribers.push(
                executor
                    .declare_subscriber(keys.executor_command())
                    .callback(|_| {})
                    .wait()
                    .map_err(err)?,
            );
            state_publishers.push(
                convey_node::control_publisher(&executor, keys.robot_state())
                    .wait()
                    .map_err(err)?,
            );
            sessions.push(planner);
            sessions.push(executor);
        }
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = stop.clone();
        let states = std::thread::spawn(move || {
            let mut pacer = convey_node::Pacer::new(Duration::from_millis(4));
            let stream_id = convey_node::new_stream_id();
            let mut seq = 0;
            while !stopping.load(Ordering::Relaxed) {
                seq += 1;
                for publisher in &state_publishers {
                    let state = RobotState {
                        header: Header::now(stream_id, seq),
                        position: [0.5, 0.0, 0.4],
                        orientation: [1.0, 0.0, 0.0, 0.0],
                        last_command_seq: seq,
                        gripper: convey_protocol::wire::GripperState::Absent,
                        ..Default::default()
                    };
                    let _ = publisher.put(state.encode()).wait();
                }
                pacer.wait();
            }
        });
        Ok(RelayCells {
            _sessions: sessions,
            _subscribers: subscribers,
            stop,
            states: Some(states),
        })
    }
}

impl Drop for RelayCells {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.states.take() {
            let _ = t.join();
        }
    }
}

fn measure(n: usize, kind: Cells, args: &Args) -> Result<Row> {
    let port = free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let common = |id: &str| -> Vec<String> {
        [
            "run",
            "--robot-id",
            id,
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--no-multicast",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let _router = NodeProcess::spawn(
        "router",
        "convey-router",
        &["--listen".into(), endpoint.clone(), "--no-multicast".into()],
        true,
    )?;
    if !wait_for_listener(port, Duration::from_secs(20)) {
        bail!("the router did not start");
    }
    let ids: Vec<String> = (0..n)
        .map(|i| format!("scale-{}-{i}", std::process::id()))
        .collect();
    let scene = workspace_root()
        .join("deploy/scenes/paper.toml")
        .display()
        .to_string();
    // The executor processes, and the planner processes (CPU is reported for both).
    let mut nodes = Vec::new();
    let mut planners = Vec::new();
    let mut relays = None;
    let mut dashboard = None;
    let dashboard_log = std::env::temp_dir().join(format!("convey-scale-dashboard-{port}.log"));
    let dashboard_rrd = std::env::temp_dir().join(format!("convey-scale-dashboard-{port}.rrd"));
    if kind == Cells::NodesWatched {
        let mut dashboard_args: Vec<String> = [
            "--robot-id",
            "*",
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--no-multicast",
            "--rerun",
            &format!("save:{}", dashboard_rrd.display()),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        if let Some(hz) = args.dashboard_rate {
            dashboard_args.extend(["--rate".to_string(), hz.to_string()]);
        }
        dashboard = Some(NodeProcess::spawn_logged(
            "dashboard",
            "convey-dashboard",
            &dashboard_args,
            &dashboard_log,
        )?);
    }
    let robot_extra = |robot: &mut Vec<String>| {
        if let Some(file) = &args.robot_config {
            robot.extend(["--config".into(), file.display().to_string()]);
        }
    };
    match kind {
        Cells::OnePlanner | Cells::OnePlannerSimFleet => {
            let mut planner = without_robot_id(common(&ids[0]));
            planner.extend([
                "--scene".into(),
                scene.clone(),
                "--robots".into(),
                ids.join(","),
            ]);
            planners.push(NodeProcess::spawn(
                "planner",
                "convey-planner",
                &planner,
                true,
            )?);
            if kind == Cells::OnePlanner {
                for id in &ids {
                    let mut robot = common(id);
                    robot_extra(&mut robot);
                    nodes.push(NodeProcess::spawn("robot", "convey-robot", &robot, true)?);
                }
            } else {
                let mut robot = without_robot_id(common(&ids[0]));
                robot.extend(["--robots".into(), ids.join(",")]);
                robot_extra(&mut robot);
                nodes.push(NodeProcess::spawn("robots", "convey-robot", &robot, true)?);
            }
        }
        Cells::Nodes | Cells::NodesWatched => {
            for id in &ids {
                let mut planner = common(id);
                planner.extend(["--scene".into(), scene.clone()]);
                planners.push(NodeProcess::spawn(
                    "planner",
                    "convey-planner",
                    &planner,
                    true,
                )?);
                let mut robot = common(id);
                robot_extra(&mut robot);
                nodes.push(NodeProcess::spawn("robot", "convey-robot", &robot, true)?);
            }
        }
        Cells::Relays => relays = Some(RelayCells::start(&ids, port)?),
    }

    let watcher = zenoh::open(client_config(port)?).wait().map_err(err)?;
    let counting = Arc::new(AtomicBool::new(false));
    let robot_tally: Tally = Arc::default();
    let planner_tally: Tally = Arc::default();
    let _robot_status = count_status(
        &watcher,
        "convey/*/robot/status",
        robot_tally.clone(),
        counting.clone(),
    )?;
    let last_planner: Arc<Mutex<HashMap<String, convey_protocol::status::PlannerCounters>>> =
        Arc::default();
    let keep = last_planner.clone();
    let _planner_counters = watcher
        .declare_subscriber("convey/*/planner/status")
        .callback(move |sample| {
            if let Ok(s) =
                convey_protocol::status::PlannerStatus::decode(&sample.payload().to_bytes())
            {
                lock(&keep).insert(s.robot_id, s.counters);
            }
        })
        .wait()
        .map_err(err)?;
    let _planner_status = count_status(
        &watcher,
        "convey/*/planner/status",
        planner_tally.clone(),
        counting.clone(),
    )?;

    if kind != Cells::Relays {
        wait_until_up(&watcher, &ids)?;
    }

    let driver = zenoh::open(client_config(port)?).wait().map_err(err)?;
    let latencies = Arc::new(Mutex::new(Vec::<f64>::new()));
    let received = Arc::new(Mutex::new(0u64));
    // The answers counted: to operator commands stamped in [from, to) (wall ns), so
    // one sent just before the window is not counted and one answered just after
    // it is.
    let window_ns = Arc::new((AtomicU64::new(u64::MAX), AtomicU64::new(u64::MAX)));
    let (sink, got, window) = (latencies.clone(), received.clone(), window_ns.clone());
    let _commands = driver
        .declare_subscriber("convey/*/executor/command")
        .callback(move |sample| {
            let now = convey_protocol::clock::now_ns();
            if let Ok(c) = ExecutorCommand::decode(&sample.payload().to_bytes())
                && c.operator_stamp_ns >= window.0.load(Ordering::Relaxed)
                && c.operator_stamp_ns < window.1.load(Ordering::Relaxed)
            {
                lock(&sink).push(now.saturating_sub(c.operator_stamp_ns) as f64 / 1000.0);
                *lock(&got) += 1;
            }
        })
        .wait()
        .map_err(err)?;
    let mut publishers = Vec::new();
    for id in &ids {
        let keys = Keys::new(&RobotId::new(id.clone())?);
        publishers.push(
            convey_node::control_publisher(&driver, keys.operator_command())
                .wait()
                .map_err(err)?,
        );
    }

    // Every cell's operator stream, spread evenly over the period as independent
    // operators would be; pushes back and forth along x so no arm hits its limits.
    let period = Duration::from_secs_f64(1.0 / args.rate);
    let slot = period / n as u32;
    let stream_id = convey_node::new_stream_id();
    let warmup = Duration::from_secs(3);
    let total = warmup + Duration::from_secs_f64(args.seconds);
    let start = Instant::now();
    let mut next = start;
    let mut seq = 0u64;
    let mut sent_measured = 0u64;
    let mut measured_from = None;
    let mut dashboard_cpu_from = None;
    let mut nodes_cpu_from = None;
    let mut planners_cpu_from = None;
    while start.elapsed() < total {
        seq += 1;
        let t = start.elapsed().as_secs_f64();
        let x = if ((t / 1.5) as u64).is_multiple_of(2) {
            0.15
        } else {
            -0.15
        };
        if measured_from.is_none() && start.elapsed() >= warmup {
            measured_from = Some(Instant::now());
            dashboard_cpu_from = total_cpu_seconds(dashboard.as_slice());
            nodes_cpu_from = total_cpu_seconds(&nodes);
            planners_cpu_from = total_cpu_seconds(&planners);
            window_ns
                .0
                .store(convey_protocol::clock::now_ns(), Ordering::Relaxed);
            counting.store(true, Ordering::Relaxed);
        }
        for publisher in &publishers {
            let command = OperatorCommand {
                header: Header::now(stream_id, seq),
                linear: [x, 0.0, 0.0],
                deadman: true,
                ..Default::default()
            };
            publisher.put(command.encode()).wait().map_err(err)?;
            if measured_from.is_some() {
                sent_measured += 1;
            }
            next += slot;
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
        }
    }
    window_ns
        .1
        .store(convey_protocol::clock::now_ns(), Ordering::Relaxed);
    counting.store(false, Ordering::Relaxed);
    let window = measured_from
        .map(|t| t.elapsed().as_secs_f64())
        .unwrap_or(args.seconds);
    // % of a core over the measured window.
    let cpu_percent = |processes: &[NodeProcess], from: Option<f64>| {
        total_cpu_seconds(processes)
            .zip(from)
            .map(|(to, from)| (to - from) / window * 100.0)
    };
    let dashboard_cpu = cpu_percent(dashboard.as_slice(), dashboard_cpu_from);
    let planners_cpu = cpu_percent(&planners, planners_cpu_from).map(|total| total / n as f64);
    let cell_cpu = cpu_percent(&nodes, nodes_cpu_from)
        .zip(planners_cpu)
        .map(|(robots, planners)| robots / n as f64 + planners);
    // Answers to the last commands still on their way.
    std::thread::sleep(Duration::from_millis(300));

    let mut l = lock(&latencies).clone();
    l.sort_by(|a, b| a.total_cmp(b));
    let pick = |p: f64| {
        l.get(((l.len().max(1) - 1) as f64 * p).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let per_cell_hz = |tally: &Tally| {
        let t = lock(tally);
        let seen = ids.iter().filter(|id| t.contains_key(*id)).count();
        let min = ids
            .iter()
            .map(|id| t.get(id).copied().unwrap_or(0) as f64 / window)
            .fold(f64::INFINITY, f64::min);
        (seen, min)
    };
    let (robots_seen, robot_status_hz) = per_cell_hz(&robot_tally);
    let (planners_seen, planner_status_hz) = per_cell_hz(&planner_tally);
    let received = *lock(&received);
    let mut row = Row {
        p50: pick(0.5),
        p99: pick(0.99),
        max: l.last().copied().unwrap_or(f64::NAN),
        mean: l.iter().sum::<f64>() / l.len().max(1) as f64,
        lost: 1.0 - received as f64 / sent_measured.max(1) as f64,
        robots_seen,
        robot_status_hz,
        planners_seen,
        planner_status_hz,
        cell_cpu,
        planner_cpu: planners_cpu,
        dashboard: None,
        refused: (kind != Cells::Relays).then(|| {
            lock(&last_planner)
                .values()
                .fold(PlannerRefusals::default(), |mut sum, c| {
                    sum.accepted += c.operator_commands;
                    sum.stale += c.dropped_stale;
                    sum.out_of_order += c.dropped_out_of_order;
                    sum
                })
        }),
    };
    if let Some(mut d) = dashboard {
        d.signal(libc::SIGTERM);
        let _ = d.wait(Duration::from_secs(10));
        let log = std::fs::read_to_string(&dashboard_log).unwrap_or_default();
        let (robots, dropped, unreadable) = dashboard_counts(&log).unwrap_or_default();
        row.dashboard = Some(DashboardCost {
            cpu_percent: dashboard_cpu.unwrap_or(f64::NAN),
            robots,
            dropped,
            unreadable,
        });
        let _ = std::fs::remove_file(&dashboard_log);
        let _ = std::fs::remove_file(&dashboard_rrd);
    }
    drop(relays);
    nodes.append(&mut planners);
    for node in &nodes {
        node.signal(libc::SIGTERM);
    }
    for node in &mut nodes {
        if node.wait(Duration::from_secs(5)).is_none() {
            node.kill();
        }
    }
    Ok(row)
}

/// The value behind `m`, even if a thread panicked while holding it (the benchmark
/// only reads counters).
fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A node's arguments without `--robot-id ID`: a process given `--robots` refuses it.
fn without_robot_id(mut args: Vec<String>) -> Vec<String> {
    if let Some(at) = args.iter().position(|a| a == "--robot-id") {
        args.drain(at..(at + 2).min(args.len()));
    }
    args
}
