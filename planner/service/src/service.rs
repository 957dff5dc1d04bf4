//! The planner service: Algorithm 1 over zenoh. Each operator command runs one tick
//! (belief update, θ*, eq. (opt), blend) against the latest robot state and is
//! answered at once by an executor command, inside zenoh's subscriber callback;
//! status is published at a fixed rate; the configuration is read and changed live
//! through queryables.
//!
//! One [`RobotPlanner`] serves one robot id; a process runs many on one session
//! (`crate::fleet`). With `--failover` it starts as a standby: it follows the robot's
//! states and the commanding planner's live configuration (`planner/config/live`,
//! published at each change and every second) but commands nothing, publishes no
//! status, applies no change request and answers no query until `crate::failover`
//! gives it command.
//!
//! What the planner decides from lives behind one lock ([`Decisions`]); counters are
//! atomics and the recorder a non-blocking handle, so nothing else is shared. Nothing
//! is acted on that is malformed, stale, replayed or out of order: such payloads are
//! counted and logged (rate-limited). Without a fresh robot state, with the
//! operator's deadman released, or when a tick fails, the executor is told to rest.

use crate::command_period::CommandPeriod;
use anyhow::Result;
use convey_assist::adaptation::OperatorMeasures;
use convey_assist::assistance::{
    AssistanceConfig, Condition, GraspPhase, Gripper, SharedAutonomy, TickOutput,
};
use convey_assist::hint::{HintContext, written_hint};
use convey_assist::live_config::{ConfigRequest, live_config};
use convey_assist::reveal::OptimizerSettings;
use convey_assist::scene::{OperatorFrame, Scene};
use convey_math::{ActionSet, Task, Vector};
use convey_node::{self as node, PeerWatch, RateLimitedWarning};
use convey_protocol::keys::{Keys, Node, RobotId};
use convey_protocol::status::{
    self as status_msg, AdaptationStatus, Peers, PlannerCounters, PlannerStatus, RobotStatus,
};
use convey_protocol::wire::{
    self, Admission, ExecutorCommand, GripperRequest, Header, OperatorCommand, RobotState,
    SenderGate, flags,
};
use convey_ros2::msg::TickInput;
use convey_viz::{Event, GoalMarker, Recorder, RecorderHandle};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// The default configuration with each key's meaning and unit (`--show-default-config`).
pub const ANNOTATED_DEFAULT: &str = include_str!("../../../deploy/config/planner.toml");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerServiceConfig {
    /// Scene file (TOML) and the layout to use.
    pub scene: PathBuf,
    pub layout: String,
    /// Status publish rate (Hz, at least 20).
    pub status_rate_hz: f64,
    /// Operator commands and robot states older than this are not acted on (ms).
    pub stale_after_ms: f64,
    pub assistance: AssistanceConfig,
}

impl Default for PlannerServiceConfig {
    fn default() -> Self {
        PlannerServiceConfig {
            scene: PathBuf::from("deploy/scenes/paper.toml"),
            layout: "far".into(),
            status_rate_hz: 25.0,
            stale_after_ms: 100.0,
            assistance: AssistanceConfig::paper_defaults(),
        }
    }
}

static BAD_OPERATOR: RateLimitedWarning =
    RateLimitedWarning::new("operator command refused", Duration::from_secs(2));
static BAD_STATE: RateLimitedWarning =
    RateLimitedWarning::new("robot state refused", Duration::from_secs(2));
static CONFLICT: RateLimitedWarning = RateLimitedWarning::new("CONFLICT", Duration::from_secs(5));
static FOREIGN_SENDER: RateLimitedWarning = RateLimitedWarning::new(
    "CONFLICT: a second sender on this robot id",
    Duration::from_secs(2),
);
static BAD_ROBOT_STATUS: RateLimitedWarning =
    RateLimitedWarning::new("robot status ignored", Duration::from_secs(5));
static FAILED_TICK: RateLimitedWarning =
    RateLimitedWarning::new("planner tick failed; the arm rests", Duration::from_secs(2));
static BAD_LIVE_CONFIG: RateLimitedWarning = RateLimitedWarning::new(
    "the commanding planner's live configuration was not taken",
    Duration::from_secs(5),
);

/// How often the commanding planner publishes its live configuration unchanged.
const LIVE_CONFIG_EVERY: Duration = Duration::from_secs(1);

/// How long a followed operator station or executor must have been silent before a
/// second one's stream is taken up (both send at 100 Hz or more).
const SENDER_RELEASE: Duration = Duration::from_secs(1);

/// Everything the planner decides from, behind the service's one lock.
struct Decisions {
    planner: SharedAutonomy,
    last_tick: Option<TickOutput>,
    /// The linear velocity the last executor command carried (m/s, base frame).
    last_sent: Option<Vector>,
    robot: Option<LatestState>,
    /// One executor's states and one station's commands are followed at a time.
    robot_gate: SenderGate,
    operator_gate: SenderGate,
    /// The planner session the executor says it follows, and when it said so.
    executor_follows: Option<(Option<String>, Instant)>,
    /// When operator commands arrive, for the tick's dt.
    command_period: CommandPeriod,
    /// The station session the operator measures (adaptive ε, fighting) belong to: a
    /// new station is a new operator, measured from scratch.
    measured_station: Option<u32>,
    /// The followed station's speed scale, from its latest command.
    speed_scale: Option<f64>,
    /// The operator's gripper requests, renumbered for the executor.
    gripper: GripperRelay,
    hint: String,
    /// The last tick's decision as ROS 2 messages (for `--ros2` and `--record`).
    decided: crate::ros2_out::Decided,
    /// Live changes the configuration has been through (carried over from the
    /// planner a standby took it from).
    generation: u64,
    /// A standby: the planner session and generation of the configuration it took
    /// last.
    adopted: Option<(String, u64)>,
}

struct LatestState {
    state: RobotState,
    received: Instant,
}

/// Passes the operator's gripper requests on to the executor under this planner's own
/// numbering: one new id per new request of a station, so that a restarted station
/// (whose ids start again at 1) is not taken for a repeat.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct GripperRelay {
    /// The station session and request id last passed on.
    heard: Option<(u32, u16)>,
    /// What every executor command carries.
    sent: GripperRequest,
}

impl GripperRelay {
    /// Takes the gripper request of an accepted operator command from `station`.
    fn hear(&mut self, station: u32, request: GripperRequest) {
        if request.made() && self.heard != Some((station, request.id)) {
            self.heard = Some((station, request.id));
            self.sent = self.sent.next(request.close);
        }
    }
}

/// The counters of `planner/status`, updated without a lock.
#[derive(Default)]
struct Counters {
    ticks: AtomicU64,
    failed_ticks: AtomicU64,
    operator_commands: AtomicU64,
    robot_states: AtomicU64,
    bad_payloads: AtomicU64,
    wrong_version: AtomicU64,
    dropped_stale: AtomicU64,
    dropped_out_of_order: AtomicU64,
    refused_updates: AtomicU64,
    config_changes: AtomicU64,
    config_rejections: AtomicU64,
    foreign_operator_commands: AtomicU64,
    foreign_robot_states: AtomicU64,
    takeovers: AtomicU64,
}

impl Counters {
    fn bump(counter: &AtomicU64) {
        counter.fetch_add(1, Ordering::Relaxed);
    }

    fn snapshot(&self) -> PlannerCounters {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        PlannerCounters {
            ticks: get(&self.ticks),
            failed_ticks: get(&self.failed_ticks),
            operator_commands: get(&self.operator_commands),
            robot_states: get(&self.robot_states),
            bad_payloads: get(&self.bad_payloads),
            wrong_version: get(&self.wrong_version),
            dropped_stale: get(&self.dropped_stale),
            dropped_out_of_order: get(&self.dropped_out_of_order),
            refused_updates: get(&self.refused_updates),
            config_changes: get(&self.config_changes),
            config_rejections: get(&self.config_rejections),
            foreign_operator_commands: get(&self.foreign_operator_commands),
            foreign_robot_states: get(&self.foreign_robot_states),
            takeovers: get(&self.takeovers),
        }
    }
}

/// What the zenoh callbacks and the service loop share.
pub struct Service {
    robot_id: RobotId,
    /// Whether this planner commands the robot: always without `--failover`; with
    /// it, while it holds the robot's planner token (`crate::failover`).
    commanding: AtomicBool,
    decisions: Mutex<Decisions>,
    counters: Counters,
    /// Set once, when the planner is up.
    recorder: OnceLock<RecorderHandle>,
    /// This planner's executor command stream: its session and last sequence number
    /// (outside the lock, so that a rest can always be sent).
    session_id: u32,
    executor_seq: AtomicU64,
    start: Vector,
    frame: OperatorFrame,
    /// The layout's objects on the table, for the recording.
    objects: Vec<convey_arm::collision::Obstacle>,
    stale: Duration,
    /// `--ros2`: the blended command and the belief on ROS 2 topics, set once up.
    ros2: OnceLock<Mutex<crate::ros2_out::Ros2Out>>,
    /// `--record`: the run as an MCAP bag.
    bag: Option<crate::bag::PlannerBag>,
}

impl Service {
    /// The robot this planner serves.
    pub fn robot_id(&self) -> &RobotId {
        &self.robot_id
    }

    /// Whether this planner commands the robot now.
    pub fn commanding(&self) -> bool {
        self.commanding.load(Ordering::Acquire)
    }

    /// Takes command of the robot (`--failover`, its planner is gone): a fresh belief
    /// and fresh operator measures, the station followed anew; only operator commands
    /// that arrive from now on are acted on.
    pub fn take_command(&self) {
        if let Some(mut d) = self.decisions() {
            d.planner.reset();
            d.last_tick = None;
            d.command_period.restart();
            // The next command's station is then a new one: its measures start afresh
            // (the operator-command path resets them).
            d.measured_station = None;
            d.operator_gate = SenderGate::new(SENDER_RELEASE);
            if let Some(bag) = &self.bag {
                bag.reset(crate::bag::RESET_INTERACTION, wire::now_ns());
            }
        }
        Counters::bump(&self.counters.takeovers);
        self.commanding.store(true, Ordering::Release);
        let text = format!(
            "commanding robot {}: it had no planner (fresh belief)",
            self.robot_id
        );
        tracing::warn!("{text}");
        self.record(|| Event::Message {
            warning: true,
            text,
        });
    }

    /// Takes the commanding planner's whole live configuration (`planner/config`'s
    /// reply, or a `planner/config/live` publication), so that a standby takes over
    /// with it — unless it is one taken already (the same planner's, not a later
    /// generation). Returns whether it was taken.
    pub fn adopt_config(&self, text: &str) -> Result<bool, String> {
        let live = convey_assist::live_config::LiveConfig::parse(text)?;
        let Some(mut d) = self.decisions() else {
            return Err("the planner's state was lost in an earlier failure".into());
        };
        if let Some((session, generation)) = &d.adopted
            && *session == live.session
            && *generation >= live.generation
        {
            return Ok(false);
        }
        let from = (live.session.clone(), live.generation);
        live.adopt(&mut d.planner)?;
        d.generation = from.1;
        d.adopted = Some(from);
        self.configured(&mut d, wire::now_ns());
        Ok(true)
    }

    /// After the configuration was set: the hint for it, the bag's copy of it, the
    /// goals drawn.
    fn configured(&self, d: &mut Decisions, now_ns: u64) {
        d.hint = self.hint_for(&d.planner);
        if let Some(bag) = &self.bag
            && let Ok(json) = serde_json::to_string(&live_config(&d.planner))
        {
            bag.config(&json, now_ns);
        }
        self.record_goals(&d.planner);
    }

    /// Gives up command (another planner outranks this one): stops acting at once.
    pub fn yield_command(&self) {
        self.commanding.store(false, Ordering::Release);
    }

    /// The decisions, or `None` if a tick panicked while holding them: the planner's
    /// state is then unknown, so every later command is answered with rest (counted
    /// and logged by the command path).
    fn decisions(&self) -> Option<MutexGuard<'_, Decisions>> {
        self.decisions.lock().ok()
    }

    fn record(&self, event: impl FnOnce() -> Event) {
        if let Some(r) = self.recorder.get() {
            r.send(event());
        }
    }

    fn record_goals(&self, planner: &SharedAutonomy) {
        self.record(|| Event::Goals(planner.tasks().iter().map(goal_of).collect()));
        if !self.objects.is_empty() {
            self.record(|| Event::Objects(self.objects.clone()));
        }
    }

    fn hint_for(&self, planner: &SharedAutonomy) -> String {
        let config = planner.config();
        let actions =
            config
                .actions
                .build(planner.dim(), config.v_max)
                .unwrap_or(ActionSet::Ball {
                    v_max: config.v_max,
                });
        written_hint(
            &config.convention,
            planner.tasks(),
            &HintContext {
                start: self.start,
                dt: HINT_DT,
                actions: &actions,
                v_max: config.v_max,
                frame: &self.frame,
            },
        )
    }

    /// The next executor command of this planner's stream.
    fn executor_command(&self, sent: Sent, answers: Option<&Header>) -> ExecutorCommand {
        ExecutorCommand {
            header: Header {
                session: self.session_id,
                seq: self.executor_seq.fetch_add(1, Ordering::Relaxed) + 1,
                stamp_ns: wire::now_ns(),
            },
            linear: sent.linear.to_array3(),
            angular: sent.angular,
            speed_scale: sent.speed_scale,
            operator_seq: answers.map_or(0, |h| h.seq),
            operator_stamp_ns: answers.map_or(0, |h| h.stamp_ns),
            engaged: sent.engaged,
            gripper: sent.gripper,
        }
    }
}

/// What one operator command is answered with.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sent {
    /// The blended linear velocity (m/s, base frame).
    linear: Vector,
    /// The operator's angular velocity, passed through (rad/s, base frame).
    angular: [f64; 3],
    /// The operator's speed scale: both velocities are scaled by it already, and the
    /// executor scales its speed limits by it.
    speed_scale: f64,
    /// Whether the executor may move.
    engaged: bool,
    /// The operator's latest gripper request, as relayed (the executor refuses it
    /// unless engaged and at rest).
    gripper: GripperRequest,
}

impl Sent {
    /// Rest: the executor stops.
    fn rest() -> Sent {
        Sent {
            linear: Vector::zeros(3),
            angular: [0.0; 3],
            speed_scale: 1.0,
            engaged: false,
            gripper: GripperRequest::default(),
        }
    }
}

/// The point drawn for a task: its goal, or the handle of an axis skill.
/// The control period a hint is worked out for: the station's 100 Hz command rate.
const HINT_DT: f64 = 0.01;

fn goal_of(task: &Task) -> GoalMarker {
    let p = match &task.kind {
        convey_math::TaskKind::Reach { goal } => *goal,
        convey_math::TaskKind::Axis { handle, .. } => *handle,
    };
    GoalMarker {
        name: task.name.clone(),
        position: p.to_array3(),
    }
}

/// The zenoh entities the service answers on; dropping them undeclares them.
struct Declared {
    session: zenoh::Session,
    keys: Keys,
    peers: PeerWatch,
    executor: Arc<zenoh::pubsub::Publisher<'static>>,
    _states: zenoh::pubsub::Subscriber<()>,
    _robot_status: zenoh::pubsub::Subscriber<()>,
    _operator: zenoh::pubsub::Subscriber<()>,
    _live_config: zenoh::pubsub::Subscriber<()>,
    config: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    change: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    reset: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
}

/// One robot as a planner process serves it.
pub struct RobotSetup {
    pub robot_id: RobotId,
    pub config: PlannerServiceConfig,
    /// `--scene` and `--layout` (override the config's).
    pub scene: Option<PathBuf>,
    pub layout: Option<String>,
    /// `--ros2`, with this robot's namespace.
    pub ros2: node::ros2::Ros2Args,
    /// `--record`: this robot's bag.
    pub bag: Option<PathBuf>,
    /// `--failover`: stand by until the robot has no planner, instead of refusing to
    /// start beside one.
    pub failover: bool,
}

/// One robot's planner, up on the process's session.
pub struct RobotPlanner {
    service: Arc<Service>,
    declared: Declared,
    recorder: Option<Recorder>,
    status_rate_hz: f64,
}

impl RobotPlanner {
    /// What the failover shares with the callbacks.
    pub fn service(&self) -> &Arc<Service> {
        &self.service
    }

    /// What its liveliness watch sees (the failover claims from it).
    pub fn peers(&self) -> convey_node::PeerView {
        self.declared.peers.view()
    }

    /// Serves until `stop` turns true (or its sender is gone), then tells the
    /// executor to rest (if commanding) and writes out the recordings. Ends with an
    /// error if another planner of the robot that came up first turns up (see
    /// `convey_node::PeerWatch::outranked`): this one then stops at once, sending
    /// nothing more.
    pub async fn run(self, stop: tokio::sync::watch::Receiver<bool>) -> Result<()> {
        let RobotPlanner {
            service,
            declared,
            recorder,
            status_rate_hz,
        } = self;
        let served = serve(&service, &declared, status_rate_hz, stop).await;
        if served.is_err() {
            service.yield_command();
        }
        shut_down(&service, declared, recorder).await?;
        served
    }
}

/// Starts one robot's planner on `session`. `start_recording` is called once the
/// planner is up (a failed start leaves no recording behind).
pub async fn start(
    session: &zenoh::Session,
    setup: RobotSetup,
    start_recording: impl FnOnce() -> Result<Option<Recorder>>,
) -> Result<RobotPlanner> {
    let RobotSetup {
        robot_id,
        config,
        scene: scene_override,
        layout: layout_override,
        ros2,
        bag,
        failover,
    } = setup;
    let scene_path = scene_override.unwrap_or(config.scene.clone());
    let scene = Scene::load(&scene_path)?;
    let layout = scene
        .layout(layout_override.as_deref().unwrap_or(&config.layout))?
        .clone();
    if !(config.status_rate_hz >= 20.0 && config.status_rate_hz <= 1000.0) {
        anyhow::bail!(
            "status_rate_hz must be between 20 and 1000, got {}",
            config.status_rate_hz
        );
    }
    let planner = SharedAutonomy::new(
        layout.tasks.clone(),
        config.assistance.clone(),
        OptimizerSettings::REAL_TIME,
    )
    .map_err(|e| anyhow::anyhow!("invalid planner config: {e}"))?;
    let service = Service {
        robot_id: robot_id.clone(),
        commanding: AtomicBool::new(!failover),
        decisions: Mutex::new(Decisions {
            planner,
            last_tick: None,
            last_sent: None,
            robot: None,
            robot_gate: SenderGate::new(SENDER_RELEASE),
            operator_gate: SenderGate::new(SENDER_RELEASE),
            executor_follows: None,
            command_period: CommandPeriod::default(),
            measured_station: None,
            speed_scale: None,
            gripper: GripperRelay::default(),
            hint: String::new(),
            decided: crate::ros2_out::Decided::new(),
            generation: 0,
            adopted: None,
        }),
        counters: Counters::default(),
        recorder: OnceLock::new(),
        session_id: node::new_session_id(),
        executor_seq: AtomicU64::new(0),
        start: scene.start(),
        frame: scene.operator_frame.clone(),
        objects: layout.objects.clone(),
        stale: Duration::from_secs_f64(config.stale_after_ms.max(1.0) / 1000.0),
        ros2: OnceLock::new(),
        bag: bag
            .as_deref()
            .map(crate::bag::PlannerBag::create)
            .transpose()?,
    };
    if let Ok(mut d) = service.decisions.lock() {
        service.configured(&mut d, wire::now_ns());
    }
    let service = Arc::new(service);
    let declared = declare(&service, session, failover).await?;
    if ros2.ros2 {
        let out = crate::ros2_out::Ros2Out::declare(&declared.session, &ros2)?;
        let _ = service.ros2.set(Mutex::new(out));
    }
    let recorder = start_recording()?;
    if let Some(handle) = recorder.as_ref().map(Recorder::handle) {
        let _ = service.recorder.set(handle);
    }
    if let Some(d) = service.decisions() {
        service.record_goals(&d.planner);
    }
    tracing::info!(
        "planner for robot {robot_id} up{}: scene {} layout {} ({} tasks), condition {}, convention {}",
        if failover { ", standing by" } else { "" },
        scene.name,
        layout.name,
        layout.tasks.len(),
        config.assistance.condition.name(),
        config.assistance.convention.name()
    );
    Ok(RobotPlanner {
        service,
        declared,
        recorder,
        status_rate_hz: config.status_rate_hz,
    })
}

/// Declares the liveliness token (the planner's, or a standby's with `failover`), the
/// subscribers (robot states; operator commands, answered in the callback) and the
/// queryables.
async fn declare(
    service: &Arc<Service>,
    session: &zenoh::Session,
    failover: bool,
) -> Result<Declared> {
    let err = |e: zenoh::Error| anyhow::anyhow!("{e}");
    let keys = Keys::new(&service.robot_id);
    let session = session.clone();
    let peers = if failover {
        // The failover declares this planner's token: standby, then planner.
        PeerWatch::watch(&session, &keys).await?
    } else {
        PeerWatch::start(&session, &keys, Node::Planner, true).await?
    };
    let executor = Arc::new(
        node::control_publisher(&session, keys.executor_command())
            .await
            .map_err(err)?,
    );
    let on_state = service.clone();
    let states = session
        .declare_subscriber(keys.robot_state())
        .callback(move |sample| on_robot_state(&on_state, &sample.payload().to_bytes()))
        .await
        .map_err(err)?;
    let on_status = service.clone();
    let robot_status = session
        .declare_subscriber(keys.robot_status())
        .callback(move |sample| on_robot_status(&on_status, &sample.payload().to_bytes()))
        .await
        .map_err(err)?;
    // The command path runs in the subscriber callback itself: decode, check, tick,
    // publish — no hand-over to another thread between joystick and executor.
    let on_command = service.clone();
    let command_publisher = executor.clone();
    let operator = session
        .declare_subscriber(keys.operator_command())
        .callback(move |sample| {
            if let Some(out) = on_operator_command(&on_command, &sample.payload().to_bytes())
                && let Err(e) = command_publisher.put(out.encode()).wait()
            {
                tracing::debug!("executor command not sent: {e}");
            }
        })
        .await
        .map_err(err)?;
    // A standby takes every configuration the commanding planner publishes; this is
    // declared before the standby asks for the configuration (`crate::failover`), so
    // no change falls between the two.
    let on_live = service.clone();
    let live_config = session
        .declare_subscriber(keys.planner_config_live())
        .callback(move |sample| {
            if on_live.commanding() {
                return;
            }
            let text = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
            match on_live.adopt_config(&text) {
                Ok(true) => tracing::info!(
                    "robot {}: took the commanding planner's live configuration (standing by)",
                    on_live.robot_id
                ),
                Ok(false) => {}
                Err(e) => BAD_LIVE_CONFIG.warn(&e),
            }
        })
        .await
        .map_err(err)?;
    let config = session
        .declare_queryable(keys.planner_config())
        .await
        .map_err(err)?;
    let change = session
        .declare_queryable(keys.planner_config_change())
        .await
        .map_err(err)?;
    let reset = session
        .declare_queryable(keys.planner_reset())
        .await
        .map_err(err)?;
    Ok(Declared {
        session,
        keys,
        peers,
        executor,
        _states: states,
        _robot_status: robot_status,
        _operator: operator,
        _live_config: live_config,
        config,
        change,
        reset,
    })
}

/// Publishes the status and the live configuration and answers the queryables until
/// `stop`. A standby publishes nothing and answers nothing: it takes the commanding
/// planner's live configuration as published (see [`declare`]).
async fn serve(
    service: &Service,
    declared: &Declared,
    status_rate_hz: f64,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<()> {
    let keys = &declared.keys;
    let robot_id = &service.robot_id;
    let status_key = keys.planner_status();
    let mut status_timer = tokio::time::interval(Duration::from_secs_f64(1.0 / status_rate_hz));
    status_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut status_seq: u64 = 0;
    let live_key = keys.planner_config_live();
    let mut live_timer = tokio::time::interval(LIVE_CONFIG_EVERY);
    live_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = stop.changed() => break, // only ever set to stop (or the sender is gone)
            outranked = declared.peers.outranked() => {
                tracing::error!("{outranked}");
                return Err(outranked.into());
            }
            _ = live_timer.tick() => {
                if service.commanding()
                    && let Ok(json) = configure(service, &[])
                    && let Err(e) = declared.session.put(&live_key, json).await
                {
                    tracing::debug!("live configuration not sent: {e}");
                }
            }
            _ = status_timer.tick() => {
                if !service.commanding() {
                    continue;
                }
                status_seq += 1;
                let conflict = declared.peers.conflict();
                let status = build_status(service, robot_id, status_seq, declared.peers.peers(), conflict);
                if let Some(conflict) = &status.conflict {
                    CONFLICT.warn(conflict);
                }
                let json = status.encode();
                if let Some(bag) = &service.bag {
                    bag.status(&json, wire::now_ns());
                }
                service.record(|| Event::Status(Box::new(status)));
                if let Err(e) = declared.session.put(&status_key, json).await {
                    tracing::debug!("status not sent: {e}");
                }
            }
            Ok(query) = declared.config.recv_async() => {
                if !service.commanding() {
                    continue; // dropped unanswered: the commanding planner answers
                }
                let has_payload = query.payload().is_some_and(|p| !p.is_empty());
                let reply = if has_payload {
                    Counters::bump(&service.counters.config_rejections);
                    Err(format!("planner/config only reads; send changes to {}", keys.planner_config_change()))
                } else {
                    configure(service, &[])
                };
                answer_config(service, &query, &keys.planner_config(), reply).await;
            }
            Ok(query) = declared.change.recv_async() => {
                if !service.commanding() {
                    continue; // dropped unanswered: the commanding planner answers
                }
                let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let reply = configure(service, &payload);
                // Published before the reply: whoever heard the change was made can
                // count on the standbys having it.
                if let Ok(json) = &reply
                    && let Err(e) = declared.session.put(&live_key, json.clone()).await
                {
                    tracing::warn!("live configuration not sent to the standbys: {e}");
                }
                answer_config(service, &query, &keys.planner_config_change(), reply).await;
            }
            Ok(query) = declared.reset.recv_async() => {
                if !service.commanding() {
                    continue;
                }
                if let Some(mut d) = service.decisions() {
                    d.planner.reset();
                    d.last_tick = None;
                    if let Some(bag) = &service.bag {
                        bag.reset(crate::bag::RESET_INTERACTION, wire::now_ns());
                    }
                }
                tracing::info!("new interaction: belief reset");
                service.record(|| Event::Message { warning: false, text: "new interaction: belief reset".into() });
                if let Err(e) = query.reply(keys.planner_reset(), r#"{"reset":true}"#).await {
                    tracing::warn!("reset reply failed: {e}");
                }
            }
        }
    }
    Ok(())
}

/// Tells the executor to rest (if this planner commands it) and writes out the
/// recordings (bounded in time whatever their sinks do); the fleet closes the session.
async fn shut_down(
    service: &Service,
    declared: Declared,
    recorder: Option<Recorder>,
) -> Result<()> {
    if service.commanding() {
        let rest = service.executor_command(Sent::rest(), None);
        if let Err(e) = declared.executor.put(rest.encode()).await {
            tracing::warn!("the final rest was not sent: {e}");
        }
    }
    tracing::info!("planner for robot {} stopped", service.robot_id);
    // Undeclare the subscribers first: no callback records after the recording closes.
    drop(declared);
    if let Some(mut recorder) = recorder {
        recorder.finish();
        if recorder.dropped() > 0 {
            tracing::warn!(
                "rerun: {} events dropped (the recording fell behind)",
                recorder.dropped()
            );
        }
    }
    if let Some(bag) = &service.bag {
        bag.recorder.close();
    }
    Ok(())
}

fn on_robot_state(service: &Service, payload: &[u8]) {
    let counters = &service.counters;
    let state = match RobotState::decode(payload) {
        Ok(state) => state,
        Err(e) => {
            count_refused(counters, e);
            BAD_STATE.warn(&e);
            return;
        }
    };
    let Some(mut d) = service.decisions() else {
        return;
    };
    match d.robot_gate.admit(&state.header, Instant::now()) {
        Admission::Accepted => {}
        Admission::OutOfOrder => {
            Counters::bump(&counters.dropped_out_of_order);
            return;
        }
        Admission::Foreign { following } => {
            drop(d);
            Counters::bump(&counters.foreign_robot_states);
            FOREIGN_SENDER.warn(&format_args!(
                "robot states of a second executor (session {:08x}) ignored; following executor {following:08x}",
                state.header.session
            ));
            return;
        }
    }
    d.robot = Some(LatestState {
        state,
        received: Instant::now(),
    });
    drop(d);
    Counters::bump(&counters.robot_states);
    service.record(|| Event::Robot(state));
}

/// Counts a payload that did not decode: another wire version apart from the rest.
fn count_refused(counters: &Counters, e: wire::DecodeError) {
    match e {
        wire::DecodeError::Version(_) => Counters::bump(&counters.wrong_version),
        _ => Counters::bump(&counters.bad_payloads),
    }
}

/// Notes which planner the executor follows (its `robot/status`).
fn on_robot_status(service: &Service, payload: &[u8]) {
    match RobotStatus::decode(payload) {
        Ok(status) => {
            if let Some(mut d) = service.decisions() {
                d.executor_follows = Some((status.following_planner, Instant::now()));
            }
        }
        Err(e) => BAD_ROBOT_STATUS.warn(&e),
    }
}

/// Checks one operator command (well formed, fresh, in order) and answers it with an
/// executor command, or with nothing if it must not be acted on.
fn on_operator_command(service: &Service, payload: &[u8]) -> Option<ExecutorCommand> {
    if !service.commanding() {
        return None;
    }
    let counters = &service.counters;
    let command = match OperatorCommand::decode(payload) {
        Ok(command) => command,
        Err(e) => {
            count_refused(counters, e);
            BAD_OPERATOR.warn(&e);
            return None;
        }
    };
    if wire::age_s(command.header.stamp_ns, wire::now_ns()).abs() > service.stale.as_secs_f64() {
        Counters::bump(&counters.dropped_stale);
        return None;
    }
    let Some(mut d) = service.decisions() else {
        Counters::bump(&counters.failed_ticks);
        FAILED_TICK.warn(&"the planner's state was lost in an earlier failure");
        return Some(service.executor_command(Sent::rest(), Some(&command.header)));
    };
    match d.operator_gate.admit(&command.header, Instant::now()) {
        Admission::Accepted => {}
        Admission::OutOfOrder => {
            Counters::bump(&counters.dropped_out_of_order);
            return None;
        }
        Admission::Foreign { following } => {
            drop(d);
            Counters::bump(&counters.foreign_operator_commands);
            FOREIGN_SENDER.warn(&format_args!(
                "operator commands of a second station (session {:08x}) ignored; following station {following:08x}",
                command.header.session
            ));
            return None;
        }
    }
    Counters::bump(&counters.operator_commands);
    d.speed_scale = Some(command.speed_scale);
    if d.measured_station != Some(command.header.session) {
        d.measured_station = Some(command.header.session);
        d.planner.set_measures(OperatorMeasures::default());
        if let Some(bag) = &service.bag {
            bag.reset(crate::bag::RESET_OPERATOR, wire::now_ns());
        }
    }
    let dt = d.command_period.next(Instant::now());
    d.gripper.hear(command.header.session, command.gripper);
    let sent = Sent {
        gripper: d.gripper.sent,
        ..tick(service, &mut d, &command, dt)
    };
    d.last_sent = Some(sent.linear);
    drop(d);
    Some(service.executor_command(sent, Some(&command.header)))
}

/// One tick for one operator command: what to send the executor. Inference and the
/// blend are on translation (the tasks are positions); the operator's angular velocity
/// passes through as teleoperation, resolved into the base frame like the linear one.
fn tick(service: &Service, d: &mut Decisions, command: &OperatorCommand, dt: f64) -> Sent {
    let state = d.robot.as_ref().and_then(|l| {
        (l.received.elapsed() <= service.stale && l.state.flags & flags::MOTION_REFUSED == 0)
            .then_some(l.state)
    });
    let Some(state) = state else {
        return Sent::rest();
    };
    let position = Vector::from(state.position);
    let (linear, angular) = command.in_base(&state.orientation);
    let (human, angular) = if command.deadman {
        (Vector::from(linear), angular)
    } else {
        (Vector::zeros(3), [0.0; 3])
    };
    let now = wire::now_ns();
    let gripper = gripper_of(state.gripper);
    if let Some(bag) = &service.bag {
        let input = TickInput {
            stamp: convey_ros2::msg::Time::from_nanos(now),
            dt,
            position: position.to_array3(),
            human_action: human.to_array3(),
            speed_scale: command.speed_scale,
            deadman: command.deadman,
            gripper: crate::bag::gripper_code(gripper),
        };
        bag.tick_input(&input, now);
    }
    match d.planner.tick_with_gripper(position, human, dt, gripper) {
        Ok(out) => {
            Counters::bump(&service.counters.ticks);
            service
                .counters
                .refused_updates
                .store(d.planner.refused_updates(), Ordering::Relaxed);
            d.last_tick = Some(out);
            // The speed scale slows what is sent, operator and assistance alike; the
            // tick (inference, eq. (opt)) sees the operator's input as given, so what
            // the robot reads does not change with the speed.
            let scale = command.speed_scale;
            let (sent, angular) = if command.deadman {
                (out.blended * scale, angular.map(|w| w * scale))
            } else {
                (Vector::zeros(3), [0.0; 3])
            };
            let ros2 = service.ros2.get();
            if ros2.is_some() || service.bag.is_some() {
                let Decisions {
                    decided, planner, ..
                } = d;
                decided.update(&sent, &angular, planner, now);
                if let Some(bag) = &service.bag {
                    bag.decided(decided, now);
                }
                if let Some(Ok(mut ros2)) = ros2.map(Mutex::lock) {
                    ros2.publish(decided, now);
                }
            }
            if out.interaction_ended {
                let text = "the gripper opened after a carry: new interaction (belief reset)";
                tracing::info!("{text}");
                if let Some(bag) = &service.bag {
                    bag.reset(crate::bag::RESET_INTERACTION, now);
                }
                service.record(|| Event::Message {
                    warning: false,
                    text: text.into(),
                });
            }
            if out.fighting_detected_now {
                // Once per operator: the detector stays fired.
                let text = if adds_written(d.planner.config(), d.planner.measures()) {
                    "the operator pushes against the guidance: switched to Written + Ours (the hint is shown)"
                } else {
                    "the operator pushes against the guidance (switching to Written + Ours is off)"
                };
                tracing::warn!("{text}");
                service.record(|| Event::Message {
                    warning: true,
                    text: text.into(),
                });
            }
            Sent {
                linear: sent,
                angular,
                speed_scale: scale,
                engaged: command.deadman,
                gripper: GripperRequest::default(),
            }
        }
        Err(e) => {
            Counters::bump(&service.counters.failed_ticks);
            FAILED_TICK.warn(&e);
            Sent::rest()
        }
    }
}

/// The gripper as the grasp phases read it: closed only once it reports closed.
fn gripper_of(state: wire::GripperState) -> Gripper {
    match state {
        wire::GripperState::Absent => Gripper::Unknown,
        wire::GripperState::Closed => Gripper::Closed,
        wire::GripperState::Open | wire::GripperState::Closing | wire::GripperState::Opening => {
            Gripper::Open
        }
    }
}

/// Replies to a config query, logging and recording a refusal.
async fn answer_config(
    service: &Service,
    query: &zenoh::query::Query,
    key: &str,
    reply: Result<String, String>,
) {
    let sent = match reply {
        Ok(json) => query.reply(key, json).await,
        Err(reason) => {
            tracing::warn!("config request refused: {reason}");
            service.record(|| Event::Message {
                warning: true,
                text: format!("config request refused: {reason}"),
            });
            query.reply_err(reason).await
        }
    };
    if let Err(e) = sent {
        tracing::warn!("config reply failed: {e}");
    }
}

/// Handles one config request: an empty one reads, any other changes.
fn configure(service: &Service, payload: &[u8]) -> Result<String, String> {
    let refuse = |reason: String| {
        Counters::bump(&service.counters.config_rejections);
        Err(reason)
    };
    let Some(mut d) = service.decisions() else {
        return Err("the planner's state was lost in an earlier failure".into());
    };
    if !payload.iter().all(|b| b.is_ascii_whitespace()) {
        let Ok(text) = std::str::from_utf8(payload) else {
            return refuse("request is not UTF-8 text".into());
        };
        if text.len() > 1 << 20 {
            return refuse("request larger than 1 MiB".into());
        }
        let request: ConfigRequest = match convey_assist::json_input::parse(text) {
            Ok(r) => r,
            Err(e) => return refuse(one_line(&e.to_string())),
        };
        if !request.is_empty() {
            if let Err(e) = request.apply(&mut d.planner) {
                return refuse(one_line(&e));
            }
            Counters::bump(&service.counters.config_changes);
            d.generation += 1;
            let now = wire::now_ns();
            if let Some(bag) = &service.bag {
                bag.change(text, now);
            }
            service.configured(&mut d, now);
            let config = d.planner.config();
            let text = format!(
                "robot {}: config changed{}: condition {}, convention {}, ε {} m/s",
                service.robot_id,
                if service.commanding() {
                    ""
                } else {
                    " (standing by)"
                },
                config.condition.name(),
                config.convention.name(),
                config.epsilon.start
            );
            tracing::info!("{text}");
            service.record(|| Event::Message {
                warning: false,
                text,
            });
        }
    }
    let reply = convey_assist::live_config::LiveConfig {
        objects: service.objects.clone(),
        session: status_msg::session_text(service.session_id),
        generation: d.generation,
        ..live_config(&d.planner)
    };
    serde_json::to_string(&reply).map_err(|e| e.to_string())
}

fn one_line(s: &str) -> String {
    s.lines().next().unwrap_or("").to_string()
}

/// Whether the fighting detector has switched this operator to Written + Ours.
fn adds_written(config: &AssistanceConfig, measures: &OperatorMeasures) -> bool {
    config.condition == Condition::Ours
        && measures.fighting_detected
        && config.fighting.is_some_and(|f| f.switch_to_written)
}

fn build_status(
    service: &Service,
    robot_id: &RobotId,
    seq: u64,
    peers: Peers,
    conflict: Option<String>,
) -> PlannerStatus {
    let own = status_msg::session_text(service.session_id);
    let mut status = PlannerStatus {
        robot_id: robot_id.to_string(),
        seq,
        stamp_ns: wire::now_ns(),
        peers,
        counters: service.counters.snapshot(),
        session: own.clone(),
        conflict,
        ..PlannerStatus::default()
    };
    let Some(d) = service.decisions() else {
        return status;
    };
    // The executor names the planner it follows; if that is not this one, this
    // planner's commands are refused — say so whatever the liveliness tokens show.
    if let Some((Some(followed), at)) = &d.executor_follows
        && at.elapsed() < Duration::from_secs(1)
        && *followed != own
    {
        status.conflict = Some(format!(
            "the arm follows another planner (session {followed}); this planner's ({own}) commands are refused"
        ));
    }
    let planner = &d.planner;
    let tasks: &[Task] = planner.tasks();
    status.tasks = tasks.iter().map(|t| t.name.clone()).collect();
    for (t, p) in tasks.iter().zip(planner.belief().probabilities()) {
        status.belief.insert(t.name.clone(), p);
    }
    let star = d
        .last_tick
        .map_or_else(|| planner.belief().most_likely(), |t| t.theta_star);
    status.theta_star = tasks[star].name.clone();
    status.confidence = planner.belief().probability(star);
    status.certainty = convey_math::certainty(status.confidence, tasks.len());
    status.condition = planner.config().condition.name().into();
    status.convention = Some(planner.config().convention.clone());
    status.epsilon = match planner.config().condition {
        Condition::Ours => planner.config().epsilon.start,
        _ => 0.0,
    };
    // Before the first tick the robot has added nothing: the operator's share is whole.
    status.human_share = 1.0;
    if let Some(out) = &d.last_tick {
        status.epsilon = out.epsilon;
        status.human_share = out.human_share;
        status.human_action = out.human_action.to_array3();
        status.robot_action = out.robot_action.to_array3();
        status.proposed = out.blended.to_array3();
        status.arrived = out.arrived;
    }
    status.blended = d.last_sent.map_or([0.0; 3], |v| v.to_array3());
    if let GraspPhase::Carrying(k) = planner.phase() {
        status.carrying = Some(tasks[k].name.clone());
    }
    status.speed_scale = d.speed_scale;
    if let Some(l) = &d.robot {
        status.robot_position = Some(l.state.position);
        status.robot_motion_refused = l.state.flags & flags::MOTION_REFUSED != 0;
    }
    let config = planner.config();
    let measures = planner.measures();
    status.adaptation = AdaptationStatus {
        adaptive_epsilon: config.adaptive_epsilon.is_some(),
        epsilon_scale: d.last_tick.map_or(1.0, |t| t.epsilon_scale),
        informativeness: (measures.informativeness_inputs > 0).then_some(measures.informativeness),
        detector: config.fighting.is_some(),
        fighting: measures.fighting,
        fighting_detected: measures.fighting_detected,
        written_added: adds_written(config, measures),
    };
    status.following_operator = d
        .operator_gate
        .following(Instant::now())
        .map(status_msg::session_text);
    status.hint = d.hint.clone();
    status
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_annotated_default_is_the_default() {
        convey_node::check_annotated_default::<PlannerServiceConfig>(ANNOTATED_DEFAULT).unwrap();
    }

    #[test]
    fn default_round_trips_through_toml_and_unknown_keys_are_rejected() {
        let text = toml::to_string_pretty(&PlannerServiceConfig::default()).unwrap();
        let back: PlannerServiceConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, PlannerServiceConfig::default());
        assert!(
            toml::from_str::<PlannerServiceConfig>("layout = \"far\"\nlayuot = \"near\"").is_err()
        );
        assert!(
            toml::from_str::<PlannerServiceConfig>(
                "[assistance]\ncondition = \"ours\"\nsparkle = 1"
            )
            .is_err()
        );
    }

    /// A config file may set one key of a section: the rest keep their defaults (the
    /// file's header says so; `[assistance.arrival] gain = 1.5` was refused for a
    /// missing `condition`).
    #[test]
    fn a_partial_assistance_section_keeps_the_other_defaults() {
        let c: PlannerServiceConfig = toml::from_str("[assistance.arrival]\ngain = 1.5").unwrap();
        let mut want = PlannerServiceConfig::default();
        want.assistance.arrival.gain = 1.5;
        assert_eq!(c, want);
        let c: PlannerServiceConfig =
            toml::from_str("[assistance]\ncondition = \"teleop\"").unwrap();
        assert_eq!(
            c.assistance.condition,
            convey_assist::assistance::Condition::Teleop
        );
        assert_eq!(c.assistance.blend, want.assistance.blend);
        let c: PlannerServiceConfig =
            toml::from_str("[assistance.blend]\nkind = \"arbitrated\"\nlow_certainty = 0.1")
                .unwrap();
        assert_eq!(
            c.assistance.blend,
            convey_math::Blend::Arbitrated {
                low_certainty: 0.1,
                high_certainty: 0.8,
                min_human_share: 0.3
            }
        );
    }

    /// Each new request of a station is one new id toward the executor; repeats are
    /// not; a restarted station's ids (from 1 again) are new requests, not repeats.
    #[test]
    fn the_gripper_relay_renumbers_requests_once_each() {
        let mut relay = GripperRelay::default();
        let request = |id, close| GripperRequest { id, close };
        relay.hear(7, GripperRequest::default());
        assert!(!relay.sent.made());
        relay.hear(7, request(1, true));
        relay.hear(7, request(1, true));
        assert_eq!(relay.sent, request(1, true));
        relay.hear(7, request(2, false));
        assert_eq!(relay.sent, request(2, false));
        // The station restarts (a new session): its id 1 is a new request.
        relay.hear(8, request(1, true));
        assert_eq!(relay.sent, request(3, true));
    }
}
