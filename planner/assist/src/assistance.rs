//! Algorithm 1, one tick at a time: observe `(s, a_H)`, update the belief under the
//! convention, pick θ*, solve eq. (opt) for `a_R`, blend `f = β·a_H + (1 − β)·a_R`.
//!
//! Conditions: `ours` (revealing, ε from the schedule), `no-assist` (assistance toward
//! θ* with ε = 0), `written` (no-assist; the operator also gets a written hint) and
//! `teleop` (direct control, β = 1).
//!
//! A live convention swap re-scores the stored window of recent inputs under the new
//! convention, starting from the prior, so the belief reflects what the operator has
//! been doing as the new convention reads it instead of jumping back to uniform.
//!
//! Around Algorithm 1, what a person at the arm expects (issue 29):
//! - **Certainty, not confidence.** The blend reads b(θ*) measured from the uniform
//!   belief ([`convey_math::certainty`]): at a tie the robot adds nothing, so with the
//!   stick centred the arm moves only toward a θ* that leads.
//! - **Arrival** ([`Arrival`]). While the robot assists, the speed toward θ*'s point
//!   (its goal; a grasp point before the grasp) is capped to `gain` × the distance
//!   left, so the arm comes to rest there instead of passing it. Once within the task's
//!   tolerance it holds there: the command pulls it to the point (never back against
//!   the way it came in: an arm that came in fast stops past the point) and the
//!   operator's translation is not passed on. While the operator's input, averaged over the last
//!   0.3 s, goes on the way they came (within 45° of that average on arrival), they
//!   push into the goal and their inputs are not evidence;
//!   other inputs are, and θ* leaves an arrived task only for one `switch_ratio` times
//!   as likely. The hold ends when θ* changes or the interaction restarts.
//! - **Grasp phases.** A task that ends with a grasp is a reach of its grasp point
//!   until the gripper reports closed there (the robot holds at the handle: no lift,
//!   no pull); then it is carried — θ* fixed, no input is evidence, no revealing —
//!   and the gripper opening ends the interaction (the belief starts again).

use crate::adaptation::{AdaptiveEpsilon, DETECTOR_TASKS, FightingDetector, OperatorMeasures};
use crate::reveal::{OptimizerSettings, RevealRequest, RevealingOptimizer, Weighting};
use convey_math::convention::{log_likelihoods_into, log_normalizers_into};
use convey_math::error::positive;
use convey_math::task::validate_tasks;
use convey_math::{
    ActionSet, Belief, Blend, Convention, ConventionSpec, EpsilonSchedule, InputHistory, MathError,
    Ring, Situation, Task, Vector,
};
use serde::{Deserialize, Serialize};

#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, strum::IntoStaticStr,
)]
/// The study's conditions, as the planner runs them.
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Condition {
    /// Revealing and assistive: eq. (opt) with ε > 0.
    #[default]
    Ours,
    /// Assistance toward θ* with ε = 0 (the usual shared autonomy).
    NoAssist,
    /// No-assist plus the written hint on the station.
    Written,
    /// The human alone (human share 1).
    Teleop,
}

impl Condition {
    /// The name in configs and status (serde's).
    pub fn name(&self) -> &'static str {
        self.into()
    }
}

/// Which velocities the robot may command and the convention normalises over.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ActionSpace {
    /// Every velocity with `‖a‖ ≤ v_max`.
    #[default]
    Ball,
    /// `count` evenly spaced directions at full speed, in the plane (2-D tasks only):
    /// a joystick with discrete directions. Eq. (opt) is then solved by enumeration.
    #[allow(missing_docs)] // count: described above
    Directions { count: usize },
}

/// Most directions a listed action space may have.
pub const MAX_DIRECTIONS: usize = 720;

impl ActionSpace {
    /// The action set for `dim`-D tasks at speed `v_max`.
    pub fn build(&self, dim: usize, v_max: f64) -> Result<ActionSet, MathError> {
        match *self {
            ActionSpace::Ball => Ok(ActionSet::Ball { v_max }),
            ActionSpace::Directions { count } => {
                if dim != 2 {
                    return Err(MathError::invalid(
                        "actions",
                        format!("directions need 2-D tasks, these are {dim}-D"),
                    ));
                }
                if !(3..=MAX_DIRECTIONS).contains(&count) {
                    return Err(MathError::invalid(
                        "actions.count",
                        format!("must be between 3 and {MAX_DIRECTIONS}"),
                    ));
                }
                Ok(ActionSet::Discrete(
                    (0..count)
                        .map(|k| {
                            let angle = std::f64::consts::TAU * k as f64 / count as f64;
                            Vector::new2(angle.cos() * v_max, angle.sin() * v_max)
                        })
                        .collect(),
                ))
            }
        }
    }
}

/// Everything the planner's tick is configured with; a key left out takes
/// [`AssistanceConfig::paper_defaults`]' value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AssistanceConfig {
    /// What the robot does.
    pub condition: Condition,
    /// How the robot reads inputs.
    pub convention: ConventionSpec,
    /// How much progress it may give up to reveal (m/s).
    pub epsilon: EpsilonSchedule,
    /// How its action and the human's are blended.
    pub blend: Blend,
    /// Whether eq. (opt) weighs tasks by the belief.
    #[serde(default)]
    pub weighting: Weighting,
    /// Speed limit of the commanded end-effector velocity (m/s).
    pub v_max: f64,
    /// The robot's action set: the speed ball, or a listed set of directions.
    #[serde(default)]
    pub actions: ActionSpace,
    /// Lower bound on any task's probability (keeps tasks recoverable).
    #[serde(default = "default_belief_floor")]
    pub belief_floor: f64,
    /// Inputs kept for re-scoring on a convention swap.
    #[serde(default = "default_rescore_window")]
    pub rescore_window: usize,
    /// Scale ε by how informative the operator already is (Ours only; off when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive_epsilon: Option<AdaptiveEpsilon>,
    /// Detect an operator who fights the guidance (Ours only; off when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fighting: Option<FightingDetector>,
    /// Coming to rest at θ*'s goal and holding it.
    #[serde(default)]
    pub arrival: Arrival,
}

/// How the robot arrives at θ*'s point and holds it (see the module).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Arrival {
    /// Whether the robot caps its approach and holds at the goal (the simulated study
    /// turns it off to run the paper's loop alone).
    pub hold: bool,
    /// The approach's speed cap per metre left, and the hold's pull (1/s).
    pub gain: f64,
    /// θ* leaves an arrived task only for a task this many times as likely.
    pub switch_ratio: f64,
}

impl Default for Arrival {
    fn default() -> Self {
        Arrival {
            hold: true,
            gain: 3.0,
            switch_ratio: 2.0,
        }
    }
}

impl Arrival {
    fn validate(&self) -> Result<(), MathError> {
        positive("arrival.gain", self.gain)?;
        if !(self.switch_ratio.is_finite() && self.switch_ratio >= 1.0) {
            return Err(MathError::invalid(
                "arrival.switch_ratio",
                format!("must be at least 1, got {}", self.switch_ratio),
            ));
        }
        Ok(())
    }
}

/// Within this distance of the point it holds, the hold commands nothing (m): a held
/// arm is still, so the gripper may close with the deadman held.
pub const HOLD_DEADBAND: f64 = 0.002;

/// An averaged input within this cosine of the one on arrival (45°) pushes into the
/// goal.
const INTO_COSINE: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// The time constant of the operator's averaged input (s).
const PUSH_MEMORY_S: f64 = 0.3;

/// What the gripper reports, for tasks that end with a grasp.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Gripper {
    /// No gripper, or no report.
    #[default]
    Unknown,
    /// Open, or not yet closed (closing, opening).
    Open,
    /// Closed.
    Closed,
}

/// Where the interaction stands with a task that ends with a grasp.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GraspPhase {
    /// No grasp has been made: a grasp task is a reach of its grasp point.
    #[default]
    Reaching,
    /// The gripper closed at this task's grasp point: the task is carried out.
    Carrying(usize),
}

/// The arm is at θ*'s point and held there.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Arrived {
    task: usize,
    /// The way the operator came (unit: their averaged input on arrival, else the
    /// arm's heading), if known: inputs along it push into the goal.
    into: Option<Vector>,
}

fn default_belief_floor() -> f64 {
    1e-4
}

fn default_rescore_window() -> usize {
    200
}

impl Default for AssistanceConfig {
    fn default() -> Self {
        Self::paper_defaults()
    }
}

impl AssistanceConfig {
    /// The paper's part-1 set-up at the service's scale: Boltzmann, ε = 0.04 m/s
    /// decaying over the last 0.15 m, confidence-arbitrated blending.
    pub fn paper_defaults() -> Self {
        AssistanceConfig {
            condition: Condition::Ours,
            convention: ConventionSpec::Boltzmann { beta: 100.0 },
            epsilon: EpsilonSchedule::default(),
            blend: Blend::arbitrated(),
            weighting: Weighting::Uniform,
            v_max: 0.25,
            actions: ActionSpace::Ball,
            belief_floor: default_belief_floor(),
            rescore_window: default_rescore_window(),
            adaptive_epsilon: None,
            fighting: None,
            arrival: Arrival::default(),
        }
    }

    /// Checks the whole configuration against the task set.
    pub fn validate(&self, tasks: &[Task]) -> Result<(), MathError> {
        positive("v_max", self.v_max)?;
        self.actions
            .build(tasks.first().map(Task::dim).unwrap_or(0), self.v_max)?;
        self.epsilon.validate()?;
        self.blend.validate()?;
        self.convention.build(tasks)?;
        if !(0.0..0.5).contains(&self.belief_floor) {
            return Err(MathError::invalid("belief_floor", "must be in [0, 0.5)"));
        }
        if self.rescore_window > 10_000 {
            return Err(MathError::invalid("rescore_window", "at most 10000 inputs"));
        }
        if let Some(adaptive) = &self.adaptive_epsilon {
            adaptive.validate()?;
        }
        if let Some(fighting) = &self.fighting {
            fighting.validate()?;
        }
        self.arrival.validate()
    }
}

/// What one tick decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutput {
    /// θ*: the most likely task after the update (kept at an arrived or carried task;
    /// see the module).
    pub theta_star: usize,
    /// b(θ*) after the update.
    pub confidence: f64,
    /// b(θ*) measured from the uniform belief ([`convey_math::certainty`]).
    pub certainty: f64,
    /// The arm is at θ*'s point and held there.
    pub arrived: bool,
    /// Where the interaction stands with a grasp.
    pub phase: GraspPhase,
    /// The gripper opened after a carry: the interaction ended and the belief started
    /// again.
    pub interaction_ended: bool,
    /// ε in force (m/s).
    pub epsilon: f64,
    /// a_H, as the planner used it (m/s).
    pub human_action: Vector,
    /// a_R: the revealing + assistive action (m/s).
    pub robot_action: Vector,
    /// The blended command, within the speed limit (m/s).
    pub blended: Vector,
    /// Human share of the blended command.
    pub human_share: f64,
    /// The paper's objective at `robot_action`.
    pub objective: f64,
    /// Whether a_H updated the belief (a refused update leaves it as it was).
    pub belief_updated: bool,
    /// The scale adaptive ε applied to the schedule (1 when off).
    pub epsilon_scale: f64,
    /// Whether the fighting detector fired on this tick (it judges a reach when the
    /// reach ends, here on arriving).
    pub fighting_detected_now: bool,
}

#[derive(Clone, Copy, Debug)]
struct Observation {
    state: Vector,
    human: Vector,
    dt: f64,
    elapsed: f64,
}

/// Algorithm 1's tick: belief update, θ*, eq. (opt), blend. Allocation-free in steady state.
pub struct SharedAutonomy {
    tasks: Vec<Task>,
    /// The tasks as they stand in the grasp phase (each grasp task a reach of its
    /// grasp point until carried): what the conventions and eq. (opt) read.
    working: Vec<Task>,
    phase: GraspPhase,
    arrived: Option<Arrived>,
    /// The direction of the last command that moved the arm (unit), for an arrival
    /// without operator input.
    last_heading: Option<Vector>,
    /// The operator's input averaged over the last [`PUSH_MEMORY_S`]: the way they
    /// came, when they arrive (a wiggle averages out).
    recent_push: Vector,
    config: AssistanceConfig,
    convention: Box<dyn Convention>,
    actions: ActionSet,
    belief: Belief,
    history: InputHistory,
    recent: Ring<Observation>,
    optimizer: RevealingOptimizer,
    last_robot_action: Option<Vector>,
    log_normalizers: Vec<f64>,
    log_likelihoods: Vec<f64>,
    refused_updates: u64,
    /// Time since the interaction started (s): the clock of rhythmic conventions.
    elapsed: f64,
    /// What was measured of this operator (carried across interactions).
    measures: OperatorMeasures,
    /// Scratch log-likelihoods for the measures (no allocation per tick).
    scratch: Vec<f64>,
    /// The state of the last tick (where a reach ends at a reset).
    last_state: Option<Vector>,
    /// The current reach was ended (arrival or [`Self::end_reach`]).
    reach_ended: bool,
}

impl SharedAutonomy {
    /// A planner for `tasks` configured by `config`, solving eq. (opt) with `settings`.
    pub fn new(
        tasks: Vec<Task>,
        config: AssistanceConfig,
        settings: OptimizerSettings,
    ) -> Result<Self, MathError> {
        let dim = tasks.first().map(Task::dim).unwrap_or(0);
        validate_tasks(&tasks, dim)?;
        config.validate(&tasks)?;
        let convention = config.convention.build(&tasks)?;
        let actions = config.actions.build(dim, config.v_max)?;
        let n = tasks.len();
        Ok(SharedAutonomy {
            actions,
            belief: Belief::uniform(n).with_floor(config.belief_floor),
            history: InputHistory::with_capacity(convention_history(&config.convention)),
            recent: Ring::with_capacity(config.rescore_window),
            optimizer: RevealingOptimizer::new(settings),
            last_robot_action: None,
            log_normalizers: vec![0.0; n],
            log_likelihoods: vec![0.0; n],
            refused_updates: 0,
            elapsed: 0.0,
            measures: OperatorMeasures::default(),
            scratch: vec![0.0; n],
            last_state: None,
            reach_ended: false,
            convention,
            working: tasks.iter().map(Task::before_grasp).collect(),
            phase: GraspPhase::Reaching,
            arrived: None,
            last_heading: None,
            recent_push: Vector::zeros(dim),
            tasks,
            config,
        })
    }

    /// The task set Θ.
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// The running configuration.
    pub fn config(&self) -> &AssistanceConfig {
        &self.config
    }

    /// The belief over the tasks.
    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    /// Every convex sub-problem through clarabel, none in closed form (the tick
    /// benchmark's baseline).
    pub fn clarabel_only(mut self) -> Self {
        self.optimizer = RevealingOptimizer::new(self.optimizer.settings()).clarabel_only();
        self
    }

    /// Convex sub-problems solved so far, and how many needed a fresh clarabel solver.
    pub fn solver_counters(&self) -> (u64, u64) {
        self.optimizer.solver_counters()
    }

    /// Belief updates refused so far.
    pub fn refused_updates(&self) -> u64 {
        self.refused_updates
    }

    /// The tasks' dimension.
    pub fn dim(&self) -> usize {
        self.tasks[0].dim()
    }

    /// Starts a new interaction: uniform belief, empty history, no grasp, no arrival.
    /// A reach not yet ended ends where the arm last was.
    pub fn reset(&mut self) {
        if !self.reach_ended {
            let reached = self.last_state.map(|s| self.goal_at(&s));
            self.close_reach(reached);
        }
        self.reach_ended = false;
        self.belief = Belief::uniform(self.tasks.len()).with_floor(self.config.belief_floor);
        self.history.clear();
        self.recent.clear();
        self.last_robot_action = None;
        self.elapsed = 0.0;
        self.phase = GraspPhase::Reaching;
        self.arrived = None;
        self.last_heading = None;
        self.recent_push = Vector::zeros(self.dim());
        for (working, task) in self.working.iter_mut().zip(&self.tasks) {
            working.kind = task.kind_before_grasp();
        }
    }

    /// Where the interaction stands with a grasp.
    pub fn phase(&self) -> GraspPhase {
        self.phase
    }

    /// Applies a new configuration. The convention is re-scored over the stored input
    /// window; everything else takes effect on the next tick.
    pub fn set_config(&mut self, config: AssistanceConfig) -> Result<(), MathError> {
        config.validate(&self.tasks)?;
        let convention_changed = config.convention != self.config.convention;
        self.convention = config.convention.build(&self.tasks)?;
        self.actions = config.actions.build(self.dim(), config.v_max)?;
        if config.rescore_window != self.recent.capacity() {
            // Keep the newest inputs that fit the new window.
            let mut recent = Ring::with_capacity(config.rescore_window);
            for o in self.recent.oldest_first() {
                recent.push(*o);
            }
            self.recent = recent;
        }
        if !config.arrival.hold {
            self.arrived = None;
        }
        self.config = config;
        if convention_changed {
            self.rescore();
            // What the robot showed under the old convention is not what it shows now.
            self.measures.forget_demonstrations();
        }
        Ok(())
    }

    /// Replaces the task set (and the configuration, whose convention may depend on the
    /// task order). The belief starts again from uniform; the fighting detector keeps
    /// what was demonstrated for the tasks that keep their names
    /// ([`OperatorMeasures::carry_demonstrations`]).
    pub fn set_tasks(
        &mut self,
        tasks: Vec<Task>,
        config: AssistanceConfig,
    ) -> Result<(), MathError> {
        let dim = tasks.first().map(Task::dim).unwrap_or(0);
        validate_tasks(&tasks, dim)?;
        if dim != self.dim() {
            return Err(MathError::invalid(
                "tasks",
                format!("expected {}-D tasks, got {dim}-D", self.dim()),
            ));
        }
        config.validate(&tasks)?;
        let convention = config.convention.build(&tasks)?;
        let actions = config.actions.build(dim, config.v_max)?;
        // The reach under way ends at the old tasks' goals, judged against what was
        // shown for them; what was shown stays with the tasks of the same name.
        if !self.reach_ended {
            let reached = self.last_state.map(|s| self.goal_at(&s));
            self.close_reach(reached);
        }
        self.measures.carry_demonstrations(&self.tasks, &tasks);
        self.convention = convention;
        self.actions = actions;
        self.log_normalizers = vec![0.0; tasks.len()];
        self.log_likelihoods = vec![0.0; tasks.len()];
        self.scratch = vec![0.0; tasks.len()];
        self.working = tasks.iter().map(Task::before_grasp).collect();
        self.tasks = tasks;
        // The new convention's history: one that reads a rhythm needs more inputs than
        // the old one kept (`reset` only empties it).
        self.history = InputHistory::with_capacity(convention_history(&config.convention));
        self.config = config;
        self.reset();
        Ok(())
    }

    /// One tick of Algorithm 1 without a gripper report (no grasp is ever made). Bad
    /// input (wrong dimension, non-finite numbers, non-positive dt) is refused and
    /// changes nothing.
    pub fn tick(&mut self, state: Vector, human: Vector, dt: f64) -> Result<TickOutput, MathError> {
        self.tick_with_gripper(state, human, dt, Gripper::Unknown)
    }

    /// One tick of Algorithm 1 with what the gripper reports (the grasp phases; see
    /// the module). Bad input is refused and changes nothing.
    pub fn tick_with_gripper(
        &mut self,
        state: Vector,
        human: Vector,
        dt: f64,
        gripper: Gripper,
    ) -> Result<TickOutput, MathError> {
        let dim = self.dim();
        state.expect_dim("state", dim)?;
        state.expect_finite("state")?;
        human.expect_dim("human_action", dim)?;
        human.expect_finite("human_action")?;
        positive("dt", dt)?;
        let v_max = self.config.v_max;
        let human = human.clamp_norm(v_max);
        self.last_state = Some(state);
        let arrival = self.config.arrival;
        let interaction_ended = self.follow_the_gripper(gripper);
        let carrying = matches!(self.phase, GraspPhase::Carrying(_));
        // Taken out for the tick so `observe` can borrow `self` mutably; moving it
        // back and forth does not allocate.
        let actions = std::mem::replace(&mut self.actions, ActionSet::Ball { v_max });

        // An idle joystick says nothing about the task; nor does one pushing on into
        // a goal reached — the operator's averaged input still the way they came (so a
        // wiggle or a stick's noise is judged as a whole, not by its samples) — nor any
        // while a grasped task is carried out.
        let keep = (-dt / PUSH_MEMORY_S).exp();
        self.recent_push = self.recent_push * keep + human * (1.0 - keep);
        let into_the_goal = self
            .arrived
            .and_then(|a| a.into)
            .zip(self.recent_push.normalized())
            .is_some_and(|(into, u)| into.dot(&u) >= INTO_COSINE);
        let observed = human.norm() > 0.0 && !carrying && !into_the_goal;
        let mut belief_updated = false;
        let mut fighting_detected_now = false;
        let memoryless = !self.convention.uses_history();
        // Held at a point, the arm is at that point as far as evidence goes: from a
        // millimetre past it, a push that would move it back onto the point reads as
        // the held task's best input, whichever goal the operator now pushes for.
        let judged_at = self
            .arrived
            .map_or(state, |a| self.working[a.task].final_point());
        if observed {
            belief_updated = self.observe(judged_at, human, dt, self.elapsed, &actions);
            let measuring =
                self.config.adaptive_epsilon.is_some() || self.config.fighting.is_some();
            if belief_updated && measuring && self.config.condition == Condition::Ours {
                self.measure_operator(state, human, dt);
            }
            self.remember(Observation {
                state: judged_at,
                human,
                dt,
                elapsed: self.elapsed,
            });
        }
        // A convention that reads a rhythm reads it in every input, evidence or not.
        if human.norm() > 0.0 {
            self.history.push(human);
        }
        // Memoryless conventions' normalisers depend only on the state: reuse them.
        let reuse_normalizers = observed && memoryless;

        let target = self.theta_star();
        if self.arrived.is_some_and(|a| a.task != target) {
            self.arrived = None;
        }
        let confidence = self.belief.probability(target);
        let certainty = convey_math::certainty(confidence, self.tasks.len());
        let assisting = self.config.condition != Condition::Teleop
            && certainty >= self.config.blend.autonomy_from();
        // The point the robot helps toward: θ*'s goal, its grasp point before the
        // grasp, the end of its pull while carried; none once a grasped reach is done.
        let point = match self.phase {
            GraspPhase::Carrying(k)
                if matches!(self.tasks[k].kind, convey_math::TaskKind::Reach { .. }) =>
            {
                None
            }
            _ => Some(self.working[target].final_point()),
        };
        let tolerance = self.tasks[target].tolerance;
        if arrival.hold
            && assisting
            && self.arrived.is_none()
            && point.is_some_and(|p| p.distance(&state) <= tolerance)
        {
            self.arrived = Some(Arrived {
                task: target,
                into: self.recent_push.normalized().or(self.last_heading),
            });
            // Arriving ends a reach for the fighting detector.
            if !self.reach_ended {
                fighting_detected_now |= self.close_reach(Some(target));
            }
        }
        if let (Some(_), Some(p)) = (self.arrived, point)
            && p.distance(&state) > 3.0 * tolerance
        {
            self.arrived = None;
        }
        let held = self.arrived.is_some() && assisting;

        let distance = self.working[target].cost_to_go(&state);
        let epsilon_scale = match &self.config.adaptive_epsilon {
            Some(adaptive) => self.measures.epsilon_scale(adaptive),
            None => 1.0,
        };
        let epsilon = match self.config.condition {
            Condition::Ours if !carrying && !held => {
                self.config.epsilon.rate(distance) * epsilon_scale
            }
            _ => 0.0,
        };
        let (robot_action, blended, human_share, objective) = if held {
            // Toward the point, but never back against the way the arm came in (the
            // heading is kept from before the hold): an arm that came in fast stops
            // past the point instead of swinging back; sideways it is still pulled.
            let hold = match point {
                Some(p) if p.distance(&state) > HOLD_DEADBAND => {
                    let pull = ((p - state) * arrival.gain).clamp_norm(v_max);
                    match self.last_heading {
                        Some(heading) => pull - heading * pull.dot(&heading).min(0.0),
                        None => pull,
                    }
                }
                _ => Vector::zeros(dim),
            };
            (hold, hold, 0.0, 0.0)
        } else if carrying && point.is_none() {
            // A grasped reach is done: the operator carries the object alone.
            (Vector::zeros(dim), human, 1.0, 0.0)
        } else {
            let situation = Situation {
                state,
                dt,
                elapsed: self.elapsed,
                tasks: &self.working,
                history: &self.history,
            };
            let revealed = self.optimizer.solve(&RevealRequest {
                convention: self.convention.as_ref(),
                situation,
                actions: &actions,
                target,
                epsilon: epsilon * dt,
                weighting: self.config.weighting,
                belief: Some(&self.belief),
                warm_start: self.last_robot_action,
                log_normalizers: reuse_normalizers.then_some(&self.log_normalizers[..]),
            });
            let (mut blended, share) = match self.config.condition {
                Condition::Teleop => (human, 1.0),
                _ => self.config.blend.apply(&human, &revealed.action, certainty),
            };
            if let Some(p) = point.filter(|_| arrival.hold && assisting) {
                blended = approach(blended, p - state, arrival.gain);
            }
            (revealed.action, blended, share, revealed.objective)
        };
        if !held {
            self.watch_demonstration(state, target, &robot_action, (1.0 - human_share) * dt);
        }
        self.actions = actions;
        self.last_robot_action = Some(robot_action);
        if let Some(heading) = blended.normalized().filter(|_| !held) {
            self.last_heading = Some(heading);
        }
        self.elapsed += dt;
        Ok(TickOutput {
            theta_star: target,
            confidence,
            certainty,
            arrived: held,
            phase: self.phase,
            interaction_ended,
            epsilon,
            human_action: human,
            robot_action,
            blended: blended.clamp_norm(v_max),
            human_share,
            objective,
            belief_updated,
            epsilon_scale,
            fighting_detected_now,
        })
    }

    /// θ*: the most likely task — but a carried task stays θ*, and an arrived one
    /// until another is [`Arrival::switch_ratio`] times as likely.
    fn theta_star(&self) -> usize {
        let leader = self.belief.most_likely();
        match (self.phase, self.arrived) {
            (GraspPhase::Carrying(k), _) => k,
            (_, Some(a))
                if leader != a.task
                    && self.belief.probability(leader)
                        < self.config.arrival.switch_ratio * self.belief.probability(a.task) =>
            {
                a.task
            }
            _ => leader,
        }
    }

    /// Moves the grasp phase on with the gripper's report: closed while held at θ*'s
    /// grasp point starts the carry; anything but closed during a carry ends the
    /// interaction (returns true: the belief started again).
    fn follow_the_gripper(&mut self, gripper: Gripper) -> bool {
        match self.phase {
            GraspPhase::Carrying(_) if gripper != Gripper::Closed => {
                self.reset();
                true
            }
            GraspPhase::Reaching if gripper == Gripper::Closed => {
                if let Some(a) = self.arrived.filter(|a| self.tasks[a.task].grasp) {
                    self.phase = GraspPhase::Carrying(a.task);
                    self.working[a.task].kind = self.tasks[a.task].kind;
                    self.arrived = None;
                }
                false
            }
            _ => false,
        }
    }

    /// The measures of [`crate::adaptation`] for one observed input, with the
    /// normalisers `observe` just computed: the input's informativeness against the
    /// direct push and the robot's last action, and its push against each task's
    /// earlier demonstration.
    fn measure_operator(&mut self, state: Vector, human: Vector, dt: f64) {
        let Some(shown) = self.last_robot_action else {
            return;
        };
        let target = self.belief.most_likely();
        let Some(toward) = self.toward(target, &state) else {
            return;
        };
        let speed = human.norm();
        let situation = Situation {
            state,
            dt,
            elapsed: self.elapsed,
            tasks: &self.working,
            history: &self.history,
        };
        let n = self.tasks.len() as f64;
        let evidence = |action: &Vector, scratch: &mut [f64]| {
            log_likelihoods_into(
                self.convention.as_ref(),
                &situation,
                action,
                &self.log_normalizers,
                scratch,
            );
            log_evidence(scratch, target, n)
        };
        let mut scratch = std::mem::take(&mut self.scratch);
        let direct = evidence(&(toward * speed), &mut scratch);
        let robot = shown
            .normalized()
            .map(|u| evidence(&(u * speed), &mut scratch));
        self.scratch = scratch;
        // The human's input was scored by `observe` in this same situation.
        let own = log_evidence(&self.log_likelihoods, target, n);
        if let (Some(adaptive), Some(robot)) = (&self.config.adaptive_epsilon, robot)
            && robot - direct > 1e-9
        {
            self.measures
                .observe_informativeness((own - direct) / (robot - direct), adaptive.smoothing);
        }
        // Under a convention that reads a rhythm (the amplitude wiggle) the revealing
        // part swings from side to side in the robot's own phase, so one input's push
        // against it says nothing about fighting: only memoryless conventions are scored.
        let Some(detector) = self.config.fighting.as_ref() else {
            return;
        };
        if self.convention.uses_history() {
            return;
        }
        // The input against every task demonstrated for in an earlier reach; the
        // reach is judged against the goal it ends at.
        for task in 0..self.working.len().min(DETECTOR_TASKS) {
            let Some(shown) = self.measures.demonstration(task) else {
                continue;
            };
            // At the goal the line's direction says nothing.
            if self.near_goal(task, &state) {
                continue;
            }
            let Some(now) = self.toward(task, &state) else {
                continue;
            };
            // Against the line as it was when the reach's pushes began: a stick held
            // in one direction keeps one angle to it while the arm drifts.
            let toward = self.measures.reference(task, now);
            let Some(side) = (shown.side - toward * shown.side.dot(&toward)).normalized() else {
                continue;
            };
            if shown.angle > 1e-6 {
                let angle = human.dot(&side).atan2(human.dot(&toward));
                self.measures
                    .observe_mirror(detector, task, -angle / shown.angle);
            }
        }
    }

    /// What the robot shows for θ* = `target` on this tick, for the fighting detector:
    /// the part of its action across the straight line to the goal, seen for `seen`
    /// (its share of the motion times the tick), whether or not the operator pushes —
    /// a person sees the robot's motion most while it carries them.
    fn watch_demonstration(&mut self, state: Vector, target: usize, action: &Vector, seen: f64) {
        if self.config.fighting.is_none()
            || self.config.condition != Condition::Ours
            || self.convention.uses_history()
            || self.near_goal(target, &state)
        {
            return;
        }
        let (Some(unit), Some(toward)) = (action.normalized(), self.toward(target, &state)) else {
            return;
        };
        let along = unit.dot(&toward);
        self.measures
            .demonstrating(target, unit - toward * along, along, seen);
    }

    /// The unit direction that makes progress on `task` from `state`, if any.
    fn toward(&self, task: usize, state: &Vector) -> Option<Vector> {
        (self.working[task].cost_shape(state).gradient(state) * -1.0).normalized()
    }

    /// Within the last stretch before `task`'s goal (3 tolerances), where the line's
    /// direction says nothing: the fighting detector neither watches nor scores there.
    fn near_goal(&self, task: usize, state: &Vector) -> bool {
        self.working[task].cost_to_go(state) <= 3.0 * self.tasks[task].tolerance
    }

    /// What was measured of the operator so far.
    pub fn measures(&self) -> &OperatorMeasures {
        &self.measures
    }

    /// Ends the current reach with the arm at `at` (the goal it is at, if any, is the
    /// one the fighting detector judges it against); a later [`Self::reset`] does not
    /// end it again. Returns whether the detector fired.
    pub fn end_reach(&mut self, at: &Vector) -> bool {
        if self.reach_ended {
            return false;
        }
        let reached = self.goal_at(at);
        self.close_reach(Some(reached))
    }

    /// The task whose goal `state` is at (within half again its tolerance: the last
    /// tick's state may be a step short); away from every goal, the one the robot
    /// believes in most.
    fn goal_at(&self, state: &Vector) -> usize {
        self.tasks
            .iter()
            .position(|t| t.cost_to_go(state) <= 1.5 * t.tolerance)
            .unwrap_or_else(|| self.belief.most_likely())
    }

    fn close_reach(&mut self, reached: Option<usize>) -> bool {
        self.reach_ended = true;
        self.measures
            .end_reach(self.config.fighting.as_ref(), reached)
    }

    /// Carries the measures of an operator over from another planner (the same
    /// operator in a new block; for other tasks, carry the demonstrations first).
    pub fn set_measures(&mut self, measures: OperatorMeasures) {
        self.measures = measures;
    }

    fn observe(
        &mut self,
        state: Vector,
        human: Vector,
        dt: f64,
        elapsed: f64,
        actions: &ActionSet,
    ) -> bool {
        let situation = Situation {
            state,
            dt,
            elapsed,
            tasks: &self.working,
            history: &self.history,
        };
        log_normalizers_into(
            self.convention.as_ref(),
            &situation,
            actions,
            &mut self.log_normalizers,
        );
        log_likelihoods_into(
            self.convention.as_ref(),
            &situation,
            &human,
            &self.log_normalizers,
            &mut self.log_likelihoods,
        );
        match self.belief.update(&self.log_likelihoods) {
            Ok(()) => true,
            Err(_) => {
                self.refused_updates += 1;
                false
            }
        }
    }

    fn remember(&mut self, observation: Observation) {
        if self.config.rescore_window == 0 {
            return;
        }
        self.recent.push(observation);
    }

    /// Re-runs the belief over the stored window (oldest first) under the current
    /// convention, from the uniform prior.
    fn rescore(&mut self) {
        let window: Vec<Observation> = self.recent.oldest_first().copied().collect();
        self.belief = Belief::uniform(self.tasks.len()).with_floor(self.config.belief_floor);
        self.history = InputHistory::with_capacity(convention_history(&self.config.convention));
        let actions = std::mem::replace(
            &mut self.actions,
            ActionSet::Ball {
                v_max: self.config.v_max,
            },
        );
        for o in &window {
            self.observe(o.state, o.human, o.dt, o.elapsed, &actions);
            self.history.push(o.human);
        }
        self.actions = actions;
        self.recent.clear();
        for o in window {
            self.remember(o);
        }
    }
}

/// `command` with its speed toward a point `to` away capped to `gain` × the distance
/// (the rest of it untouched): the arm slows as it nears the point and comes to rest
/// there, as a jerk-limited executor can follow.
fn approach(command: Vector, to: Vector, gain: f64) -> Vector {
    let Some(toward) = to.normalized() else {
        return command;
    };
    let along = command.dot(&toward);
    let cap = gain * to.norm();
    if along > cap {
        command - toward * (along - cap)
    } else {
        command
    }
}

/// `ln(n·P(θ_target | a))` under a uniform prior, from one input's log-likelihoods.
fn log_evidence(log_likelihoods: &[f64], target: usize, n: f64) -> f64 {
    let top = log_likelihoods
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let total: f64 = log_likelihoods.iter().map(|l| (l - top).exp()).sum();
    log_likelihoods[target] - top - total.ln() + n.ln()
}

fn convention_history(spec: &ConventionSpec) -> usize {
    spec.history_needed().max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Vec<Task> {
        vec![
            Task::reach("soup", Vector::new2(0.7, 0.3)),
            Task::reach("notepad", Vector::new2(0.7, -0.3)),
        ]
    }

    #[test]
    fn infers_the_goal_the_human_points_at() {
        let mut sa = SharedAutonomy::new(
            scene(),
            AssistanceConfig::paper_defaults(),
            OptimizerSettings::REAL_TIME,
        )
        .unwrap();
        let mut s = Vector::new2(-0.8, 0.0);
        let dt = 0.01;
        for _ in 0..200 {
            let toward = (Vector::new2(0.7, -0.3) - s).normalized().unwrap() * 0.2;
            let out = sa.tick(s, toward, dt).unwrap();
            s += out.blended * dt;
        }
        assert_eq!(sa.belief().most_likely(), 1);
        assert!(sa.belief().probability(1) > 0.9);
    }

    #[test]
    fn bad_input_changes_nothing() {
        let mut sa = SharedAutonomy::new(
            scene(),
            AssistanceConfig::paper_defaults(),
            OptimizerSettings::REAL_TIME,
        )
        .unwrap();
        let before = sa.belief().clone();
        assert!(
            sa.tick(Vector::new2(f64::NAN, 0.0), Vector::new2(0.1, 0.0), 0.01)
                .is_err()
        );
        assert!(
            sa.tick(Vector::new2(0.0, 0.0), Vector::new3(0.1, 0.0, 0.0), 0.01)
                .is_err()
        );
        assert!(
            sa.tick(Vector::new2(0.0, 0.0), Vector::new2(0.1, 0.0), 0.0)
                .is_err()
        );
        assert_eq!(sa.belief(), &before);
    }

    #[test]
    fn no_assist_is_pure_assistance_and_teleop_is_direct() {
        let mut config = AssistanceConfig::paper_defaults();
        config.condition = Condition::NoAssist;
        let mut sa =
            SharedAutonomy::new(scene(), config.clone(), OptimizerSettings::REAL_TIME).unwrap();
        let s = Vector::new2(-0.8, 0.0);
        let out = sa.tick(s, Vector::new2(0.1, 0.05), 0.01).unwrap();
        let goal = sa.tasks()[out.theta_star].final_point();
        let toward = (goal - s).normalized().unwrap() * config.v_max;
        assert!((out.robot_action - toward).norm() < 1e-9);
        config.condition = Condition::Teleop;
        sa.set_config(config).unwrap();
        let out = sa.tick(s, Vector::new2(0.1, 0.05), 0.01).unwrap();
        assert_eq!(out.blended, Vector::new2(0.1, 0.05));
        assert_eq!(out.human_share, 1.0);
    }

    #[test]
    fn convention_swap_rescores_instead_of_resetting() {
        let mut sa = SharedAutonomy::new(
            scene(),
            AssistanceConfig::paper_defaults(),
            OptimizerSettings::REAL_TIME,
        )
        .unwrap();
        let s = Vector::new2(-0.8, 0.0);
        for _ in 0..30 {
            sa.tick(s, Vector::new2(0.2, 0.1), 0.01).unwrap();
        }
        assert_eq!(sa.belief().most_likely(), 0);
        let mut config = sa.config().clone();
        config.convention = ConventionSpec::Cosine { beta: 8.0 };
        sa.set_config(config.clone()).unwrap();
        // Under cosine the same inputs still point at the soup can: no jump to uniform.
        assert!(
            sa.belief().probability(0) > 0.9,
            "{}",
            sa.belief().probability(0)
        );
        // Under a directional convention where "up" means notepad they read the other way.
        config.convention = ConventionSpec::Directional {
            beta: 4.0,
            directions: vec![Vector::new2(0.0, -1.0), Vector::new2(0.0, 1.0)],
        };
        sa.set_config(config).unwrap();
        assert_eq!(sa.belief().most_likely(), 1);
    }
}
