//! The revealing optimiser against the paper's numbers and a dense brute-force search.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::reveal::{
    OptimizerSettings, RevealRequest, Revealed, RevealingOptimizer, Weighting,
};
use convey_assist::scenario::Scenario;
use convey_math::convention::log_normalizers_into;
use convey_math::{ActionSet, Belief, ConventionSpec, InputHistory, Situation, Task, Vector};
use proptest::prelude::*;

fn example(name: &str) -> Scenario {
    let path = format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    convey_assist::json_input::parse(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn paper_2d_discrete_scenario_reproduces_the_published_optimum() {
    let solution = example("paper-2d-discrete.json").solve().unwrap();
    assert_eq!(solution.theta_star, "soup_can");
    assert!(
        (solution.robot_action[0] - 0.04045).abs() < 1e-5,
        "{:?}",
        solution.robot_action
    );
    assert!(
        (solution.robot_action[1] - 0.02939).abs() < 1e-5,
        "{:?}",
        solution.robot_action
    );
    assert!(
        (solution.objective - 0.5589).abs() < 1e-4,
        "{}",
        solution.objective
    );
    assert!(solution.slack >= 0.0);
    assert_eq!(solution.belief, vec![0.5, 0.5]);
}

#[test]
fn continuous_ball_beats_the_discrete_set() {
    let discrete = example("paper-2d-discrete.json").solve().unwrap();
    let ball = example("paper-2d-ball.json").solve().unwrap();
    assert!(
        ball.objective > discrete.objective + 1e-3,
        "{} vs {}",
        ball.objective,
        discrete.objective
    );
    let norm = (ball.robot_action[0].powi(2) + ball.robot_action[1].powi(2)).sqrt();
    assert!(norm <= 0.05 + 1e-12);
}

#[derive(Debug)]
struct Case {
    state: Vector,
    tasks: Vec<Task>,
    spec: ConventionSpec,
    v_max: f64,
    dt: f64,
    epsilon: f64,
}

impl Case {
    fn run(&self, weighting: Weighting, belief: Option<&Belief>) -> (Revealed, BruteForce) {
        let history = InputHistory::with_capacity(1);
        let situation = Situation {
            state: self.state,
            dt: self.dt,
            elapsed: 0.0,
            tasks: &self.tasks,
            history: &history,
        };
        let convention = self.spec.build(&self.tasks).unwrap();
        let actions = ActionSet::Ball { v_max: self.v_max };
        let target = belief.map(Belief::most_likely).unwrap_or(0);
        let mut optimizer = RevealingOptimizer::new(OptimizerSettings::THOROUGH);
        let revealed = optimizer.solve(&RevealRequest {
            convention: convention.as_ref(),
            situation,
            actions: &actions,
            target,
            epsilon: self.epsilon,
            weighting,
            belief,
            warm_start: None,
            log_normalizers: None,
        });
        let mut log_z = vec![0.0; self.tasks.len()];
        log_normalizers_into(convention.as_ref(), &situation, &actions, &mut log_z);
        let log_w: Vec<f64> = match (weighting, belief) {
            (Weighting::Posterior, Some(b)) => b.log_probabilities().to_vec(),
            _ => vec![0.0; self.tasks.len()],
        };
        let objective = |a: &Vector| -> f64 {
            let terms: Vec<f64> = (0..self.tasks.len())
                .map(|i| log_w[i] + convention.log_weight(&situation, i, a) - log_z[i])
                .collect();
            let max = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let sum: f64 = terms.iter().map(|t| (t - max).exp()).sum();
            (terms[target] - max - sum.ln()).exp()
        };
        // Reach tasks: V and Q from their definitions, independently of the code under
        // test. Axis skills: the task's own Q and V (checked against a dense search in
        // convey-common's task tests).
        let task = &self.tasks[target];
        let value = match task.kind {
            convey_math::TaskKind::Reach { goal } => {
                self.state.distance(&goal).min(self.dt * self.v_max)
            }
            _ => actions.task_value(task, &self.state, self.dt).value,
        };
        let q = |a: &Vector| match task.kind {
            convey_math::TaskKind::Reach { goal } => {
                self.state.distance(&goal) - (self.state + *a * self.dt).distance(&goal)
            }
            _ => task.q_value(&self.state, a, self.dt),
        };
        let feasible = |a: &Vector| {
            a.norm() <= self.v_max * (1.0 + 1e-12) && value - q(a) <= self.epsilon + 1e-12
        };
        let brute = brute_force(self.state.dim(), self.v_max, &objective, &feasible);
        let optimised_value = objective(&revealed.action);
        (
            revealed,
            BruteForce {
                best: brute,
                at_solution: optimised_value,
                feasible: feasible(&revealed.action),
            },
        )
    }
}

struct BruteForce {
    best: f64,
    at_solution: f64,
    feasible: bool,
}

/// Dense search of the ball: a polar/spherical grid of directions and radii, plus the
/// boundary of the feasible set found by bisection along every direction.
fn brute_force(
    dim: usize,
    v_max: f64,
    objective: &dyn Fn(&Vector) -> f64,
    feasible: &dyn Fn(&Vector) -> bool,
) -> f64 {
    let directions: Vec<Vector> = match dim {
        2 => (0..2880)
            .map(|k| {
                let phi = k as f64 * std::f64::consts::TAU / 2880.0;
                Vector::new2(phi.cos(), phi.sin())
            })
            .collect(),
        _ => {
            let n = 6000;
            let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
            (0..n)
                .map(|k| {
                    let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
                    let r = (1.0 - z * z).sqrt();
                    let phi = golden * k as f64;
                    Vector::new3(r * phi.cos(), r * phi.sin(), z)
                })
                .collect()
        }
    };
    let mut best = 0.0f64;
    let mut consider = |a: Vector| {
        if feasible(&a) {
            best = best.max(objective(&a));
        }
    };
    consider(Vector::zeros(dim));
    for u in &directions {
        for k in 1..=40 {
            consider(*u * (v_max * k as f64 / 40.0));
        }
        // Outermost feasible radius along u, if the feasible part of the ray is an
        // interval starting inside the grid.
        if feasible(&(*u * v_max)) {
            continue;
        }
        let inner = (1..=40)
            .map(|k| v_max * k as f64 / 40.0)
            .filter(|r| feasible(&(*u * *r)))
            .last();
        if let Some(r) = inner {
            let (mut lo, mut hi) = (r, v_max);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if feasible(&(*u * mid)) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            consider(*u * lo);
        }
    }
    best
}

fn coordinate() -> impl Strategy<Value = f64> {
    -1.0f64..1.0
}

fn case(dim: usize) -> impl Strategy<Value = Case> {
    let point = move || {
        prop::collection::vec(coordinate(), dim).prop_map(|c| Vector::from_slice(&c).unwrap())
    };
    (
        point(),
        prop::collection::vec(point(), 2..=4),
        0usize..3,
        1.0f64..30.0,
        0.02f64..0.3,
        prop_oneof![Just(1.0), Just(0.1), Just(0.01)],
        0.0f64..1.5,
        prop::collection::vec(point(), 4),
    )
        .prop_filter("goals apart from the state", |(s, goals, ..)| {
            goals.iter().all(|g| g.distance(s) > 0.05)
        })
        .prop_map(
            move |(state, goals, kind, beta, v_max, dt, eps_fraction, dirs)| {
                let tasks: Vec<Task> = goals
                    .iter()
                    .enumerate()
                    .map(|(i, g)| Task::reach(format!("t{i}"), *g))
                    .collect();
                let spec = match kind {
                    0 => ConventionSpec::Boltzmann {
                        beta: beta * 0.2 / (v_max * dt).max(0.01),
                    },
                    1 => ConventionSpec::Cosine { beta: beta / 3.0 },
                    _ => ConventionSpec::Directional {
                        beta: beta / 3.0,
                        directions: dirs[..tasks.len()]
                            .iter()
                            .map(|d| {
                                if d.norm() < 1e-3 {
                                    Vector::unit(dim, 0)
                                } else {
                                    *d
                                }
                            })
                            .collect(),
                    },
                };
                // ε from "nothing" to "more than the step can lose".
                let epsilon = eps_fraction * v_max * dt;
                Case {
                    state,
                    tasks,
                    spec,
                    v_max,
                    dt,
                    epsilon,
                }
            },
        )
}

fn check(case: &Case) -> Result<(), TestCaseError> {
    let (revealed, brute) = case.run(Weighting::Uniform, None);
    prop_assert!(
        brute.feasible,
        "returned action {:?} is infeasible",
        revealed.action
    );
    prop_assert!(revealed.slack >= 0.0);
    prop_assert!((revealed.objective - brute.at_solution).abs() < 1e-9);
    prop_assert!(
        revealed.objective >= brute.best - 2e-3,
        "optimiser {} < brute force {} ({:?}, eps {}, v {}, dt {})",
        revealed.objective,
        brute.best,
        case.spec,
        case.epsilon,
        case.v_max,
        case.dt
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    #[test]
    fn matches_brute_force_in_2d(c in case(2)) {
        check(&c)?;
    }

    #[test]
    fn matches_brute_force_in_3d(c in case(3)) {
        check(&c)?;
    }

    #[test]
    fn posterior_weighting_is_feasible_and_optimal(c in case(2), prior in prop::collection::vec(0.05f64..1.0, 4)) {
        let belief = Belief::from_prior(&prior[..c.tasks.len()]).unwrap();
        let (revealed, brute) = c.run(Weighting::Posterior, Some(&belief));
        prop_assert!(brute.feasible);
        prop_assert!(revealed.weighted_objective >= brute.best - 2e-3, "{} < {}", revealed.weighted_objective, brute.best);
    }

    #[test]
    fn epsilon_zero_is_the_assistive_action(c in case(3)) {
        let c = Case { epsilon: 0.0, ..c };
        let (revealed, _) = c.run(Weighting::Uniform, None);
        let goal = c.tasks[0].final_point();
        let to_goal = goal - c.state;
        let expected = to_goal.clamp_norm(c.dt * c.v_max) * (1.0 / c.dt);
        prop_assert!((revealed.action - expected).norm() <= 1e-12 * (1.0 + expected.norm()), "{:?} vs {:?}", revealed.action, expected);
    }

    #[test]
    fn epsilon_large_is_the_purely_revealing_action(c in case(2)) {
        let c = Case { epsilon: 1e6, ..c };
        let (revealed, brute) = c.run(Weighting::Uniform, None);
        prop_assert!(revealed.objective >= brute.best - 2e-3, "{} < {}", revealed.objective, brute.best);
    }
}

fn drawer_case() -> impl Strategy<Value = Case> {
    (
        -0.4f64..0.1,
        -0.06f64..0.06,
        0usize..3,
        prop_oneof![Just(0.1), Just(0.01)],
        0.0f64..1.5,
        0.05f64..0.3,
    )
        .prop_map(|(x, y, kind, dt, eps_fraction, v_max)| {
            let drawer = Task {
                name: "drawer".into(),
                kind: convey_math::TaskKind::Axis {
                    handle: Vector::new2(0.0, 0.0),
                    axis: Vector::new2(-1.0, 0.0),
                    stroke: 0.3,
                    capture_radius: 0.03,
                },
                grasp: false,
                tolerance: convey_math::task::DEFAULT_TOLERANCE,
            };
            let tasks = vec![drawer, Task::reach("soup_can", Vector::new2(-0.2, 0.4))];
            let spec = match kind {
                0 => ConventionSpec::Boltzmann { beta: 60.0 },
                1 => ConventionSpec::Cosine { beta: 5.0 },
                _ => ConventionSpec::Directional {
                    beta: 3.0,
                    directions: vec![Vector::new2(0.0, -1.0), Vector::new2(0.0, 1.0)],
                },
            };
            Case {
                state: Vector::new2(x, y),
                tasks,
                spec,
                v_max,
                dt,
                epsilon: eps_fraction * v_max * dt,
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    /// Axis skills (approach and pull phases) as θ*: feasible and near the brute force.
    #[test]
    fn matches_brute_force_for_axis_skills(c in drawer_case()) {
        check(&c)?;
    }
}
