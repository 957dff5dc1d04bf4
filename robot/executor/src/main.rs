//! `convey-robot`: the executor next to the arm. Receives blended velocity commands
//! from the planner, enforces the watchdog and the Cartesian limits, drives the
//! backend and publishes the robot state.

mod loop_bench;
mod step_response;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use convey_node::{self as node, NodeArgs, PeerWatch, RateLimitedWarning};
use convey_protocol::hold::HoldRequest;
use convey_protocol::keys::RobotId;
use convey_protocol::keys::{Keys, Node};
use convey_protocol::status::RobotStatus;
use convey_protocol::wire;
use convey_robot::backend::ArmBackend;
use convey_robot::command_gate::{CommandGate, Rejection};
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, Requests};
use convey_robot::rtde_backend::RtdeArm;
use convey_robot::sim;
use convey_ros2::msg::JointState;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use zenoh::Wait;

mod sim_fleet;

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

// Parsed once at start-up, so the size difference between variants costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Run the executor.
    Run {
        #[command(flatten)]
        node: NodeArgs,
        #[command(flatten)]
        recording: convey_viz::RerunArgs,
        #[command(flatten)]
        ros2: node::ros2::Ros2Args,
        #[command(flatten)]
        bag: convey_bag::BagArgs,
        /// Which arm to drive (default: sim, or rtde when --controller is given).
        #[arg(long, value_enum)]
        backend: Option<BackendKind>,
        /// The UR controller's address (overrides `rtde.host`); implies `--backend rtde`.
        #[arg(long)]
        controller: Option<String>,
        /// Simulate these arms in this one process (in place of --robot-id; sim backend,
        /// no recordings): a stand-in for a fleet of arm PCs, e.g. for convey-scale.
        #[arg(
            long,
            value_delimiter = ',',
            value_name = "ID,...",
            conflicts_with = "robot_id"
        )]
        robots: Vec<RobotId>,
    },
    /// Print the running executor's status: one readable line (whether and why the
    /// arm does not move, the planner followed, the gripper), `--follow` for every
    /// one, `--json` for scripts.
    Status(node::status_watch::WatchArgs),
    /// Send the arm home (the configured home joints) and wait until it is there.
    Home(node::status_watch::AskArgs),
    /// Hold the arm at rest, whatever the planner and the stations send, until
    /// `convey-robot release` (a study session's abort holds it too).
    Hold {
        #[command(flatten)]
        ask: node::status_watch::AskArgs,
        /// Why, shown in `robot/status` while the hold lasts.
        #[arg(long, default_value = "held by convey-robot hold")]
        reason: String,
    },
    /// Let a held arm move again.
    Release(node::status_watch::AskArgs),
    /// Run the control loop for a while with an in-process command stream and count
    /// deadline misses (sim backend, or a UR controller with --controller).
    LoopBench(loop_bench::LoopBenchArgs),
    /// Simulate the control tick's response to a step in the commanded speed, then a
    /// stop, on the kinematic arm; write it as an SVG figure (and CSV).
    StepResponse(step_response::StepResponseArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BackendKind {
    /// Kinematic UR10 / UR10e (joint integration at the control rate).
    Sim,
    /// A UR controller over RTDE (a real one, or `convey-ursim`); see the
    /// `[rtde]` config section.
    Rtde,
}

const HOMING_TIMEOUT: Duration = Duration::from_secs(30);

/// Robot states waiting for the publisher thread (at 250 Hz, about a quarter second).
const STATE_QUEUE: usize = 64;

static BAD_COMMANDS: RateLimitedWarning =
    RateLimitedWarning::new("executor command refused", Duration::from_secs(2));
static FOREIGN_PLANNER: RateLimitedWarning = RateLimitedWarning::new(
    "CONFLICT: a second planner commands this arm",
    Duration::from_secs(2),
);
static UNSENT_STATES: RateLimitedWarning =
    RateLimitedWarning::new("robot state not sent", Duration::from_secs(2));

fn main() -> std::process::ExitCode {
    if let Err(e) = node::prefer_lean_runtime(1) {
        return node::exit_with("convey-robot", Err(e.into()));
    }
    node::init_logging();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            node,
            recording,
            ros2,
            bag,
            backend,
            controller,
            robots,
        } => {
            if robots.is_empty() {
                run(node, recording, ros2, bag, backend, controller)
            } else {
                run_simulated_fleet(node, &recording, &ros2, &bag, backend, controller, robots)
            }
        }
        Command::Status(args) => {
            let key = Keys::new(&args.robot_id).robot_status();
            node::status_watch::watch(&args, &key, "robot status", |payload| {
                RobotStatus::decode(payload)
                    .map(|s| s.line())
                    .map_err(|e| e.to_string())
            })
        }
        Command::Home(args) => node::status_watch::ask(
            &args,
            HOMING_TIMEOUT + Duration::from_secs(5),
            Node::Robot,
            Keys::robot_home,
            "homing the arm",
        )
        .and_then(|_| Ok(node::outln!("{}: the arm is home", args.robot_id)?)),
        Command::Hold { ask, reason } => hold_or_release(&ask, true, reason),
        Command::Release(ask) => hold_or_release(&ask, false, String::new()),
        Command::LoopBench(args) => loop_bench::run(args),
        Command::StepResponse(args) => step_response::run(args),
    };
    node::exit_with(
        "convey-robot",
        result.map(|()| std::process::ExitCode::SUCCESS),
    )
}

/// `convey-robot hold` and `release`: asks the executor and prints its answer.
fn hold_or_release(ask: &node::status_watch::AskArgs, hold: bool, reason: String) -> Result<()> {
    let request = HoldRequest { hold, reason };
    // Refused here as the executor would refuse it.
    HoldRequest::decode(request.encode().as_bytes()).context("--reason")?;
    node::status_watch::ask_with(
        ask,
        Duration::from_secs(5),
        Node::Robot,
        Keys::robot_hold,
        Some(&request.encode()),
        if hold {
            "holding the arm"
        } else {
            "releasing the arm"
        },
    )?;
    node::outln!(
        "{}: {}",
        ask.robot_id,
        if hold {
            "the arm is held at rest (convey-robot release lets it move)"
        } else {
            "the arm may move again"
        }
    )?;
    Ok(())
}

fn run(
    args: NodeArgs,
    recording: convey_viz::RerunArgs,
    ros2: node::ros2::Ros2Args,
    bag: convey_bag::BagArgs,
    backend: Option<BackendKind>,
    controller: Option<String>,
) -> Result<()> {
    if args.show_default_config {
        return node::show_default_config(convey_robot::config::ANNOTATED_DEFAULT);
    }
    let backend = backend_for(backend, controller.as_deref())?;
    let mut config: RobotConfig = node::load_config(args.config.as_deref())?;
    if let Some(host) = controller {
        config.rtde.host = host;
    }
    config.validate().context("invalid robot config")?;
    let runtime = convey_node::async_runtime(2).context("starting the async runtime")?;
    runtime.block_on(serve(args, recording, ros2, bag, backend, config))
}

/// `--robots`: several simulated arms in this process.
fn run_simulated_fleet(
    args: NodeArgs,
    recording: &convey_viz::RerunArgs,
    ros2: &node::ros2::Ros2Args,
    bag: &convey_bag::BagArgs,
    backend: Option<BackendKind>,
    controller: Option<String>,
    robots: Vec<RobotId>,
) -> Result<()> {
    if args.show_default_config {
        return node::show_default_config(convey_robot::config::ANNOTATED_DEFAULT);
    }
    if controller.is_some() || matches!(backend, Some(BackendKind::Rtde)) {
        anyhow::bail!(
            "--robots simulates arms in this process; a UR controller takes one executor per arm (--robot-id)"
        );
    }
    if recording.rerun != convey_viz::RerunTarget::Off || ros2.ros2 || bag.record.is_some() {
        anyhow::bail!(
            "--robots does not record or speak ROS 2 (--rerun, --ros2, --record): run one executor per arm for those"
        );
    }
    let unique: std::collections::BTreeSet<_> = robots.iter().collect();
    if unique.len() != robots.len() {
        anyhow::bail!("--robots names a robot twice");
    }
    let config: RobotConfig = node::load_config(args.config.as_deref())?;
    config.validate().context("invalid robot config")?;
    let runtime = convey_node::async_runtime(2).context("starting the async runtime")?;
    runtime.block_on(sim_fleet::serve(&args.zenoh, robots, config))
}

/// The backend to run: a controller address means the real arm (or a simulator of
/// its controller), never the in-process sim a user might mistake for it.
fn backend_for(backend: Option<BackendKind>, controller: Option<&str>) -> Result<BackendKind> {
    match (backend, controller) {
        (Some(BackendKind::Sim), Some(host)) => anyhow::bail!(
            "--controller {host} drives a UR controller, but --backend sim simulates the arm in this process: drop --backend sim (or use --backend rtde)"
        ),
        (Some(kind), _) => Ok(kind),
        (None, Some(_)) => Ok(BackendKind::Rtde),
        (None, None) => Ok(BackendKind::Sim),
    }
}

async fn serve(
    args: NodeArgs,
    recording: convey_viz::RerunArgs,
    ros2: node::ros2::Ros2Args,
    bag: convey_bag::BagArgs,
    backend: BackendKind,
    config: RobotConfig,
) -> Result<()> {
    let keys = Keys::new(&args.robot_id);
    let session = args.zenoh.open().await?;
    let (gate, watchdog) =
        CommandGate::new(Duration::from_secs_f64(config.watchdog_timeout_ms / 1000.0));
    let gate = Arc::new(gate);
    let peers = watch_peers(&session, &keys, &gate).await?;

    let bag = bag.record.as_deref().map(RobotBag::create).transpose()?;
    let subscriber_gate = gate.clone();
    let commands_bag = bag.clone();
    let _commands = session
        .declare_subscriber(keys.executor_command())
        .callback(move |sample| {
            let payload = sample.payload().to_bytes();
            offer_command(&subscriber_gate, &payload);
            // Recorded once the gate has it: the bag never delays a command.
            if let Some(bag) = &commands_bag {
                bag.command(&payload);
            }
        })
        .await
        .map_err(convey_node::zenoh_error)?;

    let state_publisher = node::control_publisher(&session, keys.robot_state())
        .await
        .map_err(convey_node::zenoh_error)?;

    let chain = config.chain()?;
    let home = config.home_joints(&chain)?;
    let arm: Box<dyn ArmBackend> = match backend {
        BackendKind::Sim => Box::new(
            sim::SimArm::new(&chain, config.sim_start_joints.unwrap_or(home))
                .with_gripper(config.gripper.tool_output()),
        ),
        BackendKind::Rtde => Box::new(RtdeArm::start(
            &config.rtde,
            &chain,
            config.gripper.tool_output(),
        )?),
    };
    let backend_name = arm.name();
    let gripper_driver = config.gripper.describe();
    let object_names: Vec<String> = config.obstacles.iter().map(|o| o.name.clone()).collect();
    // A holdback stays in robot/status for 0.5 s after it was last seen.
    let holdback_ticks = (config.rate_hz * 0.5).round() as u64;
    tracing::info!(
        "robot {} up: backend {}, {} Hz control, {} Hz state, watchdog {} ms, gripper: {}",
        args.robot_id,
        arm.name(),
        config.rate_hz,
        config.state_rate_hz,
        config.watchdog_timeout_ms,
        gripper_driver
    );
    let executor = Executor::from_config(arm, &config, chain, home, node::new_stream_id());
    let requests = Arc::new(Requests::default());
    let report = Arc::new(LoopReport::default());
    let recorder = convey_viz::RerunRecorder::start(
        &recording.rerun,
        "robot",
        &convey_viz::recording_id(&args.robot_id),
        config.arm,
    )
    .context("starting the rerun recording")?;

    // The control thread hands each state to the publisher thread through a bounded
    // queue (try_send: a slow network drops a state, it never delays a tick).
    let (states_tx, states_rx) = std::sync::mpsc::sync_channel::<wire::RobotState>(STATE_QUEUE);
    let recorder_handle = recorder.as_ref().map(convey_viz::RerunRecorder::handle);
    let mut joint_states = ros2
        .ros2
        .then(|| JointStates::declare(&session, &ros2))
        .transpose()?;
    let states_bag = bag.clone();
    let mut bag_joints = joint_state_message();
    let publisher = std::thread::Builder::new()
        .name("state-publisher".into())
        .spawn(move || {
            while let Ok(state) = states_rx.recv() {
                if let Some(r) = &recorder_handle {
                    r.send(convey_viz::Event::Robot(state));
                }
                if let Err(e) = state_publisher.put(state.encode()).wait() {
                    UNSENT_STATES.warn(&e);
                }
                if let Some(j) = joint_states.as_mut() {
                    j.publish(&state);
                }
                if let Some(bag) = &states_bag {
                    fill_joint_state(&mut bag_joints, &state);
                    bag.joints
                        .write(&bag_joints, state.header.stamp_ns, state.header.stamp_ns);
                }
            }
        })
        .context("starting the state publisher")?;
    let (loop_requests, loop_report) = (requests.clone(), report.clone());
    let control = std::thread::Builder::new()
        .name("control".into())
        .spawn(move || {
            executor.run(watchdog, &loop_requests, &loop_report, |state| {
                if states_tx.try_send(*state).is_err() {
                    loop_report.states_dropped.fetch_add(1, Ordering::Relaxed);
                }
            });
        })
        .context("starting the control thread")?;

    let home = session
        .declare_queryable(keys.robot_home())
        .await
        .map_err(convey_node::zenoh_error)?;
    let hold = session
        .declare_queryable(keys.robot_hold())
        .await
        .map_err(convey_node::zenoh_error)?;
    // Why the arm is held (the status's `held`); the control loop reads only the flag.
    let mut held: Option<String> = None;
    let status_key = keys.robot_status();
    let robot_id = args.robot_id.clone();
    let mut status_timer = tokio::time::interval(Duration::from_millis(200));
    let shutdown = node::shutdown_signal();
    tokio::pin!(shutdown);
    // Set if an executor of this robot that came up first turns up: this one stops.
    let mut gave_way = None;
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            outranked = peers.outranked() => {
                tracing::error!("{outranked}");
                gave_way = Some(outranked);
                break;
            }
            _ = status_timer.tick() => publish_status(&session, &status_key, &robot_id, &gate, &peers, &report, ArmNames { backend: backend_name, gripper: &gripper_driver, objects: &object_names, holdback_ticks, held: held.as_deref() }).await,
            query = hold.recv_async() => {
                let Ok(query) = query else { break };
                answer_hold(query, &requests, &mut held, keys.robot_hold()).await;
            }
            query = home.recv_async() => {
                let Ok(query) = query else { break };
                if requests.hold.load(Ordering::Relaxed) {
                    if let Err(e) = query
                        .reply_err("the arm is held at rest (robot/hold): release it before homing")
                        .await
                    {
                        tracing::warn!("home reply failed: {e}");
                    }
                    continue;
                }
                // Answered by its own task: the loop keeps publishing status and
                // hearing signals while the arm travels home.
                requests.home.store(true, Ordering::Relaxed);
                tokio::spawn(answer_home(query, requests.clone(), keys.robot_home()));
            }
        }
    }
    tracing::info!("stopping the arm");
    requests.shutdown.store(true, Ordering::Relaxed);
    let joined = tokio::task::spawn_blocking(move || (control.join(), publisher.join())).await;
    if !matches!(joined, Ok((Ok(()), Ok(())))) {
        tracing::error!("the control thread ended abnormally");
    }
    if let Some(mut recorder) = recorder {
        recorder.finish();
    }
    if let Some(bag) = &bag {
        bag.recorder.close();
    }
    let c = gate.counters();
    tracing::info!(
        "arm at rest; commands accepted {}, bad {}, stale {}, out of order {}, from a second planner {}",
        c.accepted,
        c.bad_payloads,
        c.dropped_stale,
        c.dropped_out_of_order,
        c.refused_foreign
    );
    session.close().await.map_err(convey_node::zenoh_error)?;
    gave_way.map_or(Ok(()), |e| Err(e.into()))
}

/// Hands an executor command from the network to the gate; a refusal is logged
/// (rate-limited) and counted by the gate.
fn offer_command(gate: &CommandGate, payload: &[u8]) {
    match gate.offer(payload, convey_protocol::clock::now_ns(), Instant::now()) {
        Ok(()) => {}
        Err(foreign @ Rejection::Foreign { .. }) => FOREIGN_PLANNER.warn(&foreign),
        Err(rejection) => BAD_COMMANDS.warn(&rejection),
    }
}

/// Declares the executor alive (refusing to start beside another) and lets the next
/// planner in at once when the robot's last planner is gone (a failover).
async fn watch_peers(
    session: &zenoh::Session,
    keys: &Keys,
    gate: &Arc<CommandGate>,
) -> Result<PeerWatch> {
    let gate = gate.clone();
    Ok(
        PeerWatch::start_notifying(session, keys, Node::Robot, true, move |gone| {
            if gone == Node::Planner {
                gate.release_planner();
            }
        })
        .await?,
    )
}

/// `--ros2`: the arm's joints as `sensor_msgs/JointState` on `joint_states`, named as
/// ROS's UR description names them, for `robot_state_publisher` and rviz2.
struct JointStates {
    _node: node::ros2::Ros2Node,
    publisher: node::ros2::Ros2Publisher<JointState>,
    message: JointState,
}

/// The UR description's joint names (`ur_description`, empty `tf_prefix`).
const UR_JOINTS: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];

impl JointStates {
    fn declare(session: &zenoh::Session, args: &node::ros2::Ros2Args) -> Result<Self> {
        let ros2 = node::ros2::Ros2Node::declare(session, args, "convey_robot")
            .context("joining the ROS 2 graph")?;
        let publisher =
            ros2.publisher::<JointState>("joint_states", convey_ros2::Qos::default())?;
        tracing::info!("ROS 2: publishing {}", publisher.topic());
        Ok(JointStates {
            _node: ros2,
            publisher,
            message: joint_state_message(),
        })
    }

    fn publish(&mut self, state: &wire::RobotState) {
        fill_joint_state(&mut self.message, state);
        if let Err(e) = self.publisher.publish(&self.message, state.header.stamp_ns) {
            UNSENT_STATES.warn(&e);
        }
    }
}

/// A JointState with the UR joint names, to be filled by [`fill_joint_state`].
fn joint_state_message() -> JointState {
    JointState {
        name: UR_JOINTS.map(String::from).to_vec(),
        position: vec![0.0; 6],
        ..JointState::default()
    }
}

/// The state's stamp and joints, in place (no allocation).
fn fill_joint_state(message: &mut JointState, state: &wire::RobotState) {
    message.header.stamp = convey_ros2::msg::Time::from_nanos(state.header.stamp_ns);
    message.position.copy_from_slice(&state.joints);
}

/// `--record PATH.mcap`: the executor's joint states (`/joint_states`) and the
/// commands it received (`/convey/executor_command`, as TwistStamped, refused ones
/// included), with their stamps.
#[derive(Clone)]
struct RobotBag {
    recorder: convey_bag::BagRecorder,
    joints: convey_bag::Channel<JointState>,
    commands: convey_bag::Channel<convey_ros2::msg::TwistStamped>,
    /// Refilled for each command (its frame name allocated once).
    command_message: Arc<std::sync::Mutex<convey_ros2::msg::TwistStamped>>,
}

impl RobotBag {
    fn create(path: &std::path::Path) -> Result<RobotBag> {
        let recorder = convey_bag::BagRecorder::create(path).context("starting the MCAP bag")?;
        tracing::info!("recording the executor's run to {}", path.display());
        Ok(RobotBag {
            joints: recorder.channel("/joint_states"),
            commands: recorder.channel("/convey/executor_command"),
            command_message: Arc::new(std::sync::Mutex::new(convey_ros2::msg::TwistStamped {
                header: convey_ros2::msg::Header {
                    frame_id: "base".into(),
                    ..Default::default()
                },
                ..Default::default()
            })),
            recorder,
        })
    }

    fn command(&self, payload: &[u8]) {
        let now = convey_protocol::clock::now_ns();
        let Ok(command) = wire::ExecutorCommand::decode(payload) else {
            return;
        };
        let Ok(mut message) = self.command_message.lock() else {
            return;
        };
        message.header.stamp = convey_ros2::msg::Time::from_nanos(command.header.stamp_ns);
        message.twist.linear = convey_ros2::msg::Vector3::from_array(command.linear);
        message.twist.angular = convey_ros2::msg::Vector3::from_array(command.angular);
        self.commands.write(&message, now, command.header.stamp_ns);
    }
}

/// Replies to a `robot/home` query once the control loop reports the arm home, or
/// with an error after [`HOMING_TIMEOUT`].
async fn answer_home(query: zenoh::query::Query, requests: Arc<Requests>, key: String) {
    let deadline = Instant::now() + HOMING_TIMEOUT;
    while requests.home.load(Ordering::SeqCst) && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    let reply = if requests.hold.load(Ordering::SeqCst) {
        query
            .reply_err("the arm was held at rest (robot/hold) before it got home")
            .await
    } else if requests.home.load(Ordering::SeqCst) {
        query
            .reply_err(format!(
                "the arm did not reach home within {} s",
                HOMING_TIMEOUT.as_secs()
            ))
            .await
    } else {
        query.reply(key, r#"{"homed":true}"#).await
    };
    if let Err(e) = reply {
        tracing::warn!("home reply failed: {e}");
    }
}

/// Holds or releases the arm as a `robot/hold` query asks; a payload that is not a
/// hold request changes nothing and is answered with why.
async fn answer_hold(
    query: zenoh::query::Query,
    requests: &Requests,
    held: &mut Option<String>,
    key: String,
) {
    let payload = query
        .payload()
        .map(|p| p.to_bytes().to_vec())
        .unwrap_or_default();
    let reply = match HoldRequest::decode(&payload) {
        Ok(HoldRequest { hold: true, reason }) => {
            let reason = if reason.is_empty() {
                "held".to_string()
            } else {
                reason
            };
            tracing::warn!("the arm is held at rest: {reason}");
            // A homing under way gives way to the hold: its query is answered that the
            // arm was held (the hold first, so that it sees why homing ended).
            requests.hold.store(true, Ordering::SeqCst);
            requests.home.store(false, Ordering::SeqCst);
            *held = Some(reason);
            query.reply(key, r#"{"held":true}"#).await
        }
        Ok(HoldRequest { hold: false, .. }) => {
            if held.take().is_some() {
                tracing::info!("the arm is released: it may move again");
            }
            requests.hold.store(false, Ordering::Relaxed);
            query.reply(key, r#"{"held":false}"#).await
        }
        Err(e) => {
            tracing::warn!("robot/hold: {e}");
            query.reply_err(e.to_string()).await
        }
    };
    if let Err(e) = reply {
        tracing::warn!("hold reply failed: {e}");
    }
}

/// What `robot/status` says of the arm besides the loop's figures: how it names the
/// backend and the gripper's driver, the workspace's objects, the hold.
#[derive(Clone, Copy)]
pub(crate) struct ArmNames<'a> {
    pub backend: &'a str,
    pub gripper: &'a str,
    /// The workspace objects' names, in the config's order.
    pub objects: &'a [String],
    /// How many control ticks a holdback stays reported after it was last seen.
    pub holdback_ticks: u64,
    /// Why the arm is held (`robot/hold`), if it is.
    pub held: Option<&'a str>,
}

/// The gripper's part of `robot/status`.
fn gripper_status(
    report: &convey_robot::executor::GripperReport,
    driver: &str,
) -> convey_protocol::status::GripperStatus {
    let get = |c: &std::sync::atomic::AtomicU64| c.load(Ordering::Relaxed);
    convey_protocol::status::GripperStatus {
        driver: driver.to_string(),
        state: report.state().as_str().to_string(),
        done: get(&report.done),
        refused_moving: get(&report.refused_moving),
        refused_stopped: get(&report.refused_stopped),
        refused_absent: get(&report.refused_absent),
        last_refusal: report.last_refusal().map(|r| r.as_str().to_string()),
    }
}

async fn publish_status(
    session: &zenoh::Session,
    key: &str,
    robot: &RobotId,
    gate: &CommandGate,
    peers: &PeerWatch,
    report: &LoopReport,
    arm: ArmNames<'_>,
) {
    let refusal = report.refusal().map(|r| r.as_str());
    let manipulability = report.manipulability();
    let status = RobotStatus {
        robot_id: robot.to_string(),
        stamp_ns: convey_protocol::clock::now_ns(),
        backend: arm.backend.to_string(),
        motion_refused: refusal.map(str::to_string),
        not_following: report
            .holdback(arm.holdback_ticks)
            .map(|why| why.describe(arm.objects)),
        held: arm.held.map(str::to_string),
        manipulability: manipulability.is_finite().then_some(manipulability),
        speed_slider: report.speed_slider(),
        control_ticks: report.ticks.load(Ordering::Relaxed),
        deadline_misses: report.deadline_misses.load(Ordering::Relaxed),
        backend_errors: report.backend_errors.load(Ordering::Relaxed),
        states_dropped: report.states_dropped.load(Ordering::Relaxed),
        tick_allocations: report.tick_allocations.load(Ordering::Relaxed),
        counters: gate.counters(),
        following_planner: gate
            .following(Instant::now())
            .map(convey_protocol::status::stream_id_text),
        peers: peers.peers(),
        gripper: gripper_status(&report.gripper, arm.gripper),
    };
    // A bug if it ever shows: the tick must not touch the heap.
    static TICK_ALLOCATED: RateLimitedWarning = RateLimitedWarning::new(
        "the control tick allocated (a bug; counted in robot/status tick_allocations)",
        Duration::from_secs(5),
    );
    if let Some(allocations) = report.tick_allocations_grew() {
        TICK_ALLOCATED.warn(&format_args!("{robot}: {allocations} allocations so far"));
    }
    if let Err(e) = session.put(key, status.encode()).await {
        tracing::debug!("robot status not sent: {e}");
    }
}
