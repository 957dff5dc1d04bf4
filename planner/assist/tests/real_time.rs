//! The service's real-time iteration (two trust-region steps per tick, warm-started)
//! must track the thorough multi-start optimum along a reach.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::assistance::{AssistanceConfig, SharedAutonomy};
use convey_assist::fixtures::shelf;
use convey_assist::reveal::{OptimizerSettings, RevealRequest, RevealingOptimizer, Weighting};
use convey_math::{ActionSet, ConventionSpec, InputHistory, Situation, Vector};

#[test]
fn real_time_iteration_tracks_the_thorough_optimum() {
    let dt = 0.01;
    for convention in [
        ConventionSpec::Boltzmann { beta: 100.0 },
        ConventionSpec::Cosine { beta: 8.0 },
        ConventionSpec::Directional {
            beta: 4.0,
            directions: vec![
                Vector::new3(0.0, 0.0, 1.0),
                Vector::new3(0.0, 1.0, 0.0),
                Vector::new3(-1.0, 0.0, 0.0),
            ],
        },
    ] {
        let tasks = shelf(3);
        let mut config = AssistanceConfig::paper_defaults();
        config.convention = convention.clone();
        // Eq. (opt) all the way to the goal: no hold there, where no eq. (opt) is solved.
        config.arrival.hold = false;
        let mut planner =
            SharedAutonomy::new(tasks.clone(), config.clone(), OptimizerSettings::REAL_TIME)
                .unwrap();
        let built = convention.build(&tasks).unwrap();
        let mut thorough = RevealingOptimizer::new(OptimizerSettings::THOROUGH);
        let history = InputHistory::with_capacity(1);
        let goal = tasks[0].final_point();
        let mut s = Vector::new3(0.3, 0.0, 0.4);
        let mut worst: f64 = 0.0;
        for k in 0..300 {
            let wobble = Vector::new3(
                0.0,
                0.05 * (k as f64 * 0.07).sin(),
                0.03 * (k as f64 * 0.05).cos(),
            );
            let human = ((goal - s).normalized().unwrap() * 0.2 + wobble).clamp_norm(config.v_max);
            let out = planner.tick(s, human, dt).unwrap();
            let reference = thorough.solve(&RevealRequest {
                convention: built.as_ref(),
                situation: Situation {
                    state: s,
                    dt,
                    elapsed: 0.0,
                    tasks: &tasks,
                    history: &history,
                },
                actions: &ActionSet::Ball {
                    v_max: config.v_max,
                },
                target: out.theta_star,
                epsilon: out.epsilon * dt,
                weighting: Weighting::Uniform,
                belief: None,
                warm_start: None,
                log_normalizers: None,
            });
            worst = worst.max(reference.objective - out.objective);
            s += out.blended * dt;
        }
        assert!(
            worst < 1e-3,
            "{}: real-time objective fell {worst} below the thorough optimum",
            convention.name()
        );
    }
}
