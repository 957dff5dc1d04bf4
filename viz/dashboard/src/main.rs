//! `convey-dashboard`: the dashboard of one robot (`--robot-id ID`) or of every robot
//! it sees (`--robot-id '*'`), from the public keys over zenoh — planner statuses,
//! robot states, executor statuses and the nodes' liveliness — drawn with the nodes'
//! own conversions, one tab per robot, and served to any number of rerun viewers
//! (`--rerun serve`, the default). It is an ordinary subscriber: it never sends
//! anything a node acts on, its callbacks never wait (a full queue drops a dashboard
//! frame and counts it), and bad payloads are counted and shown, never fatal.

mod intake;

use anyhow::{Context, Result};
use clap::Parser;
use convey_arm::ArmModel;
use convey_node::{self as node, ZenohArgs};
use convey_protocol::keys::Robots;
use convey_viz::{FleetLog, RerunTarget};
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "convey-dashboard",
    version,
    about = "convey dashboard: one robot or a fleet, served to rerun viewers"
)]
struct Cli {
    /// Where and how to talk (the nodes' zenoh options).
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// The robot to show, or `*` for every robot seen (added as they appear).
    #[arg(long, default_value = "ur10", value_parser = clap::value_parser!(Robots))]
    robot_id: Robots,
    /// Where the dashboard goes: serve[:ADDR:PORT] (default, 127.0.0.1:9877),
    /// save:PATH, spawn or connect[:URL].
    #[arg(long, default_value = "serve", value_name = "TARGET")]
    rerun: RerunTarget,
    /// The arm drawn for every robot.
    #[arg(long, value_enum, default_value = "ur10")]
    arm: ArmModel,
    /// Stop after this many seconds (default: on SIGINT/SIGTERM).
    #[arg(long, value_name = "S")]
    seconds: Option<f64>,
}

fn main() -> std::process::ExitCode {
    if let Err(e) = node::prefer_lean_runtime(1) {
        return node::exit_with("convey-dashboard", Err(e.into()));
    }
    node::init_logging();
    let cli = Cli::parse();
    node::exit_with(
        "convey-dashboard",
        run(cli).map(|()| std::process::ExitCode::SUCCESS),
    )
}

/// The stream for `target` (never off: a dashboard that draws nowhere is a mistake).
fn stream(target: &RerunTarget) -> Result<rerun::RecordingStream> {
    let builder = rerun::RecordingStreamBuilder::new("convey-dashboard");
    convey_viz::open_stream(builder, target)?
        .context("--rerun off: a dashboard needs somewhere to draw")
}

fn run(cli: Cli) -> Result<()> {
    let rec = stream(&cli.rerun).context("starting the dashboard's recording")?;
    let session = zenoh::open(cli.zenoh.to_config()?)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let (intake, events) = intake::Intake::start(&session, &cli.robot_id)?;
    let stop = node::stop_flag()?;
    let mut fleet = FleetLog::new(rec, cli.arm);
    let started = Instant::now();
    let mut last_count = Instant::now();
    let mut shown_dropped = 0;
    tracing::info!(
        "dashboard of {} up",
        match &cli.robot_id {
            Robots::All => "every robot".to_string(),
            Robots::One(id) => format!("robot {id}"),
        }
    );
    loop {
        if stop.load(std::sync::atomic::Ordering::Relaxed)
            || cli
                .seconds
                .is_some_and(|s| started.elapsed().as_secs_f64() >= s)
        {
            break;
        }
        match events.recv_timeout(Duration::from_millis(200)) {
            Ok(intake::Incoming::Robot { robot_id, event }) => {
                if let Err(e) = fleet.log(robot_id.as_str(), event) {
                    tracing::warn!("dashboard: {e}");
                }
            }
            Ok(intake::Incoming::Note { warning, text }) => {
                let _ = fleet.note(warning, &text);
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if last_count.elapsed() >= Duration::from_secs(1) {
            let dropped = intake.dropped() + intake.unreadable();
            if dropped != shown_dropped {
                let _ = fleet.dropped(dropped);
                shown_dropped = dropped;
            }
            last_count = Instant::now();
        }
    }
    let _ = fleet.finish();
    tracing::info!(
        "dashboard stopped: {} robots, {} frames dropped (queue full), {} payloads unreadable",
        fleet.robots().count(),
        intake.dropped(),
        intake.unreadable()
    );
    drop(intake);
    let _ = fleet
        .stream()
        .flush_with_timeout(convey_viz::FINISH_DEADLINE);
    let _ = session.close().wait();
    Ok(())
}

use zenoh::Wait;
