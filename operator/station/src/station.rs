//! The station's link to the rest: publishes operator commands at a fixed rate and
//! keeps the latest robot state and planner status. Synchronous (zenoh's `Wait`), so
//! the loop stays on one thread with the input device.

use convey_math::Vector;
use convey_node::{self as node, NodeArgs};
use convey_protocol::keys::{Keys, Node};
use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::{self, Header, OperatorCommand, RobotState};
use convey_viz::{Event, Recorder};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

pub struct Station {
    pub session: zenoh::Session,
    pub keys: Keys,
    publisher: zenoh::pubsub::Publisher<'static>,
    robot: Arc<Mutex<Option<(RobotState, Instant)>>>,
    status: Arc<Mutex<Option<PlannerStatus>>>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _alive: zenoh::liveliness::LivelinessToken,
    /// The rerun recording of what the station sees, if `--rerun` asked for one.
    recorder: Arc<Mutex<Option<Recorder>>>,
    /// Planner statuses that did not decode.
    bad_statuses: Arc<AtomicU64>,
    session_id: u32,
    seq: u64,
}

static BAD_STATUS: node::RateLimitedWarning =
    node::RateLimitedWarning::new("planner status ignored", Duration::from_secs(2));

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// What the station's commands take: the node options and where to record.
#[derive(Clone, Debug, clap::Args)]
pub struct StationArgs {
    #[command(flatten)]
    pub node: NodeArgs,
    #[command(flatten)]
    pub recording: convey_viz::RecordingArgs,
    #[command(flatten)]
    pub drawn_arm: convey_viz::DrawnArmArgs,
}

impl Station {
    pub fn connect(station_args: &StationArgs) -> anyhow::Result<Station> {
        let args = &station_args.node;
        let keys = Keys::new(&args.robot_id);
        let session = zenoh::open(args.zenoh.to_config()?).wait().map_err(err)?;
        let alive = session
            .liveliness()
            .declare_token(keys.alive(Node::Operator))
            .wait()
            .map_err(err)?;
        let publisher = node::control_publisher(&session, keys.operator_command())
            .wait()
            .map_err(err)?;
        let robot = Arc::new(Mutex::new(None));
        let status = Arc::new(Mutex::new(None));
        let recorder = Arc::new(Mutex::new(Recorder::start(
            &station_args.recording.rerun,
            "operator",
            &convey_viz::recording_id(&args.robot_id),
            station_args.drawn_arm.rerun_arm,
        )?));
        let record = |recorder: &Arc<Mutex<Option<Recorder>>>, event: Event| {
            if let Ok(slot) = recorder.lock()
                && let Some(r) = slot.as_ref()
            {
                r.send(event);
            }
        };
        let robot_slot = robot.clone();
        let robot_recorder = recorder.clone();
        let robot_sub = session
            .declare_subscriber(keys.robot_state())
            .callback(move |sample| {
                if let Ok(state) = RobotState::decode(&sample.payload().to_bytes()) {
                    record(&robot_recorder, Event::Robot(state));
                    if let Ok(mut r) = robot_slot.lock() {
                        *r = Some((state, Instant::now()));
                    }
                }
            })
            .wait()
            .map_err(err)?;
        let status_slot = status.clone();
        let bad_statuses = Arc::new(AtomicU64::new(0));
        let bad_status_count = bad_statuses.clone();
        let status_recorder = recorder.clone();
        let status_sub = session
            .declare_subscriber(keys.planner_status())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                match PlannerStatus::decode(&bytes) {
                    Ok(s) => {
                        record(&status_recorder, Event::Status(Box::new(s.clone())));
                        if let Ok(mut slot) = status_slot.lock() {
                            *slot = Some(s);
                        }
                    }
                    Err(e) => {
                        bad_status_count.fetch_add(1, Ordering::Relaxed);
                        BAD_STATUS.warn(&e);
                    }
                }
            })
            .wait()
            .map_err(err)?;
        Ok(Station {
            session,
            keys,
            publisher,
            robot,
            status,
            _subscribers: vec![robot_sub, status_sub],
            _alive: alive,
            recorder,
            bad_statuses,
            session_id: node::new_session_id(),
            seq: 0,
        })
    }

    pub fn publish(&mut self, velocity: Vector, deadman: bool) {
        self.seq += 1;
        let command = OperatorCommand {
            header: Header {
                session: self.session_id,
                seq: self.seq,
                stamp_ns: wire::now_ns(),
            },
            velocity: velocity.to_array3(),
            deadman,
        };
        if let Err(e) = self.publisher.put(command.encode()).wait() {
            tracing::debug!("operator command not sent: {e}");
        }
    }

    /// The end-effector position, if a robot state arrived in the last 200 ms.
    pub fn robot_position(&self) -> Option<Vector> {
        let r = self.robot.lock().ok()?;
        let (state, at) = r.as_ref()?;
        (at.elapsed() < Duration::from_millis(200)).then(|| Vector::from(state.position))
    }

    /// How many planner statuses did not decode so far.
    pub fn bad_statuses(&self) -> u64 {
        self.bad_statuses.load(Ordering::Relaxed)
    }

    pub fn status(&self) -> Option<PlannerStatus> {
        self.status.lock().ok()?.clone()
    }

    /// Undeclares everything and closes the session (no in-flight data left behind).
    pub fn close(self) {
        let Station {
            session,
            publisher,
            _subscribers,
            _alive,
            recorder,
            ..
        } = self;
        let _ = publisher.undeclare().wait();
        for s in _subscribers {
            let _ = s.undeclare().wait();
        }
        let taken = recorder.lock().ok().and_then(|mut r| r.take());
        if let Some(mut r) = taken {
            r.finish();
        }
        let _ = _alive.undeclare().wait();
        let _ = session.close().wait();
    }

    /// A get on `key`, returning the first reply's text (or its error).
    /// Asks `node` on `key`: waits for it to be up, then queries, within `timeout`.
    pub fn ask(
        &self,
        node: Node,
        key: &str,
        payload: Option<&str>,
        timeout: Duration,
    ) -> Result<String, node::query::QueryError> {
        node::query::ask(&self.session, &self.keys, node, key, payload, timeout)
    }
}
