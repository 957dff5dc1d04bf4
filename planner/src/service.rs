//! The planner service: Algorithm 1 over zenoh. Each operator command runs one tick
//! (belief update, θ*, eq. (opt), blend) against the latest robot state and is
//! answered at once by an executor command, inside zenoh's subscriber callback; status is published at a fixed rate;
//! the configuration is read and changed live through a queryable.
//!
//! Nothing is acted on that is malformed, stale, replayed or out of order: such
//! payloads are counted and logged (rate-limited). Without a fresh robot state, or
//! with the operator's deadman released, the executor is told to rest.

use crate::assistance::{AssistanceConfig, Condition, SharedAutonomy, TickOutput};
use crate::hint::written_hint;
use crate::live_config::{ConfigRequest, live_config};
use crate::reveal::OptimizerSettings;
use crate::scene::{OperatorFrame, Scene};
use anyhow::Result;
use convey_common::keys::{Keys, Node, RobotId};
use convey_common::node::{self, PeerWatch, RateLimitedWarning};
use convey_common::status::{PlannerCounters, PlannerStatus};
use convey_common::wire::{
    self, ExecutorCommand, Header, OperatorCommand, RobotState, SequenceGate, flags,
};
use convey_common::{Task, Vector};
use convey_viz::{Event, Goal, Recorder};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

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

struct LatestState {
    state: RobotState,
    received: Instant,
}

struct Shared {
    planner: Mutex<SharedAutonomy>,
    /// The rerun recording, if `--rerun` asked for one (off the command path: events
    /// are queued without blocking).
    recorder: Mutex<Option<Recorder>>,
    last_tick: Mutex<Option<TickOutput>>,
    robot: Mutex<Option<LatestState>>,
    robot_gate: Mutex<SequenceGate>,
    counters: Mutex<PlannerCounters>,
    hint: Mutex<String>,
    start: Vector,
    frame: OperatorFrame,
    /// The command path's own state: operator stream gate, executor sequence, the
    /// time of the previous operator command (for dt).
    command_path: Mutex<CommandPath>,
    stale: Duration,
}

struct CommandPath {
    operator_gate: SequenceGate,
    executor_seq: u64,
    last_operator: Option<Instant>,
    session_id: u32,
}

impl Shared {
    fn record(&self, event: impl FnOnce() -> Event) {
        if let Ok(slot) = self.recorder.lock()
            && let Some(r) = slot.as_ref()
        {
            r.send(event());
        }
    }

    fn record_goals(&self, planner: &SharedAutonomy) {
        self.record(|| Event::Goals(planner.tasks().iter().map(goal_of).collect()));
    }

    fn count(&self, f: impl FnOnce(&mut PlannerCounters)) {
        if let Ok(mut c) = self.counters.lock() {
            f(&mut c);
        }
    }

    fn refresh_hint(&self, planner: &SharedAutonomy) {
        let hint = written_hint(
            &planner.config().convention,
            planner.tasks(),
            self.start,
            planner.config().v_max,
            &self.frame,
        );
        if let Ok(mut h) = self.hint.lock() {
            *h = hint;
        }
    }
}

/// The point drawn for a task: its goal, or the handle of an axis skill.
fn goal_of(task: &convey_common::Task) -> Goal {
    let p = match &task.kind {
        convey_common::TaskKind::Reach { goal } => *goal,
        convey_common::TaskKind::Axis { handle, .. } => *handle,
    };
    Goal {
        name: task.name.clone(),
        position: arr(p),
    }
}

fn vec3(v: [f64; 3]) -> Vector {
    Vector::new3(v[0], v[1], v[2])
}

fn arr(v: Vector) -> [f64; 3] {
    [v.get(0), v.get(1), v.get(2)]
}

pub async fn run(
    robot_id: RobotId,
    zenoh: &node::ZenohArgs,
    recorder: Option<Recorder>,
    config: PlannerServiceConfig,
    scene_override: Option<PathBuf>,
    layout_override: Option<String>,
) -> Result<()> {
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
    let stale = Duration::from_secs_f64(config.stale_after_ms.max(1.0) / 1000.0);
    let planner = SharedAutonomy::new(
        layout.tasks.clone(),
        config.assistance.clone(),
        OptimizerSettings::REAL_TIME,
    )
    .map_err(|e| anyhow::anyhow!("invalid planner config: {e}"))?;
    let shared = Arc::new(Shared {
        planner: Mutex::new(planner),
        recorder: Mutex::new(recorder),
        last_tick: Mutex::new(None),
        robot: Mutex::new(None),
        robot_gate: Mutex::new(SequenceGate::default()),
        counters: Mutex::new(PlannerCounters::default()),
        hint: Mutex::new(String::new()),
        start: scene.start(),
        frame: scene.operator_frame.clone(),
        command_path: Mutex::new(CommandPath {
            operator_gate: SequenceGate::default(),
            executor_seq: 0,
            last_operator: None,
            session_id: node::new_session_id(),
        }),
        stale,
    });
    if let Ok(p) = shared.planner.lock() {
        shared.refresh_hint(&p);
        shared.record_goals(&p);
    }

    let keys = Keys::new(&robot_id);
    let session = zenoh.open().await?;
    let peers = PeerWatch::start(&session, &keys, Node::Planner).await?;
    let executor = node::control_publisher(&session, keys.executor_command())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;

    let state_shared = shared.clone();
    let _states = session
        .declare_subscriber(keys.robot_state())
        .callback(move |sample| {
            let payload = sample.payload().to_bytes();
            match RobotState::decode(&payload) {
                Ok(state) => {
                    let fresh = state_shared
                        .robot_gate
                        .lock()
                        .map(|mut g| g.accept(&state.header))
                        .unwrap_or(false);
                    if !fresh {
                        state_shared.count(|c| c.dropped_out_of_order += 1);
                        return;
                    }
                    state_shared.count(|c| c.robot_states += 1);
                    state_shared.record(|| Event::Robot(state));
                    if let Ok(mut r) = state_shared.robot.lock() {
                        *r = Some(LatestState {
                            state,
                            received: Instant::now(),
                        });
                    }
                }
                Err(e) => {
                    state_shared.count(|c| c.bad_payloads += 1);
                    BAD_STATE.warn(&e);
                }
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;

    // The command path runs in the subscriber callback itself: decode, check, tick,
    // publish — no hand-over to another thread between joystick and executor.
    let executor = Arc::new(executor);
    let op_shared = shared.clone();
    let op_executor = executor.clone();
    let _operator = session
        .declare_subscriber(keys.operator_command())
        .callback(move |sample| {
            let payload = sample.payload().to_bytes();
            match OperatorCommand::decode(&payload) {
                Ok(command) => {
                    if let Some(out) = handle_operator_command(&op_shared, &command)
                        && let Err(e) = op_executor.put(out.encode()).wait()
                    {
                        tracing::debug!("executor command not sent: {e}");
                    }
                }
                Err(e) => {
                    op_shared.count(|c| c.bad_payloads += 1);
                    BAD_OPERATOR.warn(&e);
                }
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;

    let config_queryable = session
        .declare_queryable(keys.planner_config())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let change_queryable = session
        .declare_queryable(keys.planner_config_change())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let reset_queryable = session
        .declare_queryable(keys.planner_reset())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let status_key = keys.planner_status();
    let mut status_timer =
        tokio::time::interval(Duration::from_secs_f64(1.0 / config.status_rate_hz));
    status_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut status_seq: u64 = 0;
    tracing::info!(
        "planner for robot {robot_id} up: scene {} layout {} ({} tasks), condition {}, convention {}",
        scene.name,
        layout.name,
        layout.tasks.len(),
        config.assistance.condition.name(),
        config.assistance.convention.name()
    );
    let shutdown = node::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = status_timer.tick() => {
                status_seq += 1;
                let status = build_status(&shared, &robot_id, status_seq, peers.peers());
                shared.record(|| Event::Status(Box::new(status.clone())));
                match serde_json::to_string(&status) {
                    Ok(json) => {
                        if let Err(e) = session.put(&status_key, json).await {
                            tracing::debug!("status not sent: {e}");
                        }
                    }
                    Err(e) => tracing::error!("status not serialisable: {e}"),
                }
            }
            Ok(query) = config_queryable.recv_async() => {
                let has_payload = query.payload().is_some_and(|p| !p.is_empty());
                let reply = if has_payload {
                    shared.count(|c| c.config_rejections += 1);
                    Err(format!("planner/config only reads; send changes to {}", keys.planner_config_change()))
                } else {
                    configure(&shared, &[])
                };
                answer_config(&shared, &query, &keys.planner_config(), reply).await;
            }
            Ok(query) = change_queryable.recv_async() => {
                let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let reply = configure(&shared, &payload);
                answer_config(&shared, &query, &keys.planner_config_change(), reply).await;
            }
            Ok(query) = reset_queryable.recv_async() => {
                if let Ok(mut p) = shared.planner.lock() {
                    p.reset();
                }
                if let Ok(mut t) = shared.last_tick.lock() {
                    *t = None;
                }
                tracing::info!("new interaction: belief reset");
                shared.record(|| Event::Message { warning: false, text: "new interaction: belief reset".into() });
                if let Err(e) = query.reply(keys.planner_reset(), r#"{"reset":true}"#).await {
                    tracing::warn!("reset reply failed: {e}");
                }
            }
        }
    }
    // Tell the executor to rest before leaving.
    let rest = shared.command_path.lock().ok().map(|mut path| {
        path.executor_seq += 1;
        ExecutorCommand {
            header: Header {
                session: path.session_id,
                seq: path.executor_seq,
                stamp_ns: wire::now_ns(),
            },
            velocity: [0.0; 3],
            operator_seq: 0,
            operator_stamp_ns: 0,
            engaged: false,
        }
    });
    if let Some(rest) = rest {
        let _ = executor.put(rest.encode()).await;
    }
    tracing::info!("planner stopped");
    let recorder = shared.recorder.lock().ok().and_then(|mut r| r.take());
    if let Some(mut recorder) = recorder {
        recorder.finish();
        if recorder.dropped() > 0 {
            tracing::warn!(
                "rerun: {} events dropped (the recording fell behind)",
                recorder.dropped()
            );
        }
    }
    session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

/// Checks one operator command (fresh, in order) and answers it with an executor
/// command, or with nothing if it must not be acted on.
fn handle_operator_command(shared: &Shared, command: &OperatorCommand) -> Option<ExecutorCommand> {
    let now_ns = wire::now_ns();
    if wire::age_s(command.header.stamp_ns, now_ns).abs() > shared.stale.as_secs_f64() {
        shared.count(|c| c.dropped_stale += 1);
        return None;
    }
    let mut path = shared.command_path.lock().ok()?;
    if !path.operator_gate.accept(&command.header) {
        shared.count(|c| c.dropped_out_of_order += 1);
        return None;
    }
    shared.count(|c| c.operator_commands += 1);
    let now = Instant::now();
    let dt = path
        .last_operator
        .map(|t| now.duration_since(t).as_secs_f64())
        .unwrap_or(0.01)
        .clamp(0.001, 0.1);
    path.last_operator = Some(now);
    let (velocity, engaged) = tick(shared, command, dt, shared.stale);
    path.executor_seq += 1;
    Some(ExecutorCommand {
        header: Header {
            session: path.session_id,
            seq: path.executor_seq,
            stamp_ns: wire::now_ns(),
        },
        velocity: arr(velocity),
        operator_seq: command.header.seq,
        operator_stamp_ns: command.header.stamp_ns,
        engaged,
    })
}

/// One tick for one operator command: the velocity to send and whether the executor
/// may move.
fn tick(shared: &Shared, command: &OperatorCommand, dt: f64, stale: Duration) -> (Vector, bool) {
    let robot = shared.robot.lock().ok().and_then(|r| {
        r.as_ref()
            .filter(|l| l.received.elapsed() <= stale && l.state.flags & flags::MOTION_REFUSED == 0)
            .map(|l| vec3(l.state.position))
    });
    let Some(position) = robot else {
        return (Vector::zeros(3), false);
    };
    let human = if command.deadman {
        vec3(command.velocity)
    } else {
        Vector::zeros(3)
    };
    let Ok(mut planner) = shared.planner.lock() else {
        return (Vector::zeros(3), false);
    };
    match planner.tick(position, human, dt) {
        Ok(out) => {
            shared.count(|c| {
                c.ticks += 1;
                c.refused_updates = planner.refused_updates();
            });
            if let Ok(mut t) = shared.last_tick.lock() {
                *t = Some(out);
            }
            if command.deadman {
                (out.blended, true)
            } else {
                (Vector::zeros(3), false)
            }
        }
        Err(e) => {
            BAD_OPERATOR.warn(&e);
            (Vector::zeros(3), false)
        }
    }
}

/// Replies to a config query, logging and recording a refusal.
async fn answer_config(
    shared: &Shared,
    query: &zenoh::query::Query,
    key: &str,
    reply: Result<String, String>,
) {
    let sent = match reply {
        Ok(json) => query.reply(key, json).await,
        Err(reason) => {
            tracing::warn!("config request refused: {reason}");
            shared.record(|| Event::Message {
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
fn configure(shared: &Shared, payload: &[u8]) -> Result<String, String> {
    let Ok(mut planner) = shared.planner.lock() else {
        return Err("planner unavailable".into());
    };
    if !payload.iter().all(|b| b.is_ascii_whitespace()) {
        let text =
            std::str::from_utf8(payload).map_err(|_| "request is not UTF-8 text".to_string())?;
        if text.len() > 1 << 20 {
            shared.count(|c| c.config_rejections += 1);
            return Err("request larger than 1 MiB".into());
        }
        let request: ConfigRequest = match crate::json_input::parse(text) {
            Ok(r) => r,
            Err(e) => {
                shared.count(|c| c.config_rejections += 1);
                return Err(one_line(&e.to_string()));
            }
        };
        if !request.is_empty() {
            if let Err(e) = request.apply(&mut planner) {
                shared.count(|c| c.config_rejections += 1);
                return Err(one_line(&e));
            }
            shared.count(|c| c.config_changes += 1);
            shared.refresh_hint(&planner);
            shared.record_goals(&planner);
            shared.record(|| Event::Message {
                warning: false,
                text: format!(
                    "config changed: condition {}, convention {}, ε {} m/s",
                    planner.config().condition.name(),
                    planner.config().convention.name(),
                    planner.config().epsilon.start
                ),
            });
            tracing::info!(
                "config changed: condition {}, convention {}, ε {} m/s",
                planner.config().condition.name(),
                planner.config().convention.name(),
                planner.config().epsilon.start
            );
        }
    }
    serde_json::to_string(&live_config(&planner)).map_err(|e| e.to_string())
}

fn one_line(s: &str) -> String {
    s.lines().next().unwrap_or("").to_string()
}

fn build_status(
    shared: &Shared,
    robot_id: &RobotId,
    seq: u64,
    peers: convey_common::status::Peers,
) -> PlannerStatus {
    let mut status = PlannerStatus {
        robot_id: robot_id.to_string(),
        seq,
        stamp_ns: wire::now_ns(),
        peers,
        ..PlannerStatus::default()
    };
    if let Ok(planner) = shared.planner.lock() {
        let tasks: &[Task] = planner.tasks();
        status.tasks = tasks.iter().map(|t| t.name.clone()).collect();
        for (t, p) in tasks.iter().zip(planner.belief().probabilities()) {
            status.belief.insert(t.name.clone(), p);
        }
        let star = planner.belief().most_likely();
        status.theta_star = tasks[star].name.clone();
        status.confidence = planner.belief().probability(star);
        status.condition = planner.config().condition.name().into();
        status.convention = Some(planner.config().convention.clone());
        status.epsilon = match planner.config().condition {
            Condition::Ours => planner.config().epsilon.start,
            _ => 0.0,
        };
    }
    if let Ok(Some(out)) = shared.last_tick.lock().as_deref() {
        status.epsilon = out.epsilon;
        status.beta = out.beta;
        status.human_action = arr(out.human_action);
        status.robot_action = arr(out.robot_action);
        status.blended = arr(out.blended);
    }
    if let Ok(robot) = shared.robot.lock()
        && let Some(l) = robot.as_ref()
    {
        status.robot_position = Some(l.state.position);
        status.robot_motion_refused = l.state.flags & flags::MOTION_REFUSED != 0;
    }
    if let Ok(h) = shared.hint.lock() {
        status.hint = h.clone();
    }
    if let Ok(c) = shared.counters.lock() {
        status.counters = c.clone();
    }
    status
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
