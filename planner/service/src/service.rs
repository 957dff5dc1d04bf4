//! The planner service: one [`PlannerCore`] per robot, fed over zenoh. Each operator
//! command runs one tick against the latest robot state and is answered at once by an
//! executor command; status is published at a fixed rate; the configuration is read
//! and changed live through queryables.
//!
//! The core has one owner, its own thread (`planner-<robot>`), and one event stream:
//! zenoh's callbacks only stamp what arrived with the time and push it on a bounded
//! channel; the tokio task turns queries and timers into events as well (a change
//! request is parsed there, off the core's thread); the thread takes the events in
//! order, calls the core, and sends and records what it returns. No lock is shared
//! with the core, and a change is applied between two ticks.
//!
//! One [`RobotPlanner`] serves one robot id; a process runs many on one session
//! (`crate::fleet`). With `--failover` it starts as a standby (see
//! [`PlannerCore`]) until `crate::failover` gives it command through its
//! [`PlannerHandle`].

pub use crate::config::{ANNOTATED_DEFAULT, PlannerServiceConfig};
use crate::planner_core::{
    ChangeRequest, CoreSetup, Now, Output, Outputs, PlannerCore, ResetCause,
};
use anyhow::{Context, Result};
use convey_assist::assistance::SharedAutonomy;
use convey_assist::live_config::{LiveConfig, live_config};
use convey_assist::reveal::OptimizerSettings;
use convey_assist::scene::Scene;
use convey_math::Task;
use convey_node::{self as node, PeerWatch, RateLimitedWarning};
use convey_protocol::keys::{Keys, Node, RobotId};
use convey_protocol::status::Peers;
use convey_viz::{Event as Recorded, GoalMarker, RerunHandle, RerunRecorder};
use crossbeam_channel::{Receiver, Sender, TrySendError};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::sync::oneshot;
use zenoh::Wait;
use zenoh::bytes::ZBytes;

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
static BUSY: RateLimitedWarning = RateLimitedWarning::new(
    "the planner fell behind: its event queue is full, payloads dropped",
    Duration::from_secs(2),
);

/// How often the commanding planner publishes its live configuration unchanged.
const LIVE_CONFIG_EVERY: Duration = Duration::from_secs(1);

/// Events waiting for the core at most: a second of 500 Hz commands and states; a
/// core that far behind has stalled. (Every event is small: the rare large ones are
/// boxed.)
const EVENT_QUEUE: usize = 1024;

/// How long a query, a timer or the failover waits for room in a full queue.
const CONTROL_WAIT: Duration = Duration::from_millis(200);

/// One input to the core, stamped when it arrived.
enum Event {
    Operator {
        payload: ZBytes,
        at: Now,
    },
    RobotState {
        payload: ZBytes,
        at: Now,
    },
    RobotStatus {
        payload: ZBytes,
        at: Now,
    },
    ConfigRead {
        has_payload: bool,
        reply: oneshot::Sender<Option<Result<String, String>>>,
    },
    ConfigChange {
        request: Box<Result<Option<ChangeRequest>, String>>,
        reply: oneshot::Sender<Option<Result<String, String>>>,
    },
    Reset {
        reply: oneshot::Sender<bool>,
    },
    /// The commanding planner's live configuration (`planner/config/live`, or its
    /// reply to a standby asking); `reply` if someone waits for the outcome.
    LiveConfig {
        live: Box<Result<LiveConfig, String>>,
        reply: Option<oneshot::Sender<Result<bool, String>>>,
    },
    TakeCommand,
    Yield,
    /// Time for a status; what the liveliness watch sees.
    StatusTimer(Box<(Peers, Option<String>)>),
    LiveConfigTimer,
    /// Send the final rest (if commanding) and end the thread.
    Stop,
}

/// The core's thread is gone (it panicked): nothing reaches the arm any more, and the
/// executor's watchdog rests it.
#[derive(Debug, thiserror::Error)]
#[error("robot {0}: the planner's core stopped; the arm rests on the executor's watchdog")]
pub struct CoreGone(RobotId);

/// What reaches one robot's core: cloneable, for the callbacks, the tokio task and the
/// failover.
#[derive(Clone)]
pub struct PlannerHandle {
    robot_id: RobotId,
    events: Sender<Event>,
    /// Payloads dropped on a full queue (reported in the status's counters).
    dropped_busy: Arc<AtomicU64>,
}

impl PlannerHandle {
    /// The robot this planner serves.
    pub fn robot_id(&self) -> &RobotId {
        &self.robot_id
    }

    /// A payload from a callback: dropped (counted) if the core is that far behind,
    /// and quietly once the core has stopped.
    fn offer(&self, event: Event) {
        if let Err(TrySendError::Full(_)) = self.events.try_send(event) {
            self.dropped_busy.fetch_add(1, Ordering::Relaxed);
            BUSY.warn(&format_args!("robot {}", self.robot_id));
        }
    }

    /// An event that must not be dropped: waits a little for room.
    fn control(&self, event: Event) -> Result<(), CoreGone> {
        match self.events.send_timeout(event, CONTROL_WAIT) {
            Ok(()) => Ok(()),
            Err(crossbeam_channel::SendTimeoutError::Timeout(_)) => {
                self.dropped_busy.fetch_add(1, Ordering::Relaxed);
                BUSY.warn(&format_args!("robot {}", self.robot_id));
                Ok(())
            }
            Err(crossbeam_channel::SendTimeoutError::Disconnected(_)) => {
                Err(CoreGone(self.robot_id.clone()))
            }
        }
    }

    /// Takes command of the robot (its planner is gone): see
    /// [`PlannerCore::take_command`].
    pub fn take_command(&self) -> Result<(), CoreGone> {
        self.control(Event::TakeCommand)
    }

    /// Gives up command at once (another planner outranks this one).
    pub fn yield_command(&self) -> Result<(), CoreGone> {
        self.control(Event::Yield)
    }

    /// Takes the commanding planner's configuration as `planner/config` replied it, if
    /// standing by; whether it was taken.
    pub async fn adopt_config(&self, text: &str) -> Result<bool, String> {
        let (reply, answer) = oneshot::channel();
        let live = Box::new(LiveConfig::parse(text));
        self.control(Event::LiveConfig {
            live,
            reply: Some(reply),
        })
        .map_err(|e| e.to_string())?;
        answer
            .await
            .map_err(|_| CoreGone(self.robot_id.clone()).to_string())?
    }

    /// Asks the core and waits for its answer (`None` if the core is gone).
    async fn ask<T>(&self, event: impl FnOnce(oneshot::Sender<T>) -> Event) -> Option<T> {
        let (reply, answer) = oneshot::channel();
        self.control(event(reply)).ok()?;
        answer.await.ok()
    }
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
    handle: PlannerHandle,
    declared: Declared,
    recorder: Option<RerunRecorder>,
    status_rate_hz: f64,
    core: std::thread::JoinHandle<CoreIo>,
}

impl RobotPlanner {
    /// What the failover gives and takes command through.
    pub fn handle(&self) -> &PlannerHandle {
        &self.handle
    }

    /// What its liveliness watch sees (the failover claims from it).
    pub fn peers(&self) -> convey_node::PeerView {
        self.declared.peers.view()
    }

    /// Serves until `stop` turns true (or its sender is gone), then tells the
    /// executor to rest (if commanding) and writes out the recordings. Ends with an
    /// error if another planner of the robot that came up first turns up (see
    /// `convey_node::PeerWatch::outranked`): this one then stops at once, sending
    /// nothing more — or if the core stopped.
    pub async fn run(self, stop: tokio::sync::watch::Receiver<bool>) -> Result<()> {
        let RobotPlanner {
            handle,
            declared,
            recorder,
            status_rate_hz,
            core,
        } = self;
        let served = serve(
            &handle,
            &declared,
            recorder.as_ref().map(RerunRecorder::handle),
            status_rate_hz,
            stop,
        )
        .await;
        if served.is_err() {
            let _ = handle.yield_command();
        }
        // Stop waits for room whatever it takes: the thread ends only on it.
        let events = handle.events.clone();
        let io = tokio::task::spawn_blocking(move || {
            let _ = events.send(Event::Stop);
            core.join()
        })
        .await
        .ok()
        .and_then(Result::ok);
        tracing::info!("planner for robot {} stopped", handle.robot_id);
        // Undeclare the subscribers first: no callback records after the recording
        // closes.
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
        match io {
            Some(io) => {
                if let Some(bag) = &io.bag {
                    bag.recorder.close();
                }
            }
            None if served.is_ok() => return Err(CoreGone(handle.robot_id.clone()).into()),
            None => {}
        }
        served
    }
}

/// Starts one robot's planner on `session`. `start_recording` is called once the
/// planner is up (a failed start leaves no recording behind).
pub async fn start(
    session: &zenoh::Session,
    setup: RobotSetup,
    start_recording: impl FnOnce() -> Result<Option<RerunRecorder>>,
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
    let keys = Keys::new(&robot_id);
    let core = PlannerCore::new(
        planner,
        CoreSetup {
            stream_id: node::new_stream_id(),
            stale: Duration::from_secs_f64(config.stale_after_ms.max(1.0) / 1000.0),
            start: scene.start(),
            frame: scene.operator_frame.clone(),
            objects: layout.objects.clone(),
            change_key: keys.planner_config_change(),
            keep_decided: ros2.ros2 || bag.is_some(),
            standby: failover,
        },
    );
    let bag = bag
        .as_deref()
        .map(crate::bag::PlannerBag::create)
        .transpose()?;
    let (events, inbox) = crossbeam_channel::bounded(EVENT_QUEUE);
    let handle = PlannerHandle {
        robot_id: robot_id.clone(),
        events,
        dropped_busy: Arc::new(AtomicU64::new(0)),
    };
    let declared = declare(&handle, session, &keys, failover).await?;
    let ros2 = ros2
        .ros2
        .then(|| crate::ros2_out::Ros2Out::declare(&declared.session, &ros2))
        .transpose()?;
    let recorder = start_recording()?;
    let io = CoreIo {
        robot_id: robot_id.clone(),
        session: declared.session.clone(),
        executor: declared.executor.clone(),
        status_key: keys.planner_status(),
        recorder: recorder.as_ref().map(RerunRecorder::handle),
        bag,
        ros2,
        objects: layout.objects.clone(),
        dropped_busy: handle.dropped_busy.clone(),
    };
    let core = std::thread::Builder::new()
        .name(format!("planner-{robot_id}"))
        .spawn(move || run_core(core, io, inbox))
        .context("starting the planner's thread")?;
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
        handle,
        declared,
        recorder,
        status_rate_hz: config.status_rate_hz,
        core,
    })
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

/// Declares the liveliness token (the planner's, or a standby's with `failover`), the
/// subscribers (each pushes what arrives on the core's stream) and the queryables.
async fn declare(
    handle: &PlannerHandle,
    session: &zenoh::Session,
    keys: &Keys,
    failover: bool,
) -> Result<Declared> {
    let err = |e: zenoh::Error| anyhow::anyhow!("{e}");
    let session = session.clone();
    let peers = if failover {
        // The failover declares this planner's token: standby, then planner.
        PeerWatch::watch(&session, keys).await?
    } else {
        PeerWatch::start(&session, keys, Node::Planner, true).await?
    };
    let executor = Arc::new(
        node::control_publisher(&session, keys.executor_command())
            .await
            .map_err(err)?,
    );
    let subscribe = async |key: String, event: fn(ZBytes, Now) -> Event| {
        let handle = handle.clone();
        session
            .declare_subscriber(key)
            .callback(move |sample| handle.offer(event(sample.payload().clone(), Now::read())))
            .await
            .map_err(err)
    };
    let states = subscribe(keys.robot_state(), |payload, at| Event::RobotState {
        payload,
        at,
    })
    .await?;
    let robot_status = subscribe(keys.robot_status(), |payload, at| Event::RobotStatus {
        payload,
        at,
    })
    .await?;
    let operator = subscribe(keys.operator_command(), |payload, at| Event::Operator {
        payload,
        at,
    })
    .await?;
    // A standby takes every configuration the commanding planner publishes; this is
    // declared before the standby asks for the configuration (`crate::failover`), so
    // no change falls between the two.
    let on_live = handle.clone();
    let live_config = session
        .declare_subscriber(keys.planner_config_live())
        .callback(move |sample| {
            let text = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
            on_live.offer(Event::LiveConfig {
                live: Box::new(LiveConfig::parse(&text)),
                reply: None,
            });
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
        keys: keys.clone(),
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

/// Turns the timers and the queries into events and answers the queries until `stop`.
/// A standby's core answers nothing: its queries are dropped unanswered (the
/// commanding planner answers).
async fn serve(
    handle: &PlannerHandle,
    declared: &Declared,
    recorder: Option<RerunHandle>,
    status_rate_hz: f64,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<()> {
    let keys = &declared.keys;
    let mut status_timer = tokio::time::interval(Duration::from_secs_f64(1.0 / status_rate_hz));
    status_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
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
            _ = live_timer.tick() => handle.control(Event::LiveConfigTimer)?,
            _ = status_timer.tick() => {
                let peers = declared.peers.peers();
                let conflict = declared.peers.conflict();
                handle.control(Event::StatusTimer(Box::new((peers, conflict))))?;
            }
            Ok(query) = declared.config.recv_async() => {
                let has_payload = query.payload().is_some_and(|p| !p.is_empty());
                if let Some(Some(reply)) = handle.ask(|reply| Event::ConfigRead { has_payload, reply }).await {
                    answer_config(recorder.as_ref(), &query, &keys.planner_config(), reply).await;
                }
            }
            Ok(query) = declared.change.recv_async() => {
                let request = Box::new(query
                    .payload()
                    .map_or(Ok(None), |p| ChangeRequest::parse(&p.to_bytes())));
                let Some(Some(reply)) = handle.ask(|reply| Event::ConfigChange { request, reply }).await else {
                    continue;
                };
                // Published before the reply: whoever heard the change was made can
                // count on the standbys having it.
                if let Ok(json) = &reply
                    && let Err(e) = declared.session.put(&live_key, json.clone()).await
                {
                    tracing::warn!("live configuration not sent to the standbys: {e}");
                }
                answer_config(recorder.as_ref(), &query, &keys.planner_config_change(), reply).await;
            }
            Ok(query) = declared.reset.recv_async() => {
                if handle.ask(|reply| Event::Reset { reply }).await == Some(true)
                    && let Err(e) = query.reply(keys.planner_reset(), r#"{"reset":true}"#).await
                {
                    tracing::warn!("reset reply failed: {e}");
                }
            }
        }
    }
    Ok(())
}

/// Replies to a config query, logging and recording a refusal.
async fn answer_config(
    recorder: Option<&RerunHandle>,
    query: &zenoh::query::Query,
    key: &str,
    reply: Result<String, String>,
) {
    let sent = match reply {
        Ok(json) => query.reply(key, json).await,
        Err(reason) => {
            tracing::warn!("config request refused: {reason}");
            if let Some(r) = recorder {
                r.send(Recorded::Message {
                    warning: true,
                    text: format!("config request refused: {reason}"),
                });
            }
            query.reply_err(reason).await
        }
    };
    if let Err(e) = sent {
        tracing::warn!("config reply failed: {e}");
    }
}

/// What the core's thread sends and records through.
struct CoreIo {
    robot_id: RobotId,
    session: zenoh::Session,
    executor: Arc<zenoh::pubsub::Publisher<'static>>,
    status_key: String,
    recorder: Option<RerunHandle>,
    /// `--record`: the run as an MCAP bag.
    bag: Option<crate::bag::PlannerBag>,
    /// `--ros2`: the blended command and the belief on ROS 2 topics.
    ros2: Option<crate::ros2_out::Ros2Out>,
    /// The layout's objects on the table, for the recording.
    objects: Vec<convey_arm::collision::Obstacle>,
    dropped_busy: Arc<AtomicU64>,
}

/// The core's thread: takes the events in order until told to stop (or every sender
/// is gone), and hands back what it sent through.
fn run_core(mut core: PlannerCore, mut io: CoreIo, inbox: Receiver<Event>) -> CoreIo {
    let mut out = Outputs::default();
    io.configured(&core, Now::read());
    while let Ok(event) = inbox.recv() {
        match event {
            Event::Operator { payload, at } => {
                if let Some(command) = core.on_operator_command(&payload.to_bytes(), at, &mut out)
                    && let Err(e) = io.executor.put(command.encode()).wait()
                {
                    tracing::debug!("executor command not sent: {e}");
                }
            }
            Event::RobotState { payload, at } => {
                core.on_robot_state(&payload.to_bytes(), at, &mut out);
            }
            Event::RobotStatus { payload, at } => {
                core.on_robot_status(&payload.to_bytes(), at, &mut out);
            }
            Event::ConfigRead { has_payload, reply } => {
                let _ = reply.send(core.on_config_read(has_payload));
            }
            Event::ConfigChange { request, reply } => {
                let text = match &*request {
                    Ok(Some(change)) => Some(change.text.clone()),
                    _ => None,
                };
                let answer = core.on_config_change(*request, &mut out);
                if let (Some(text), true) = (text, out.contains(&Output::Configured)) {
                    if let Some(bag) = &io.bag {
                        bag.change(&text, Now::read().wall_ns);
                    }
                    io.changed(&core);
                }
                let _ = reply.send(answer);
            }
            Event::Reset { reply } => {
                let _ = reply.send(core.on_reset(&mut out));
            }
            Event::LiveConfig { live, reply } => {
                let taken = (*live).and_then(|live| core.on_live_config(live, &mut out));
                match (&taken, reply) {
                    (_, Some(reply)) => {
                        let _ = reply.send(taken);
                    }
                    (Ok(true), None) => tracing::info!(
                        "robot {}: took the commanding planner's live configuration (standing by)",
                        io.robot_id
                    ),
                    (Ok(false), None) => {}
                    (Err(e), None) => BAD_LIVE_CONFIG.warn(e),
                }
            }
            Event::TakeCommand => {
                if !core.commanding() {
                    core.take_command(&mut out);
                    let text = format!(
                        "commanding robot {}: it had no planner (fresh belief)",
                        io.robot_id
                    );
                    tracing::warn!("{text}");
                    io.record(|| Recorded::Message {
                        warning: true,
                        text,
                    });
                }
            }
            Event::Yield => core.yield_command(),
            Event::StatusTimer(seen) => {
                let (peers, conflict) = *seen;
                let now = Now::read();
                if let Some(mut status) =
                    core.on_status_timer(io.robot_id.as_str(), peers, conflict, now)
                {
                    status.counters.dropped_busy = io.dropped_busy.load(Ordering::Relaxed);
                    if let Some(conflict) = &status.conflict {
                        CONFLICT.warn(conflict);
                    }
                    let json = status.encode();
                    if let Some(bag) = &io.bag {
                        bag.status(&json, now.wall_ns);
                    }
                    io.record(|| Recorded::Status(Box::new(status)));
                    if let Err(e) = io.session.put(io.status_key.as_str(), json).wait() {
                        tracing::debug!("status not sent: {e}");
                    }
                }
            }
            Event::LiveConfigTimer => {
                if let Some(json) = core.on_live_config_timer() {
                    let key = Keys::new(&io.robot_id).planner_config_live();
                    if let Err(e) = io.session.put(key, json).wait() {
                        tracing::debug!("live configuration not sent: {e}");
                    }
                }
            }
            Event::Stop => {
                if let Some(rest) = core.on_stop(Now::read())
                    && let Err(e) = io.executor.put(rest.encode()).wait()
                {
                    tracing::warn!("the final rest was not sent: {e}");
                }
                break;
            }
        }
        io.report(&core, &out);
        out.clear();
    }
    io
}

impl CoreIo {
    fn record(&self, event: impl FnOnce() -> Recorded) {
        if let Some(r) = &self.recorder {
            r.send(event());
        }
    }

    /// After the configuration was set: the bag's copy of it, the goals drawn.
    fn configured(&self, core: &PlannerCore, now: Now) {
        if let Some(bag) = &self.bag
            && let Ok(json) = serde_json::to_string(&live_config(core.planner()))
        {
            bag.config(&json, now.wall_ns);
        }
        let planner = core.planner();
        self.record(|| Recorded::Goals(planner.tasks().iter().map(goal_of).collect()));
        if !self.objects.is_empty() {
            self.record(|| Recorded::Objects(self.objects.clone()));
        }
    }

    /// A live change was applied: said in the log and the recording.
    fn changed(&self, core: &PlannerCore) {
        let config = core.planner().config();
        let text = format!(
            "robot {}: config changed: condition {}, convention {}, ε {} m/s",
            self.robot_id,
            config.condition.name(),
            config.convention.name(),
            config.epsilon.start
        );
        tracing::info!("{text}");
        self.record(|| Recorded::Message {
            warning: false,
            text,
        });
    }

    /// Sends and records what an input produced, in its order.
    fn report(&mut self, core: &PlannerCore, out: &Outputs) {
        let now = || Now::read().wall_ns;
        for output in out.iter() {
            match output {
                Output::RobotState(state) => self.record(|| Recorded::Robot(*state)),
                Output::TickInput { input, at_ns } => {
                    if let Some(bag) = &self.bag {
                        bag.tick_input(input, *at_ns);
                    }
                }
                Output::Decided { at_ns } => {
                    let decided = core.decided();
                    let at = *at_ns;
                    if let Some(bag) = &self.bag {
                        bag.decided(decided, at);
                    }
                    if let Some(ros2) = &mut self.ros2 {
                        ros2.publish(decided, at);
                    }
                }
                Output::OperatorRefused(e) => BAD_OPERATOR.warn(e),
                Output::StateRefused(e) => BAD_STATE.warn(e),
                Output::RobotStatusRefused(e) => BAD_ROBOT_STATUS.warn(e),
                Output::ForeignStation { sender, following } => FOREIGN_SENDER.warn(&format_args!(
                    "operator commands of a second station (stream {sender:08x}) ignored; following station {following:08x}"
                )),
                Output::ForeignExecutor { sender, following } => FOREIGN_SENDER.warn(&format_args!(
                    "robot states of a second executor (stream {sender:08x}) ignored; following executor {following:08x}"
                )),
                Output::TickFailed(e) => FAILED_TICK.warn(e),
                Output::BeliefReset(cause) => {
                    if let Some(bag) = &self.bag {
                        bag.reset(crate::bag::RESET_INTERACTION, now());
                    }
                    let text = match cause {
                        ResetCause::Requested => "new interaction: belief reset",
                        ResetCause::InteractionEnded => {
                            "the gripper opened after a carry: new interaction (belief reset)"
                        }
                        ResetCause::TookCommand => continue, // said with the takeover
                    };
                    tracing::info!("{text}");
                    self.record(|| Recorded::Message {
                        warning: false,
                        text: text.into(),
                    });
                }
                Output::NewOperator => {
                    if let Some(bag) = &self.bag {
                        bag.reset(crate::bag::RESET_OPERATOR, now());
                    }
                }
                Output::Fighting { written_added } => {
                    let text = if *written_added {
                        "the operator pushes against the guidance: switched to Written + Ours (the hint is shown)"
                    } else {
                        "the operator pushes against the guidance (switching to Written + Ours is off)"
                    };
                    tracing::warn!("{text}");
                    self.record(|| Recorded::Message {
                        warning: true,
                        text: text.into(),
                    });
                }
                Output::Configured => self.configured(core, Now::read()),
            }
        }
    }
}

/// The point drawn for a task: its goal, or the handle of an axis skill.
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every event waits in a queue of [`EVENT_QUEUE`] slots per robot, allocated up
    /// front: the rare large ones are boxed so that a slot stays small.
    #[test]
    fn an_event_is_small() {
        assert!(
            std::mem::size_of::<Event>() <= 64,
            "{} bytes",
            std::mem::size_of::<Event>()
        );
    }
}
