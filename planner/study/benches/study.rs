//! Study simulator throughput: planner ticks per second per core, against the
//! service's own set-up (continuous ball, clarabel) as the baseline in the same run,
//! and the default study's wall time on every core.
//!
//! `cargo bench -p convey-planner --bench study`
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::assistance::{ActionSpace, AssistanceConfig, Condition, SharedAutonomy};
use convey_assist::reveal::OptimizerSettings;
use convey_math::Vector;
use convey_study::{StudyConfig, StudyRequest, run};
use std::hint::black_box;
use std::time::Instant;

/// Ticks per second of the study's tick (Ours, part 1, far layout) with the given
/// action space, along repeated wobbling reaches.
fn tick_rate(actions: ActionSpace, ticks: u32) -> f64 {
    let config = StudyConfig::default();
    let layout = &config.part1.layouts[0];
    let assistance = AssistanceConfig {
        condition: Condition::Ours,
        convention: config.part1.convention.clone(),
        epsilon: config.part1.epsilon,
        blend: config.blend,
        actions,
        v_max: config.v_max,
        // The paper's loop alone: the interaction ends at the goal, no hold there.
        arrival: convey_assist::assistance::Arrival {
            hold: false,
            ..Default::default()
        },
        ..AssistanceConfig::paper_defaults()
    };
    let mut planner = SharedAutonomy::new(
        layout.tasks.clone(),
        assistance,
        OptimizerSettings::REAL_TIME,
    )
    .expect("valid bench set-up");
    let goal = layout.tasks[0].final_point();
    let mut s = config.start;
    let started = Instant::now();
    for k in 0..ticks {
        let toward = (goal - s).normalized().unwrap_or(Vector::zeros(2));
        let wobble = Vector::new2(0.0, 0.05 * (f64::from(k) * 0.07).sin());
        let out = planner
            .tick(s, (toward * 0.2 + wobble).clamp_norm(0.25), config.dt)
            .expect("valid tick");
        s += black_box(out.blended) * config.dt;
        if s.distance(&goal) < config.goal_tolerance {
            s = config.start;
            planner.reset();
        }
    }
    f64::from(ticks) / started.elapsed().as_secs_f64()
}

fn study_rate(participants: usize, interactions: usize, threads: usize) -> (u64, f64) {
    let result = run(
        StudyRequest {
            config: StudyConfig::default(),
            participants,
            interactions,
            seed: 1,
            threads,
        },
        &|| {},
    )
    .expect("the default study runs");
    (result.ticks, result.elapsed.as_secs_f64())
}

fn main() {
    // `cargo test --benches` runs this with --bench absent: keep that quick.
    let quick = !std::env::args().any(|a| a == "--bench");
    let ticks = if quick { 2_000 } else { 200_000 };
    let directions = tick_rate(ActionSpace::Directions { count: 72 }, ticks);
    let ball = tick_rate(ActionSpace::Ball, ticks / 10);
    println!("study tick (72 directions, exact eq. (opt)): {directions:>9.0} ticks/s on one core");
    println!("service tick (ball, clarabel), baseline:     {ball:>9.0} ticks/s on one core");
    let (p, k) = if quick { (2, 5) } else { (9, 100) };
    let (ticks, seconds) = study_rate(p, k, 1);
    println!(
        "study, {p} participants × 4 conditions, K = {k}, 1 thread: {ticks} ticks in {seconds:.2} s = {:.0} ticks/s",
        ticks as f64 / seconds
    );
    if !quick {
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let (ticks, seconds) = study_rate(9, 100, threads);
        println!(
            "default study (9 participants per condition, K = 100 on three layouts), {threads} threads: {ticks} ticks in {seconds:.2} s = {:.0} ticks/s",
            ticks as f64 / seconds
        );
    }
}
