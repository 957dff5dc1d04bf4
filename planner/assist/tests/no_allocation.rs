//! A steady-state planner tick (belief update, eq. (opt) with clarabel, blend) does not
//! touch the heap — except inside clarabel: its `solve()` profiles itself, and
//! resetting its timer tree may free and re-create one nested map, one small
//! allocation per solve that no setting turns off. The test allows at most that (with
//! the clarabel in Cargo.lock it measures none) and nothing of ours. Counted on the
//! test's own thread (`allocation-counter`).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::adaptation::{AdaptiveEpsilon, FightingDetector};
use convey_assist::assistance::{AssistanceConfig, SharedAutonomy};
use convey_assist::reveal::OptimizerSettings;
use convey_math::{ConventionSpec, Task, Vector};

#[test]
fn steady_state_ticks_do_not_allocate() {
    for (convention, remedies) in [
        (ConventionSpec::Boltzmann { beta: 100.0 }, false),
        (ConventionSpec::Cosine { beta: 8.0 }, false),
        // Adaptive ε and the fighting detector measure every input: still no allocation.
        (ConventionSpec::Boltzmann { beta: 100.0 }, true),
        // A rhythm: the phase fit and its cache, the demonstration (no clarabel).
        (
            ConventionSpec::Amplitude {
                beta: 125.0,
                axis: Vector::new3(0.0, 1.0, 0.0),
                amplitudes: vec![0.04, 0.08, 0.12],
                window: 8,
                period_s: 0.5,
            },
            false,
        ),
    ] {
        let tasks = vec![
            Task::reach("soup_can", Vector::new3(0.7, 0.2, 0.1)),
            Task::reach("notepad", Vector::new3(0.7, -0.2, 0.1)),
            Task::reach("marker", Vector::new3(0.6, -0.25, 0.1)),
        ];
        let mut config = AssistanceConfig::paper_defaults();
        config.convention = convention.clone();
        if remedies {
            config.adaptive_epsilon = Some(AdaptiveEpsilon::default());
            config.fighting = Some(FightingDetector::default());
        }
        let mut planner = SharedAutonomy::new(tasks, config, OptimizerSettings::REAL_TIME).unwrap();
        let goal = Vector::new3(0.7, -0.2, 0.1);
        let mut s = Vector::new3(0.3, 0.0, 0.4);
        let run = |planner: &mut SharedAutonomy, ticks: usize, s: &mut Vector| {
            for k in 0..ticks {
                let wiggle = Vector::new3(0.0, 0.08 * (k as f64 * 0.13).sin(), 0.0);
                let human = (goal - *s).normalized().unwrap() * 0.2 + wiggle;
                let out = planner.tick(*s, human, 0.01).unwrap();
                *s += out.blended * 0.01;
            }
        };
        run(&mut planner, 50, &mut s);
        let (solves_before, rebuilds_before) = planner.solver_counters();
        let during = allocation_counter::measure(|| {
            run(&mut planner, 100, &mut s);
        })
        .count_total;
        let (solves_after, rebuilds) = planner.solver_counters();
        let clarabel_solves = solves_after - solves_before;
        let rhythm = matches!(convention, ConventionSpec::Amplitude { .. });
        assert!(rhythm || clarabel_solves > 0);
        assert_eq!(
            rebuilds, rebuilds_before,
            "the clarabel solver must be reused, not rebuilt"
        );
        assert!(
            during <= clarabel_solves,
            "{} (remedies {remedies}): {during} allocations in 100 ticks with {clarabel_solves} clarabel solves",
            convention.name()
        );
    }
}
