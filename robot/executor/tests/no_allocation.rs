//! The executor's control tick touches neither the heap nor a lock shared with the
//! network: following fresh commands on the kinematic arm, resting on the watchdog,
//! and every tick while the controller is gone (each command fails). Counted on the
//! test's own thread (`allocation-counter`).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_arm::Joints;
use convey_node::Now;
use convey_protocol::wire::{EXECUTOR_COMMAND_LEN, ExecutorCommand, GripperRequest, Header};
use convey_robot::backend::{ArmBackend, BackendError, Measured, Refusal};
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, Requests, Tick};
use convey_robot::sim::SimArm;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// A UR controller that has gone away: it refuses motion and every command fails.
struct GoneController {
    q: Joints,
}

impl ArmBackend for GoneController {
    fn name(&self) -> &'static str {
        "gone"
    }
    fn read(&mut self) -> Measured {
        Measured {
            q: self.q,
            qd: [0.0; 6],
            refused: Some(Refusal::Disconnected),
            known: true,
        }
    }
    fn command(&mut self, _qd: &Joints, _dt: f64) -> Result<(), BackendError> {
        Err(BackendError::NotConnected)
    }
}

fn executor(backend: Box<dyn ArmBackend>, config: &RobotConfig, home: Joints) -> Executor {
    Executor::from_config(backend, config, config.chain().unwrap(), home, 7)
}

fn command(seq: u64, stamp_ns: u64, engaged: bool) -> [u8; EXECUTOR_COMMAND_LEN] {
    ExecutorCommand {
        header: Header::new(3, seq, stamp_ns),
        linear: [0.05, 0.02, -0.01],
        angular: [0.0, 0.1, 0.0],
        operator_seq: seq,
        operator_stamp_ns: stamp_ns,
        engaged,
        // A new gripper request every 50 commands: carried out or refused, both
        // without allocating.
        gripper: GripperRequest {
            id: (seq / 50 % 1000) as u16 + 1,
            close: (seq / 50).is_multiple_of(2),
        },
        ..Default::default()
    }
    .encode()
}

#[test]
fn control_ticks_do_not_allocate() {
    let mut config = RobotConfig::default();
    config.gripper.driver = convey_robot::config::GripperDriver::ToolDigitalOutput;
    let chain = config.chain().unwrap();
    let home = config.home_joints(&chain).unwrap();
    for (name, backend) in [
        (
            "sim, following",
            Box::new(SimArm::new(&chain, home).with_gripper(config.gripper.tool_output()))
                as Box<dyn ArmBackend>,
        ),
        ("controller gone", Box::new(GoneController { q: home })),
    ] {
        let mut executor = executor(backend, &config, home);
        let (gate, mut watchdog) = CommandGate::new(Duration::from_millis(100));
        let (requests, report) = (Requests::default(), LoopReport::default());
        let mut published = 0u64;
        let mut publish = |_: &convey_protocol::wire::RobotState| published += 1;
        let mut state = executor.start(&report);
        // The ticks run on a made-up clock, 2 ms apart, however fast they run here.
        let (base, base_ns) = (Instant::now(), 1_000_000_000_000u64);
        let at = |i: u64| Now {
            instant: base + Duration::from_millis(2 * i),
            wall_ns: base_ns + i * 2_000_000,
        };
        let mut run = |from: u64, ticks: u64, state: &mut _, executor: &mut Executor| {
            for i in from..from + ticks {
                let now = at(i);
                // Commands for the first half, then silence: the watchdog fires.
                if i < from + ticks / 2 {
                    let bytes = command(i + 1, now.wall_ns, true);
                    gate.offer(&bytes, now.wall_ns, now.instant).unwrap();
                }
                let tick =
                    executor.tick(now, state, &mut watchdog, &requests, &report, &mut publish);
                assert_eq!(tick, Tick::Continue);
            }
        };
        run(0, 200, &mut state, &mut executor);
        let during = allocation_counter::measure(|| {
            run(200, 1000, &mut state, &mut executor);
        })
        .count_total;
        assert_eq!(
            during, 0,
            "{name}: {during} allocations in 1000 control ticks"
        );
        assert!(report.ticks.load(Ordering::Relaxed) >= 1200, "{name}");
        if name == "controller gone" {
            assert_eq!(report.backend_errors.load(Ordering::Relaxed), 1200);
            assert_eq!(report.refusal(), Some(Refusal::Disconnected));
        }
        assert!(published > 0, "{name}: no state published");
        let gripper = &report.gripper;
        let decided = gripper.done.load(Ordering::Relaxed)
            + gripper.refused_moving.load(Ordering::Relaxed)
            + gripper.refused_stopped.load(Ordering::Relaxed);
        assert!(
            decided >= 10,
            "{name}: only {decided} gripper requests decided"
        );
    }
}
