//! The planner's public status, published as JSON on `convey/<robot_id>/planner/status`.

use crate::convention::ConventionSpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerStatus {
    pub robot_id: String,
    pub seq: u64,
    /// Wall clock of the planner host (ns since the Unix epoch).
    pub stamp_ns: u64,
    /// `ours`, `no-assist`, `written` or `teleop`.
    pub condition: String,
    /// Task names in scene order.
    pub tasks: Vec<String>,
    /// b(θ) per task name.
    pub belief: BTreeMap<String, f64>,
    pub theta_star: String,
    pub confidence: f64,
    pub convention: Option<ConventionSpec>,
    /// ε in force (m/s of forgone progress).
    pub epsilon: f64,
    /// Human share β of the last blended command.
    pub beta: f64,
    /// Last operator command, revealing action and blended command (m/s, base frame).
    pub human_action: [f64; 3],
    pub robot_action: [f64; 3],
    pub blended: [f64; 3],
    /// The plain-language hint (always computed; shown to the operator in `written`).
    pub hint: String,
    /// Last end-effector position reported by the executor.
    pub robot_position: Option<[f64; 3]>,
    /// The executor reports that it refuses motion (stop, fault).
    pub robot_motion_refused: bool,
    pub counters: PlannerCounters,
    pub peers: Peers,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerCounters {
    pub ticks: u64,
    pub operator_commands: u64,
    pub robot_states: u64,
    /// Payloads that did not decode (garbage, truncated, NaN, oversized).
    pub bad_payloads: u64,
    /// Commands older than the staleness limit, or replayed / out of order.
    pub dropped_stale: u64,
    pub dropped_out_of_order: u64,
    pub refused_updates: u64,
    pub config_changes: u64,
    pub config_rejections: u64,
}

/// Which other nodes' liveliness tokens are present.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Peers {
    pub operator: bool,
    pub planner: bool,
    pub robot: bool,
}
