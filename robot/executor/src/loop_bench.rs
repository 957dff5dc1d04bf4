//! `convey-robot loop-bench`: the executor's control loop for a fixed time with an
//! in-process command stream (100 Hz, a sweep across the scene, as the planner would
//! send), counting ticks that missed their deadline. No network between planner and
//! executor, so what is measured is the loop and its backend.

use anyhow::Result;
use convey_protocol::wire::{ExecutorCommand, Header};
use convey_robot::backend::ArmBackend;
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, Requests};
use convey_robot::rtde_backend::RtdeArm;
use convey_robot::sim::SimArm;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// `convey-robot loop-bench`'s options.
#[derive(Clone, Debug, clap::Args)]
pub struct LoopBenchArgs {
    /// How long to run (s).
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// Drive the UR controller at this address over RTDE instead of the sim backend.
    #[arg(long)]
    pub controller: Option<String>,
    /// Arm model (for the sim backend and the URDF).
    #[arg(long, value_enum, default_value = "ur10")]
    pub arm: convey_arm::ArmModel,
    /// Run the control thread at this SCHED_FIFO priority (1–99).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub priority: Option<i32>,
    /// The executor's configuration (e.g. with `[[obstacles]]` and a gripper); `--arm`
    /// and `--controller` override its arm and controller address.
    #[arg(long, value_name = "FILE")]
    pub config: Option<std::path::PathBuf>,
}

/// Runs the loop with an in-process command stream and reports deadline misses.
pub fn run(args: LoopBenchArgs) -> Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        anyhow::bail!("--seconds must be > 0");
    }
    let mut config: RobotConfig = convey_node::load_config(args.config.as_deref())?;
    config.validate()?;
    config.arm = args.arm;
    if let Some(host) = &args.controller {
        config.rtde.host = host.clone();
    }
    let chain = config.chain()?;
    let home = config.home_joints(&chain)?;
    let backend: Box<dyn ArmBackend> = match &args.controller {
        None => Box::new(SimArm::new(&chain, home).with_gripper(config.gripper.tool_output())),
        Some(_) => Box::new(RtdeArm::start(
            &config.rtde,
            &chain,
            config.gripper.tool_output(),
        )?),
    };
    let name = backend.name();
    let (gate, watchdog) =
        CommandGate::new(Duration::from_secs_f64(config.watchdog_timeout_ms / 1000.0));
    let executor = Executor {
        priority: args.priority,
        ..Executor::from_config(backend, &config, chain, home, 1)
    };
    let requests = Arc::new(Requests::default());
    let report = Arc::new(LoopReport::default());
    let (r, p) = (requests.clone(), report.clone());
    let control = std::thread::Builder::new()
        .name("control".into())
        .spawn(move || executor.run(watchdog, &r, &p, |_| {}))?;
    // Wait for the backend to accept motion (the RTDE backend connects first).
    let ready = Instant::now();
    while report.refusal().is_some() {
        if ready.elapsed() > Duration::from_secs(10) {
            requests.shutdown.store(true, Ordering::Relaxed);
            anyhow::bail!("the {name} backend did not accept motion within 10 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let ticks_before = report.ticks.load(Ordering::Relaxed);
    let misses_before = report.deadline_misses.load(Ordering::Relaxed);
    let errors_before = report.backend_errors.load(Ordering::Relaxed);
    report.worst_lateness_us.store(0, Ordering::Relaxed);
    eprintln!(
        "loop-bench: {name} backend, {} Hz, {} s, {} ...",
        config.rate_hz,
        args.seconds,
        args.priority
            .map_or("normal scheduling".to_string(), |p| format!(
                "SCHED_FIFO {p}"
            ))
    );
    let start = Instant::now();
    let mut seq = 0;
    while start.elapsed().as_secs_f64() < args.seconds {
        seq += 1;
        let t = start.elapsed().as_secs_f64();
        let command = ExecutorCommand {
            header: Header::now(7, seq),
            linear: [0.0, 0.15 * (t * 0.8).sin(), 0.05 * (t * 0.5).cos()],
            angular: [0.0, 0.0, 0.2 * (t * 0.6).sin()],
            operator_seq: seq,
            operator_stamp_ns: convey_protocol::clock::now_ns(),
            engaged: true,
            ..Default::default()
        };
        if let Err(e) = gate.offer(
            &command.encode(),
            convey_protocol::clock::now_ns(),
            Instant::now(),
        ) {
            tracing::warn!("bench command refused: {e}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let ticks = report.ticks.load(Ordering::Relaxed) - ticks_before;
    let misses = report.deadline_misses.load(Ordering::Relaxed) - misses_before;
    let worst = report.worst_lateness_us.load(Ordering::Relaxed);
    let errors = report.backend_errors.load(Ordering::Relaxed) - errors_before;
    requests.shutdown.store(true, Ordering::Relaxed);
    let _ = control.join();
    println!(
        "{name} ({}): {ticks} ticks in {:.1} s ({:.1} Hz), deadline misses {misses} ({:.3} %), worst lateness {:.2} ms, backend errors {errors}",
        args.priority
            .map_or("normal".to_string(), |p| format!("fifo {p}")),
        args.seconds,
        ticks as f64 / args.seconds,
        100.0 * misses as f64 / ticks.max(1) as f64,
        worst as f64 / 1000.0
    );
    Ok(())
}
