//! The station's link to the rest: publishes operator commands at a fixed rate and
//! keeps the latest robot state, robot status and planner status with the time each
//! arrived, and the liveliness of the other nodes. Synchronous (zenoh's `Wait`), so
//! the loop stays on one thread with the input device.

use crate::mapping::Twist;
use anyhow::Context as _;
use convey_math::Vector;
use convey_node::{self as node, NodeArgs, PeerWatch};
use convey_protocol::keys::{Keys, Node};
use convey_protocol::prompt::{StudyPrompt, StudyReady};
use convey_protocol::status::{self, PlannerStatus, RobotStatus};
use convey_protocol::wire::{
    GripperRequest, GripperState, Header, OperatorCommand, RobotState, TwistFrames,
};
use convey_ros2::Qos;
use convey_ros2::msg::{self as ros2_msg, TwistStamped};
use convey_viz::{Event, RerunHandle, RerunRecorder};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// A value and when it arrived.
type Latest<T> = Arc<Mutex<Option<(T, Instant)>>>;

pub struct Station {
    pub session: zenoh::Session,
    pub keys: Keys,
    publisher: zenoh::pubsub::Publisher<'static>,
    robot: Latest<RobotState>,
    robot_status: Latest<RobotStatus>,
    status: Latest<PlannerStatus>,
    /// The study session's latest prompt (`convey-study session`), if one runs.
    prompt: Latest<StudyPrompt>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    peers: PeerWatch,
    /// The rerun recording of what the station sees, if `--rerun` asked for one.
    recorder: Option<RerunRecorder>,
    /// Planner statuses that did not decode.
    bad_statuses: Arc<AtomicU64>,
    stream_id: u32,
    seq: u64,
    /// When this station sent its first command.
    sending_since: Option<Instant>,
    /// The last ready answer and when it was sent (sent again while its step waits).
    ready_sent: Option<(StudyReady, Instant)>,
    /// In the ROS graph (`--ros2`, or a ROS 2 input).
    pub ros2: Option<convey_node::ros2::Ros2Node>,
    /// `--ros2`: the command, also as `geometry_msgs/TwistStamped`.
    ros2_command: Option<(convey_node::ros2::Ros2Publisher<TwistStamped>, TwistStamped)>,
    /// `--record`: the commands sent (`/convey/operator_command`) and the planner
    /// statuses received (`/convey/planner_status`).
    bag: Option<StationBag>,
}

struct StationBag {
    recorder: convey_bag::BagRecorder,
    commands: convey_bag::Channel<ros2_msg::OperatorCommand>,
}

static BAD_STATUS: node::RateLimitedWarning =
    node::RateLimitedWarning::new("status ignored", Duration::from_secs(2));

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// What the station's commands take: the node options and where to record.
#[derive(Clone, Debug, clap::Args)]
pub struct StationArgs {
    #[command(flatten)]
    pub node: NodeArgs,
    #[command(flatten)]
    pub recording: convey_viz::RerunArgs,
    #[command(flatten)]
    pub drawn_arm: convey_viz::DrawnArmArgs,
    #[command(flatten)]
    pub ros2: convey_node::ros2::Ros2Args,
    #[command(flatten)]
    pub bag: convey_bag::BagArgs,
}

/// Stores `value` as the latest, stamped now.
fn store<T>(slot: &Latest<T>, value: T) {
    if let Ok(mut s) = slot.lock() {
        *s = Some((value, Instant::now()));
    }
}

/// Keeps the latest message on `key` in `slot`; one that does not decode is counted in
/// `bad` and warned of (rate-limited).
fn keep_latest<T: Send + 'static, E: std::fmt::Display + 'static>(
    session: &zenoh::Session,
    key: String,
    slot: &Latest<T>,
    bad: &Arc<AtomicU64>,
    decode: fn(&[u8]) -> Result<T, E>,
) -> anyhow::Result<zenoh::pubsub::Subscriber<()>> {
    let (slot, bad) = (slot.clone(), bad.clone());
    session
        .declare_subscriber(key)
        .callback(move |sample| match decode(&sample.payload().to_bytes()) {
            Ok(value) => store(&slot, value),
            Err(e) => {
                bad.fetch_add(1, Ordering::Relaxed);
                BAD_STATUS.warn(&e);
            }
        })
        .wait()
        .map_err(err)
}

fn record(recorder: &Option<RerunHandle>, event: impl FnOnce() -> Event) {
    if let Some(r) = recorder {
        r.send(event());
    }
}

impl Station {
    pub fn connect(station_args: &StationArgs) -> anyhow::Result<Station> {
        let args = &station_args.node;
        let keys = Keys::new(&args.robot_id);
        let session = zenoh::open(args.zenoh.to_config()?).wait().map_err(err)?;
        // A second station is not refused (the planner follows the first and ignores
        // the other's commands); the panel shows the conflict.
        let peers = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?
            .block_on(PeerWatch::start(&session, &keys, Node::Operator, false))?;
        let publisher = node::control_publisher(&session, keys.operator_command())
            .wait()
            .map_err(err)?;
        let recorder = RerunRecorder::start(
            &station_args.recording.rerun,
            "operator",
            &convey_viz::recording_id(&args.robot_id),
            station_args.drawn_arm.rerun_arm,
        )?;
        let handle = || recorder.as_ref().map(RerunRecorder::handle);
        let robot: Latest<RobotState> = Arc::default();
        let (robot_slot, robot_recorder) = (robot.clone(), handle());
        let robot_sub = session
            .declare_subscriber(keys.robot_state())
            .callback(move |sample| {
                if let Ok(state) = RobotState::decode(&sample.payload().to_bytes()) {
                    record(&robot_recorder, || Event::Robot(state));
                    store(&robot_slot, state);
                }
            })
            .wait()
            .map_err(err)?;
        let bad_statuses = Arc::new(AtomicU64::new(0));
        let robot_status: Latest<RobotStatus> = Arc::default();
        let robot_status_sub = keep_latest(
            &session,
            keys.robot_status(),
            &robot_status,
            &bad_statuses,
            RobotStatus::decode,
        )?;
        let bag = station_args
            .bag
            .record
            .as_deref()
            .map(convey_bag::BagRecorder::create)
            .transpose()
            .context("starting the MCAP bag")?;
        let status_bag = bag
            .as_ref()
            .map(|b| b.channel::<ros2_msg::StringMessage>("/convey/planner_status"));
        let status: Latest<PlannerStatus> = Arc::default();
        let (status_slot, bad, status_recorder) = (status.clone(), bad_statuses.clone(), handle());
        let status_sub = session
            .declare_subscriber(keys.planner_status())
            .callback(move |sample| {
                let payload = sample.payload().to_bytes();
                match PlannerStatus::decode(&payload) {
                    Ok(s) => {
                        if let Some(channel) = &status_bag {
                            let now = convey_protocol::clock::now_ns();
                            let text = ros2_msg::StringMessage {
                                data: String::from_utf8_lossy(&payload).into_owned(),
                            };
                            channel.write(&text, now, s.stamp_ns);
                        }
                        record(&status_recorder, || Event::Status(Box::new(s.clone())));
                        store(&status_slot, s);
                    }
                    Err(e) => {
                        bad.fetch_add(1, Ordering::Relaxed);
                        BAD_STATUS.warn(&e);
                    }
                }
            })
            .wait()
            .map_err(err)?;
        let prompt: Latest<StudyPrompt> = Arc::default();
        let prompt_sub = keep_latest(
            &session,
            keys.study_prompt(),
            &prompt,
            &bad_statuses,
            StudyPrompt::decode,
        )?;
        Station {
            session,
            keys,
            publisher,
            robot,
            robot_status,
            status,
            prompt,
            _subscribers: vec![robot_sub, robot_status_sub, status_sub, prompt_sub],
            peers,
            recorder,
            bad_statuses,
            stream_id: node::new_stream_id(),
            seq: 0,
            sending_since: None,
            ready_sent: None,
            ros2: None,
            ros2_command: None,
            bag: bag.map(|recorder| StationBag {
                commands: recorder.channel("/convey/operator_command"),
                recorder,
            }),
        }
        .with_ros2(&station_args.ros2)
    }

    /// With `--ros2`: joins the ROS graph and publishes each command as a
    /// `TwistStamped` on `convey/operator_command` (base frame; zero while the deadman
    /// is released).
    fn with_ros2(mut self, args: &convey_node::ros2::Ros2Args) -> anyhow::Result<Station> {
        if !args.ros2 {
            return Ok(self);
        }
        let node = self.ros2_node(args)?;
        let publisher =
            node.publisher::<TwistStamped>("convey/operator_command", Qos::default())?;
        let message = TwistStamped {
            header: ros2_msg::Header {
                frame_id: "base".into(),
                ..Default::default()
            },
            ..Default::default()
        };
        self.ros2_command = Some((publisher, message));
        Ok(self)
    }

    /// The station's ROS 2 node, declared on first use.
    pub fn ros2_node(
        &mut self,
        args: &convey_node::ros2::Ros2Args,
    ) -> anyhow::Result<&convey_node::ros2::Ros2Node> {
        if self.ros2.is_none() {
            let node = convey_node::ros2::Ros2Node::declare(&self.session, args, "convey_operator")
                .context("joining the ROS 2 graph")?;
            self.ros2 = Some(node);
        }
        self.ros2.as_ref().context("ROS 2 node")
    }

    /// Sends one operator command: `twist` in `frames` (zero while the deadman is
    /// released, as the caller makes it) at the operator's speed scale, with the
    /// latest gripper request.
    pub fn publish(
        &mut self,
        twist: Twist,
        frames: TwistFrames,
        speed_scale: f64,
        deadman: bool,
        gripper: GripperRequest,
    ) {
        self.seq += 1;
        self.sending_since.get_or_insert_with(Instant::now);
        let command = OperatorCommand {
            header: Header {
                stream_id: self.stream_id,
                seq: self.seq,
                stamp_ns: convey_protocol::clock::now_ns(),
            },
            linear: twist.linear.to_array3(),
            angular: twist.angular,
            speed_scale,
            frames,
            deadman,
            gripper,
        };
        if let Err(e) = self.publisher.put(command.encode()).wait() {
            tracing::debug!("operator command not sent: {e}");
        }
        if let Some(bag) = &self.bag {
            bag.commands
                .write(&command, command.header.stamp_ns, command.header.stamp_ns);
        }
        // The ROS twist is in the base frame: tool-frame parts are turned with the
        // tool's latest orientation, and without one nothing is published.
        if self.ros2_command.is_none() {
            return;
        }
        let tool = self.robot_orientation();
        if let Some((publisher, message)) = self.ros2_command.as_mut() {
            let needs_tool = frames != TwistFrames::BASE;
            let Some((linear, angular)) = (match tool {
                Some(tool) => Some(command.in_base(&tool)),
                None if !needs_tool => Some((command.linear, command.angular)),
                None => None,
            }) else {
                return;
            };
            let stamp = command.header.stamp_ns;
            message.header.stamp = ros2_msg::Time::from_nanos(stamp);
            message.twist.linear = ros2_msg::Vector3::from_array(linear);
            message.twist.angular = ros2_msg::Vector3::from_array(angular);
            if let Err(e) = publisher.publish(message, stamp) {
                tracing::debug!("ROS 2 operator command not sent: {e}");
            }
        }
    }

    /// The latest robot state, if it arrived in the last 200 ms.
    fn fresh_robot_state(&self) -> Option<RobotState> {
        let r = self.robot.lock().ok()?;
        let (state, at) = r.as_ref()?;
        (at.elapsed() < Duration::from_millis(200)).then_some(*state)
    }

    /// The tool's orientation, if a robot state arrived in the last 200 ms.
    fn robot_orientation(&self) -> Option<[f64; 4]> {
        self.fresh_robot_state().map(|s| s.orientation)
    }

    /// The gripper's state, if a robot state arrived in the last 200 ms.
    pub fn gripper_state(&self) -> Option<GripperState> {
        self.fresh_robot_state().map(|s| s.gripper)
    }

    /// The end-effector position, if a robot state arrived in the last 200 ms.
    pub fn robot_position(&self) -> Option<Vector> {
        self.fresh_robot_state().map(|s| Vector::from(s.position))
    }

    /// How many statuses (planner's or robot's) did not decode so far.
    pub fn bad_statuses(&self) -> u64 {
        self.bad_statuses.load(Ordering::Relaxed)
    }

    /// The study session's latest prompt and how long ago it came (a session prompts
    /// every second while a step lasts).
    pub fn prompt(&self) -> Option<(StudyPrompt, Duration)> {
        let slot = self.prompt.lock().ok()?;
        let (prompt, at) = slot.as_ref()?;
        Some((prompt.clone(), at.elapsed()))
    }

    /// The study session's current step, if it is not silent (see
    /// [`convey_protocol::prompt::SILENT_AFTER`]) and not over.
    fn current_step(&self) -> Option<StudyPrompt> {
        self.prompt()
            .filter(|(p, age)| *age <= convey_protocol::prompt::SILENT_AFTER && !p.done)
            .map(|(p, _)| p)
    }

    /// Whether a study session's current step is not a reach (the arm homing, the
    /// participant asked to get ready): the stick moves nothing then.
    pub fn between_reaches(&self) -> bool {
        self.current_step().is_some_and(|p| p.task.is_none())
    }

    /// Answers the study session's current step with "ready" if it waits for it,
    /// saying what the station drives with (`input`); `false` when no step waits.
    pub fn answer_ready(&mut self, input: &str) -> bool {
        let Some(prompt) = self.current_step().filter(|p| p.ready) else {
            return false;
        };
        let ready = StudyReady {
            participant: prompt.participant,
            step: prompt.step,
            stream_id: status::stream_id_text(self.stream_id),
            input: input.to_string(),
        };
        self.send_ready(&ready);
        self.ready_sent = Some((ready, Instant::now()));
        true
    }

    /// Sends the last ready answer again, once a second, while its step is still the
    /// session's current one: a lost message does not leave the participant waiting.
    pub fn repeat_ready(&mut self) {
        let Some((ready, at)) = self.ready_sent.as_ref() else {
            return;
        };
        if at.elapsed() < READY_AGAIN {
            return;
        }
        let waiting = self
            .current_step()
            .is_some_and(|p| p.ready && p.step == ready.step && p.participant == ready.participant);
        if !waiting {
            self.ready_sent = None;
            return;
        }
        let ready = ready.clone();
        self.send_ready(&ready);
        self.ready_sent = Some((ready, Instant::now()));
    }

    fn send_ready(&self, ready: &StudyReady) {
        let sent = self
            .session
            .put(self.keys.study_ready(), ready.encode())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait();
        if let Err(e) = sent {
            tracing::warn!("ready not sent: {e}");
        }
    }

    /// The latest planner status, however old.
    pub fn status(&self) -> Option<PlannerStatus> {
        Some(self.status.lock().ok()?.as_ref()?.0.clone())
    }

    /// What the panel needs beyond the planner's status: its age, who is up, whether
    /// the planner follows this station, why the robot refuses motion.
    pub fn health(&self) -> Health {
        let now = Instant::now();
        let status = self.status.lock().ok();
        let planner = status.as_ref().and_then(|s| s.as_ref());
        let robot_status = self.robot_status.lock().ok();
        let robot = robot_status
            .as_ref()
            .and_then(|s| s.as_ref())
            .filter(|(_, at)| now.duration_since(*at) < ROBOT_STATUS_FRESH);
        let own = status::stream_id_text(self.stream_id);
        Health {
            status_age: planner.map(|(_, at)| now.duration_since(*at)),
            peers: self.peers.peers(),
            conflict: self.peers.conflict(),
            followed: planner.map(|(s, at)| {
                followed(
                    s.following_operator.as_deref(),
                    &own,
                    *at,
                    self.sending_since,
                )
            }),
            motion_refused: robot.and_then(|(s, _)| s.motion_refused.clone()),
            not_following: robot.and_then(|(s, _)| s.not_following.clone()),
            speed_slider: robot.and_then(|(s, _)| s.speed_slider),
            gripper: robot.map(|(s, _)| s.gripper.clone()),
            executor_wrong_version: robot.map_or(0, |(s, _)| s.counters.wrong_version),
        }
    }

    /// Undeclares everything, writes out the recording (bounded in time) and closes
    /// the session (no in-flight data left behind).
    pub fn close(self) {
        let Station {
            session,
            publisher,
            _subscribers,
            peers,
            recorder,
            bag,
            ..
        } = self;
        let _ = publisher.undeclare().wait();
        for s in _subscribers {
            let _ = s.undeclare().wait();
        }
        if let Some(mut r) = recorder {
            r.finish();
        }
        if let Some(bag) = bag {
            bag.recorder.close();
        }
        drop(peers);
        let _ = session.close().wait();
    }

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

/// How often a ready answer is sent again while its step still waits.
const READY_AGAIN: Duration = Duration::from_secs(1);

/// A robot status older than this is not shown (it is published at 5 Hz).
const ROBOT_STATUS_FRESH: Duration = Duration::from_secs(1);

/// A planner status that arrived this long after the station's first command should
/// show that the planner follows it (statuses come at 10 Hz; commands at the station's
/// rate).
const ANSWER_WITHIN: Duration = Duration::from_secs(1);

/// Whose commands the planner follows, by its status `following` (a stream id) that
/// arrived at `status_at`, for the station `own` that has sent since `sending_since`.
fn followed(
    following: Option<&str>,
    own: &str,
    status_at: Instant,
    sending_since: Option<Instant>,
) -> Followed {
    match following {
        Some(stream) if stream == own => Followed::This,
        Some(stream) => Followed::Other(stream.to_string()),
        None => match sending_since {
            Some(since) if status_at.saturating_duration_since(since) >= ANSWER_WITHIN => {
                Followed::NoStation
            }
            _ => Followed::NotYet,
        },
    }
}

/// Whose commands the planner follows, by its latest status.
#[derive(Clone, Debug, PartialEq)]
pub enum Followed {
    /// This station's.
    This,
    /// No station's, though this one has been sending for a while.
    NoStation,
    /// No station's yet: this one has sent nothing, or only just started.
    NotYet,
    /// Another station's (its stream id): this one's commands are ignored.
    Other(String),
}

/// The station's view of the rest of the system, for the panel.
#[derive(Clone, Debug)]
pub struct Health {
    /// How long ago the latest planner status arrived.
    pub status_age: Option<Duration>,
    /// Whose liveliness tokens are present.
    pub peers: convey_protocol::status::Peers,
    /// A kind of node up twice on this robot id, in words.
    pub conflict: Option<String>,
    /// Whose commands the planner follows.
    pub followed: Option<Followed>,
    /// The robot's own reason for refusing motion.
    pub motion_refused: Option<String>,
    /// Why the arm does not follow the commands now (a limit, the collision guard, …).
    pub not_following: Option<String>,
    /// A UR controller's speed slider (0–1).
    pub speed_slider: Option<f64>,
    /// The gripper as the robot reports it.
    pub gripper: Option<convey_protocol::status::GripperStatus>,
    /// Executor commands of another wire version the executor refused.
    pub executor_wrong_version: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_planner_not_yet_following_is_no_alarm_until_the_station_has_sent_a_while() {
        let start = Instant::now();
        let later = start + Duration::from_secs(2);
        // Nothing sent yet, or sent only just before the status: not yet.
        assert_eq!(followed(None, "0a", later, None), Followed::NotYet);
        assert_eq!(
            followed(None, "0a", later, Some(later - Duration::from_millis(300))),
            Followed::NotYet
        );
        // Sending for over a second and still no station followed: an alarm.
        assert_eq!(
            followed(None, "0a", later, Some(start)),
            Followed::NoStation
        );
        assert_eq!(followed(Some("0a"), "0a", later, None), Followed::This);
        assert_eq!(
            followed(Some("0b"), "0a", later, Some(start)),
            Followed::Other("0b".into())
        );
    }
}
