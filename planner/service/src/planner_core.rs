//! One robot's planner as a state machine: [`PlannerCore`] owns everything the planner
//! decides from — the tick (`SharedAutonomy`), the latest robot state, the sender
//! gates, the gripper relay, the counters, whether it commands — and each input is one
//! call given the moment it arrived ([`Now`]). A call returns what to send or fills
//! [`Outputs`]; it does no I/O, takes no lock and reads no clock, so every rule here
//! (gating, staleness, rest, failover, relay, live changes) is tested in-process with
//! a made-up clock. `crate::service` feeds it from one event stream and does the
//! sending.
//!
//! Nothing is acted on that is malformed, stale, replayed, out of order or from a
//! second sender: such payloads are counted and reported as an [`Output`]. Without a
//! fresh robot state, with the operator's deadman released, or when a tick fails, the
//! executor is told to rest. A standby (`--failover`) follows robot states and takes
//! the commanding planner's live configuration, but answers nothing until it is given
//! command.

use crate::command_period::CommandPeriod;
use crate::gripper_relay::GripperRelay;
use crate::ros2_out::Decided;
use convey_assist::adaptation::OperatorMeasures;
use convey_assist::assistance::{Gripper, SharedAutonomy, TickOutput};
use convey_assist::hint::{HintContext, written_hint};
use convey_assist::live_config::{ConfigRequest, LiveConfig, live_config};
use convey_assist::scene::OperatorFrame;
use convey_math::{ActionSet, Vector};
pub use convey_node::Now;
use convey_protocol::sender_gate::{Admission, SenderGate};
use convey_protocol::status::{
    self as status_msg, Peers, PlannerCounters, PlannerStatus, RobotStatus,
};
use convey_protocol::wire::{
    self, ExecutorCommand, GripperRequest, Header, OperatorCommand, RobotState, StateFlags,
};
use convey_ros2::msg::TickInput;
use std::time::{Duration, Instant};

/// How long a followed operator station or executor must have been silent before a
/// second one's stream is taken up (both send at 100 Hz or more).
pub const SENDER_RELEASE: Duration = Duration::from_secs(1);

/// How long the executor's word on which planner it follows counts.
const FOLLOWS_FOR: Duration = Duration::from_secs(1);

/// The control period a hint is worked out for: the station's 100 Hz command rate.
const HINT_DT: f64 = 0.01;

/// The largest change request taken.
pub const MAX_REQUEST: usize = 1 << 20;

/// What does not change while a planner runs.
pub struct CoreSetup {
    /// This planner's executor command stream (and its id as the status names it).
    pub stream_id: u32,
    /// Operator commands and robot states older than this are not acted on.
    pub stale: Duration,
    /// Where the arm starts and how the operator's frame sits (for the written hint).
    pub start: Vector,
    pub frame: OperatorFrame,
    /// The layout's objects on the table (in the configuration replies).
    pub objects: Vec<convey_arm::collision::Obstacle>,
    /// Where changes go (named when a read carries one).
    pub change_key: String,
    /// Whether to keep each tick's decision as ROS 2 messages (`--ros2`, `--record`).
    pub keep_decided: bool,
    /// A standby (`--failover`) until given command.
    pub standby: bool,
}

/// What an input produced, in the order it happened (the bag's order is the tick's):
/// what to record, and what is worth a log line or a rerun message.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    /// A robot state taken (for the recording).
    RobotState(RobotState),
    /// The tick's input as the bag records it (`--record`), at `at_ns` (wall clock).
    TickInput {
        input: TickInput,
        at_ns: u64,
    },
    /// A tick decided at `at_ns`: [`PlannerCore::decided`] holds it as ROS 2 messages.
    Decided {
        at_ns: u64,
    },
    /// A payload that did not decode.
    OperatorRefused(wire::DecodeError),
    StateRefused(wire::DecodeError),
    RobotStatusRefused(String),
    /// A second station's or executor's stream, ignored.
    ForeignStation {
        sender: u32,
        following: u32,
    },
    ForeignExecutor {
        sender: u32,
        following: u32,
    },
    /// The tick failed; the arm was told to rest.
    TickFailed(String),
    /// The belief was reset (a new interaction).
    BeliefReset(ResetCause),
    /// A new station: the operator measures start afresh.
    NewOperator,
    /// The fighting detector fired, and whether that switched to Written + Ours.
    Fighting {
        written_added: bool,
    },
    /// The configuration was set (a live change, a standby taking one).
    Configured,
}

/// Why the belief was reset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResetCause {
    /// A `planner/reset` request.
    Requested,
    /// This planner took command (`--failover`).
    TookCommand,
    /// The gripper opened after a carry.
    InteractionEnded,
}

/// What inputs produced, for the adapter to handle and clear; it keeps its capacity,
/// so a tick does not allocate.
pub struct Outputs(Vec<Output>);

impl Default for Outputs {
    fn default() -> Self {
        Outputs(Vec::with_capacity(16))
    }
}

impl Outputs {
    pub fn push(&mut self, output: Output) {
        self.0.push(output);
    }

    pub fn iter(&self) -> std::slice::Iter<'_, Output> {
        self.0.iter()
    }

    pub fn contains(&self, output: &Output) -> bool {
        self.0.contains(output)
    }

    pub fn clear(&mut self) {
        self.0.clear();
    }
}

/// A change request as the adapter parsed it, off the core's thread.
#[derive(Debug)]
pub struct ChangeRequest {
    pub request: ConfigRequest,
    /// The request as sent (for the bag).
    pub text: String,
}

impl ChangeRequest {
    /// Reads a `planner/config/change` payload: `Ok(None)` for an empty one (a read).
    pub fn parse(payload: &[u8]) -> Result<Option<ChangeRequest>, String> {
        if payload.iter().all(|b| b.is_ascii_whitespace()) {
            return Ok(None);
        }
        if payload.len() > MAX_REQUEST {
            return Err("request larger than 1 MiB".into());
        }
        let text = std::str::from_utf8(payload).map_err(|_| "request is not UTF-8 text")?;
        let request: ConfigRequest =
            convey_assist::json_input::parse(text).map_err(|e| one_line(&e.to_string()))?;
        Ok((!request.is_empty()).then(|| ChangeRequest {
            request,
            text: text.to_string(),
        }))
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

/// The latest robot state and when it arrived.
#[derive(Clone, Copy, Debug)]
struct LatestState {
    state: RobotState,
    received: Instant,
}

/// One robot's planner: its state, and one method per input.
pub struct PlannerCore {
    setup: CoreSetup,
    planner: SharedAutonomy,
    commanding: bool,
    counters: PlannerCounters,
    executor_seq: u64,
    last_tick: Option<TickOutput>,
    /// The linear velocity the last executor command carried (m/s, base frame).
    last_sent: Option<Vector>,
    robot: Option<LatestState>,
    /// One executor's states and one station's commands are followed at a time.
    robot_gate: SenderGate,
    operator_gate: SenderGate,
    /// The planner stream the executor says it follows, and when it said so.
    executor_follows: Option<(Option<String>, Instant)>,
    /// When operator commands arrive, for the tick's dt.
    command_period: CommandPeriod,
    /// The station stream the operator measures (adaptive ε, fighting) belong to: a
    /// new station is a new operator, measured from scratch.
    measured_station: Option<u32>,
    /// The followed station's speed scale, from its latest command.
    speed_scale: Option<f64>,
    gripper: GripperRelay,
    hint: String,
    /// The last tick's decision as ROS 2 messages (with `keep_decided`).
    decided: Decided,
    /// Live changes the configuration has been through (carried over from the
    /// planner a standby took it from).
    generation: u64,
    /// A standby: the planner stream and generation of the configuration it took
    /// last.
    adopted: Option<(String, u64)>,
    status_seq: u64,
}

impl PlannerCore {
    pub fn new(planner: SharedAutonomy, setup: CoreSetup) -> PlannerCore {
        let mut core = PlannerCore {
            commanding: !setup.standby,
            setup,
            planner,
            counters: PlannerCounters::default(),
            executor_seq: 0,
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
            decided: Decided::new(),
            generation: 0,
            adopted: None,
            status_seq: 0,
        };
        core.hint = core.hint_for_config();
        core
    }

    /// Whether this planner commands the robot now.
    pub fn commanding(&self) -> bool {
        self.commanding
    }

    /// The tick as it runs (its tasks and configuration).
    pub fn planner(&self) -> &SharedAutonomy {
        &self.planner
    }

    /// The last tick's decision as ROS 2 messages (see [`Outputs::decided`]).
    pub fn decided(&self) -> &Decided {
        &self.decided
    }

    #[cfg(test)]
    pub fn counters(&self) -> &PlannerCounters {
        &self.counters
    }

    /// The running configuration as `planner/config` replies it.
    pub fn config_reply(&self) -> Result<String, String> {
        let reply = LiveConfig {
            objects: self.setup.objects.clone(),
            stream_id: status_msg::stream_id_text(self.setup.stream_id),
            generation: self.generation,
            ..live_config(&self.planner)
        };
        serde_json::to_string(&reply).map_err(|e| e.to_string())
    }

    /// An operator command: checked (well formed, fresh, in order, the followed
    /// station), then answered with an executor command — or with nothing if it must
    /// not be acted on, or while standing by.
    pub fn on_operator_command(
        &mut self,
        payload: &[u8],
        now: Now,
        out: &mut Outputs,
    ) -> Option<ExecutorCommand> {
        if !self.commanding {
            return None;
        }
        let command = match OperatorCommand::decode(payload) {
            Ok(command) => command,
            Err(e) => {
                self.count_refused(e);
                out.push(Output::OperatorRefused(e));
                return None;
            }
        };
        if convey_protocol::clock::age_s(command.header.stamp_ns, now.wall_ns).abs()
            > self.setup.stale.as_secs_f64()
        {
            self.counters.dropped_stale += 1;
            return None;
        }
        match self.operator_gate.admit(&command.header, now.instant) {
            Admission::Accepted => {}
            Admission::OutOfOrder => {
                self.counters.dropped_out_of_order += 1;
                return None;
            }
            Admission::Foreign { following } => {
                self.counters.foreign_operator_commands += 1;
                out.push(Output::ForeignStation {
                    sender: command.header.stream_id,
                    following,
                });
                return None;
            }
        }
        self.counters.operator_commands += 1;
        self.speed_scale = Some(command.speed_scale);
        if self.measured_station != Some(command.header.stream_id) {
            self.measured_station = Some(command.header.stream_id);
            self.planner.set_measures(OperatorMeasures::default());
            out.push(Output::NewOperator);
        }
        let dt = self.command_period.next(now.instant);
        self.gripper.hear(command.header.stream_id, command.gripper);
        let sent = Sent {
            gripper: self.gripper.sent,
            ..self.tick(&command, dt, now, out)
        };
        self.last_sent = Some(sent.linear);
        Some(self.executor_command(sent, Some(&command.header), now))
    }

    /// One tick for one operator command: what to send the executor. Inference and the
    /// blend are on translation (the tasks are positions); the operator's angular
    /// velocity passes through as teleoperation, resolved into the base frame like
    /// the linear one.
    fn tick(&mut self, command: &OperatorCommand, dt: f64, now: Now, out: &mut Outputs) -> Sent {
        let stale = self.setup.stale;
        let state = self.robot.and_then(|l| {
            (now.instant.saturating_duration_since(l.received) <= stale
                && !l.state.flags.contains(StateFlags::MOTION_REFUSED))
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
        let gripper = gripper_of(state.gripper);
        let input = TickInput {
            stamp_ns: now.wall_ns,
            dt,
            position: position.to_array3(),
            human_action: human.to_array3(),
            speed_scale: command.speed_scale,
            deadman: command.deadman,
            gripper: crate::bag::gripper_code(gripper),
        };
        out.push(Output::TickInput {
            input,
            at_ns: now.wall_ns,
        });
        let tick = match self.planner.tick_with_gripper(position, human, dt, gripper) {
            Ok(tick) => tick,
            Err(e) => {
                self.counters.failed_ticks += 1;
                out.push(Output::TickFailed(e.to_string()));
                return Sent::rest();
            }
        };
        self.counters.ticks += 1;
        self.counters.refused_updates = self.planner.refused_updates();
        self.last_tick = Some(tick);
        // The speed scale slows what is sent, operator and assistance alike; the tick
        // (inference, eq. (opt)) sees the operator's input as given, so what the robot
        // reads does not change with the speed.
        let scale = command.speed_scale;
        let (linear, angular) = if command.deadman {
            (tick.blended * scale, angular.map(|w| w * scale))
        } else {
            (Vector::zeros(3), [0.0; 3])
        };
        if self.setup.keep_decided {
            self.decided
                .update(&linear, &angular, &self.planner, now.wall_ns);
            out.push(Output::Decided { at_ns: now.wall_ns });
        }
        if tick.interaction_ended {
            out.push(Output::BeliefReset(ResetCause::InteractionEnded));
        }
        if tick.fighting_detected_now {
            // Once per operator: the detector stays fired.
            out.push(Output::Fighting {
                written_added: convey_assist::status::adds_written(
                    self.planner.config(),
                    self.planner.measures(),
                ),
            });
        }
        Sent {
            linear,
            angular,
            speed_scale: scale,
            engaged: command.deadman,
            gripper: GripperRequest::default(),
        }
    }

    /// A robot state from an executor: taken if well formed, in order and from the
    /// followed executor (a standby follows states too).
    pub fn on_robot_state(&mut self, payload: &[u8], now: Now, out: &mut Outputs) {
        let state = match RobotState::decode(payload) {
            Ok(state) => state,
            Err(e) => {
                self.count_refused(e);
                out.push(Output::StateRefused(e));
                return;
            }
        };
        match self.robot_gate.admit(&state.header, now.instant) {
            Admission::Accepted => {}
            Admission::OutOfOrder => {
                self.counters.dropped_out_of_order += 1;
                return;
            }
            Admission::Foreign { following } => {
                self.counters.foreign_robot_states += 1;
                out.push(Output::ForeignExecutor {
                    sender: state.header.stream_id,
                    following,
                });
                return;
            }
        }
        self.robot = Some(LatestState {
            state,
            received: now.instant,
        });
        self.counters.robot_states += 1;
        out.push(Output::RobotState(state));
    }

    /// The executor's status: which planner it follows.
    pub fn on_robot_status(&mut self, payload: &[u8], now: Now, out: &mut Outputs) {
        match RobotStatus::decode(payload) {
            Ok(status) => self.executor_follows = Some((status.following_planner, now.instant)),
            Err(e) => out.push(Output::RobotStatusRefused(e.to_string())),
        }
    }

    /// A change request (parsed by the adapter, or refused there with `Err`): applied
    /// between ticks, answered with the whole configuration. `None` while standing by
    /// (the commanding planner answers).
    pub fn on_config_change(
        &mut self,
        request: Result<Option<ChangeRequest>, String>,
        out: &mut Outputs,
    ) -> Option<Result<String, String>> {
        if !self.commanding {
            return None;
        }
        let applied = request.and_then(|change| match change {
            Some(change) => change.request.apply(&mut self.planner).map(|()| true),
            None => Ok(false),
        });
        match applied {
            Err(reason) => {
                self.counters.config_rejections += 1;
                Some(Err(one_line(&reason)))
            }
            Ok(changed) => {
                if changed {
                    self.counters.config_changes += 1;
                    self.generation += 1;
                    self.configured(out);
                }
                Some(self.config_reply())
            }
        }
    }

    /// A read of the configuration on `planner/config` (which takes no change: one
    /// with a payload is refused). `None` while standing by.
    pub fn on_config_read(&mut self, has_payload: bool) -> Option<Result<String, String>> {
        if !self.commanding {
            return None;
        }
        if has_payload {
            self.counters.config_rejections += 1;
            return Some(Err(format!(
                "planner/config only reads; send changes to {}",
                self.setup.change_key
            )));
        }
        Some(self.config_reply())
    }

    /// A belief reset (a new interaction). Whether it was done: not while standing by.
    pub fn on_reset(&mut self, out: &mut Outputs) -> bool {
        if !self.commanding {
            return false;
        }
        self.planner.reset();
        // The status then says what happened since: nothing sent yet, not the last
        // command of the interaction before beside a fresh tie.
        self.last_tick = None;
        self.last_sent = None;
        out.push(Output::BeliefReset(ResetCause::Requested));
        true
    }

    /// The commanding planner's whole live configuration, taken by a standby so that
    /// it takes over with it — unless it is one taken already (the same planner's,
    /// not a later generation). Returns whether it was taken; a commanding planner
    /// takes none.
    pub fn on_live_config(&mut self, live: LiveConfig, out: &mut Outputs) -> Result<bool, String> {
        if self.commanding {
            return Ok(false);
        }
        if let Some((stream_id, generation)) = &self.adopted
            && *stream_id == live.stream_id
            && *generation >= live.generation
        {
            return Ok(false);
        }
        let from = (live.stream_id.clone(), live.generation);
        live.adopt(&mut self.planner)?;
        self.generation = from.1;
        self.adopted = Some(from);
        self.configured(out);
        Ok(true)
    }

    /// Takes command of the robot (`--failover`: its planner is gone): a fresh belief
    /// and fresh operator measures, the station followed anew; only operator commands
    /// that arrive from now on are acted on.
    pub fn take_command(&mut self, out: &mut Outputs) {
        if self.commanding {
            return;
        }
        self.planner.reset();
        self.last_tick = None;
        self.last_sent = None;
        self.command_period.restart();
        // The next command's station is then a new one: its measures start afresh.
        self.measured_station = None;
        self.operator_gate = SenderGate::new(SENDER_RELEASE);
        self.counters.takeovers += 1;
        self.commanding = true;
        out.push(Output::BeliefReset(ResetCause::TookCommand));
    }

    /// Gives up command (another planner outranks this one): acts on nothing from now.
    pub fn yield_command(&mut self) {
        self.commanding = false;
    }

    /// The status timer: the next `planner/status`, or `None` while standing by.
    /// `peers` and `conflict` are what the liveliness watch sees.
    pub fn on_status_timer(
        &mut self,
        robot_id: &str,
        peers: Peers,
        conflict: Option<String>,
        now: Now,
    ) -> Option<PlannerStatus> {
        if !self.commanding {
            return None;
        }
        self.status_seq += 1;
        Some(self.status(robot_id, peers, conflict, now))
    }

    /// The live-configuration timer: the configuration to publish for the standbys,
    /// or `None` while standing by.
    pub fn on_live_config_timer(&self) -> Option<String> {
        self.commanding.then(|| self.config_reply().ok()).flatten()
    }

    /// The last word to the executor when the planner stops: rest, if it commands.
    pub fn on_stop(&mut self, now: Now) -> Option<ExecutorCommand> {
        self.commanding
            .then(|| self.executor_command(Sent::rest(), None, now))
    }

    /// After the configuration was set: the hint for it.
    fn configured(&mut self, out: &mut Outputs) {
        self.hint = self.hint_for_config();
        out.push(Output::Configured);
    }

    fn hint_for_config(&self) -> String {
        let config = self.planner.config();
        let actions = config
            .actions
            .build(self.planner.dim(), config.v_max)
            .unwrap_or(ActionSet::Ball {
                v_max: config.v_max,
            });
        written_hint(
            &config.convention,
            self.planner.tasks(),
            &HintContext {
                start: self.setup.start,
                dt: HINT_DT,
                actions: &actions,
                v_max: config.v_max,
                frame: &self.setup.frame,
            },
        )
    }

    /// Counts a payload that did not decode: another wire version apart from the rest.
    fn count_refused(&mut self, e: wire::DecodeError) {
        match e {
            wire::DecodeError::Version(_) => self.counters.wrong_version += 1,
            _ => self.counters.bad_payloads += 1,
        }
    }

    /// The next executor command of this planner's stream.
    fn executor_command(
        &mut self,
        sent: Sent,
        answers: Option<&Header>,
        now: Now,
    ) -> ExecutorCommand {
        self.executor_seq += 1;
        ExecutorCommand {
            header: Header {
                stream_id: self.setup.stream_id,
                seq: self.executor_seq,
                stamp_ns: now.wall_ns,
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

    fn status(
        &self,
        robot_id: &str,
        peers: Peers,
        conflict: Option<String>,
        now: Now,
    ) -> PlannerStatus {
        let own = status_msg::stream_id_text(self.setup.stream_id);
        let mut status = PlannerStatus {
            robot_id: robot_id.to_string(),
            seq: self.status_seq,
            stamp_ns: now.wall_ns,
            peers,
            counters: self.counters.clone(),
            stream_id: own.clone(),
            conflict,
            ..PlannerStatus::default()
        };
        // The executor names the planner it follows; if that is not this one, this
        // planner's commands are refused — say so whatever the liveliness tokens show.
        if let Some((Some(followed), at)) = &self.executor_follows
            && now.instant.saturating_duration_since(*at) < FOLLOWS_FOR
            && *followed != own
        {
            status.conflict = Some(format!(
                "the arm follows another planner (stream {followed}); this planner's ({own}) commands are refused"
            ));
        }
        let planner = &self.planner;
        convey_assist::status::describe(
            &mut status,
            planner,
            self.last_tick.as_ref(),
            self.last_sent.map_or([0.0; 3], |v| v.to_array3()),
        );
        status.speed_scale = self.speed_scale;
        if let Some(l) = &self.robot {
            status.robot_position = Some(l.state.position);
            status.robot_motion_refused = l.state.flags.contains(StateFlags::MOTION_REFUSED);
        }
        status.following_operator = self
            .operator_gate
            .following(now.instant)
            .map(status_msg::stream_id_text);
        status.hint = self.hint.clone();
        status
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

fn one_line(s: &str) -> String {
    s.lines().next().unwrap_or("").to_string()
}

#[cfg(test)]
mod tests;
