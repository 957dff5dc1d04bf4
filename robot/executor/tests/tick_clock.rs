//! The control tick runs on the clock it is given: the watchdog's timeout and the
//! robot states' stamps are counted on it, however fast the ticks run here.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_node::Now;
use convey_protocol::wire::{ExecutorCommand, Header, RobotState, StateFlags};
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, Requests};
use convey_robot::sim::SimArm;
use std::time::{Duration, Instant};

#[test]
fn the_watchdog_and_the_stamps_count_on_the_ticks_clock() {
    let config = RobotConfig::default();
    let chain = config.chain().unwrap();
    let home = config.home_joints(&chain).unwrap();
    let mut executor = Executor {
        priority: None,
        ..Executor::from_config(
            Box::new(SimArm::new(&chain, home)),
            &config,
            chain.clone(),
            home,
            7,
        )
    };
    let timeout = Duration::from_millis(100);
    let (gate, mut watchdog) = CommandGate::new(timeout);
    let (requests, report) = (Requests::default(), LoopReport::default());
    let (base, base_ns) = (Instant::now(), 1_700_000_000_000_000_000u64);
    let period_ms = (1000.0 / config.rate_hz) as u64;
    let at = |tick: u64| Now {
        instant: base + Duration::from_millis(period_ms * tick),
        wall_ns: base_ns + tick * period_ms * 1_000_000,
    };
    let mut state = executor.start(&report);
    let mut published: Vec<(u64, RobotState)> = Vec::new();
    let last_command = 50;
    for tick in 0..200 {
        let now = at(tick);
        if tick <= last_command {
            let command = ExecutorCommand {
                header: Header::new(9, tick + 1, now.wall_ns),
                linear: [0.05, 0.0, 0.0],
                operator_seq: tick + 1,
                operator_stamp_ns: now.wall_ns,
                engaged: true,
                ..Default::default()
            };
            gate.offer(&command.encode(), now.wall_ns, now.instant)
                .unwrap();
        }
        executor.tick(
            now,
            &mut state,
            &mut watchdog,
            &requests,
            &report,
            &mut |s| published.push((tick, *s)),
        );
    }
    for (tick, s) in &published {
        assert_eq!(s.header.stamp_ns, at(*tick).wall_ns, "tick {tick}'s stamp");
    }
    let fired = |s: &RobotState| s.flags.contains(StateFlags::WATCHDOG);
    let first = published
        .iter()
        .find(|(_, s)| fired(s))
        .map(|(tick, _)| *tick)
        .expect("the watchdog never fired on the tick's clock");
    let silent_ms = (first - last_command) * period_ms;
    let publish_ms = (1000.0 / config.state_rate_hz) as u64;
    eprintln!("the watchdog fired {silent_ms} ms after the last command, on the tick's clock");
    assert!(
        silent_ms > timeout.as_millis() as u64
            && silent_ms <= timeout.as_millis() as u64 + publish_ms + period_ms,
        "the watchdog fired {silent_ms} ms after the last command on the tick's clock"
    );
    assert!(
        published
            .iter()
            .filter(|(tick, _)| *tick < first)
            .all(|(_, s)| !fired(s)),
        "the watchdog fired before its timeout"
    );
}
