//! Several simulated arms in one control thread (`convey-robot run --robots`): each
//! follows only its own commands, publishes its own state stream, and all come to
//! rest on shutdown.
#![allow(clippy::unwrap_used)] // tests fail loudly

use convey_protocol::wire::{ExecutorCommand, Header, RobotState};
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, PooledArm, Requests};
use convey_robot::sim::SimArm;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

#[test]
fn each_pooled_arm_follows_its_own_commands_and_all_stop_at_rest() {
    let config = RobotConfig::default();
    let chain = config.chain().unwrap();
    let home = config.home_joints(&chain).unwrap();
    let mut gates = Vec::new();
    let mut arms = Vec::new();
    for stream_id in [11, 22] {
        let (gate, watchdog) = CommandGate::new(Duration::from_millis(100));
        gates.push(Arc::new(gate));
        arms.push(PooledArm {
            executor: Executor {
                priority: None,
                ..Executor::from_config(
                    Box::new(SimArm::new(&chain, home)),
                    &config,
                    chain.clone(),
                    home,
                    stream_id,
                )
            },
            watchdog,
            requests: Arc::new(Requests::default()),
            report: Arc::new(LoopReport::default()),
        });
    }
    let requests: Vec<Arc<Requests>> = arms.iter().map(|a| a.requests.clone()).collect();
    // Only arm 0 is commanded, along +x, for half a second; then both shut down.
    let feeder_gate = gates[0].clone();
    let feeder = std::thread::spawn(move || {
        let start = Instant::now();
        let mut seq = 0;
        while start.elapsed() < Duration::from_millis(500) {
            seq += 1;
            let now = convey_protocol::clock::now_ns();
            let command = ExecutorCommand {
                header: Header::new(5, seq, now),
                linear: [0.05, 0.0, 0.0],
                operator_seq: seq,
                operator_stamp_ns: now,
                engaged: true,
                ..Default::default()
            };
            feeder_gate
                .offer(&command.encode(), now, Instant::now())
                .unwrap();
            std::thread::sleep(Duration::from_millis(10));
        }
        for r in &requests {
            r.shutdown.store(true, Ordering::Relaxed);
        }
    });
    let mut states: [Vec<RobotState>; 2] = [Vec::new(), Vec::new()];
    // It returns once every arm is at rest (its joints commanded to zero).
    Executor::run_many(&mut arms, |i, state| states[i].push(*state));
    feeder.join().unwrap();
    for (i, arm_states) in states.iter().enumerate() {
        assert!(
            arm_states.len() > 50,
            "arm {i}: {} states",
            arm_states.len()
        );
        assert!(arm_states.iter().all(|s| s.header.stream_id == [11, 22][i]));
        assert!(
            arm_states
                .windows(2)
                .all(|w| w[1].header.seq == w[0].header.seq + 1),
            "arm {i}: its state stream skips"
        );
    }
    let moved = |s: &Vec<RobotState>| s.last().unwrap().position[0] - s[0].position[0];
    assert!(
        moved(&states[0]) > 0.01,
        "arm 0 moved {} m",
        moved(&states[0])
    );
    assert!(
        moved(&states[1]).abs() < 1e-9,
        "arm 1 moved {} m",
        moved(&states[1])
    );
    assert!(
        arms.iter()
            .all(|a| a.report.ticks.load(Ordering::Relaxed) > 200)
    );
}
