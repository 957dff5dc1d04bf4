//! The `convey-planner solve` audit contract: one scenario in, one JSON object out.
//!
//! ```text
//! input:  {"dt", "v_max", "state", "tasks": [{"name", "goal"}], "prior"?, "epsilon",
//!          "convention": {"kind", "beta", "directions"?}, "actions"?, "human_action"?}
//! output: {"belief", "theta_star", "robot_action", "objective", "slack"}
//! ```
//!
//! `epsilon` here is the per-step bound on `V − Q` in metres (the service's ε is a rate,
//! see `convey_math::epsilon`). Without `actions` the action set is the ball
//! `‖a‖ ≤ v_max`. Beyond the contract a scenario may set `"weighting": "posterior"`.

use crate::reveal::{OptimizerSettings, RevealRequest, RevealingOptimizer, Weighting};
use convey_math::convention::{log_likelihoods_into, log_normalizers_into};
use convey_math::error::{non_negative, positive};
use convey_math::task::validate_tasks;
use convey_math::{
    ActionSet, Belief, ConventionSpec, InputHistory, MathError, Situation, Task, Vector,
};
use serde::{Deserialize, Serialize};

/// One `solve` scenario (the contract's input).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The step (s).
    pub dt: f64,
    /// The speed limit (m/s).
    pub v_max: f64,
    /// The state s.
    pub state: Vec<f64>,
    /// The task set.
    pub tasks: Vec<Task>,
    /// The belief before `human_action` (uniform without it).
    #[serde(default)]
    pub prior: Option<Vec<f64>>,
    /// The per-step bound on V − Q (m).
    pub epsilon: f64,
    /// The convention.
    pub convention: ConventionSpec,
    /// A listed action set (the speed ball without it).
    #[serde(default)]
    pub actions: Option<Vec<Vec<f64>>>,
    /// A human input that updates the belief before θ* is chosen.
    #[serde(default)]
    pub human_action: Option<Vec<f64>>,
    /// How tasks are weighed.
    #[serde(default)]
    pub weighting: Weighting,
}

/// The contract's output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// The belief after `human_action`.
    pub belief: Vec<f64>,
    /// θ*'s name.
    pub theta_star: String,
    /// a_R.
    pub robot_action: Vec<f64>,
    /// The objective at a_R.
    pub objective: f64,
    /// ε − (V − Q(a_R)): how much of ε is left (≥ 0).
    pub slack: f64,
}

fn vector(field: &str, values: &[f64], dim: usize) -> Result<Vector, MathError> {
    let v = Vector::from_slice(values).map_err(|e| e.within(field))?;
    v.expect_dim(field, dim)?;
    v.expect_finite(field)?;
    Ok(v)
}

impl Scenario {
    /// Validates the scenario and solves it thoroughly.
    pub fn solve(&self) -> Result<Solution, MathError> {
        self.solve_with(RevealingOptimizer::new(OptimizerSettings::THOROUGH))
    }

    /// [`Scenario::solve`] with `optimizer` (the benchmark's clarabel-only baseline).
    pub fn solve_with(&self, mut optimizer: RevealingOptimizer) -> Result<Solution, MathError> {
        positive("dt", self.dt)?;
        positive("v_max", self.v_max)?;
        non_negative("epsilon", self.epsilon)?;
        let state = Vector::from_slice(&self.state).map_err(|e| e.within("state"))?;
        state.expect_finite("state")?;
        let dim = state.dim();
        validate_tasks(&self.tasks, dim)?;
        let mut belief = match &self.prior {
            None => Belief::uniform(self.tasks.len()),
            Some(prior) if prior.len() != self.tasks.len() => {
                return Err(MathError::invalid(
                    "prior",
                    format!(
                        "expected one weight per task ({}), got {}",
                        self.tasks.len(),
                        prior.len()
                    ),
                ));
            }
            Some(prior) => Belief::from_prior(prior)?,
        };
        let convention = self.convention.build(&self.tasks)?;
        let actions = match &self.actions {
            None => ActionSet::Ball { v_max: self.v_max },
            Some(list) => {
                let mut set = Vec::with_capacity(list.len());
                for (i, a) in list.iter().enumerate() {
                    set.push(vector(&format!("actions[{i}]"), a, dim)?);
                }
                let set = ActionSet::Discrete(set);
                set.validate(dim)?;
                set
            }
        };
        let history = InputHistory::with_capacity(convention.spec().history_needed().max(1));
        let situation = Situation {
            state,
            dt: self.dt,
            elapsed: 0.0,
            tasks: &self.tasks,
            history: &history,
        };
        if let Some(h) = &self.human_action {
            let human = vector("human_action", h, dim)?;
            let mut log_z = vec![0.0; self.tasks.len()];
            let mut ll = vec![0.0; self.tasks.len()];
            log_normalizers_into(convention.as_ref(), &situation, &actions, &mut log_z);
            log_likelihoods_into(convention.as_ref(), &situation, &human, &log_z, &mut ll);
            belief
                .update(&ll)
                .map_err(|e| MathError::invalid("human_action", e.to_string()))?;
        }
        let target = belief.most_likely();
        let revealed = optimizer.solve(&RevealRequest {
            convention: convention.as_ref(),
            situation,
            actions: &actions,
            target,
            epsilon: self.epsilon,
            weighting: self.weighting,
            belief: Some(&belief),
            warm_start: None,
            log_normalizers: None,
        });
        Ok(Solution {
            belief: belief.probabilities().collect(),
            theta_star: self.tasks[target].name.clone(),
            robot_action: revealed.action.as_slice().to_vec(),
            objective: revealed.objective,
            slack: revealed.slack,
        })
    }
}
