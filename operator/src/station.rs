//! The station's link to the rest: publishes operator commands at a fixed rate and
//! keeps the latest robot state and planner status. Synchronous (zenoh's `Wait`), so
//! the loop stays on one thread with the input device.

use convey_common::Vector;
use convey_common::keys::{Keys, Node};
use convey_common::node::{self, NodeArgs};
use convey_common::status::PlannerStatus;
use convey_common::wire::{self, Header, OperatorCommand, RobotState};
use convey_viz::{Event, Recorder};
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
    session_id: u32,
    seq: u64,
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

impl Station {
    pub fn connect(args: &NodeArgs) -> anyhow::Result<Station> {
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
            &args.rerun,
            "operator",
            &args.recording_id(),
            args.rerun_arm,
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
        let status_recorder = recorder.clone();
        let status_sub = session
            .declare_subscriber(keys.planner_status())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                if let Ok(s) = serde_json::from_slice::<PlannerStatus>(&bytes) {
                    record(&status_recorder, Event::Status(Box::new(s.clone())));
                    if let Ok(mut slot) = status_slot.lock() {
                        *slot = Some(s);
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
            velocity: [velocity.get(0), velocity.get(1), velocity.get(2)],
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
        (at.elapsed() < Duration::from_millis(200))
            .then(|| Vector::new3(state.position[0], state.position[1], state.position[2]))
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
    pub fn query(
        &self,
        key: &str,
        payload: Option<&str>,
        timeout: Duration,
    ) -> anyhow::Result<String> {
        let mut get = self.session.get(key).timeout(timeout);
        if let Some(p) = payload {
            get = get.payload(p.to_string());
        }
        let replies = get.wait().map_err(err)?;
        match replies.recv() {
            Ok(reply) => match reply.result() {
                Ok(sample) => Ok(sample.payload().try_to_string().map_err(err)?.into_owned()),
                Err(e) => anyhow::bail!(
                    "{key}: {}",
                    e.payload()
                        .try_to_string()
                        .map(|s| s.into_owned())
                        .unwrap_or_default()
                ),
            },
            Err(_) => anyhow::bail!(
                "{key}: no reply within {:?} (is the node running?)",
                timeout
            ),
        }
    }
}
