//! The dashboard's subscriptions: each callback decodes its payload, tags it with the
//! robot id from the key and hands it on with `try_send` — it never waits, so a
//! slow viewer costs dashboard frames (counted), never anything a node does. Payloads
//! that do not decode are counted and reported (rate-limited), never fatal.

use anyhow::Result;
use convey_node::RateLimitedWarning;
use convey_protocol::keys::{RobotId, Robots, robot_of_key};
use convey_protocol::status::{PlannerStatus, RobotStatus};
use convey_protocol::wire::RobotState;
use convey_viz::{Event, GoalMarker};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Frames waiting for the dashboard thread (several seconds of a few cells).
const QUEUE: usize = 8192;

/// What the dashboard thread gets.
pub enum Incoming {
    /// One robot's event.
    Robot { robot_id: RobotId, event: Event },
    /// A line for the dashboard's own log.
    Note { warning: bool, text: String },
}

static UNREADABLE: RateLimitedWarning =
    RateLimitedWarning::new("dashboard: payload ignored", Duration::from_secs(5));

#[derive(Default)]
struct Counters {
    dropped: AtomicU64,
    unreadable: AtomicU64,
}

/// Subscribes to `key` (of one robot or all); `on_payload` gets the robot id of each
/// sample's key and its payload (samples on keys without a robot id are ignored).
fn subscribe(
    session: &zenoh::Session,
    key: String,
    on_payload: impl Fn(RobotId, &str, &[u8]) + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    session
        .declare_subscriber(key)
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            if let Some(robot_id) = robot_of_key(key) {
                on_payload(robot_id, key, &sample.payload().to_bytes());
            }
        })
        .wait()
        .map_err(convey_node::zenoh_error)
}

/// The live subscriptions (undeclared on drop) and their counters.
pub struct Intake {
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    counters: Arc<Counters>,
}

#[derive(Clone)]
struct Sink {
    tx: SyncSender<Incoming>,
    counters: Arc<Counters>,
}

impl Sink {
    fn send(&self, incoming: Incoming) {
        if let Err(TrySendError::Full(_)) = self.tx.try_send(incoming) {
            self.counters.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn robot(&self, robot_id: RobotId, event: Event) {
        self.send(Incoming::Robot { robot_id, event });
    }

    /// Counts an unreadable payload and says so on the dashboard.
    fn unreadable(&self, key: &str, why: &dyn std::fmt::Display) {
        self.counters.unreadable.fetch_add(1, Ordering::Relaxed);
        UNREADABLE.warn(&format_args!("{key}: {why}"));
        self.send(Incoming::Note {
            warning: true,
            text: format!("unreadable payload on {key}: {why}"),
        });
    }
}

impl Intake {
    /// Subscribes to `robots` on `session`; robot states are handed on at most
    /// `states_hz` per robot.
    pub fn start(
        session: &zenoh::Session,
        robots: &Robots,
        states_hz: f64,
    ) -> Result<(Intake, Receiver<Incoming>)> {
        let (tx, rx) = sync_channel(QUEUE);
        let counters = Arc::new(Counters::default());
        let sink = Sink {
            tx,
            counters: counters.clone(),
        };
        let err = |e: zenoh::Error| anyhow::anyhow!("{e}");
        let mut subscribers = Vec::new();

        // Per robot: the task names last seen, so the goals are asked for again when
        // the task set changes.
        let tasks_seen: Arc<Mutex<BTreeMap<String, Vec<String>>>> = Arc::default();
        let (s, goals_session) = (sink.clone(), session.clone());
        subscribers.push(subscribe(
            session,
            robots.planner_status(),
            move |robot_id, key, payload| match PlannerStatus::decode(payload) {
                Ok(status) => {
                    let new_tasks = tasks_seen.lock().is_ok_and(|mut seen| {
                        let known = seen.get(robot_id.as_str()) == Some(&status.tasks);
                        if !known {
                            seen.insert(robot_id.to_string(), status.tasks.clone());
                        }
                        !known
                    });
                    if new_tasks {
                        ask_goals(&goals_session, &robot_id, &s);
                    }
                    s.robot(robot_id, Event::Status(Box::new(status)));
                }
                Err(e) => s.unreadable(key, &e),
            },
        )?);
        // States stream at 100–500 Hz and never stop, so most are dropped here, once
        // decoded (bad ones are still counted) but before they are queued; the
        // drawing thread's pace keeps the newest of those handed on.
        let s = sink.clone();
        let gap = Duration::from_secs_f64(1.0 / states_hz);
        let handed: Mutex<BTreeMap<String, Instant>> = Mutex::default();
        subscribers.push(subscribe(
            session,
            robots.robot_state(),
            move |robot_id, key, payload| match RobotState::decode(payload) {
                Ok(state) => {
                    let now = Instant::now();
                    let due =
                        handed
                            .lock()
                            .is_ok_and(|mut last| match last.get_mut(robot_id.as_str()) {
                                Some(t) if now.duration_since(*t) < gap => false,
                                Some(t) => {
                                    *t = now;
                                    true
                                }
                                None => {
                                    last.insert(robot_id.to_string(), now);
                                    true
                                }
                            });
                    if due {
                        s.robot(robot_id, Event::Robot(state));
                    }
                }
                Err(e) => s.unreadable(key, &e),
            },
        )?);
        // Executor statuses: the refusal of motion as it changes.
        let refused: Arc<Mutex<BTreeMap<String, Option<String>>>> = Arc::default();
        let s = sink.clone();
        subscribers.push(subscribe(
            session,
            robots.robot_status(),
            move |robot_id, key, payload| match RobotStatus::decode(payload) {
                Ok(status) => {
                    let changed = refused.lock().is_ok_and(|mut r| {
                        let before = r.insert(robot_id.to_string(), status.motion_refused.clone());
                        before.flatten() != status.motion_refused
                    });
                    if changed {
                        let (warning, text) = match &status.motion_refused {
                            Some(why) => (true, format!("executor refuses motion: {why}")),
                            None => (false, "executor accepts motion".to_string()),
                        };
                        s.robot(robot_id, Event::Message { warning, text });
                    }
                }
                Err(e) => s.unreadable(key, &e),
            },
        )?);
        // Nodes coming and going.
        let s = sink.clone();
        subscribers.push(
            session
                .liveliness()
                .declare_subscriber(robots.alive())
                .history(true)
                .callback(move |sample| {
                    let key = sample.key_expr().as_str();
                    let Some(robot_id) = robot_of_key(key) else {
                        return;
                    };
                    let node = key.split('/').nth(3).unwrap_or("node");
                    let text = match sample.kind() {
                        zenoh::sample::SampleKind::Put => format!("{node} up"),
                        zenoh::sample::SampleKind::Delete => format!("{node} gone"),
                    };
                    let warning = sample.kind() == zenoh::sample::SampleKind::Delete;
                    s.robot(robot_id, Event::Message { warning, text });
                })
                .wait()
                .map_err(err)?,
        );
        Ok((
            Intake {
                _subscribers: subscribers,
                counters,
            },
            rx,
        ))
    }

    /// Frames dropped because the dashboard thread fell behind.
    pub fn dropped(&self) -> u64 {
        self.counters.dropped.load(Ordering::Relaxed)
    }

    /// Payloads that did not decode.
    pub fn unreadable(&self) -> u64 {
        self.counters.unreadable.load(Ordering::Relaxed)
    }
}

/// Asks the robot's planner for its tasks' goals, off the callback thread.
fn ask_goals(session: &zenoh::Session, robot_id: &RobotId, sink: &Sink) {
    let (session, robot_id, sink) = (session.clone(), robot_id.clone(), sink.clone());
    let spawned = std::thread::Builder::new()
        .name("goals".into())
        .spawn(move || {
            let keys = convey_protocol::keys::Keys::new(&robot_id);
            let reply = convey_node::query::ask(
                &session,
                &keys,
                convey_protocol::keys::Node::Planner,
                &keys.planner_config(),
                None,
                Duration::from_secs(5),
            );
            let text = reply.ok();
            let goals = text.as_deref().and_then(goals_of);
            if let Some(objects) = text.as_deref().and_then(objects_of) {
                sink.robot(robot_id.clone(), Event::Objects(objects));
            }
            match goals {
                Some(goals) => sink.robot(robot_id, Event::Goals(goals)),
                None => sink.send(Incoming::Note {
                    warning: true,
                    text: format!("robot {robot_id}: the planner's goals could not be read"),
                }),
            }
        });
    if let Err(e) = spawned {
        tracing::warn!("dashboard: no thread to read the goals: {e}");
    }
}

/// The goals in a planner's configuration reply.
/// The objects on the table in a planner config reply (none if it lists none).
fn objects_of(text: &str) -> Option<Vec<convey_arm::collision::Obstacle>> {
    let value: serde_json::Value = serde_json::from_str(text).ok()?;
    let objects: Vec<convey_arm::collision::Obstacle> =
        serde_json::from_value(value.get("objects")?.clone()).ok()?;
    (!objects.is_empty()).then_some(objects)
}

fn goals_of(text: &str) -> Option<Vec<GoalMarker>> {
    let value: serde_json::Value = serde_json::from_str(text).ok()?;
    let tasks: Vec<convey_math::Task> = serde_json::from_value(value.get("tasks")?.clone()).ok()?;
    Some(
        tasks
            .iter()
            .map(|t| GoalMarker {
                name: t.name.clone(),
                position: t.final_point().to_array3(),
            })
            .collect(),
    )
}
