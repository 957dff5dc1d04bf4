//! The live tick's allocation guard: a tick that allocates is counted in
//! `LoopReport::tick_allocations` (robot/status), and the tick's own log lines — which
//! format, and may allocate — are not, with a subscriber writing them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_arm::Joints;
use convey_node::Now;
use convey_protocol::wire::{ExecutorCommand, Header};
use convey_robot::backend::{ArmBackend, BackendError, Measured, Refusal};
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, Requests};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// An arm whose controller refuses motion every other 10 ticks (so the tick logs each
/// change) and, if `allocate`, whose command path allocates.
struct Flaky {
    q: Joints,
    reads: u64,
    allocate: bool,
}

impl ArmBackend for Flaky {
    fn name(&self) -> &'static str {
        "flaky"
    }
    fn read(&mut self) -> Measured {
        self.reads += 1;
        Measured {
            q: self.q,
            qd: [0.0; 6],
            refused: (self.reads / 10 % 2 == 1).then_some(Refusal::ProtectiveStop),
            known: true,
        }
    }
    fn command(&mut self, qd: &Joints, _dt: f64) -> Result<(), BackendError> {
        if self.allocate {
            std::hint::black_box(qd.to_vec());
        }
        // Every command fails: one more log line on each change.
        Err(BackendError::NotConnected)
    }
}

/// Ticks of an executor on `backend`, with fresh commands, logs written to nowhere;
/// the allocations the guard counted.
fn run(allocate: bool, ticks: u64) -> u64 {
    let config = RobotConfig::default();
    let chain = config.chain().unwrap();
    let home = config.home_joints(&chain).unwrap();
    let mut executor = Executor {
        priority: None,
        ..Executor::from_config(
            Box::new(Flaky {
                q: home,
                reads: 0,
                allocate,
            }),
            &config,
            chain,
            home,
            7,
        )
    };
    let (gate, mut watchdog) = CommandGate::new(Duration::from_millis(100));
    let (requests, report) = (Requests::default(), LoopReport::default());
    let mut state = executor.start(&report);
    let (base, base_ns) = (Instant::now(), 1_000_000_000_000u64);
    let subscriber = tracing_subscriber::fmt()
        .with_writer(std::io::sink)
        .with_max_level(tracing::Level::DEBUG)
        .finish();
    tracing::subscriber::with_default(subscriber, || {
        for i in 0..ticks {
            let now = Now {
                instant: base + Duration::from_millis(2 * i),
                wall_ns: base_ns + i * 2_000_000,
            };
            let command = ExecutorCommand {
                header: Header::new(3, i + 1, now.wall_ns),
                linear: [0.05, 0.0, 0.0],
                operator_seq: i + 1,
                operator_stamp_ns: now.wall_ns,
                engaged: true,
                ..Default::default()
            };
            gate.offer(&command.encode(), now.wall_ns, now.instant)
                .unwrap();
            executor.tick(
                now,
                &mut state,
                &mut watchdog,
                &requests,
                &report,
                &mut |_| {},
            );
        }
    });
    report.tick_allocations.load(Ordering::Relaxed)
}

#[test]
fn a_tick_that_allocates_is_counted_and_its_log_lines_are_not() {
    let clean = run(false, 100);
    assert_eq!(
        clean, 0,
        "100 ticks with 10 refusal changes logged: {clean} allocations counted"
    );
    let allocating = run(true, 100);
    eprintln!("a command path that allocates once per tick: {allocating} counted in 100 ticks");
    assert_eq!(
        allocating, 100,
        "one allocation per tick, counted once each"
    );
}
