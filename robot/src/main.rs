//! `convey-robot`: the executor next to the arm. Receives blended velocity commands
//! from the planner, enforces the watchdog and the Cartesian limits, drives the
//! backend and publishes the robot state.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use convey_common::keys::RobotId;
use convey_common::keys::{Keys, Node};
use convey_common::node::{self, NodeArgs, PeerWatch, RateLimitedWarning};
use convey_common::wire;
use convey_robot::backend::ArmBackend;
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, Requests};
use convey_robot::rtde::arm::RtdeArm;
use convey_robot::sim;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use zenoh::Wait;

#[derive(Parser)]
#[command(
    name = "convey-robot",
    version,
    about = "convey executor: drives the arm from the planner's commands, safely"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the executor.
    Run {
        #[command(flatten)]
        node: NodeArgs,
        /// Which arm to drive.
        #[arg(long, value_enum, default_value = "sim")]
        backend: BackendKind,
        /// The UR controller's address for `--backend rtde` (overrides `rtde.host`).
        #[arg(long)]
        controller: Option<String>,
    },
    /// Simulate a UR controller on its standard ports (RTDE, dashboard, scripts).
    Ursim(convey_robot::ursim::UrSimArgs),
    /// Run the control loop for a while with an in-process command stream and count
    /// deadline misses (sim backend, or a UR controller with --controller).
    LoopBench(convey_robot::loop_bench::LoopBenchArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BackendKind {
    /// Kinematic UR10 / UR10e (joint integration at the control rate).
    Sim,
    /// A UR controller over RTDE (a real one, or `convey-robot ursim`); see the
    /// `[rtde]` config section.
    Rtde,
}

const HOMING_TIMEOUT: Duration = Duration::from_secs(30);

static BAD_COMMANDS: RateLimitedWarning =
    RateLimitedWarning::new("executor command refused", Duration::from_secs(2));

fn main() -> std::process::ExitCode {
    if let Err(e) = node::prefer_lean_runtime(1) {
        return node::exit_with("convey-robot", Err(e.into()));
    }
    node::init_logging();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            node,
            backend,
            controller,
        } => run(node, backend, controller),
        Command::Ursim(args) => convey_robot::ursim::run(args),
        Command::LoopBench(args) => convey_robot::loop_bench::run(args),
    };
    node::exit_with(
        "convey-robot",
        result.map(|()| std::process::ExitCode::SUCCESS),
    )
}

fn run(args: NodeArgs, backend: BackendKind, controller: Option<String>) -> Result<()> {
    if args.show_default_config {
        return node::show_default_config::<RobotConfig>();
    }
    let mut config: RobotConfig = node::load_config(args.config.as_deref())?;
    if let Some(host) = controller {
        config.rtde.host = host;
    }
    config.validate().context("invalid robot config")?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(serve(args, backend, config))
}

async fn serve(args: NodeArgs, backend: BackendKind, config: RobotConfig) -> Result<()> {
    let keys = Keys::new(&args.robot_id);
    let session = args.zenoh.open().await?;
    let peers = PeerWatch::start(&session, &keys, Node::Robot).await?;
    let gate = Arc::new(CommandGate::new(Duration::from_secs_f64(
        config.watchdog_timeout_ms / 1000.0,
    )));

    let subscriber_gate = gate.clone();
    let _commands = session
        .declare_subscriber(keys.executor_command())
        .callback(move |sample| {
            let payload = sample.payload().to_bytes();
            if let Err(rejection) = subscriber_gate.offer(&payload, wire::now_ns(), Instant::now())
            {
                BAD_COMMANDS.warn(&rejection);
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;

    let state_publisher = node::control_publisher(&session, keys.robot_state())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;

    let chain = config.chain()?;
    let home = config.home_joints(&chain)?;
    let arm: Box<dyn ArmBackend> = match backend {
        BackendKind::Sim => Box::new(sim::SimArm::new(&chain, home)),
        BackendKind::Rtde => Box::new(RtdeArm::start(&config.rtde, &chain)?),
    };
    let backend_name = arm.name();
    tracing::info!(
        "robot {} up: backend {}, {} Hz control, {} Hz state, watchdog {} ms",
        args.robot_id,
        arm.name(),
        config.rate_hz,
        config.state_rate_hz,
        config.watchdog_timeout_ms
    );
    let executor = Executor {
        backend: arm,
        controller: config.controller(chain, home),
        gate: gate.clone(),
        rate_hz: config.rate_hz,
        state_rate_hz: config.state_rate_hz,
        session: node::new_session_id(),
        priority: config.control_thread_priority,
    };
    let requests = Arc::new(Requests::default());
    let report = Arc::new(LoopReport::default());
    let loop_requests = requests.clone();
    let loop_report = report.clone();
    let recorder =
        convey_viz::Recorder::start(&args.rerun, "robot", &args.recording_id(), config.arm)
            .context("starting the rerun recording")?;
    let control = std::thread::Builder::new()
        .name("control".into())
        .spawn(move || {
            // The recorder's queue never blocks; it is flushed when this thread ends.
            executor.run(&loop_requests, &loop_report, |state| {
                if let Some(r) = &recorder {
                    r.send(convey_viz::Event::Robot(*state));
                }
                if let Err(e) = state_publisher.put(state.encode()).wait() {
                    tracing::debug!("robot state not sent: {e}");
                }
            })
        })
        .context("starting the control thread")?;

    let home = session
        .declare_queryable(keys.robot_home())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let status_key = keys.robot_status();
    let robot_id = args.robot_id.clone();
    let mut status_timer = tokio::time::interval(Duration::from_millis(200));
    let shutdown = node::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = status_timer.tick() => publish_status(&session, &status_key, &robot_id, &gate, &peers, &report, backend_name).await,
            query = home.recv_async() => {
                let Ok(query) = query else { break };
                requests.home.store(true, Ordering::Relaxed);
                let deadline = Instant::now() + HOMING_TIMEOUT;
                while requests.home.load(Ordering::Relaxed) && Instant::now() < deadline {
                    tokio::time::sleep(Duration::from_millis(2)).await;
                }
                let reply = if requests.home.load(Ordering::Relaxed) {
                    query.reply_err(format!("the arm did not reach home within {} s", HOMING_TIMEOUT.as_secs())).await
                } else {
                    query.reply(keys.robot_home(), r#"{"homed":true}"#).await
                };
                if let Err(e) = reply {
                    tracing::warn!("home reply failed: {e}");
                }
            }
        }
    }
    tracing::info!("stopping the arm");
    requests.shutdown.store(true, Ordering::Relaxed);
    let joined = tokio::task::spawn_blocking(move || control.join()).await;
    if !matches!(joined, Ok(Ok(()))) {
        tracing::error!("the control thread ended abnormally");
    }
    let c = gate.counters();
    tracing::info!(
        "arm at rest; commands accepted {}, bad {}, stale {}, out of order {}",
        c.accepted,
        c.bad_payloads,
        c.dropped_stale,
        c.dropped_out_of_order
    );
    session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

async fn publish_status(
    session: &zenoh::Session,
    key: &str,
    robot: &RobotId,
    gate: &CommandGate,
    peers: &PeerWatch,
    report: &LoopReport,
    backend: &str,
) {
    let refusal = report
        .refusal
        .lock()
        .ok()
        .and_then(|r| *r)
        .map(|r| r.as_str());
    let manipulability = report.manipulability.lock().map(|m| *m).unwrap_or(f64::NAN);
    let status = serde_json::json!({
        "robot_id": robot.as_str(),
        "stamp_ns": wire::now_ns(),
        "backend": backend,
        "motion_refused": refusal,
        "manipulability": manipulability.is_finite().then_some(manipulability),
        "control_ticks": report.ticks.load(Ordering::Relaxed),
        "deadline_misses": report.deadline_misses.load(Ordering::Relaxed),
        "backend_errors": report.backend_errors.load(Ordering::Relaxed),
        "counters": gate.counters(),
        "peers": peers.peers(),
    });
    if let Err(e) = session.put(key, status.to_string()).await {
        tracing::debug!("robot status not sent: {e}");
    }
}
