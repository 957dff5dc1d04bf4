//! The revealing + assistive action of eq. (opt):
//!
//! `a_R = argmax_a π(a|θ*) / Σ_θ π(a|θ)  s.t.  V_θ*(s) − Q_θ*(s, a) ≤ ε,  a ∈ 𝒜`.
//!
//! On a listed action set the problem is solved exactly by enumeration. On the speed
//! ball the feasible set is convex (the speed ball intersected with a sub-level set of
//! θ*'s convex cost-to-go: a ball around the goal for a reach) but the objective is not
//! concave, so a trust-region sequential convex programme is run from several starts:
//! each step minimises the linearised objective over the feasible set intersected with
//! a trust region — a second-order-cone programme solved by clarabel — and the best
//! feasible action found is returned. The purely assistive action is always one of the
//! starts, so the result is never worse than plain assistance.
//!
//! Two objectives are offered ([`Weighting`]): the paper's, which drops the prior, and
//! the posterior-weighted one, which maximises `b^{t+1}(θ*)` itself. The paper's keeps
//! exaggerating at any confidence (it scores how much an input *would* say about θ*);
//! the posterior-weighted one saturates once the robot is confident and then reveals
//! little, trading teaching for directness.

mod ball_program;
mod cone_program;
mod objective;

use cone_program::{ConeProgram, SubProblem, SubSolution, TaskRegion};
use objective::Objective;

use convey_math::convention::log_normalizers_into;
use convey_math::task::CostShape;
use convey_math::{ActionSet, Belief, Convention, Situation, Vector};
use serde::{Deserialize, Serialize};

/// How eq. (opt) weighs the tasks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Weighting {
    /// The paper's eq. (opt): `π(a|θ*) / Σ_θ π(a|θ)`.
    #[default]
    Uniform,
    /// `b(θ*)π(a|θ*) / Σ_θ b(θ)π(a|θ) = b^{t+1}(θ*)`.
    Posterior,
}

/// How hard the optimiser works per solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerSettings {
    /// Trust-region iterations (convex sub-problems) per descent.
    pub max_iterations: usize,
    /// Extra starts at the feasible set's extreme points along ±each axis and along
    /// the objective's steepest ascent from the assistive action (and, when ε allows
    /// standing still, on the ray of the best direction with θ*'s region lifted).
    pub extreme_starts: bool,
    /// Descend from every start (else only from the best one).
    pub descend_from_every_start: bool,
}

impl OptimizerSettings {
    /// Thorough: many starts, run to convergence (audit, tests, study).
    pub const THOROUGH: OptimizerSettings = OptimizerSettings {
        max_iterations: 60,
        extreme_starts: true,
        descend_from_every_start: true,
    };
    /// The service's real-time iteration: each tick continues from the previous tick's
    /// action (or the assistive one, whichever is better now) with two trust-region
    /// steps, so the optimisation converges across ticks while the state moves slowly,
    /// at a bounded cost per tick.
    pub const REAL_TIME: OptimizerSettings = OptimizerSettings {
        max_iterations: 2,
        extreme_starts: false,
        descend_from_every_start: false,
    };
}

impl Default for OptimizerSettings {
    fn default() -> Self {
        Self::THOROUGH
    }
}

/// One instance of eq. (opt).
pub struct RevealRequest<'a> {
    /// The robot's convention.
    pub convention: &'a dyn Convention,
    /// State, step, tasks and input history.
    pub situation: Situation<'a>,
    /// The action set 𝒜.
    pub actions: &'a ActionSet,
    /// Index of θ*.
    pub target: usize,
    /// Bound on `V − Q` for this step (metres).
    pub epsilon: f64,
    /// How tasks are weighed.
    pub weighting: Weighting,
    /// Needed for [`Weighting::Posterior`]; ignored otherwise.
    pub belief: Option<&'a Belief>,
    /// The previous tick's action, if any.
    pub warm_start: Option<Vector>,
    /// Log-normalisers of the convention over `actions` in this situation, when the
    /// caller already has them (one per task).
    pub log_normalizers: Option<&'a [f64]>,
}

/// The solution of eq. (opt).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Revealed {
    /// The revealing + assistive action a_R (m/s).
    pub action: Vector,
    /// The paper's objective `π(a|θ*) / Σ_θ π(a|θ)` at `action`.
    pub objective: f64,
    /// The optimised objective (equal to `objective` for [`Weighting::Uniform`]).
    pub weighted_objective: f64,
    /// `ε − (V − Q)`, never negative.
    pub slack: f64,
    /// `V_θ*(s)` (metres).
    pub value: f64,
    /// The purely assistive action toward θ*.
    pub assistive_action: Vector,
    /// Convex sub-problems solved for this action.
    pub subproblems: u32,
}

/// Solves eq. (opt), reusing its solver across calls.
pub struct RevealingOptimizer {
    settings: OptimizerSettings,
    program: ConeProgram,
    log_normalizers: Vec<f64>,
    log_weights: Vec<f64>,
    uniform_weights: Vec<f64>,
    scratch: Vec<f64>,
    /// Trust-region radius (fraction of v_max) the last descent ended with; the next
    /// warm-started descent begins there instead of re-learning it every tick.
    carried_radius: Option<f64>,
    /// θ* of the previous request: a change makes the warm start meaningless.
    last_target: Option<usize>,
}

/// Trust-region steps of a cold real-time tick.
const COLD_ITERATIONS: usize = 6;

const MAX_STARTS: usize = 2 + 2 * convey_math::MAX_DIM + 2;

impl RevealingOptimizer {
    /// An optimiser working as `settings` say.
    pub fn new(settings: OptimizerSettings) -> Self {
        RevealingOptimizer {
            settings,
            program: ConeProgram::new(),
            log_normalizers: Vec::new(),
            log_weights: Vec::new(),
            uniform_weights: Vec::new(),
            scratch: Vec::new(),
            carried_radius: None,
            last_target: None,
        }
    }

    /// Every convex sub-problem through clarabel, none in closed form: the baseline
    /// the benchmark compares with, and a cross-check.
    pub fn clarabel_only(mut self) -> Self {
        self.program.clarabel_only = true;
        self
    }

    /// How it works.
    pub fn settings(&self) -> OptimizerSettings {
        self.settings
    }

    /// Sub-problems solved so far and how many needed a fresh clarabel solver.
    pub fn solver_counters(&self) -> (u64, u64) {
        (self.program.solves, self.program.rebuilds)
    }

    /// The best action within ε of the assistive one's progress toward θ*.
    pub fn solve(&mut self, request: &RevealRequest) -> Revealed {
        let tasks = request.situation.tasks.len();
        // Sizes only change when the task set does; steady state does not allocate.
        self.log_normalizers.resize(tasks, 0.0);
        self.uniform_weights.resize(tasks, 0.0);
        self.scratch.resize(tasks, 0.0);
        self.log_weights.clear();
        match (request.weighting, request.belief) {
            (Weighting::Posterior, Some(b)) if b.len() == tasks => {
                self.log_weights.extend_from_slice(b.log_probabilities())
            }
            _ => self.log_weights.resize(tasks, 0.0),
        }
        match request.log_normalizers {
            Some(given) if given.len() == tasks => self.log_normalizers.copy_from_slice(given),
            _ => log_normalizers_into(
                request.convention,
                &request.situation,
                request.actions,
                &mut self.log_normalizers,
            ),
        }
        if let Some(offset) = request
            .convention
            .demonstration(&request.situation, request.target)
        {
            return self.solve_demonstration(request, offset);
        }
        match request.actions {
            ActionSet::Discrete(list) => self.solve_discrete(request, list),
            ActionSet::Ball { v_max } => self.solve_ball(request, *v_max),
        }
    }

    /// A convention that shows θ*'s own input ([`Convention::demonstration`]): the
    /// assistive action plus that offset, within the speed ball, narrowed until the
    /// progress it gives up is within ε (on a listed set, the feasible action nearest
    /// to it).
    fn solve_demonstration(&mut self, request: &RevealRequest, offset: Vector) -> Revealed {
        let s = &request.situation;
        let tv = request
            .actions
            .task_value(&s.tasks[request.target], &s.state, s.dt);
        let assistive = tv.assistive_action;
        let (action, slack) = match request.actions {
            ActionSet::Ball { v_max } => {
                let feasibility = Feasibility {
                    request,
                    v_max: *v_max,
                    value: tv.value,
                    epsilon: request.epsilon,
                    assistive,
                };
                let shown = |t: f64| within_speed(assistive, offset * t, *v_max);
                let t = if request.epsilon <= 0.0 {
                    0.0
                } else if feasibility.feasible(&shown(1.0)) {
                    1.0
                } else {
                    feasibility.last_feasible(1.0, shown)
                };
                let action = shown(t);
                (action, feasibility.slack(&action))
            }
            ActionSet::Discrete(list) => {
                let wanted = assistive + offset;
                let task = &s.tasks[request.target];
                let mut best = (assistive, request.epsilon, f64::INFINITY);
                for a in list {
                    let gap = tv.value - task.q_value(&s.state, a, s.dt);
                    let distance = a.distance(&wanted);
                    if gap <= request.epsilon && distance < best.2 {
                        best = (*a, request.epsilon - gap, distance);
                    }
                }
                (best.0, best.1)
            }
        };
        self.revealed(request, action, slack, tv.value, assistive)
    }

    /// The paper's objective and the optimised (possibly posterior-weighted) one at `a`.
    fn objectives(&self, request: &RevealRequest, a: &Vector) -> (f64, f64) {
        let ratio = |weights: &[f64]| {
            let objective = Objective {
                convention: request.convention,
                situation: &request.situation,
                log_normalizers: &self.log_normalizers,
                log_weights: weights,
                target: request.target,
            };
            (-objective.cost(a)).exp()
        };
        (ratio(&self.uniform_weights), ratio(&self.log_weights))
    }

    fn solve_discrete(&mut self, request: &RevealRequest, list: &[Vector]) -> Revealed {
        let s = &request.situation;
        let task = &s.tasks[request.target];
        let tv = request.actions.task_value(task, &s.state, s.dt);
        let mut best: Option<(f64, Vector, f64)> = None;
        for a in list {
            let gap = tv.value - task.q_value(&s.state, a, s.dt);
            if gap > request.epsilon {
                continue;
            }
            let (_, weighted) = self.objectives(request, a);
            if best.is_none_or(|(w, _, _)| weighted > w) {
                best = Some((weighted, *a, request.epsilon - gap));
            }
        }
        let (_, action, slack) = best.unwrap_or((0.0, tv.assistive_action, request.epsilon));
        self.revealed(request, action, slack, tv.value, tv.assistive_action)
    }

    /// The result for `action`, found with no convex sub-problem.
    fn revealed(
        &self,
        request: &RevealRequest,
        action: Vector,
        slack: f64,
        value: f64,
        assistive_action: Vector,
    ) -> Revealed {
        let (objective, weighted) = self.objectives(request, &action);
        Revealed {
            action,
            objective,
            weighted_objective: weighted,
            slack: slack.max(0.0),
            value,
            assistive_action,
            subproblems: 0,
        }
    }

    fn solve_ball(&mut self, request: &RevealRequest, v_max: f64) -> Revealed {
        let s = &request.situation;
        let task = &s.tasks[request.target];
        let tv = request.actions.task_value(task, &s.state, s.dt);
        let feasibility = Feasibility {
            request,
            v_max,
            value: tv.value,
            epsilon: request.epsilon,
            assistive: tv.assistive_action,
        };
        let solves_before = self.program.solves;
        let mut best = tv.assistive_action;
        // A real-time tick with no usable warm start (first tick, θ* changed) is cold:
        // it searches like a thorough solve, once, and the following ticks track.
        let cold = request.warm_start.is_none() || self.last_target != Some(request.target);
        self.last_target = Some(request.target);
        if cold {
            self.carried_radius = None;
        }
        let extreme_starts = self.settings.extreme_starts || cold;
        let iterations = if cold {
            self.settings.max_iterations.max(COLD_ITERATIONS)
        } else {
            self.settings.max_iterations
        };
        if request.epsilon > 0.0 {
            let region = task_region(request, v_max, tv.value);
            let mut starts = [Vector::zeros(s.state.dim()); MAX_STARTS];
            let mut count = 0;
            let mut add_start = |a: Vector, starts: &mut [Vector; MAX_STARTS]| {
                if count < MAX_STARTS
                    && starts[..count]
                        .iter()
                        .all(|b| b.distance(&a) > 1e-9 * v_max)
                {
                    starts[count] = a;
                    count += 1;
                }
            };
            add_start(tv.assistive_action, &mut starts);
            if let Some(w) = request
                .warm_start
                .filter(|w| w.is_finite() && w.dim() == s.state.dim())
            {
                add_start(feasibility.repair(w), &mut starts);
            }
            if extreme_starts {
                // The extreme point along steepest ascent of the objective from the
                // assistive action, and along ±every axis.
                let (_, g) = self.cost_and_gradient(request, &tv.assistive_action);
                if let Some(a) = g
                    .normalized()
                    .and_then(|dir| self.extreme_point(&region, v_max, dir))
                {
                    add_start(feasibility.repair(a), &mut starts);
                }
                for axis in 0..s.state.dim() {
                    for sign in [1.0, -1.0] {
                        let dir = Vector::unit(s.state.dim(), axis) * sign;
                        if let Some(a) = self.extreme_point(&region, v_max, dir) {
                            add_start(feasibility.repair(a), &mut starts);
                        }
                    }
                }
                // When ε allows standing still (ε > V), every direction is feasible
                // close enough to 0, so a convention that scores only an input's
                // direction (cosine, directional) peaks wherever its best direction
                // over the whole sphere points. Find that direction with θ*'s region
                // lifted, then take the feasible end of its ray.
                if feasibility.slack(&Vector::zeros(s.state.dim())) > 0.0 {
                    let free = Feasibility {
                        epsilon: f64::INFINITY,
                        ..feasibility
                    };
                    let start = g.normalized().map_or(tv.assistive_action, |d| d * v_max);
                    let carried = self.carried_radius.take();
                    let (a, _) = self.descend(
                        request,
                        &TaskRegion::Inactive,
                        v_max,
                        &free,
                        start,
                        iterations,
                    );
                    self.carried_radius = carried;
                    if let Some(dir) = a.normalized() {
                        add_start(feasibility.ray_end(dir), &mut starts);
                    }
                }
            }
            let mut best_cost = self.cost(request, &best);
            if self.settings.descend_from_every_start {
                for start in &starts[..count] {
                    let (a, cost) =
                        self.descend(request, &region, v_max, &feasibility, *start, iterations);
                    if cost < best_cost {
                        best_cost = cost;
                        best = a;
                    }
                }
            } else {
                for start in &starts[1..count] {
                    let cost = self.cost(request, start);
                    if cost < best_cost {
                        best_cost = cost;
                        best = *start;
                    }
                }
                let (a, cost) =
                    self.descend(request, &region, v_max, &feasibility, best, iterations);
                if cost < best_cost {
                    best = a;
                }
            }
        }
        let (objective, weighted) = self.objectives(request, &best);
        Revealed {
            action: best,
            objective,
            weighted_objective: weighted,
            slack: feasibility.slack(&best).max(0.0),
            value: tv.value,
            assistive_action: tv.assistive_action,
            subproblems: (self.program.solves - solves_before) as u32,
        }
    }

    fn cost(&mut self, request: &RevealRequest, a: &Vector) -> f64 {
        self.cost_and_gradient(request, a).0
    }

    fn cost_and_gradient(&mut self, request: &RevealRequest, a: &Vector) -> (f64, Vector) {
        let objective = Objective {
            convention: request.convention,
            situation: &request.situation,
            log_normalizers: &self.log_normalizers,
            log_weights: &self.log_weights,
            target: request.target,
        };
        objective.cost_and_gradient(a, &mut self.scratch)
    }

    /// The feasible action furthest along `direction`. The trust region (radius
    /// 2·v_max around 0) cannot bind; it keeps the problem structure of the descent
    /// steps so that one clarabel solver serves both.
    fn extreme_point(
        &mut self,
        region: &TaskRegion,
        v_max: f64,
        direction: Vector,
    ) -> Option<Vector> {
        match self.program.solve(&SubProblem {
            cost: -direction,
            v_max,
            region: *region,
            trust_region: Some((Vector::zeros(direction.dim()), 2.0 * v_max)),
        }) {
            SubSolution::Solved(a) => Some(a),
            SubSolution::Failed => None,
        }
    }

    /// Trust-region sequential convex programming from a feasible start.
    fn descend(
        &mut self,
        request: &RevealRequest,
        region: &TaskRegion,
        v_max: f64,
        feasibility: &Feasibility,
        start: Vector,
        iterations: usize,
    ) -> (Vector, f64) {
        let mut a = start;
        let (mut cost, mut gradient) = self.cost_and_gradient(request, &a);
        let carry = !self.settings.descend_from_every_start && request.warm_start.is_some();
        let mut radius = match self.carried_radius {
            Some(fraction) if carry => (2.0 * fraction).clamp(1e-4, 0.5) * v_max,
            _ => 0.5 * v_max,
        };
        for _ in 0..iterations {
            if radius < 1e-9 * v_max || gradient.norm() == 0.0 || !cost.is_finite() {
                break;
            }
            let step = match self.program.solve(&SubProblem {
                cost: gradient,
                v_max,
                region: *region,
                trust_region: Some((a, radius)),
            }) {
                SubSolution::Solved(z) => feasibility.repair(z),
                SubSolution::Failed => {
                    radius *= 0.25;
                    continue;
                }
            };
            let predicted = gradient.dot(&(a - step));
            if predicted <= 1e-13 * (1.0 + cost.abs()) {
                break;
            }
            let (new_cost, new_gradient) = self.cost_and_gradient(request, &step);
            let ratio = (cost - new_cost) / predicted;
            if new_cost < cost {
                let full_step = a.distance(&step) >= 0.9 * radius;
                a = step;
                cost = new_cost;
                gradient = new_gradient;
                if ratio > 0.75 && full_step {
                    radius = (2.0 * radius).min(2.0 * v_max);
                } else if ratio < 0.25 {
                    radius *= 0.5;
                }
            } else {
                radius *= 0.25;
            }
        }
        self.carried_radius = Some(radius / v_max);
        (a, cost)
    }
}

/// The feasible set's exact test and a repair for solver output that is a hair outside.
struct Feasibility<'a> {
    request: &'a RevealRequest<'a>,
    v_max: f64,
    value: f64,
    epsilon: f64,
    assistive: Vector,
}

impl Feasibility<'_> {
    fn slack(&self, a: &Vector) -> f64 {
        let s = &self.request.situation;
        let q = s.tasks[self.request.target].q_value(&s.state, a, s.dt);
        self.epsilon - (self.value - q)
    }

    fn feasible(&self, a: &Vector) -> bool {
        a.norm() <= self.v_max && self.slack(a) >= 0.0
    }

    /// The feasible point furthest along the ray `t·direction` (unit), given that 0 is
    /// feasible: the set is convex, so the feasible part of the ray is one interval.
    fn ray_end(&self, direction: Vector) -> Vector {
        if self.feasible(&(direction * self.v_max)) {
            return direction * self.v_max;
        }
        direction * self.last_feasible(self.v_max, |t| direction * t)
    }

    /// Returns `a` if feasible, else the feasible point nearest to it on the segment
    /// from the (always feasible) assistive action. The set is convex.
    fn repair(&self, a: Vector) -> Vector {
        if self.feasible(&a) {
            return a;
        }
        let along = |t: f64| self.assistive + (a - self.assistive) * t;
        along(self.last_feasible(1.0, along))
    }

    /// The largest `t` in `[0, end]` with `point(t)` feasible, by bisection, given
    /// that `point(0)` is feasible and `point(end)` is not (the set is convex).
    fn last_feasible(&self, end: f64, point: impl Fn(f64) -> Vector) -> f64 {
        let (mut inside, mut outside) = (0.0, end);
        for _ in 0..60 {
            let mid = 0.5 * (inside + outside);
            if self.feasible(&point(mid)) {
                inside = mid;
            } else {
                outside = mid;
            }
        }
        inside
    }
}

/// `assistive + offset` if it is within `v_max`; else the action that reads the same
/// along the offset's axis (`n·a = n·assistive + |offset|`, clamped to ±`v_max`) and
/// keeps as much of the assistive action's part across that axis as the speed bound
/// leaves room for — the most progress a wiggle of that reading allows.
fn within_speed(assistive: Vector, offset: Vector, v_max: f64) -> Vector {
    let whole = assistive + offset;
    if whole.norm() <= v_max {
        return whole;
    }
    let Some(axis) = offset.normalized() else {
        return assistive.clamp_norm(v_max);
    };
    let reading = (assistive.dot(&axis) + offset.norm()).clamp(-v_max, v_max);
    let across = assistive - axis * assistive.dot(&axis);
    let room = (v_max * v_max - reading * reading).max(0.0).sqrt();
    axis * reading + across.clamp_norm(room)
}

/// θ*'s region `{a : V − Q(a) ≤ ε}` in action space, or `Inactive` where it cannot bind.
fn task_region(request: &RevealRequest, v_max: f64, value: f64) -> TaskRegion {
    let s = &request.situation;
    let state = s.state;
    let shape = s.tasks[request.target].cost_shape(&state);
    let level = shape.cost(&state) - value + request.epsilon;
    let to_action = 1.0 / s.dt;
    match shape {
        CostShape::Euclidean { target, offset } => {
            let centre = (target - state) * to_action;
            let radius = (level - offset) * to_action;
            if centre.norm() + v_max <= radius {
                TaskRegion::Inactive
            } else {
                TaskRegion::Ball { centre, radius }
            }
        }
        CostShape::Rail { end, axis } => {
            let centre = (end - state) * to_action;
            let radius = level * to_action;
            let along = centre.dot(&axis);
            let at_zero = (centre - axis * along).norm() + along.abs();
            if at_zero + std::f64::consts::SQRT_2 * v_max <= radius {
                TaskRegion::Inactive
            } else {
                TaskRegion::Rail {
                    centre,
                    axis,
                    radius,
                }
            }
        }
    }
}
