//! A hold (`robot/hold`) brings the arm to rest under fresh commands that ask it to
//! move, keeps it there — homing included — and lets it follow again once released.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_node::Now;
use convey_protocol::wire::{ExecutorCommand, Header, RobotState};
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, Requests};
use convey_robot::holdback::Holdback;
use convey_robot::sim::SimArm;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

fn speed(s: &RobotState) -> f64 {
    s.linear_velocity.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[test]
fn a_held_arm_stops_under_fresh_commands_ignores_homing_and_follows_once_released() {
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
    let (gate, mut watchdog) = CommandGate::new(Duration::from_millis(100));
    let (requests, report) = (Requests::default(), LoopReport::default());
    let (base, base_ns) = (Instant::now(), 1_700_000_000_000_000_000u64);
    let period_ms = (1000.0 / config.rate_hz) as u64;
    let mut state = executor.start(&report);
    let mut last: Option<RobotState> = None;
    // Ticks 0–999 (2 s at 500 Hz): a fresh command at 0.1 m/s on every tick; held from
    // tick 300, homing asked at 500, released at 700.
    let mut speeds = Vec::new();
    for tick in 0..1000u64 {
        let now = Now {
            instant: base + Duration::from_millis(period_ms * tick),
            wall_ns: base_ns + tick * period_ms * 1_000_000,
        };
        match tick {
            300 => requests.hold.store(true, Ordering::Relaxed),
            500 => requests.home.store(true, Ordering::Relaxed),
            700 => {
                requests.home.store(false, Ordering::Relaxed);
                requests.hold.store(false, Ordering::Relaxed);
            }
            _ => {}
        }
        let command = ExecutorCommand {
            header: Header::new(9, tick + 1, now.wall_ns),
            linear: [0.1, 0.0, 0.0],
            operator_seq: tick + 1,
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
            &mut |s| last = Some(*s),
        );
        speeds.push((
            tick,
            last.map_or(0.0, |s| speed(&s)),
            last.map(|s| s.position),
        ));
    }
    let at = |tick: u64| speeds[tick as usize];
    assert!(
        at(299).1 > 0.09,
        "not following before the hold: {:?}",
        at(299)
    );
    // To rest within 0.2 s of the hold, and still there, not homing, until released.
    let rest_from = at(400).2.unwrap();
    for tick in 400..700 {
        let (_, v, position) = at(tick);
        assert_eq!(v, 0.0, "moving at tick {tick} while held");
        assert_eq!(
            position.unwrap(),
            rest_from,
            "moved at tick {tick} while held"
        );
    }
    assert_eq!(
        report.holdback(1000),
        Some(Holdback::Held),
        "the status does not say the arm is held"
    );
    assert!(
        at(999).1 > 0.09,
        "not following after the release: {:?}",
        at(999)
    );
}
