//! `convey-dashboard`: the dashboard of one robot (`--robot-id ID`) or of every robot
//! it sees (`--robot-id '*'`), from the public keys over zenoh — planner statuses,
//! robot states, executor statuses and the nodes' liveliness — drawn with the nodes'
//! own conversions, one tab per robot, and served to any number of rerun viewers
//! (`--rerun serve`, the default), and with `--web` to browsers through rerun's web
//! viewer, served from here. It is an ordinary subscriber: it never sends
//! anything a node acts on, its callbacks never wait (a full queue drops a dashboard
//! frame and counts it), and bad payloads are counted and shown, never fatal.

mod intake;
mod pace;
#[cfg(feature = "web")]
mod web;

use anyhow::{Context, Result};
use clap::Parser;
use convey_arm::ArmModel;
use convey_node::{self as node, ZenohArgs};
use convey_protocol::keys::Robots;
use convey_viz::{FleetLog, RerunTarget};
use std::time::{Duration, Instant};

/// Where `--web` serves the viewer unless told otherwise: this machine only.
const DEFAULT_WEB: &str = "127.0.0.1:9090";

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
    /// Also serve rerun's web viewer at ADDR:PORT (default 127.0.0.1:9090); the page
    /// address printed opens straight onto this dashboard's stream. Needs --rerun
    /// serve[:ADDR:PORT].
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = DEFAULT_WEB)]
    web: Option<std::net::SocketAddr>,
    /// Each robot's status and state are drawn at most this often (Hz); the newest
    /// is always drawn, events never thinned. A browser viewer drawing in software
    /// keeps up only at low rates.
    #[arg(long, value_name = "HZ", default_value_t = 10.0, value_parser = rate)]
    rate: f64,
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

fn rate(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(hz) if (0.5..=1000.0).contains(&hz) => Ok(hz),
        _ => Err(format!(
            "expected a rate between 0.5 and 1000 Hz, got {text:?}"
        )),
    }
}

/// The stream for `target` (never off: a dashboard that draws nowhere is a mistake).
fn stream(
    builder: rerun::RecordingStreamBuilder,
    target: &RerunTarget,
) -> Result<rerun::RecordingStream> {
    convey_viz::open_stream(builder, target)?
        .context("--rerun off: a dashboard needs somewhere to draw")
}

/// The stream, and with `--web` the web viewer's page onto it.
fn open(cli: &Cli) -> Result<(rerun::RecordingStream, Option<String>)> {
    let builder = rerun::RecordingStreamBuilder::new("convey-dashboard");
    let Some(web) = cli.web else {
        return Ok((stream(builder, &cli.rerun)?, None));
    };
    let RerunTarget::Serve(served) = cli.rerun else {
        anyhow::bail!(
            "--web opens a browser onto the stream this dashboard serves: it needs --rerun serve[:ADDR:PORT] (the default), not {}",
            cli.rerun
        );
    };
    web_viewer(builder, web, served)
}

#[cfg(feature = "web")]
fn web_viewer(
    builder: rerun::RecordingStreamBuilder,
    web: std::net::SocketAddr,
    served: std::net::SocketAddr,
) -> Result<(rerun::RecordingStream, Option<String>)> {
    let rec = convey_viz::serve(builder, served, web::origins(web))?;
    let page = web::start(web, served)?;
    Ok((rec, Some(page)))
}

#[cfg(not(feature = "web"))]
fn web_viewer(
    _builder: rerun::RecordingStreamBuilder,
    _web: std::net::SocketAddr,
    _served: std::net::SocketAddr,
) -> Result<(rerun::RecordingStream, Option<String>)> {
    anyhow::bail!(
        "this convey-dashboard was built without the web viewer (feature `web`, on by default): rebuild it with default features, or open the stream in a native viewer"
    )
}

fn run(cli: Cli) -> Result<()> {
    let (rec, page) = open(&cli).context("starting the dashboard's recording")?;
    if let Some(page) = &page {
        println!("web viewer: open {page}");
    }
    let session = zenoh::open(cli.zenoh.to_config()?)
        .wait()
        .map_err(convey_node::zenoh_error)?;
    // Twice the drawing rate: the pace below still finds a state newer than the
    // last drawn whenever one is due.
    let (intake, events) = intake::Intake::start(&session, &cli.robot_id, 2.0 * cli.rate)?;
    let stop = node::stop_flag()?;
    let mut fleet = FleetLog::new(rec, cli.arm);
    let started = Instant::now();
    let mut last_count = Instant::now();
    let mut shown_dropped = 0;
    let mut pace = pace::Pace::new(cli.rate);
    let wait = pace.period().min(Duration::from_millis(200));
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
        match events.recv_timeout(wait) {
            Ok(intake::Incoming::Robot { robot_id, event }) => {
                if let Some(event) = pace.offer(robot_id.as_str(), event, Instant::now()) {
                    draw(&mut fleet, robot_id.as_str(), event);
                }
            }
            Ok(intake::Incoming::Note { warning, text }) => {
                let _ = fleet.note(warning, &text);
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        pace.due(Instant::now(), |robot_id, event| {
            draw(&mut fleet, robot_id, event)
        });
        if last_count.elapsed() >= Duration::from_secs(1) {
            let dropped = intake.dropped() + intake.unreadable();
            if dropped != shown_dropped {
                let _ = fleet.dropped(dropped);
                shown_dropped = dropped;
            }
            last_count = Instant::now();
        }
    }
    // The newest frames still waiting are drawn before the end.
    pace.due(Instant::now() + pace.period(), |robot_id, event| {
        draw(&mut fleet, robot_id, event)
    });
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

/// Logs one robot's frame; a failure is reported, never fatal.
fn draw(fleet: &mut FleetLog, robot_id: &str, event: convey_viz::Event) {
    if let Err(e) = fleet.log(robot_id, event) {
        tracing::warn!("dashboard: {e}");
    }
}

use zenoh::Wait;
