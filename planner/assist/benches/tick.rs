//! Tick = belief update + eq. (opt) + blend, 3-D, continuous ball, for 2/8/32/64 tasks,
//! plus the paper's 2-D scenario. Criterion measures the medians; a second pass times
//! single ticks along a reach to report p50/p99/max, which criterion does not.
//!
//! `cargo bench -p convey-assist --bench tick` (`-- --percentiles` for the latency
//! table alone, `-- --percentiles --only amplitude,ampl@500` for some of its rows)
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_assist::adaptation::{AdaptiveEpsilon, FightingDetector};
use convey_assist::assistance::{AssistanceConfig, SharedAutonomy};
use convey_assist::fixtures::shelf;
use convey_assist::reveal::{OptimizerSettings, RevealingOptimizer};
use convey_assist::scenario::Scenario;
use convey_math::{ConventionSpec, Vector};
use criterion::{BenchmarkId, Criterion};
use std::hint::black_box;
use std::time::Instant;

const DT: f64 = 0.01;

fn planner(n: usize, convention: ConventionSpec, remedies: bool) -> SharedAutonomy {
    let mut config = AssistanceConfig::paper_defaults();
    config.convention = convention;
    if remedies {
        config.adaptive_epsilon = Some(AdaptiveEpsilon::default());
        config.fighting = Some(FightingDetector::default());
    }
    SharedAutonomy::new(shelf(n), config, OptimizerSettings::REAL_TIME).expect("valid bench set-up")
}

/// A wobbling operator reaching for task 0 again and again; the trajectory carries
/// over between calls so every measured tick is a fresh state along a reach.
struct Driver {
    planner: SharedAutonomy,
    state: Vector,
    tick: usize,
    dt: f64,
}

const START: Vector = Vector::new3(0.3, 0.0, 0.4);

impl Driver {
    fn new(n: usize, convention: ConventionSpec) -> Self {
        Self::with(n, convention, false)
    }

    /// `remedies`: adaptive ε and the fighting detector on.
    fn with(n: usize, convention: ConventionSpec, remedies: bool) -> Self {
        Driver {
            planner: planner(n, convention, remedies),
            state: START,
            tick: 0,
            dt: DT,
        }
    }

    fn step(&mut self) {
        let goal = self.planner.tasks()[0].final_point();
        let k = self.tick as f64 * self.dt / DT;
        let wobble = Vector::new3(0.0, 0.05 * (k * 0.07).sin(), 0.03 * (k * 0.05).cos());
        let toward = (goal - self.state).normalized().unwrap_or(Vector::zeros(3));
        let human = (toward * 0.2 + wobble).clamp_norm(0.25);
        let out = self
            .planner
            .tick(self.state, human, self.dt)
            .expect("valid tick");
        self.state += black_box(out.blended) * self.dt;
        self.tick += 1;
        if self.state.distance(&goal) < 0.01 {
            self.state = START;
            self.planner.reset();
        }
    }
}

/// The amplitude convention over `n` tasks: amplitudes spread from 0.03 to 0.12 m/s
/// sideways, the wiggle of period 0.5 s.
fn amplitude(n: usize) -> ConventionSpec {
    ConventionSpec::Amplitude {
        beta: 125.0,
        axis: Vector::new3(0.0, 1.0, 0.0),
        amplitudes: (0..n)
            .map(|i| 0.03 + 0.09 * i as f64 / (n.max(2) - 1) as f64)
            .collect(),
        window: 8,
        period_s: 0.5,
    }
}

fn percentile(sorted: &[u64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0
}

fn criterion_benches(c: &mut Criterion) {
    let mut group = c.benchmark_group("tick_3d_ball");
    for n in [2usize, 8, 32, 64] {
        for (name, conv) in [
            ("boltzmann", ConventionSpec::Boltzmann { beta: 100.0 }),
            ("cosine", ConventionSpec::Cosine { beta: 8.0 }),
        ] {
            let mut driver = Driver::new(n, conv);
            group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| driver.step())
            });
        }
    }
    group.finish();

    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples");
    let mut group = c.benchmark_group("paper_2d");
    for file in ["paper-2d-discrete.json", "paper-2d-ball.json"] {
        let text = std::fs::read_to_string(format!("{dir}/{file}")).expect("example exists");
        let scenario: Scenario = convey_assist::json_input::parse(&text).expect("example parses");
        group.bench_function(file, |b| {
            b.iter(|| black_box(scenario.solve().expect("solves")))
        });
        // The baseline: every convex sub-problem through clarabel.
        group.bench_function(format!("{file} clarabel only"), |b| {
            b.iter(|| {
                let optimizer =
                    RevealingOptimizer::new(OptimizerSettings::THOROUGH).clarabel_only();
                black_box(scenario.solve_with(optimizer).expect("solves"))
            })
        });
    }
    group.finish();
}

fn percentiles() {
    println!("\nsingle-tick latency along reaches (µs), 3-D ball, real-time settings:");
    println!(
        "{:<10} {:>6} {:>9} {:>9} {:>9} {:>9} {:>13} {:>7}",
        "convention", "tasks", "p50", "p90", "p99", "max", "solves/tick", "builds"
    );
    let boltzmann = ConventionSpec::Boltzmann { beta: 100.0 };
    let cosine = ConventionSpec::Cosine { beta: 8.0 };
    let rows = [
        ("boltzmann", boltzmann.clone(), false, false),
        // A rhythm: the phase is fitted to half a period of inputs each tick (25 at
        // 100 Hz; "ampl@500" runs the ticks at 500 Hz, 125 inputs).
        ("amplitude", amplitude(1), false, false),
        ("ampl@500", amplitude(1), false, false),
        ("cosine", cosine.clone(), false, false),
        // Adaptive ε and the fighting detector on: their cost on the tick.
        ("boltz+adapt", boltzmann.clone(), true, false),
        // The baseline: every sub-problem through clarabel, as before the closed form.
        ("boltz/clar", boltzmann, false, true),
        ("cos/clar", cosine, false, true),
    ];
    // `--only a,b`: just those rows.
    let args: Vec<String> = std::env::args().collect();
    let only: Option<Vec<&str>> = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .map(|list| list.split(',').collect());
    for (name, conv, remedies, clarabel) in rows {
        if only.as_ref().is_some_and(|only| !only.contains(&name)) {
            continue;
        }
        for n in [2usize, 8, 32, 64] {
            let conv = match conv {
                ConventionSpec::Amplitude { .. } => amplitude(n),
                _ => conv.clone(),
            };
            let mut driver = Driver::with(n, conv, remedies);
            if name == "ampl@500" {
                driver.dt = 0.002;
            }
            if clarabel {
                driver.planner = driver.planner.clarabel_only();
            }
            for _ in 0..1000 {
                driver.step();
            }
            let mut record = Vec::with_capacity(20_000);
            for _ in 0..20_000 {
                let start = Instant::now();
                driver.step();
                record.push(start.elapsed().as_nanos() as u64);
            }
            record.sort_unstable();
            let (solves, builds) = driver.planner.solver_counters();
            println!(
                "{:<10} {:>6} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>13.2} {:>7}",
                name,
                n,
                percentile(&record, 0.5),
                percentile(&record, 0.9),
                percentile(&record, 0.99),
                *record.last().unwrap_or(&0) as f64 / 1000.0,
                solves as f64 / 21_000.0,
                builds
            );
        }
    }
}

/// The tick with the service's rerun recorder busy in the background (a planner
/// status every 4th tick as at 25 Hz of 100 Hz commands, a robot state every tick),
/// against the same driver without it, measured back to back in blocks. The recorder
/// writes to a memory sink; the events are queued outside the timed region, as the
/// service queues them outside the command path.
fn recorder_overhead() {
    use convey_protocol::status::PlannerStatus;
    use convey_protocol::wire::{Header, RobotState};
    use convey_viz::{Event, RerunRecorder};
    let rec = rerun::RecordingStreamBuilder::new("bench")
        .buffered()
        .expect("a buffered recording");
    let recorder =
        RerunRecorder::with_stream(rec, "bench", convey_arm::ArmModel::Ur10).expect("recorder");
    let mut plain = Driver::new(8, ConventionSpec::Boltzmann { beta: 100.0 });
    let mut logged = Driver::new(8, ConventionSpec::Boltzmann { beta: 100.0 });
    let (mut a, mut b) = (Vec::with_capacity(40_000), Vec::with_capacity(40_000));
    let tasks: Vec<String> = logged
        .planner
        .tasks()
        .iter()
        .map(|t| t.name.clone())
        .collect();
    for block in 0..40 {
        for _ in 0..1000 {
            let start = Instant::now();
            plain.step();
            if block > 0 {
                a.push(start.elapsed().as_nanos() as u64);
            }
        }
        for _ in 0..1000 {
            let start = Instant::now();
            logged.step();
            if block > 0 {
                b.push(start.elapsed().as_nanos() as u64);
            }
            let p = logged.state;
            let position = p.to_array3();
            recorder.send(Event::Robot(RobotState {
                header: Header::new(1, logged.tick as u64, logged.tick as u64 * 10_000_000),
                position,
                orientation: [1.0, 0.0, 0.0, 0.0],
                joints: [2.8, -1.46, 1.9, 1.13, 1.57, 1.24],
                flags: convey_protocol::wire::StateFlags::empty(),
                last_command_seq: logged.tick as u64,
                gripper: convey_protocol::wire::GripperState::Absent,
                ..Default::default()
            }));
            if logged.tick.is_multiple_of(4) {
                let belief = tasks
                    .iter()
                    .cloned()
                    .zip(logged.planner.belief().probabilities())
                    .collect();
                recorder.send(Event::Status(Box::new(PlannerStatus {
                    seq: logged.tick as u64,
                    stamp_ns: logged.tick as u64 * 10_000_000,
                    tasks: tasks.clone(),
                    belief,
                    robot_position: Some(position),
                    ..Default::default()
                })));
            }
        }
    }
    a.sort_unstable();
    b.sort_unstable();
    println!("\nrerun recorder overhead on the tick (µs), 8 tasks, boltzmann, 39 000 ticks each:");
    println!("{:<22} {:>9} {:>9} {:>9}", "", "p50", "p90", "p99");
    for (name, r) in [("without recorder", &a), ("with recorder", &b)] {
        println!(
            "{:<22} {:>9.1} {:>9.1} {:>9.1}",
            name,
            percentile(r, 0.5),
            percentile(r, 0.9),
            percentile(r, 0.99)
        );
    }
    println!(
        "overhead: p50 {:+.1} %, p99 {:+.1} %; events dropped {}",
        100.0 * (percentile(&b, 0.5) / percentile(&a, 0.5) - 1.0),
        100.0 * (percentile(&b, 0.99) / percentile(&a, 0.99) - 1.0),
        recorder.dropped()
    );
}

fn main() {
    let only_percentiles = std::env::args().any(|a| a == "--percentiles");
    if !only_percentiles {
        let mut c = Criterion::default().configure_from_args();
        criterion_benches(&mut c);
        c.final_summary();
    }
    percentiles();
    recorder_overhead();
}
