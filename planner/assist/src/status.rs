//! The planner's decisions as `planner/status` reports them: the belief, θ*, the
//! condition and convention, ε, the operator's share and the actions of the last
//! tick, arrival and carrying, and what it measured of the operator (adaptive ε, the
//! fighting detector). One filling for the service and for the study's in-process
//! stack, so that a station and a study session read the same status from both.

use crate::adaptation::OperatorMeasures;
use crate::assistance::{AssistanceConfig, Condition, GraspPhase, SharedAutonomy, TickOutput};
use convey_protocol::status::{AdaptationStatus, PlannerStatus};

/// Whether the fighting detector has switched this operator to Written + Ours.
pub fn adds_written(config: &AssistanceConfig, measures: &OperatorMeasures) -> bool {
    config.condition == Condition::Ours
        && measures.fighting_detected
        && config.fighting.is_some_and(|f| f.switch_to_written)
}

/// Fills `status` with what `planner` decided, its last tick being `last_tick` (`None`
/// before the first tick of an interaction); `blended` is what was sent.
pub fn describe(
    status: &mut PlannerStatus,
    planner: &SharedAutonomy,
    last_tick: Option<&TickOutput>,
    blended: [f64; 3],
) {
    let tasks = planner.tasks();
    status.tasks = tasks.iter().map(|t| t.name.clone()).collect();
    status.belief.clear();
    for (t, p) in tasks.iter().zip(planner.belief().probabilities()) {
        status.belief.insert(t.name.clone(), p);
    }
    let star = last_tick.map_or_else(|| planner.belief().most_likely(), |t| t.theta_star);
    status.theta_star = tasks[star].name.clone();
    status.confidence = planner.belief().probability(star);
    status.certainty = convey_math::certainty(status.confidence, tasks.len());
    let config = planner.config();
    status.condition = config.condition.name().into();
    status.convention = Some(config.convention.clone());
    status.epsilon = match config.condition {
        Condition::Ours => config.epsilon.start,
        _ => 0.0,
    };
    // Before the first tick the robot has added nothing: the operator's share is whole.
    status.human_share = 1.0;
    if let Some(out) = last_tick {
        status.epsilon = out.epsilon;
        status.human_share = out.human_share;
        status.human_action = out.human_action.to_array3();
        status.robot_action = out.robot_action.to_array3();
        status.proposed = out.blended.to_array3();
        status.arrived = out.arrived;
    }
    status.blended = blended;
    if let GraspPhase::Carrying(k) = planner.phase() {
        status.carrying = Some(tasks[k].name.clone());
    }
    let measures = planner.measures();
    status.adaptation = AdaptationStatus {
        adaptive_epsilon: config.adaptive_epsilon.is_some(),
        epsilon_scale: last_tick.map_or(1.0, |t| t.epsilon_scale),
        informativeness: (measures.informativeness_inputs > 0).then_some(measures.informativeness),
        detector: config.fighting.is_some(),
        fighting: measures.fighting,
        fighting_detected: measures.fighting_detected,
        written_added: adds_written(config, measures),
    };
}
