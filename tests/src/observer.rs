//! An in-process watcher of one robot's public keys for the cross-process tests: the
//! planner's status, the robot's state and status, and the executor commands on the
//! wire, each kept with the local time it arrived; plus queries to the queryables.

use anyhow::Result;
use convey_protocol::keys::{Keys, RobotId};
use convey_protocol::status::{PlannerStatus, RobotStatus};
use convey_protocol::wire::{ExecutorCommand, RobotState};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Locks `m`, carrying on with the data if a panicking callback poisoned it.
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

type Log<T> = Arc<Mutex<Vec<T>>>;

/// A zenoh session that records what one robot's nodes publish.
pub struct Observer {
    /// Its session.
    pub session: zenoh::Session,
    /// The robot's keys.
    pub keys: Keys,
    /// Every planner status.
    pub statuses: Log<PlannerStatus>,
    /// Every robot state.
    pub states: Log<RobotState>,
    /// Every executor command.
    pub commands: Log<ExecutorCommand>,
    /// Every robot status with the time it arrived here.
    pub robot_statuses: Log<(Instant, RobotStatus)>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

/// Subscribes `key`, keeping what `decode` accepts.
fn subscribe<T: Send + 'static>(
    session: &zenoh::Session,
    key: String,
    decode: impl Fn(&[u8]) -> Option<T> + Send + Sync + 'static,
    log: Log<T>,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    session
        .declare_subscriber(key)
        .callback(move |sample| {
            if let Some(value) = decode(&sample.payload().to_bytes()) {
                lock(&log).push(value);
            }
        })
        .wait()
        .map_err(convey_node::zenoh_error)
}

impl Observer {
    /// Opens a session with `config` and subscribes to `robot_id`'s keys.
    pub fn new(config: zenoh::Config, robot_id: &str) -> Result<Self> {
        let session = zenoh::open(config)
            .wait()
            .map_err(convey_node::zenoh_error)?;
        let keys = Keys::new(&RobotId::new(robot_id)?);
        let statuses: Log<PlannerStatus> = Arc::default();
        let states: Log<RobotState> = Arc::default();
        let commands: Log<ExecutorCommand> = Arc::default();
        let robot_statuses: Log<(Instant, RobotStatus)> = Arc::default();
        let subs = vec![
            subscribe(
                &session,
                keys.planner_status(),
                |p| PlannerStatus::decode(p).ok(),
                statuses.clone(),
            )?,
            subscribe(
                &session,
                keys.robot_state(),
                |p| RobotState::decode(p).ok(),
                states.clone(),
            )?,
            subscribe(
                &session,
                keys.executor_command(),
                |p| ExecutorCommand::decode(p).ok(),
                commands.clone(),
            )?,
            subscribe(
                &session,
                keys.robot_status(),
                |p| RobotStatus::decode(p).ok().map(|v| (Instant::now(), v)),
                robot_statuses.clone(),
            )?,
        ];
        Ok(Observer {
            session,
            keys,
            statuses,
            states,
            commands,
            robot_statuses,
            _subs: subs,
        })
    }

    /// Polls `f` until it gives a value; panics with `what` after `limit`.
    pub fn wait_for<T>(
        &self,
        what: &str,
        limit: Duration,
        mut f: impl FnMut(&Self) -> Option<T>,
    ) -> T {
        crate::poll_until(limit, || f(self))
            .unwrap_or_else(|| panic!("timed out waiting for {what}"))
    }

    /// The latest planner status.
    pub fn last_status(&self) -> Option<PlannerStatus> {
        lock(&self.statuses).last().cloned()
    }

    /// The latest robot state.
    pub fn last_state(&self) -> Option<RobotState> {
        lock(&self.states).last().copied()
    }

    /// The latest robot status.
    pub fn robot_status(&self) -> Option<RobotStatus> {
        lock(&self.robot_statuses).last().map(|(_, v)| v.clone())
    }

    /// Asks the queryable `key` (with `payload`); the reply's text, or the error's.
    pub fn query(&self, key: &str, payload: Option<&str>) -> std::result::Result<String, String> {
        query(&self.session, key, payload, Duration::from_secs(5))
    }
}

/// A get on `key` from `session` (with `payload`): the first reply's text, or the
/// error reply's text, or what went wrong when nobody answered within `timeout`.
pub fn query(
    session: &zenoh::Session,
    key: &str,
    payload: Option<&str>,
    timeout: Duration,
) -> std::result::Result<String, String> {
    match convey_node::query::query_text(session, key, payload, timeout) {
        Ok(text) => Ok(text),
        Err(convey_node::query::QueryError::Refused { reason, .. }) => Err(reason),
        Err(e) => Err(e.to_string()),
    }
}
