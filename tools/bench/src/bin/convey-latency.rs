//! Latency benchmark: joystick publish → executor receives the blended command,
//! through the planner process, on loopback, at 100 and 500 Hz; measured in the same
//! run as a raw zenoh two-hop relay process that does no work (the floor).
//!
//! `cargo build --release --workspace --bins && ./target/release/convey-latency`

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use convey_launch::{NodeProcess, Topology, endpoint};
use convey_protocol::keys::{Keys, RobotId};
use convey_protocol::wire::{ExecutorCommand, Header, OperatorCommand, RobotState};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

#[derive(Parser)]
#[command(name = "convey-latency")]
struct Args {
    #[command(subcommand)]
    command: Option<Sub>,
    /// Commands per rate and path.
    #[arg(long, default_value_t = 10_000)]
    count: usize,
    /// Publish rates (Hz).
    #[arg(long, value_delimiter = ',', default_value = "100,500")]
    rates: Vec<f64>,
}

#[derive(Subcommand)]
enum Sub {
    /// Internal: the floor — republish operator commands as executor commands, no work.
    Relay {
        #[arg(long)]
        robot_id: RobotId,
        #[arg(long)]
        listen: String,
    },
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

fn main() -> Result<()> {
    let args = Args::parse();
    if let Some(Sub::Relay { robot_id, listen }) = args.command {
        return relay(&robot_id, &listen);
    }
    let floor_topology = Topology::new(&format!("latency-floor-{}", std::process::id()))?;
    let planner_topology = Topology::new(&format!("latency-planner-{}", std::process::id()))?;
    let self_exe = std::env::current_exe()?;
    let relay_child = std::process::Command::new(&self_exe)
        .args([
            "relay",
            "--robot-id",
            &floor_topology.robot_id,
            "--listen",
            &endpoint(floor_topology.planner_port),
        ])
        .stdin(std::process::Stdio::null())
        .spawn()
        .context("starting the relay")?;
    let _relay = ChildGuard(relay_child);
    let _planner = NodeProcess::spawn(
        "planner",
        "convey-planner",
        &planner_topology.planner_args(&[]),
        true,
    )?;
    std::thread::sleep(Duration::from_secs(2));

    println!(
        "joystick → executor latency on loopback (µs), {} commands per row",
        args.count
    );
    println!(
        "{:<22} {:>6} {:>9} {:>9} {:>9} {:>9} {:>7}",
        "path", "Hz", "p50", "p99", "max", "mean", "lost"
    );
    for &rate in &args.rates {
        for (name, topology, through_planner) in [
            ("raw 2-hop relay", &floor_topology, false),
            ("through planner", &planner_topology, true),
        ] {
            let r = measure(topology, through_planner, rate, args.count)?;
            println!(
                "{:<22} {:>6.0} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>7}",
                name, rate, r.p50, r.p99, r.max, r.mean, r.lost
            );
        }
    }
    Ok(())
}

struct ChildGuard(std::process::Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn relay(robot_id: &RobotId, listen: &str) -> Result<()> {
    let keys = Keys::new(robot_id);
    let mut config = zenoh::Config::default();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .map_err(err)?;
    config
        .insert_json5("listen/endpoints", &serde_json::to_string(&[listen])?)
        .map_err(err)?;
    let session = zenoh::open(config).wait().map_err(err)?;
    let publisher = convey_node::control_publisher(&session, keys.executor_command())
        .wait()
        .map_err(err)?;
    let _sub = session
        .declare_subscriber(keys.operator_command())
        .callback(move |sample| {
            let _ = publisher
                .put(sample.payload().to_bytes().into_owned())
                .wait();
        })
        .wait()
        .map_err(err)?;
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

struct Figures {
    p50: f64,
    p99: f64,
    max: f64,
    mean: f64,
    lost: usize,
}

fn measure(topology: &Topology, through_planner: bool, rate: f64, count: usize) -> Result<Figures> {
    let keys = Keys::new(&RobotId::new(topology.robot_id.clone())?);
    let session = zenoh::open(topology.client_config()?).wait().map_err(err)?;
    let latencies = Arc::new(Mutex::new(Vec::with_capacity(count)));
    let sink = latencies.clone();
    let _sub = session
        .declare_subscriber(keys.executor_command())
        .callback(move |sample| {
            let now = convey_protocol::clock::now_ns();
            let bytes = sample.payload().to_bytes();
            let sent = if through_planner {
                ExecutorCommand::decode(&bytes)
                    .map(|c| c.operator_stamp_ns)
                    .ok()
            } else {
                OperatorCommand::decode(&bytes)
                    .map(|c| c.header.stamp_ns)
                    .ok()
            };
            if let (Some(sent), Ok(mut l)) = (sent, sink.lock())
                && sent > 0
            {
                l.push(now.saturating_sub(sent) as f64 / 1000.0);
            }
        })
        .wait()
        .map_err(err)?;
    let operator = convey_node::control_publisher(&session, keys.operator_command())
        .wait()
        .map_err(err)?;
    let state = convey_node::control_publisher(&session, keys.robot_state())
        .wait()
        .map_err(err)?;
    let stream_id = convey_node::new_stream_id();
    let period = Duration::from_secs_f64(1.0 / rate);
    // Let the routes settle, feeding the planner a robot state meanwhile.
    let warmup = (rate * 1.0) as usize;
    let mut next = Instant::now();
    let mut state_seq = 0u64;
    for i in 0..(warmup + count) {
        if i == warmup
            && let Ok(mut l) = latencies.lock()
        {
            l.clear();
        }
        if i % ((rate / 250.0).ceil() as usize).max(1) == 0 {
            state_seq += 1;
            let s = RobotState {
                header: Header::now(stream_id, state_seq),
                position: [0.3, 0.0, 0.4],
                orientation: [1.0, 0.0, 0.0, 0.0],
                gripper: convey_protocol::wire::GripperState::Absent,
                ..Default::default()
            };
            state.put(s.encode()).wait().map_err(err)?;
        }
        let command = OperatorCommand {
            header: Header::now(stream_id, i as u64 + 1),
            linear: [0.2, 0.05 * ((i as f64) * 0.01).sin(), 0.0],
            deadman: true,
            ..Default::default()
        };
        operator.put(command.encode()).wait().map_err(err)?;
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
    }
    std::thread::sleep(Duration::from_millis(300));
    let mut l = latencies.lock().map(|l| l.clone()).unwrap_or_default();
    l.sort_by(|a, b| a.total_cmp(b));
    let pick = |p: f64| {
        l.get(((l.len().max(1) - 1) as f64 * p).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let figures = Figures {
        p50: pick(0.5),
        p99: pick(0.99),
        max: l.last().copied().unwrap_or(f64::NAN),
        mean: l.iter().sum::<f64>() / l.len().max(1) as f64,
        lost: count.saturating_sub(l.len()),
    };
    drop(session);
    Ok(figures)
}
