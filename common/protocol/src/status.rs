//! The status messages, published as JSON: the planner's on
//! `convey/<robot_id>/planner/status` (25 Hz) and the executor's on
//! `convey/<robot_id>/robot/status` (5 Hz). One encode/decode entry per message.
//! Readers tolerate fields they do not know and fill the ones a sender left out with
//! their defaults, so a newer node's status does not blind an older station.

use convey_math::convention::ConventionSpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use thiserror::Error;

/// A status payload that is not a status of its kind.
#[derive(Debug, Error)]
#[error("undecodable {what}: {reason}")]
pub struct StatusDecodeError {
    what: &'static str,
    reason: String,
}

fn decode<T: serde::de::DeserializeOwned>(
    what: &'static str,
    bytes: &[u8],
) -> Result<T, StatusDecodeError> {
    serde_json::from_slice(bytes).map_err(|e| StatusDecodeError {
        what,
        reason: e.to_string(),
    })
}

fn encode<T: Serialize>(status: &T) -> String {
    // Plain structs of numbers, strings and maps with string keys always serialise.
    serde_json::to_string(status).unwrap_or_default()
}

/// The planner's status.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlannerStatus {
    /// The robot the planner serves.
    pub robot_id: String,
    /// Increases by one per status.
    pub seq: u64,
    /// Wall clock of the planner host (ns since the Unix epoch).
    pub stamp_ns: u64,
    /// `ours`, `no-assist`, `written` or `teleop`.
    pub condition: String,
    /// Task names in scene order.
    pub tasks: Vec<String>,
    /// b(θ) per task name.
    pub belief: BTreeMap<String, f64>,
    /// θ*: the most likely task's name.
    pub theta_star: String,
    /// b(θ*).
    pub confidence: f64,
    /// The running convention.
    pub convention: Option<ConventionSpec>,
    /// ε in force (m/s of forgone progress).
    pub epsilon: f64,
    /// The human's share of the last blended command.
    pub human_share: f64,
    /// Last operator command, revealing action and blended command (m/s, base frame).
    pub human_action: [f64; 3],
    /// The revealing + assistive action a_R (m/s).
    pub robot_action: [f64; 3],
    /// The linear velocity the executor was last sent (m/s, base frame): the tick's
    /// blend times the speed scale, zero with the deadman released or the arm at rest.
    pub blended: [f64; 3],
    /// What the tick's blend proposed (m/s), before the deadman and the speed scale:
    /// what would be sent with the deadman held.
    pub proposed: [f64; 3],
    /// b(θ*) measured from the uniform belief: 0 at a tie, 1 when sure; the blend
    /// gives the robot a share only above its threshold.
    pub certainty: f64,
    /// The arm is at θ*'s goal (or grasp point) and held there.
    pub arrived: bool,
    /// The task whose grasp the robot carries out (the gripper closed at its grasp
    /// point), if any.
    pub carrying: Option<String>,
    /// The followed station's speed scale (0.1–1), or `None` before its first command.
    pub speed_scale: Option<f64>,
    /// The plain-language hint (always computed; shown to the operator in `written`).
    pub hint: String,
    /// Last end-effector position reported by the executor.
    pub robot_position: Option<[f64; 3]>,
    /// The executor reports that it refuses motion (stop, fault).
    pub robot_motion_refused: bool,
    /// What the planner did with what it received.
    pub counters: PlannerCounters,
    /// The stream id (8 hex digits) of this planner's executor commands; the executor's
    /// `following_planner` names the planner whose commands it follows.
    pub stream_id: String,
    /// The stream id (8 hex digits) of the operator station whose commands the planner
    /// follows, or `None` while none is sending. Every other station's are ignored.
    pub following_operator: Option<String>,
    /// A conflict on this robot id, in words (two planners, two executors, or the arm
    /// following another planner), or `None`.
    pub conflict: Option<String>,
    /// The nodes it sees.
    pub peers: Peers,
    /// What the planner measured of the operator: adaptive ε and the fighting
    /// detector.
    pub adaptation: AdaptationStatus,
}

/// Adaptive ε and the detector of an operator who fights the guidance, as measured
/// from the operator's inputs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AdaptationStatus {
    /// Whether adaptive ε is on.
    pub adaptive_epsilon: bool,
    /// The scale it applies to the schedule's ε (1 when off).
    pub epsilon_scale: f64,
    /// The smoothed informativeness of the operator's inputs (0 direct, 1 as
    /// informative as the robot's revealing action), once measured.
    pub informativeness: Option<f64>,
    /// Whether the fighting detector is on.
    pub detector: bool,
    /// The share of the last judged reach's pushes that mirrored the robot's earlier
    /// demonstration for its goal (0 before any; from the detector's
    /// `mirroring_share`, 0.4 by default, the reach counts as mirroring).
    pub fighting: f64,
    /// Whether the detector has fired for this operator.
    pub fighting_detected: bool,
    /// Whether that switched the operator to Written + Ours (the hint is shown).
    pub written_added: bool,
}

/// The planner's counters since it started.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlannerCounters {
    /// Operator commands answered by a tick.
    pub ticks: u64,
    /// Ticks that failed (the executor was told to rest instead).
    pub failed_ticks: u64,
    /// Operator commands accepted (fresh, in order).
    pub operator_commands: u64,
    /// Robot states accepted.
    pub robot_states: u64,
    /// Payloads that did not decode (garbage, truncated, NaN, oversized).
    pub bad_payloads: u64,
    /// Operator commands and robot states of another wire version (an older station
    /// or executor), refused.
    pub wrong_version: u64,
    /// Commands older than the staleness limit, or replayed / out of order.
    pub dropped_stale: u64,
    /// Replayed or out-of-order messages.
    pub dropped_out_of_order: u64,
    /// Belief updates refused (a likelihood that rules out every task, or NaN).
    pub refused_updates: u64,
    /// Live config changes applied.
    pub config_changes: u64,
    /// Config requests refused.
    pub config_rejections: u64,
    /// Operator commands from a second station while the followed one was sending.
    pub foreign_operator_commands: u64,
    /// Robot states from a second executor while the followed one was sending.
    pub foreign_robot_states: u64,
    /// Times this planner took command of the robot (`--failover`; its first claim
    /// counts, so a planner that took over from a dead one shows 1).
    pub takeovers: u64,
    /// Payloads dropped because the planner's event queue was full (it fell behind).
    pub dropped_busy: u64,
}

/// Which nodes' liveliness tokens are present.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Peers {
    /// An operator station is up.
    pub operator: bool,
    /// A planner is up.
    pub planner: bool,
    /// An executor is up.
    pub robot: bool,
    /// Planners standing by to take over (`--failover`); not a conflict.
    pub standby: usize,
    /// Kinds of node (`operator`, `planner`, `robot`) with more than one instance up
    /// on this robot id: a conflict (one arm has one planner and one executor).
    pub duplicated: Vec<String>,
}

impl Peers {
    /// The conflict on `robot` in words, if a kind of node is up twice: each kind by
    /// the program a user started, and what the stack does about it.
    pub fn conflict(&self, robot: &str) -> Option<String> {
        if self.duplicated.is_empty() {
            return None;
        }
        let kinds: Vec<&str> = self
            .duplicated
            .iter()
            .map(|kind| match kind.as_str() {
                "operator" => "station (convey-operator)",
                "planner" => "planner (convey-planner)",
                "robot" => "executor (convey-robot)",
                other => other,
            })
            .collect();
        let mut text = format!(
            "more than one {} on robot {robot}",
            kinds.join(" and more than one ")
        );
        if self.duplicated.iter().any(|k| k == "operator") {
            text.push_str(
                ": the planner follows the station it heard first and ignores the other's \
                 commands (stop one)",
            );
        }
        Some(text)
    }
}

/// A wire stream's id as status messages write it (8 hex digits).
pub fn stream_id_text(stream_id: u32) -> String {
    format!("{stream_id:08x}")
}

impl PlannerStatus {
    /// The status as JSON.
    pub fn encode(&self) -> String {
        encode(self)
    }

    /// Reads a status, tolerating unknown fields and filling missing ones.
    pub fn decode(bytes: &[u8]) -> Result<Self, StatusDecodeError> {
        decode("planner status", bytes)
    }
}

/// The executor's status.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RobotStatus {
    /// The robot.
    pub robot_id: String,
    /// Wall clock of the executor host (ns since the Unix epoch).
    pub stamp_ns: u64,
    /// `sim` or `rtde`.
    pub backend: String,
    /// Why the arm refuses motion ("protective stop", "controller disconnected", …),
    /// or `None` while it may move.
    pub motion_refused: Option<String>,
    /// Why the arm did not follow a command that asked it to move, in words ("joint
    /// limit: wrist 2 is at its upper limit", "collision guard: …", "singularity: …",
    /// "workspace box: …", "homing: …"), seen within the last 0.5 s; `None` while it
    /// follows.
    pub not_following: Option<String>,
    /// Why the arm is held at rest (`robot/hold`: a study session's abort, an
    /// experimenter), or `None` while it is not held.
    pub held: Option<String>,
    /// |det J| of the arm's Jacobian (m³); `None` before the first tick.
    pub manipulability: Option<f64>,
    /// A UR controller's speed slider (`target_speed_fraction`, 0–1): the controller
    /// scales the arm's motion by it. None for the sim backend.
    pub speed_slider: Option<f64>,
    /// Control loop ticks since start.
    pub control_ticks: u64,
    /// Ticks that finished after the next one was due.
    pub deadline_misses: u64,
    /// Commands that did not reach the controller.
    pub backend_errors: u64,
    /// Robot states the publisher could not take in time (dropped, never queued).
    pub states_dropped: u64,
    /// Heap allocations made inside control ticks: 0 unless the tick broke its
    /// promise (counted by the executor's allocation guard, its `alloc-guard`
    /// feature, on by default).
    pub tick_allocations: u64,
    /// What the executor did with the commands it received.
    pub counters: CommandCounters,
    /// The stream id (8 hex digits) of the planner whose commands the arm follows, or
    /// `None` while no planner commands it. Every other planner's commands are refused.
    pub following_planner: Option<String>,
    /// The nodes it sees.
    pub peers: Peers,
    /// The gripper and what became of the operator's requests.
    pub gripper: GripperStatus,
}

/// The gripper as the executor reports it in `robot/status`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct GripperStatus {
    /// How the executor drives it (e.g. "tool digital output 0"), or "none".
    pub driver: String,
    /// Its state (`absent`, `open`, `closing`, `closed`, `opening`).
    pub state: String,
    /// Requests carried out.
    pub done: u64,
    /// Requests refused because the arm was moving or was asked to move.
    pub refused_moving: u64,
    /// Requests refused because the controller refuses motion (a stop, a fault).
    pub refused_stopped: u64,
    /// Requests refused because the arm has no gripper configured.
    pub refused_absent: u64,
    /// Why the latest refused request was refused, in words.
    pub last_refusal: Option<String>,
}

/// What the executor did with the executor commands it received.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct CommandCounters {
    /// Fresh, in-order commands taken up.
    pub accepted: u64,
    /// Payloads that did not decode.
    pub bad_payloads: u64,
    /// Commands of another wire version (an older planner), refused.
    pub wrong_version: u64,
    /// Older than the watchdog timeout (or from the future) when they arrived.
    pub dropped_stale: u64,
    /// Replayed or out of order within their sender's stream.
    pub dropped_out_of_order: u64,
    /// From a second planner while the followed one was commanding (refused).
    pub refused_foreign: u64,
}

impl RobotStatus {
    /// The status as JSON.
    pub fn encode(&self) -> String {
        encode(self)
    }

    /// Reads a status, tolerating unknown fields and filling missing ones.
    pub fn decode(bytes: &[u8]) -> Result<Self, StatusDecodeError> {
        decode("robot status", bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_round_trip() {
        let planner = PlannerStatus {
            robot_id: "ur10".into(),
            theta_star: "soup_can".into(),
            belief: [("soup_can".to_string(), 0.75)].into(),
            ..Default::default()
        };
        assert_eq!(
            PlannerStatus::decode(planner.encode().as_bytes()).unwrap(),
            planner
        );
        let robot = RobotStatus {
            backend: "sim".into(),
            motion_refused: Some("protective stop".into()),
            counters: CommandCounters {
                accepted: 3,
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(
            RobotStatus::decode(robot.encode().as_bytes()).unwrap(),
            robot
        );
    }

    #[test]
    fn a_newer_senders_extra_fields_are_ignored_and_missing_ones_default() {
        let newer =
            br#"{"robot_id":"ur10","seq":7,"theta_star":"notepad","adaptive_epsilon":{"ratio":0.4},
            "counters":{"ticks":5,"new_counter":1},"peers":{"robot":true,"dashboard":true}}"#;
        let status = PlannerStatus::decode(newer).unwrap();
        assert_eq!((status.seq, status.theta_star.as_str()), (7, "notepad"));
        assert_eq!(status.counters.ticks, 5);
        assert!(status.peers.robot);
        let robot =
            RobotStatus::decode(br#"{"backend":"rtde","motion_refused":null,"gripper":{}}"#)
                .unwrap();
        assert_eq!(robot.backend, "rtde");
    }

    #[test]
    fn what_is_not_a_status_is_an_error_naming_the_message() {
        for bad in [&b""[..], b"[1,2]", b"{\"seq\":-1}", b"\xff\xfe"] {
            let e = PlannerStatus::decode(bad).unwrap_err().to_string();
            assert!(e.starts_with("undecodable planner status"), "{e}");
        }
        assert!(RobotStatus::decode(b"{\"control_ticks\":\"many\"}").is_err());
    }
}
