//! Before the controller has reported a state, the executor publishes no robot state:
//! an RTDE backend's joints read zero until its first data package, and their pose is
//! not where the arm is (a dashboard drew the arm there; a planner steered from it).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use convey_arm::Joints;
use convey_node::Now;
use convey_protocol::wire::RobotState;
use convey_robot::backend::{ArmBackend, BackendError, Measured, Refusal};
use convey_robot::command_gate::CommandGate;
use convey_robot::config::RobotConfig;
use convey_robot::executor::{Executor, LoopReport, Requests};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A controller that answers only from `answers_from` reads on, at `q`.
struct LateController {
    q: Joints,
    reads: Arc<Mutex<u32>>,
    answers_from: u32,
}

impl ArmBackend for LateController {
    fn name(&self) -> &'static str {
        "late"
    }
    fn read(&mut self) -> Measured {
        let mut reads = self.reads.lock().unwrap();
        *reads += 1;
        let known = *reads > self.answers_from;
        Measured {
            q: if known { self.q } else { [0.0; 6] },
            qd: [0.0; 6],
            refused: (!known).then_some(Refusal::Disconnected),
            known,
        }
    }
    fn command(&mut self, _qd: &Joints, _dt: f64) -> Result<(), BackendError> {
        Ok(())
    }
}

#[test]
fn no_robot_state_is_published_before_the_controller_reports_one() {
    let config = RobotConfig::default();
    let chain = config.chain().unwrap();
    let home = config.home_joints(&chain).unwrap();
    let mut q = home;
    q[0] += 0.4;
    q[4] -= 0.3;
    let reads = Arc::new(Mutex::new(0));
    let mut executor = Executor {
        priority: None,
        ..Executor::from_config(
            Box::new(LateController {
                q,
                reads: reads.clone(),
                answers_from: 300,
            }),
            &config,
            chain.clone(),
            home,
            7,
        )
    };
    let (_gate, mut watchdog) = CommandGate::new(Duration::from_millis(100));
    let (requests, report) = (Requests::default(), LoopReport::default());
    let mut published: Vec<(u32, RobotState)> = Vec::new();
    let mut state = executor.start(&report);
    for _ in 0..600 {
        let at = *reads.lock().unwrap() + 1;
        executor.tick(
            Now::read(),
            &mut state,
            &mut watchdog,
            &requests,
            &report,
            &mut |s| published.push((at, *s)),
        );
    }
    let (first_at, first) = published
        .first()
        .expect("nothing published once the controller answered");
    assert!(
        *first_at > 300,
        "a state was published at read {first_at}, before the controller answered"
    );
    assert_eq!(first.joints, q, "the first state is not the measured one");
    assert_eq!(first.header.seq, 1);
    let pose = chain.forward(&q);
    let off: f64 = (0..3)
        .map(|i| (first.position[i] - pose.tip.translation.vector[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        off < 1e-9,
        "the first position is {off} m from the measured joints' pose"
    );
}
