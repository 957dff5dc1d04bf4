//! The executor's per-tick kinematics on the UR10: velocity IK alone (FK, Jacobian and
//! 6×6 damped least squares), the collision guard's clearances alone (FK, the links'
//! capsules against the table and each other, with their closing speeds) and the
//! whole control tick (Cartesian limits, IK, collision guard, joint limits), also with
//! a 15 cm tool on the flange and four objects on the table (the guard then checks six
//! capsules against each, and the tool against the table and four links). Criterion measures the medians; a second pass times
//! single calls along a reach to report p50/p99/max, which criterion does not. The
//! baseline in the same run is bare forward kinematics.
//!
//! `cargo bench -p convey-robot --bench ik_step` (`-- --percentiles` for the table only)
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_arm::collision::{self, ABOVE_TABLE, Obstacle, SELF_PAIRS, UR_CAPSULES};
use convey_arm::tool_down;
use convey_arm::{DOF, Joints};
use convey_math::Vector;
use convey_robot::arm_control::{ArmController, Motion};
use convey_robot::backend::Measured;
use convey_robot::config::RobotConfig;
use criterion::Criterion;
use nalgebra::Vector3;
use std::hint::black_box;
use std::time::Instant;

const DT: f64 = 0.002;

/// A kinematic UR10 sweeping back and forth across the scene, so every measured
/// call sees a fresh joint state.
struct Sweep {
    controller: ArmController,
    q: Joints,
    qd: Joints,
    tick: u64,
}

/// A busy table: the scene's soup can and notepad, the drawer's cabinet and a post.
fn objects() -> Vec<Obstacle> {
    vec![
        Obstacle::fixed("soup_can", [0.75, 0.35, 0.035], [0.75, 0.35, 0.065], 0.035).to_grasp(),
        Obstacle::fixed("notepad", [0.70, -0.35, 0.005], [0.80, -0.35, 0.005], 0.005),
        Obstacle::fixed("cabinet", [1.0, -0.5, 0.15], [1.0, -0.2, 0.15], 0.05),
        Obstacle::fixed("post", [0.3, 0.45, 0.0], [0.3, 0.45, 0.6], 0.04),
    ]
}

impl Sweep {
    /// With a 15 cm gripper on the flange and [`objects`] on the table.
    fn with_objects() -> Sweep {
        let mut sweep = Sweep::new();
        let gripper = collision::Tool {
            length: 0.15,
            radius: 0.045,
        };
        sweep.controller = sweep
            .controller
            .with_obstacles(objects())
            .with_tool(Some(gripper));
        sweep
    }

    fn new() -> Sweep {
        let config = RobotConfig::default();
        let chain = config.chain().expect("built-in URDF");
        let home = config.home_joints(&chain).expect("reachable home");
        Sweep {
            controller: config.controller(chain, home),
            q: home,
            qd: [0.0; DOF],
            tick: 0,
        }
    }

    /// A twist that sweeps and turns: linear (m/s) and angular (rad/s).
    fn command(&self) -> (Vector, [f64; 3]) {
        let phase = (self.tick as f64 * DT * 0.5).sin();
        (
            Vector::new3(0.05, 0.25 * phase, -0.05 * phase),
            [0.0, 0.1 * phase, 0.3 * phase],
        )
    }

    fn step(&mut self) {
        let (linear, angular) = self.command();
        let measured = Measured {
            q: self.q,
            qd: self.qd,
            refused: None,
            known: true,
        };
        let step = self.controller.step(
            &measured,
            Motion::Follow {
                linear,
                angular,
                speed_scale: 1.0,
            },
            DT,
        );
        self.qd = step.qd;
        for i in 0..DOF {
            self.q[i] += self.qd[i] * DT;
        }
        self.tick += 1;
    }

    fn ik(&self) -> f64 {
        let c = &self.controller;
        let frames = c.chain.forward(&self.q);
        let (v, w) = self.command();
        let step = c.ik.solve(
            &c.chain,
            &self.q,
            &frames,
            Vector3::new(v.get(0), v.get(1), v.get(2)),
            Vector3::from(w),
            &tool_down(),
        );
        step.qd[0]
    }

    fn clearances(&self) -> f64 {
        let c = &self.controller;
        let frames = c.chain.forward(&self.q);
        let mut least = f64::INFINITY;
        for i in ABOVE_TABLE {
            let table = c.clearances.table_z;
            let clearance =
                collision::above_plane(&c.chain, &frames, &UR_CAPSULES[i], table, &self.qd);
            least = least.min(clearance.distance - clearance.closing_speed * DT);
        }
        for pair in SELF_PAIRS {
            let clearance = collision::of_pair(&c.chain, &frames, pair, &self.qd);
            least = least.min(clearance.distance - clearance.closing_speed * DT);
        }
        least
    }

    fn fk(&self) -> f64 {
        self.controller
            .chain
            .forward(&self.q)
            .tip
            .translation
            .vector
            .x
    }
}

fn criterion_benches(c: &mut Criterion) {
    let mut sweep = Sweep::new();
    c.bench_function("forward kinematics (baseline)", |b| {
        b.iter(|| {
            sweep.step();
            black_box(sweep.fk())
        })
    });
    c.bench_function("velocity IK (DLS, 6-DoF)", |b| {
        b.iter(|| {
            sweep.step();
            black_box(sweep.ik())
        })
    });
    c.bench_function("capsule clearances (FK, table, 8 pairs)", |b| {
        b.iter(|| {
            sweep.step();
            black_box(sweep.clearances())
        })
    });
    c.bench_function("control tick", |b| b.iter(|| sweep.step()));
    let mut busy = Sweep::with_objects();
    c.bench_function("control tick, tool, 4 objects", |b| b.iter(|| busy.step()));
}

fn percentile(sorted: &[u64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted.get(i).copied().unwrap_or(0) as f64 / 1000.0
}

fn percentiles() {
    println!("\nsingle-call latency along a sweep (µs), UR10, 20 000 calls each:");
    println!(
        "{:<28} {:>8} {:>8} {:>8} {:>8}",
        "what", "p50", "p90", "p99", "max"
    );
    type Call = fn(&mut Sweep) -> f64;
    type Make = fn() -> Sweep;
    let tick: Call = |s| {
        s.step();
        0.0
    };
    let calls: [(&str, Call, Make); 5] = [
        ("forward kinematics", |s| s.fk(), Sweep::new),
        ("velocity IK (DLS, 6-DoF)", |s| s.ik(), Sweep::new),
        ("capsule clearances", |s| s.clearances(), Sweep::new),
        ("control tick", tick, Sweep::new),
        ("control tick, tool, 4 objects", tick, Sweep::with_objects),
    ];
    for (name, call, make) in calls {
        let mut sweep = make();
        let mut record = Vec::with_capacity(20_000);
        for k in 0..21_000 {
            sweep.step();
            let start = Instant::now();
            black_box(call(&mut sweep));
            if k >= 1000 {
                record.push(start.elapsed().as_nanos() as u64);
            }
        }
        record.sort_unstable();
        println!(
            "{:<28} {:>8.2} {:>8.2} {:>8.2} {:>8.2}",
            name,
            percentile(&record, 0.5),
            percentile(&record, 0.9),
            percentile(&record, 0.99),
            *record.last().unwrap_or(&0) as f64 / 1000.0
        );
    }
}

fn main() {
    if !std::env::args().any(|a| a == "--percentiles") {
        let mut c = Criterion::default().configure_from_args();
        criterion_benches(&mut c);
        c.final_summary();
    }
    percentiles();
}
